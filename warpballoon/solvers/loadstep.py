"""Quasi-static load stepping: walk a schedule, solve each step, cut the step back on failure.

The load parameter is the pressure (Pa) under pressure control, the enclosed volume (m³)
under volume control, or the displacement of the moving colliders (m) under displacement
control, where the pressure follows from an enclosed gas (or stays at the starting
pressure).  With friction or exact contact, each converged step updates the contact
history (anchors, stick/slip, multipliers) and is solved again until that update changes
nothing (at most ``max_lag`` passes, counted in ``State.extra["contact_passes"]``).  A
secant predictor from the last two converged steps gives each solve its starting point.  A step that fails is split in halves, at most ``max_cutbacks``
times; the sub-steps are not recorded, only the scheduled loads are.
"""

from __future__ import annotations

import warnings
from typing import Callable

import numpy as np

from .. import linalg
from ..model import Control, Model, State
from .fire import fire_solve
from .newton import NewtonStats, bulk_continued_solve, newton_solve

SOLVERS = {"newton": newton_solve, "fire": fire_solve}
STALL_VOLUME_CHANGE = 1e-3  # a failed pressure increment predicted to change the volume less is a stall
SOFT_CONTACT = 0.01   # penalty scale of the first pass into first contact (see Stepper.soft_start)
SOFT_CONTACT_TOL = 1e-3  # its tolerance: it only has to find the contact set
MAX_LAG, MAX_LAG_EXACT = 8, 25  # passes a step may take; exact contact's multipliers may need more


class StepFailed(RuntimeError):
    """A load step that did not converge even after all cutbacks."""


CONTROLS = ("pressure", "volume", "displacement")


def step_control(kind: str, load: float, state: State, gas) -> Control:
    """The Control of one step of a schedule of kind ``kind`` at load parameter ``load``."""
    if kind == "pressure":
        return Control(pressure=load, load=load)
    if kind == "volume":
        return Control(pressure=state.pressure, volume=load, load=load)
    return Control(pressure=state.pressure, gas=gas, load=load)


