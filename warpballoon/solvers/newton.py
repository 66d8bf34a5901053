"""Newton–Raphson equilibrium under pressure, volume or gas control (sparse direct solves).

Unknowns are the admissible node motions q (x = x₀ + T q, T from the boundary
conditions) and, under volume or gas control, the pressure p:

    pressure control:  Kₜ dq = f,             Kₜ = Tᵀ(K − p ∂²V) T
    volume control:    [Kₜ  −b; −bᵀ  0] [dq; dp] = [f; V − V*],  b = Tᵀ ∂V/∂x
    enclosed gas:      [Kₜ  −b; −bᵀ  G'] [dq; dp] = [f; V − G(p)]

where f are the out-of-balance forces and G(p) is the volume the gas fills at pressure p
(a fixed volume is G = V*, G' = 0).  Residual and tangent come from the same energy: the
tangent is the sum of the terms' closed-form Hessians.  The bordered systems are solved
with one factorization of Kₜ (:func:`warpballoon.linalg.solve_bordered`), and the
factorization's symbolic analysis is reused while the sparsity pattern holds.

Globalisation: under pressure control the total potential Π = E − pV exists, and a step
is accepted by an Armijo test on Π; so it is under gas control, where Π = E + Φ(V) with Φ
the gas's potential (dΦ/dV = −p(V), :meth:`~warpballoon.loads.GasLaw.potential`: the
pressure eliminated, the bordered step is Newton's step on Π).  Under volume control (a
saddle point) and wherever Π is flat to rounding or the step does not descend it, by an
Armijo test on the squared scaled residual (force scale fixed for the solve).  A step that
lowers the largest nodal residual — the convergence measure — is accepted too (a filter of
the two), except against a gas potential that rises.  A step that no backtracking makes
acceptable raises a Levenberg–Marquardt shift of the tangent.

Chord steps: once a full step has cut the error a hundredfold (the quadratic basin), the
next step first reuses the tangent already factorized; with e the error, it contracts by
about e_previous · e / e_previous² = e / e_previous as well, so the closing iteration of
a step (typically 1e-5 → 1e-10) needs neither a new Hessian nor a factorization.  It is
kept only if it cuts the error tenfold; otherwise the iteration goes on with a fresh
tangent.
"""

from __future__ import annotations

import time

import numpy as np

from .. import linalg
from ..model import Control, Model, State

ARMIJO = 1e-4
CHORD_BASIN = 1e-2  # a full step that cut the error by this factor or more allows chord steps
CHORD_RATE = 0.1    # a chord step is kept while it cuts the error by this factor or more
BULK_CONTINUATION = (0.1, 0.3)  # κ scales of the passes before a step's own (bulk_continued_solve)
SOFT_BULK_TOL = 1e-6  # their tolerance: the stiff pass settles the rest
BULK_FIRST_TRY = 10  # Newton iterations a step gets at full κ before the continuation


def force_scale(model: Model, x: np.ndarray, pressure: float) -> float:
    """Pressure-force scale max(|p|, the model's ``pressure_floor``)·(mean current nodal
    area of the loaded surface), N: residuals are measured in it."""
    return max(abs(pressure), model.pressure_floor, 1e-300) * model.pressure.mean_nodal_area(x)


def residual_norms(model: Model, x: np.ndarray, control: Control, history: dict) -> tuple[np.ndarray, float, float]:
    """Projected out-of-balance forces (n, 3), their largest nodal magnitude (N) and the
    total potential (J) under ``control``."""
    e, f = model.energy_forces(x, control, history)
    with np.errstate(over="ignore", invalid="ignore"):  # a wild line-search trial reads as inf: rejected
        return f, float(np.sqrt(np.max(np.sum(f * f, axis=1)))), e


class NewtonStats:
    """Wall time (s) split into forces, Hessian assembly, factorization and solves."""

    def __init__(self):
        self.forces = self.hessian = self.factorize = self.solve = 0.0
        self.factorizations = self.iterations = self.chord_steps = 0

    def as_dict(self) -> dict:
        return {"iterations": self.iterations, "factorizations": self.factorizations,
                "chord_steps": self.chord_steps, "forces_s": self.forces, "hessian_s": self.hessian,
                "factorize_s": self.factorize, "solve_s": self.solve}


def newton_solve(model: Model, state: State, control: Control, *, tol: float = 1e-8, max_iter: int = 60,
                 solver=None, stats: NewtonStats | None = None) -> tuple[State, bool]:
    """Solve one load step from ``state`` under ``control`` (pressure, volume or gas: see
    :class:`~warpballoon.model.Control`).

    ``solver`` is a :mod:`warpballoon.linalg` solver (kept by the caller so the symbolic
    analysis is reused across steps; default a fresh one).  Converged when the largest
    nodal residual force is below ``tol`` × the pressure-force scale and, under volume or
    gas control, |V − G(p)| < ``tol`` · |G(p)| (the target volume).  Returns (new state,
    converged).  A pressure-controlled step at p = 0 has no force scale unless the model
    has a ``pressure_floor``.
    """
    if model.pressure is None:
        raise ValueError("newton_solve needs a model with a pressure term")
    mode = control.mode
    gas = control.gas
    if mode == "gas":
        target, slope = gas.volume_at, gas.dvolume_dp
    elif mode == "volume":
        target, slope = (lambda p: control.volume), (lambda p: 0.0)
    solver = solver or linalg.make_solver()
    stats = stats or NewtonStats()
    history = state.history
    st = state.copy()
    x, p = st.x, (st.pressure if mode != "pressure" else float(control.pressure))
    if mode == "gas" and p <= 0:
        p = gas.pressure(model.volume(x))
    t = model.bc.reduced_basis()
    tt = t.T.tocsr()
    shift = 0.0

    # the merit function's force scale is fixed for the solve (a scale that moved with p
    # would reward steps towards p = 0); from a stress-free start it is set by the first
    # Newton step's pressure
    merit_scale = [force_scale(model, x, p) if p != 0.0 or model.pressure_floor > 0 else None]

    def measure(x, p):
        """(forces, constraint, max-norm error, squared scaled residual, potential)."""
        t0 = time.perf_counter()
        f, fmax, energy = residual_norms(model, x, control.at(pressure=p), history)
        stats.forces += time.perf_counter() - t0
        err = fmax / force_scale(model, x, p)
        fs = merit_scale[0] or 1.0
        with np.errstate(over="ignore", invalid="ignore"):
            merit = float(np.sum((f / fs) ** 2)) if merit_scale[0] or fmax == 0.0 else np.inf
        c = 0.0
        if mode != "pressure":
            if p <= 0 and mode == "gas":
                return f, np.inf, np.inf, np.inf, np.inf
            v_target = target(p)
            volume = model.volume(x)
            c = volume - v_target
            err = max(err, abs(c) / abs(v_target))
            merit += (c / v_target) ** 2
            if mode == "gas":  # the sealed balloon's potential E(x) + Φ(V(x)): energy holds E − pV
                energy += p * volume + gas.potential(volume)
        return f, c, err, merit, energy

    def bordered_step(fr, c, b):
        t0 = time.perf_counter()
        if mode != "pressure":
            dq, dp = linalg.solve_bordered(solver, b, slope(p), fr, c)
        else:
            dq, dp = solver.solve(fr), 0.0
        stats.solve += time.perf_counter() - t0
        return dq, dp

    f, c, err, merit, energy = measure(x, p)
    it = 0
    chord = False  # whether the factorized tangent may serve the next step
    for it in range(1, max_iter + 1):
        if err < tol:
            it -= 1
            break
        fr = tt @ f.ravel()
        b = tt @ model.volume_gradient(x).ravel() if mode != "pressure" else None
        if chord:
            try:
                dq, dp = bordered_step(fr, c, b)
            except linalg.SingularMatrix:
                dq = None
            if dq is not None and np.all(np.isfinite(dq)) and np.isfinite(dp):
                x_try, p_try = x + (t @ dq).reshape(-1, 3), p + dp
                f_try, c_try, err_try, merit_try, energy_try = measure(x_try, p_try)
                if err_try <= CHORD_RATE * err:
                    stats.iterations += 1
                    stats.chord_steps += 1
                    x, p, f, c, err, merit, energy = x_try, p_try, f_try, c_try, err_try, merit_try, energy_try
                    continue
            chord = False
        t0 = time.perf_counter()
        a = model.reduced_hessian(x, control.at(pressure=p), history)
        stats.hessian += time.perf_counter() - t0
        stats.iterations += 1
        on_diag = np.flatnonzero(np.repeat(np.arange(a.shape[0]), np.diff(a.indptr)) == a.indices)
        diag = np.abs(a.data[on_diag])
        accepted = False
        for _attempt in range(6):
            # the damping has a floor: nodes held only by slack or wrinkled (tension-field)
            # elements have a near-zero diagonal, and a purely proportional shift would
            # leave their motion undamped (the first pre-inflation step then stalls)
            a_s, used_shift = a, shift
            if shift != 0.0:  # on the stored diagonal, so the sparsity pattern stays
                a_s = a.copy()
                a_s.data[on_diag] += shift * np.maximum(diag, 1e-2 * diag.mean())
            dq = None
            try:
                t0 = time.perf_counter()
                solver.factorize(a_s)
                stats.factorize += time.perf_counter() - t0
                stats.factorizations += 1
                dq, dp = bordered_step(fr, c, b)
            except linalg.SingularMatrix:
                dq = None
            if dq is not None and np.all(np.isfinite(dq)) and np.isfinite(dp):
                dx = (t @ dq).reshape(-1, 3)
                if merit_scale[0] is None and p + dp != 0.0:
                    merit_scale[0] = force_scale(model, x, p + dp)
                    merit = measure(x, p)[3]
                # dΠ/ds along the step; under gas control Π = E + Φ(V) has the gradient
                # −f + (p − p_gas(V)) ∂V/∂x at an iterate whose p is not yet the gas's
                slope_pi = -float(fr @ dq)
                if mode == "gas":
                    slope_pi += (p - gas.pressure(c + target(p))) * float(b @ dq)  # c + target: V(x)
                use_potential = mode in ("pressure", "gas") and slope_pi < 0.0
                step = 1.0
                for _ls in range(10):
                    x_try = x + step * dx
                    p_try = p + step * dp
                    f_try, c_try, err_try, merit_try, energy_try = measure(x_try, p_try)
                    flat = abs(energy_try - energy) <= 1e-12 * max(abs(energy), 1e-300)
                    if use_potential and not flat:
                        ok = energy_try <= energy + ARMIJO * step * slope_pi
                    else:
                        ok = merit_try <= (1.0 - 2.0 * ARMIJO * step) * merit
                    # a filter of two measures: the smooth merit above, or the largest
                    # nodal residual (the convergence measure) going down; a gas potential
                    # is not overruled: with stick–slip friction, a node whose slip tangent
                    # has no stiffness along the slip was carried back and forth across its
                    # anchor by steps that each lowered the largest residual a little
                    ok = ok or (err_try < err and not (mode == "gas" and use_potential and not flat))
                    if ok and np.isfinite(err_try):
                        accepted = True
                        break
                    step *= 0.5
            if accepted:
                # Levenberg–Marquardt: a step the line search had to cut hard means the
                # tangent is near singular (a stress-free membrane's inextensional modes),
                # so damp the next one; a full step relaxes the damping again.
                if step < 0.25:
                    shift = 1e-4 if shift == 0.0 else min(shift * 10.0, 1e6)
                else:
                    shift = shift * 0.1 if shift > 1e-8 else 0.0
                break
            shift = 1e-4 if shift == 0.0 else shift * 10.0
        if not accepted:
            break
        chord = step == 1.0 and used_shift == 0.0 and err_try <= CHORD_BASIN * err
        x, p, f, c, err, merit, energy = x_try, p_try, f_try, c_try, err_try, merit_try, energy_try
    st.x = x
    st.pressure = p
    st.volume = model.volume(x)
    st.iterations = it
    st.residual = err
    return st, err < tol