class Stepper:
    """Solves one load step with the chosen solver; keeps the linear solver (and so its
    symbolic analysis) and the Newton timings across steps, and records per solve
    whether FIRE had to take over (``fire_fallbacks``)."""

    def __init__(self, model: Model, solver: str, tol: float, relax_iter: int, linear_solver: str,
                 max_lag: int, lag_tol: float, max_iter: int = 60, bulk_continuation: bool = False):
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)}")
        self.model, self.solver, self.tol, self.relax_iter = model, solver, tol, relax_iter
        self.max_lag, self.lag_tol, self.max_iter = max_lag, lag_tol, max_iter
        self.bulk_continuation = bulk_continuation
        self.linear = linalg.make_solver(linear_solver) if solver == "newton" else None
        self.stats = NewtonStats()
        self.fire_fallbacks = 0
        self.fire_failures = 0
        self.soft_starts = 0
        self.stress_free_volume = None  # see _inverted; set by continuation

    def record(self) -> dict:
        """The run's totals so far (see :func:`continuation`)."""
        out = {"solver": self.solver, "fire_fallbacks": self.fire_fallbacks, "fire_failures": self.fire_failures,
               "soft_contact_starts": self.soft_starts}
        if self.linear is not None:
            out.update(linear_solver=self.linear.name, symbolic_analyses=self.linear.analyses,
                       unknowns=int(self.model.bc.reduced_basis().shape[1]), newton=self.stats.as_dict())
        return out

    def volume_compliance(self, state: State) -> float | None:
        """dV/dp = bᵀ Kₜ⁻¹ b at ``state`` (m³/Pa), b = Tᵀ ∂V/∂x, with the tangent Newton
        factorized last for this state's step (within one iteration of ``state``: a
        prediction is all it is used for); the tangent is factorized here only when Newton
        has not run yet.  None where it is singular or there is no linear solver (FIRE)."""
        if self.linear is None or self.model.pressure is None:
            return None
        try:
            if self.stats.factorizations == 0:
                control = Control(pressure=state.pressure, load=state.load)
                self.linear.factorize(self.model.reduced_hessian(state.x, control, state.history))
            b = self.model.bc.reduced_basis().T @ self.model.volume_gradient(state.x).ravel()
            return float(b @ self.linear.solve(b))
        except linalg.SingularMatrix:
            return None

    def _posed(self, state: State, load: float) -> State:
        """A copy of ``state`` with the prescribed displacements of ``load`` applied."""
        state = state.copy()
        if self.model.bc.prescribed:
            self.model.bc.apply_prescribed(state.x, self.model.mesh.vertices, load)
        return state

    def soft_start(self, state: State, control: Control) -> tuple[State, int]:
        """The start of a step that makes first contact, and the Newton iterations it took:
        ``state`` solved loosely with the contact penalty softened to ``SOFT_CONTACT``
        (path following in the penalty, after Hintermüller and Kunisch), or ``state``
        itself (the same object) if that fails.

        From a contact-free state every node within the collider's travel penetrates, the
        stiff penalty holds that too large patch flat, and Newton releases it about one
        ring of nodes per iteration (20 iterations at n = 160 in the plates scene).  Soft
        springs let the patch curve, so the linear model sees where it lifts off; the
        stiff solve from there has only the boundary layer to settle."""
        if self.solver != "newton":
            return state, 0
        soft, ok = SOLVERS["newton"](self.model, self._posed(state, control.load), control.at(penalty_scale=SOFT_CONTACT),
                                     tol=max(self.tol, SOFT_CONTACT_TOL), solver=self.linear, stats=self.stats,
                                     max_iter=self.max_iter)
        self.soft_starts += 1
        return (soft if ok else state), soft.iterations

    def _once(self, state: State, control: Control) -> tuple[State, bool, int]:
        if self.solver == "fire":
            new, ok = SOLVERS["fire"](self.model, state, control, tol=self.tol)
            return new, ok, 0
        newton = bulk_continued_solve if self.bulk_continuation else SOLVERS["newton"]
        new, ok = newton(self.model, state, control, tol=self.tol, solver=self.linear, stats=self.stats,
                         max_iter=self.max_iter)
        if ok or self.relax_iter <= 0 or control.mode == "gas":
            return new, ok, 0
        # Newton failed: relax with FIRE (robust where the tangent is near singular, as for
        # a stress-free membrane meeting a wall) and polish the result with Newton
        relaxed, relaxed_ok = SOLVERS["fire"](self.model, state, control, tol=1e-4, max_iter=self.relax_iter)
        self.fire_fallbacks += 1
        if not relaxed_ok:
            self.fire_failures += 1
        polished, ok = SOLVERS["newton"](self.model, relaxed, control, tol=self.tol, solver=self.linear,
                                         stats=self.stats, max_iter=self.max_iter)
        polished.iterations += new.iterations + relaxed.iterations
        return polished, ok, 1

    def _inverted(self, state: State) -> bool:
        """An equilibrium that no inflation reaches: under a positive pressure, a negative
        enclosed volume (the membrane has passed through itself; its energy does not see a
        triangle flip), or for a free membrane less than its stress-free volume (a coarse
        tube collapsed to λ = 0.31 at 5 kPa).  Newton lands there when a step leaps past a
        limit point with no branch within reach."""
        if self.model.pressure is None or not state.pressure > 0.0:
            return False
        floor = 0.0 if self.stress_free_volume is None else self.stress_free_volume * (1.0 - 1e-9)
        return state.volume < floor

    def solve(self, state: State, control: Control) -> tuple[State, bool]:
        """Solve ``control`` from ``state``; with history-dependent terms (friction, exact
        contact) commit and re-solve until the history is a fixed point (at most
        ``max_lag`` passes; a step whose history does not settle fails with
        ``extra["history_unsettled"]``, its last change)."""
        new, iterations, fallbacks = self._posed(state, control.load), 0, 0
        for passes in range(1, max(1, self.max_lag) + 1):
            new, ok, fb = self._once(new, control)
            ok = ok and not self._inverted(new)
            iterations += new.iterations
            fallbacks += fb
            new.iterations = iterations
            new.extra["contact_passes"] = passes
            new.extra["fire_fallbacks"] = fallbacks
            if not ok:
                return new, False
            if not self.model.has_history():
                return new, True
            used = new.history
            new.history, change = self.model.commit(new.x, control.at(pressure=new.pressure), used)
            if change <= self.lag_tol:
                return new, True
            new.history = self.model.repass(new.history, used)
        new.residual = np.inf
        new.extra["history_unsettled"] = change
        return new, False


class SnapThrough(UserWarning):
    """A pressure-controlled step that jumped past a pressure maximum to another branch;
    ``record`` is its entry of ``snap_through`` (see :func:`snap_through`)."""

    def __init__(self, message: str, record: dict | None = None):
        super().__init__(message)
        self.record = record


def _leap(before: State, new: State, factor: float, floor: float) -> bool:
    """A volume change beyond ``floor`` of the volume and ``factor`` times the tangent's
    prediction dV ≈ (dV/dp) dp, dV/dp = bᵀ Kₜ⁻¹ b at ``before``.  Without a tangent
    (FIRE, or a singular one) nothing can be told: no leap."""
    dv = new.volume - before.volume
    slope = before.extra.get("dvolume_dpressure")
    if slope is None or not np.isfinite(slope) or abs(dv) <= floor * abs(before.volume):
        return False
    return abs(dv) > factor * abs(slope * (new.load - before.load))


def snap_through(stepper: "Stepper", before: State, new: State, factor: float = 10.0, floor: float = 0.05,
                 substeps: int = 8) -> dict | None:
    """The record of a jump to another branch between the converged states ``before`` and
    ``new`` of a pressure schedule, or None.

    On one branch the volume follows the pressure as the tangent says; across a limit
    point it leaps.  A step whose volume change is larger than ``floor`` of the volume
    and than twice the tangent's prediction is walked again from ``before`` in
    ``substeps`` equal sub-steps; it is a jump if one of them still changes the volume by
    more than ``factor`` times its own prediction (on a smooth branch a sub-step's change
    shrinks with the sub-step), ``resolved`` then.  A sub-step that does not converge is
    a jump too: just past a limit point there is no equilibrium near the branch, so
    Newton from the last sub-step has nothing to converge to.  Its record brackets the
    jump between the last converged sub-step and the step's end (``resolved: false``).
    """
    if not _leap(before, new, 2.0, floor):
        return None
    current = before
    for p in np.linspace(before.load, new.load, substeps + 1)[1:]:
        sub, ok = stepper.solve(current, Control(pressure=p, load=p))
        if ok:
            sub.load = p
            sub.extra["dvolume_dpressure"] = stepper.volume_compliance(sub)
        if not ok or _leap(current, sub, factor, floor):
            after = sub if ok else new
            return {"pressure_Pa": float(p), "resolved": bool(ok),
                    "before": {"pressure_Pa": float(current.load), "volume_m3": float(current.volume)},
                    "after": {"pressure_Pa": float(after.load), "volume_m3": float(after.volume)}}
        current = sub
    return None


def _predict(model: Model, prev: list[State], load: float) -> State | None:
    """The secant extrapolation of the last two converged states to ``load``, with the
    terms' corrections (where contact begins: :meth:`Model.correct_prediction`)."""
    if len(prev) < 2 or prev[-1].load == prev[-2].load:
        return None
    a, b = prev[-2], prev[-1]
    s = (load - b.load) / (b.load - a.load)
    guess = b.copy()
    guess.extra["predicted"] = True
    guess.x = model.correct_prediction(a, b, b.x + s * (b.x - a.x), load)
    guess.pressure = b.pressure + s * (b.pressure - a.pressure)
    return guess