def bulk_continued_solve(model: Model, state: State, control: Control, *, tol: float = 1e-8,
                         scales: tuple[float, ...] | None = None, first_try: int = BULK_FIRST_TRY,
                         **kwargs) -> tuple[State, bool]:
    """:func:`newton_solve` through a continuation in the bulk penalty, for a model with a
    nearly incompressible solid (:meth:`~warpballoon.model.Model.bulk_penalty`); any other
    model is solved directly.

    With κ ≫ μ (tissue: κ/c about 2·10⁴) Newton's quadratic model of the energy holds
    over a short step only: the full step overshoots by orders of magnitude in energy and
    the line search halves it several times per iteration, 70 iterations for a 50 Pa step
    of the continuum catheter.  A step that Newton does not solve at full κ within
    ``first_try`` iterations (a small step from a good prediction takes 3) is solved again
    from ``state``, first with κ·s for each s of ``scales`` (default
    :data:`BULK_CONTINUATION`, through ``Control.bulk_scale``; tolerance max(``tol``,
    :data:`SOFT_BULK_TOL`)), each pass from the last, which leaves the stiff pass only the
    volumetric correction (about 3 iterations).  The answer is the stiff pass's: the
    softer passes only move its start.  A soft pass that fails is skipped; a stiff pass
    that fails from the soft start is solved again from ``state``, as plain Newton would
    have been, so a step that fails costs up to about 4 times ``max_iter`` (the soft
    pre-stretch of a soft matrix needs the soft passes' full ``max_iter``: a third did not
    do).  The returned State's ``iterations`` counts every pass; ``kwargs`` go to
    :func:`newton_solve`."""
    max_iter = kwargs.pop("max_iter", 60)
    scales = BULK_CONTINUATION if scales is None else scales
    if not scales or not model.bulk_penalty():
        return newton_solve(model, state, control, tol=tol, max_iter=max_iter, **kwargs)
    first, ok = newton_solve(model, state, control, tol=tol, max_iter=min(first_try, max_iter), **kwargs)
    if ok or first_try >= max_iter:
        return first, ok
    start, iterations = state, first.iterations
    for s in scales:
        soft, ok = newton_solve(model, start, control.at(bulk_scale=control.bulk_scale * s),
                                tol=max(tol, SOFT_BULK_TOL), max_iter=max_iter, **kwargs)
        iterations += soft.iterations
        if ok:
            start = soft
    new, ok = newton_solve(model, start, control, tol=tol, max_iter=max_iter, **kwargs)
    if not ok and start is not state:
        iterations += new.iterations
        new, ok = newton_solve(model, state, control, tol=tol, max_iter=max_iter, **kwargs)
    new.iterations += iterations
    return new, ok