def continuation(model: Model, state: State, control: str, loads, *, solver: str = "newton",
                 tol: float | None = None, max_cutbacks: int = 6, gas=None, max_lag: int | None = None,
                 lag_tol: float = 1e-3, relax_iter: int = 0, linear_solver: str = "auto", max_iter: int = 60,
                 on_step: Callable[[int, State], None] | None = None, record: dict | None = None,
                 bulk_continuation: bool = False) -> list[State]:
    """Solve the schedule ``loads`` (of kind ``control``) from ``state``; ``on_step(k, state)``
    after each step.

    ``relax_iter`` > 0 (Newton, pressure or volume control): a Newton solve that fails is
    retried from a FIRE relaxation of at most that many iterations (its iterations are
    counted, and each step records ``fire_fallbacks`` in ``state.extra``).

    ``bulk_continuation``: a Newton solve slow at full bulk penalty is solved through a
    continuation in it (:func:`~warpballoon.solvers.newton.bulk_continued_solve`: large
    steps of a nearly incompressible solid, as between the pressures of a data file; at
    the continuum catheter's own 10 Pa steps it costs 24 % more iterations, so it is not
    the default; a failing solve then costs up to about 4 ``max_iter``, and the FIRE
    fallback's polish is plain Newton).

    ``max_iter``: Newton iterations per solve before it counts as failed.  ``max_lag``:
    solves per step while a history settles (default :data:`MAX_LAG`, :data:`MAX_LAG_EXACT`
    with an augmented-Lagrangian contact term).

    ``gas`` (a charged :class:`~warpballoon.loads.GasLaw`) closes displacement control;
    without it the pressure stays at ``state.pressure``.  ``linear_solver`` names the
    sparse solver (:func:`warpballoon.linalg.make_solver`).  Each step's State records in
    ``extra``: ``cutbacks``, ``predictor_discarded`` (sub-steps whose secant predictor
    failed and were solved again from the last converged state), ``fire_fallbacks``;
    pass a dict as ``record`` to have the run's totals and timings written into it, even
    when the run fails (:meth:`Stepper.record`: solver, FIRE fallbacks and failures, soft
    contact starts, linear solver, symbolic analyses, unknowns and Newton timings; and
    ``predictor_discarded``, ``cutbacks``, ``snap_through``).

    Raises ``ValueError`` when a pressure schedule runs past the pressure maximum (no
    equilibrium under pressure control) and :class:`StepFailed` for other failures; the
    steps already handed to ``on_step`` are kept by the caller.
    """
    if control not in CONTROLS:
        raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
    if control == "displacement" and solver != "newton":
        raise ValueError("displacement control (moving colliders, enclosed gas) needs solver='newton'")
    if gas is not None and control != "displacement":
        raise ValueError("an enclosed gas sets the pressure itself: use it with displacement control")
    tol = tol if tol is not None else (1e-8 if solver == "newton" else 1e-4)
    if max_lag is None:
        max_lag = MAX_LAG_EXACT if any(t.augmented for t in model.contact_terms()) else MAX_LAG
    stepper = Stepper(model, solver, tol, relax_iter if control != "displacement" else 0,
                      linear_solver, max_lag, lag_tol, max_iter, bulk_continuation)
    # a free membrane (no contact term) inflated from its stress-free shape never holds a
    # positive pressure below that shape's volume; a pre-stretched or pre-inflated start
    # (which a lower pressure may deflate) has no such floor
    free = model.pressure is not None and not model.contact_terms()
    if free and np.array_equal(state.x, model.mesh.vertices):
        stepper.stress_free_volume = model.volume(state.x)
    totals = {"predictor_discarded": 0, "cutbacks": 0, "snap_through": []}
    try:
        with linalg.single_threaded_blas():
            return _walk(model, state, control, loads, stepper, gas, max_cutbacks, on_step, totals)
    finally:
        if record is not None:
            record.update(stepper.record(), **totals)
        if stepper.linear is not None:
            stepper.linear.close()


def _walk(model, state, control, loads, stepper, gas, max_cutbacks, on_step, totals) -> list[State]:
    state = state.copy()
    # the load parameter of the starting state, for cutbacks and the secant predictor
    if control == "volume":
        state.load = state.volume
    elif control == "pressure":
        state.load = state.pressure
    start = Control(pressure=state.pressure, load=state.load)
    state.history = model.initial_history(state.x, start, state.history)
    if model.has_history():
        for term in model.contact_terms():  # friction would anchor a node that starts inside
            term.initial_penetration(state.x, state.load)
        # positions the friction history starts from
        state.history, _ = model.commit(state.x, start, state.history)
    if control == "pressure":
        state.extra["dvolume_dpressure"] = stepper.volume_compliance(state)
    history = [state]
    out = []
    for k, target in enumerate(np.asarray(loads, float)):
        current = history[-1]
        pending = [target]
        cutbacks = discarded = fallbacks = 0
        while pending:
            load = pending[-1]
            predicted = _predict(model, history, load)
            guess, soft_iterations = predicted or current, 0
            # first contact without a predictor (a predicted step has the touch-down
            # correction, and a soft pass after it measured no better): the rigid guess,
            # the last state at the new load, decides
            if predicted is None and model.penalty_contacts(current.x, current.load) == 0 \
                    and model.penalty_contacts(current.x, load) > 0:
                guess, soft_iterations = stepper.soft_start(current, step_control(control, load, current, gas))
            new, ok = stepper.solve(guess, step_control(control, load, guess, gas))
            new.iterations += soft_iterations
            fallbacks += new.extra.get("fire_fallbacks", 0)
            if not ok and guess is not current:  # a predictor or a soft start that led astray
                discarded += predicted is not None
                new, ok = stepper.solve(current, step_control(control, load, current, gas))
                fallbacks += new.extra.get("fire_fallbacks", 0)
            if ok:
                new.load = load
                new.extra.pop("predicted", None)
                new.extra.pop("snap_through", None)  # a per-step mark, not inherited
                if control == "pressure":
                    new.extra["dvolume_dpressure"] = stepper.volume_compliance(new)
                    jump = snap_through(stepper, current, new)
                    if jump is not None:
                        totals["snap_through"].append(jump)
                        new.extra["snap_through"] = True
                        warnings.warn(SnapThrough(
                            f"snap-through between {jump['before']['pressure_Pa']:.6g} and {jump['pressure_Pa']:.6g} Pa"
                            + ("" if jump["resolved"] else " (no equilibrium near the branch past it)") + ": "
                            f"the volume jumped from {jump['before']['volume_m3']:.6g} to "
                            f"{jump['after']['volume_m3']:.6g} m^3, past a pressure maximum onto another branch "
                            "(pressure control cannot follow the curve between; use control=volume)", jump), stacklevel=2)
                history = (history + [new])[-2:]
                current = new
                pending.pop()
                continue
            cutbacks += 1
            if cutbacks > max_cutbacks and new.extra.get("history_unsettled") is not None:
                raise StepFailed(
                    f"step {k}: load {load:.6g}: the contact history (friction anchors, exact-contact multipliers) did "
                    f"not settle in {stepper.max_lag} solves of the step after {max_cutbacks} cutbacks (its last "
                    f"change measure {new.extra['history_unsettled']:.3g}, settled at <= {stepper.lag_tol:g}); with "
                    f"contact=augmented loosen contact_tolerance or stiffen the penalty (a smaller penetration)")
            if cutbacks > max_cutbacks:
                slope = current.extra.get("dvolume_dpressure")
                # over the whole increment still to go (the last halved sub-step would bias a
                # real pressure maximum, whose compliance grows as it nears, towards a stall)
                predicted = None if slope is None else slope * (target - current.load) / max(abs(current.volume), 1e-300)
                if control == "pressure" and load > current.load and predicted is not None \
                        and 0.0 < predicted < STALL_VOLUME_CHANGE:
                    # far from a pressure maximum the tangent predicts a tiny volume change
                    # over the failed increment: the solve stalled (non-smooth contact …)
                    raise StepFailed(
                        f"step {k}: Newton stalled at pressure {load:.6g} Pa (last converged "
                        f"{current.load:.6g} Pa; residual {new.residual:.3g} after {max_cutbacks} cutbacks) "
                        f"although the tangent predicts a volume change of only {predicted:.2g} of the volume "
                        f"up to {target:.6g} Pa: not a pressure maximum")
                if control == "pressure" and load > current.load:
                    raise ValueError(
                        f"step {k}: no equilibrium found at pressure {load:.6g} Pa (last converged "
                        f"{current.load:.6g} Pa, volume {current.volume:.6g} m^3). The pressure schedule "
                        "probably runs past the pressure maximum of this membrane, where pressure control "
                        "has no solution: trace the curve with volume control (--set control=volume).")
                raise StepFailed(f"step {k}: load {load:.6g} did not converge after {max_cutbacks} cutbacks "
                                 f"(residual {new.residual:.3g}, {new.iterations} iterations)")
            pending.append(0.5 * (current.load + load))
        current.extra.update(cutbacks=cutbacks, predictor_discarded=discarded, fire_fallbacks=fallbacks)
        totals["cutbacks"] += cutbacks
        totals["predictor_discarded"] += discarded
        out.append(current)
        if on_step is not None:
            on_step(k, current)
    return out
