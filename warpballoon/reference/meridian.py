"""Seed 000's balloon between plates as a 1D axisymmetric membrane: meridian elements, exact
contact and an exact Coulomb return mapping, marched in the plate travel.

A discretisation independent of both the shooting references (:mod:`.plates`,
:mod:`.stick_slip`) and the 3D simulator, and general in the loading history: material that
slips may stick again and slip may reverse, which the stick–slip march cannot follow.

The meridian of the upper half, polar angle α ∈ [0, π/2] of the reference sphere (R, H), is
cut into ``n_elements`` equal elements with nodes (ρ_i, z_i).  Per element the meridional
stretch λ1 = ℓ/(R Δα) is constant, the hoop stretch λ2 = ρ(α)/(R sin α) is taken at two Gauss
points with ρ linear; the energy is Σ 2π R² H W̃(λ1, λ2) sin α dα (W̃ the incompressible
plane-stress energy of :class:`.MembraneEnergy`), minus the gas work ∫ p dV with V the exact
volume of the revolved polygon (×2 for the lower half).  Symmetry: ρ = 0 at the pole, z = 0
at the equator.  The gas closes the system as in :class:`.PlatesProblem`,
(p + p_amb) V^γ = const from the free balloon at stretch λ_s (its discrete equilibrium at the
continuum volume), with p an unknown beside the positions.

Contact with the plate z = h is exact: a node on the plate has z = h and carries the normal
reaction N = −∂Π/∂z ≥ 0.  Coulomb friction per load step is the backward-Euler return map:
a node either keeps its radius of the step's start (stick, |T| ≤ μ N with T = ∂Π/∂ρ the
plate's radial force on it) or slides with T = −μ N sign(Δρ) (slip).  An arriving node sticks
where it crossed the plate.  The active set (free / stick / slip, with the slip's sign) is
iterated to consistency at every step, Newton (sparse, closed-form Hessian) inside.

Plate force F = Σ N; contact radius √(F/(π p)) (the contact pressure is p on a flat plate);
the contact angle is the material angle of that radius.  Units: m, Pa, N, m³, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from .closed_form import sphere_pressure
from .ogden import MembraneEnergy
from .plates import PlatesSolution, gas_exponent

STICK, PARTIAL, SLIP = "stick", "partial", "slip"
_GAUSS = np.array([0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0)])


@dataclass
class _Step:
    """A converged state in scaled units (R = 1, μ0 H = 1): positions x = (ρ0, z0, ρ1, z1, …),
    pressure p, plate height h, the nodes on the plate, their friction state (0 stick,
    ±1 slipping with the plate's shear along ±ρ) and the gradient of Π there."""
    d: float
    h: float
    x: np.ndarray
    p: float
    on: np.ndarray
    state: np.ndarray
    grad: np.ndarray


@dataclass
class MeridianSolution(PlatesSolution):
    """A :class:`.PlatesSolution` with the friction state, as :class:`.StickSlipSolution` has
    it: ``regime`` "stick" (nothing slides in the step), "partial" or "slip" (all but the
    pole), ``front_radius`` (m) the innermost sliding radius (the contact radius while
    everything sticks, 0 once the pole's neighbour slides) at material angle ``front_angle``
    (rad); ``min_tension`` (N/m) the smallest principal tension on the meridian (negative:
    the membrane would wrinkle there)."""
    friction: float = 0.0
    regime: str = STICK
    front_angle: float = 0.0
    front_radius: float = 0.0
    min_tension: float = math.nan


class MeridianPlates:
    """The balloon of :class:`.PlatesProblem` pressed by a plate at friction ``friction``
    (μ ≥ 0, ``inf`` = no slip), solved on ``n_elements`` meridian elements.

    ``curve(max_displacement, n_steps)`` marches the plate travel in equal steps;
    ``at(displacements, n_steps)`` returns the states at given travels of one loading;
    ``at_contact_angle(angle, n_steps)`` the state where the contact angle (rad) is reached.
    Each returns :class:`MeridianSolution` (its ``profile`` at the element midpoints:
    alpha, stretch_meridional, stretch_hoop, rho, z, shear_traction).  The plate starts at the
    pole (travel from first touch, m, each plate).  ``tol`` bounds Newton's residual: nodal
    forces relative to μ0 H R Δα, and the gas law's relative mismatch.  A state where the membrane would be compressed raises nothing but is
    reported in ``min_tension`` (N/m) of the solution.
    """

    def __init__(self, material, radius: float, thickness: float, stretch: float, friction: float,
                 gas: str = "isothermal", gamma: float = 1.4, ambient: float = 0.0, n_elements: int = 400,
                 tol: float = 1e-8):
        mu = float(friction)
        if not (mu >= 0):
            raise ValueError(f"friction must be >= 0 (inf: no slip), got {friction}")
        if int(n_elements) < 8:
            raise ValueError(f"n_elements must be >= 8, got {n_elements}")
        w = MembraneEnergy.of(material)
        self.mu0 = w.shear_modulus
        self.w = MembraneEnergy(w.mu / self.mu0, w.alpha)
        self.r, self.thickness, self.stretch, self.friction = float(radius), float(thickness), float(stretch), mu
        self.gas, self.gamma = gas, gas_exponent(gas, gamma, ambient)
        self.p_scale = self.mu0 * self.thickness / self.r
        self.p_amb = float(ambient) / self.p_scale
        n = self.n = int(n_elements)
        self.alpha = np.linspace(0.0, 0.5 * np.pi, n + 1)
        self.da = self.alpha[1] - self.alpha[0]
        self.tol = float(tol) * self.da  # nodal forces scale with the element
        ag = self.alpha[:-1, None] + _GAUSS[None, :] * self.da
        self._sin_g = np.sin(ag)
        self._weight_g = np.pi * self.da * self._sin_g  # 2π sin α dα over two Gauss points
        dofs = 2 * np.arange(n)[:, None] + np.arange(4)[None, :]
        self._dofs = dofs
        self._rows = np.repeat(dofs, 4, axis=1).ravel()
        self._cols = np.tile(dofs, (1, 4)).ravel()
        self.v_s = 4.0 / 3.0 * np.pi * self.stretch ** 3  # scaled by R³
        self.newton_iterations = self.active_set_iterations = 0
        self._start = self._free_balloon()

    # ---- energy and volume, with closed-form derivatives -------------------------------
    def _membrane(self, x):
        """Gradient (2n+2) and sparse Hessian of the membrane energy at positions x."""
        r, z = x[0::2], x[1::2]
        dr, dz = np.diff(r), np.diff(z)
        length = np.hypot(dr, dz)
        l1 = (length / self.da)[:, None] * np.ones(2)
        l2 = (r[:-1, None] * (1 - _GAUSS) + r[1:, None] * _GAUSS) / self._sin_g
        w, wq = self.w, self._weight_g
        w1, w2 = w.w1(l1, l2), w.w2(l1, l2)
        w11, w12, w22 = w.w11(l1, l2), w.w12(l1, l2), w.w11(l2, l1)
        g1 = np.stack([-dr, -dz, dr, dz], 1) / (self.da * length)[:, None]
        g2 = np.zeros((self.n, 2, 4))
        g2[:, :, 0] = (1 - _GAUSS) / self._sin_g
        g2[:, :, 2] = _GAUSS / self._sin_g
        grad = (np.sum(wq * w1, 1)[:, None] * g1 + np.einsum("eg,egk->ek", wq * w2, g2))
        u = np.stack([dr, dz], 1) / length[:, None]
        m = (np.eye(2)[None] - u[:, :, None] * u[:, None, :]) / (self.da * length)[:, None, None]
        h1 = np.block([[m, -m], [-m, m]])
        g12 = np.einsum("ei,egj->egij", g1, g2)
        hess = (np.sum(wq * w11, 1)[:, None, None] * g1[:, :, None] * g1[:, None, :]
                + np.einsum("eg,egij->eij", wq * w12, g12 + g12.transpose(0, 1, 3, 2))
                + np.einsum("eg,egi,egj->eij", wq * w22, g2, g2)
                + np.sum(wq * w1, 1)[:, None, None] * h1)
        return self._assemble_vec(grad), self._assemble_mat(hess)

    def _volume(self, x):
        """Half volume (scaled), its gradient and sparse Hessian: frustums of the revolved polygon."""
        r, z = x[0::2], x[1::2]
        ra, rb, dz = r[:-1], r[1:], z[:-1] - z[1:]
        s = ra * ra + ra * rb + rb * rb
        c = np.pi / 3.0
        grad = c * np.stack([(2 * ra + rb) * dz, s, (ra + 2 * rb) * dz, -s], 1)
        hess = np.zeros((self.n, 4, 4))
        hess[:, 0, 0], hess[:, 0, 2], hess[:, 2, 2] = 2 * c * dz, c * dz, 2 * c * dz
        hess[:, 0, 1], hess[:, 0, 3] = c * (2 * ra + rb), -c * (2 * ra + rb)
        hess[:, 2, 1], hess[:, 2, 3] = c * (ra + 2 * rb), -c * (ra + 2 * rb)
        hess = hess + hess.transpose(0, 2, 1) - np.einsum("eii->ei", hess)[:, :, None] * np.eye(4)
        return c * float(np.sum(s * dz)), self._assemble_vec(grad), self._assemble_mat(hess)

    def _assemble_vec(self, local):
        return np.bincount(self._dofs.ravel(), local.ravel(), minlength=2 * self.n + 2)

    def _assemble_mat(self, local):
        size = 2 * self.n + 2
        return sp.csr_matrix((local.ravel(), (self._rows, self._cols)), shape=(size, size))

    def _gas(self, v_half, p, fixed_volume):
        """(residual, d/dV_half, d/dp) of the gas law in the well-conditioned γ-th root form."""
        v = 2.0 * v_half
        if self.gas == "constant" and not fixed_volume:
            return p / self.p_s - 1.0, 0.0, 1.0 / self.p_s
        if fixed_volume or math.isinf(self.gamma):
            return v / self.v_s - 1.0, 2.0 / self.v_s, 0.0
        ratio = (p + self.p_amb) / (self.p_s + self.p_amb)
        q = ratio ** (1.0 / self.gamma)
        return q * v / self.v_s - 1.0, 2.0 * q / self.v_s, q / (self.gamma * (p + self.p_amb)) * v / self.v_s

    # ---- one contact set: semi-smooth Newton on the positions, p and the friction -----
    def _residual(self, x, p, on, anchor, free, stiff, fixed_volume):
        """The equations at (x, p) for the nodes ``on`` the plate: ∂Π/∂q = 0 for every unknown
        q, the gas law, and per node on the plate with 0 < μ < ∞ the Coulomb return map in
        its complementarity form (Alart–Curnier), ρ − ρ_a = 0 where |T − k (ρ − ρ_a)| ≤ μ N₊
        (stick) and T = μ N₊ s otherwise (slip, s the sign of T − k (ρ − ρ_a)); T = ∂Π/∂ρ,
        N = −∂Π/∂z, N₊ = max(N, 0), k a stiffness that scales the two branches alike.  A node
        the plate would have to pull (N < 0, released once the solve has converged) thus
        carries no shear.  Returns the residual, what the Jacobian needs, and the per-node
        friction state (+1/−1 slip, 0 stick)."""
        ge, ke = self._membrane(x)
        vh, gv, kv = self._volume(x)
        grad = ge - p * gv
        g, dg_dv, dg_dp = self._gas(vh, p, fixed_volume)
        res = grad[free]
        state = np.zeros(self.n + 1)
        nodes = np.flatnonzero(on)
        nodes = nodes[nodes > 0]  # the pole's radius is held by symmetry
        rows = np.searchsorted(free, 2 * nodes)
        if 0 < self.friction < math.inf and len(nodes):
            slide = x[2 * nodes] - anchor[nodes]
            trial = grad[2 * nodes] - stiff[nodes] * slide
            # the bound of the positive part: extended to N < 0, T = μ N s is a "friction" of
            # μ|N| along the slide; a tensile edge node of a contact set that lands too many
            # nodes was dragged inward by it, at μ = 100 several elements, folding the
            # meridian, and Newton settled on another equilibrium (11 % less plate force)
            # once the contact set had released those nodes
            bound = self.friction * np.maximum(-grad[2 * nodes + 1], 0.0)
            slip = np.abs(trial) > bound
            state[nodes[slip]] = np.sign(trial[slip])
            res = res.copy()
            res[rows] = np.where(slip, grad[2 * nodes] - state[nodes] * bound, stiff[nodes] * slide)
        return np.append(res, g), (ke - p * kv, gv, dg_dv, dg_dp, grad, nodes, rows, state)

    def _jacobian(self, free, stiff, parts):
        hess, gv, dg_dv, dg_dp, grad, nodes, rows, state = parts
        size = len(free)
        # C maps ∂Π/∂x to the rows: identity, a slipping node's radial row plus μ s times its
        # normal row where N > 0 (the bound μ N₊ is flat below), a sticking node's row
        # replaced by k e_ρ
        keep = np.ones(size)
        c_rows, c_cols, c_vals = [np.arange(size)], [free], [keep]
        extra = None
        if 0 < self.friction < math.inf and len(nodes):
            slip = state[nodes] != 0
            keep[rows[~slip]] = 0.0
            pressed = grad[2 * nodes + 1] < 0
            c_rows.append(rows[slip])
            c_cols.append(2 * nodes[slip] + 1)
            c_vals.append(self.friction * state[nodes[slip]] * pressed[slip])
            extra = sp.csr_matrix((stiff[nodes[~slip]], (rows[~slip], rows[~slip])), shape=(size, size))
        c = sp.csr_matrix((np.concatenate(c_vals), (np.concatenate(c_rows), np.concatenate(c_cols))),
                          shape=(size, 2 * self.n + 2))
        top = (c @ hess)[:, free]
        if extra is not None:
            top = top + extra
        return sp.bmat([[top, sp.csr_matrix(-(c @ gv)[:, None])],
                        [sp.csr_matrix(dg_dv * gv[free][None, :]), sp.csr_matrix([[dg_dp]])]], format="csc")

    def _solve(self, x, p, h, on, anchor, fixed_volume=False):
        """Equilibrium with the nodes ``on`` held on the plate z = h (radii at ``anchor`` if
        μ = ∞); returns (x, p, ∇Π, friction state) or raises RuntimeError."""
        nn = self.n + 1
        fixed = np.zeros(2 * nn, bool)
        fixed[0] = fixed[-1] = True               # ρ at the pole, z at the equator
        fixed[1::2] |= on
        x = x.copy()
        x[1::2][on] = h
        if math.isinf(self.friction):
            fixed[0::2] |= on
            x[0::2][on] = anchor[on]
        free = np.flatnonzero(~fixed)
        stiff = np.abs(self._membrane(x)[1].diagonal()[0::2])
        norm = math.inf
        res, parts = self._residual(x, p, on, anchor, free, stiff, fixed_volume)
        for it in range(80):
            norm = float(np.max(np.abs(res)))
            if not np.isfinite(norm):
                raise RuntimeError("the meridian went astray (non-finite residual)")
            if norm < self.tol:
                self.newton_iterations += it
                return x, p, parts[4], parts[7]
            step = spsolve(self._jacobian(free, stiff, parts), -res)
            if not np.all(np.isfinite(step)):
                raise RuntimeError("singular tangent")
            # halve the step until the residual drops; failing that, take the shortest
            # admissible trial (a way out of a stall between branches of the return map), but
            # always a point whose residual was evaluated there: none admissible is a failure
            # of this solve, which the load step's halving can recover from
            t, trial = 1.0, None
            for _ in range(12):
                xt = x.copy()
                xt[free] += t * step[:-1]
                pt = p + t * step[-1]
                if np.all(np.hypot(np.diff(xt[0::2]), np.diff(xt[1::2])) > 0) and np.all(xt[2::2] > 0):
                    rt, pa = self._residual(xt, pt, on, anchor, free, stiff, fixed_volume)
                    if np.all(np.isfinite(rt)):
                        trial = xt, pt, rt, pa
                        if np.max(np.abs(rt)) < (1 - 1e-4 * t) * norm:
                            break
                t *= 0.5
            if trial is None:
                raise RuntimeError(f"Newton's line search found no admissible point in 12 halvings (residual "
                                   f"{norm:.3g}): every trial collapses an element, puts a node on the axis "
                                   f"or has a non-finite residual")
            x, p, res, parts = trial
        raise RuntimeError(f"Newton did not converge (residual {norm:.3g})")

    def _free_balloon(self) -> _Step:
        """The discrete free balloon at the continuum volume of stretch λ_s, sealed there."""
        a = self.alpha
        x = np.empty(2 * self.n + 2)
        x[0::2], x[1::2] = self.stretch * np.sin(a), self.stretch * np.cos(a)
        x[0], x[-1] = 0.0, 0.0
        p0 = float(sphere_pressure((self.w.mu, self.w.alpha), 1.0, 1.0, self.stretch))
        off = np.zeros(self.n + 1, bool)
        x, p, grad, state = self._solve(x, p0, np.inf, off, x[0::2], fixed_volume=True)
        self.p_s = p
        return _Step(0.0, float(x[1]), x, p, off, state, grad)

    # ---- one load step: the contact set iterated, the friction solved inside -----------
    @staticmethod
    def _land(prev: _Step, h: float, x, on, anchor, hit):
        """Nodes ``hit`` (through the plate in x) land on it, sticking where they crossed."""
        for i in np.flatnonzero(hit):
            # the node's path and the plate's, both linear over the step, meet at t
            z0, z1 = prev.x[2 * i + 1], x[2 * i + 1]
            closing = (z1 - z0) - (h - prev.h)
            t = min(max((prev.h - z0) / closing, 0.0), 1.0) if closing > 0 else 1.0
            anchor[i] = prev.x[2 * i] + t * (x[2 * i] - prev.x[2 * i])
            on[i] = True

    def _step(self, prev: _Step, d: float, guess: tuple | None = None) -> _Step:
        """The state at travel d (scaled) from prev; ``guess`` = predicted (x, p), whose
        nodes through the plate start on it.  A node sticks at its radius of the step's
        start (``anchor``), an arriving one where it crossed the plate."""
        h = self._start.h - d
        on = prev.on.copy()
        anchor = prev.x[0::2].copy()
        x, p = (prev.x.copy(), prev.p) if guess is None else (guess[0].copy(), guess[1])
        if guess is not None:
            self._land(prev, h, x, on, anchor, ~on & (x[1::2] > h))
        seen = set()
        for _ in range(200):
            self.active_set_iterations += 1
            x, p, grad, state = self._solve(x, p, h, on, anchor)
            hit = ~on & (x[1::2] > h + 1e-13)
            off = on & (grad[1::2] > 1e-13)  # the plate would have to pull: the node leaves
            if not (hit.any() or off.any()):
                return _Step(d, h, x, p, on, state, grad)
            self._land(prev, h, x, on, anchor, hit)
            on[off] = False
            key = on.tobytes()
            if key in seen:
                raise RuntimeError(f"the contact set cycles at plate travel {d * self.r:.4g} m")
            seen.add(key)
        raise RuntimeError(f"the contact set did not settle at plate travel {d * self.r:.4g} m")

    def _advance(self, prev: _Step, d: float, before: _Step | None = None, depth: int = 0) -> _Step:
        """The state at travel d from prev (predicted along the step from ``before``),
        halving the step where a solve fails."""
        guess = None
        if before is not None and prev.d > before.d:
            f = (d - prev.d) / (prev.d - before.d)
            guess = (prev.x + f * (prev.x - before.x), prev.p + f * (prev.p - before.p))
        try:
            return self._step(prev, d, guess)
        except RuntimeError:
            if depth >= 6:
                raise
            mid = self._advance(prev, 0.5 * (prev.d + d), before, depth + 1)
            return self._advance(mid, d, prev, depth + 1)

    # ---- results -----------------------------------------------------------------------
    def _contact(self, st: _Step):
        force = float(np.sum(-st.grad[1::2][st.on]))
        rho_c = math.sqrt(max(force, 0.0) / (math.pi * st.p)) if force > 0 else 0.0
        return force, rho_c

    def _contact_angle(self, st: _Step) -> float:
        force, rho_c = self._contact(st)
        if rho_c == 0.0:
            return 0.0
        r = st.x[0::2]
        last = int(np.flatnonzero(st.on).max())
        k = min(last + 2, self.n + 1)
        return float(np.interp(rho_c, r[:k], self.alpha[:k]))

    def _to_solution(self, st: _Step) -> MeridianSolution:
        sc = self.r
        x, r, z = st.x, st.x[0::2], st.x[1::2]
        force, rho_c = self._contact(st)
        am = 0.5 * (self.alpha[1:] + self.alpha[:-1])
        rm, zm = 0.5 * (r[1:] + r[:-1]), 0.5 * (z[1:] + z[:-1])
        l1 = np.hypot(np.diff(r), np.diff(z)) / self.da
        l2 = rm / np.sin(am)
        # tension per current length, for the compression check (N/m)
        t1 = self.w.w1(l1, l2) / l2 * self.mu0 * self.thickness
        t2 = self.w.w2(l1, l2) / l1 * self.mu0 * self.thickness
        # the plate's radial traction (Pa): nodal force over the node's current ring area
        seg = np.hypot(np.diff(r), np.diff(z))
        ring = np.zeros(self.n + 1)
        ring[:-1] += 0.5 * seg
        ring[1:] += 0.5 * seg
        area = 2 * np.pi * np.maximum(r, 1e-300) * ring
        tau = np.where(st.on, st.grad[0::2] / np.where(area > 0, area, np.inf), 0.0)
        tau[0] = 0.0
        tau_m = 0.5 * (tau[1:] + tau[:-1]) * self.p_scale
        slipping = np.flatnonzero(st.on & (st.state != 0) & (np.arange(self.n + 1) > 0))
        on = np.flatnonzero(st.on)
        if len(on) <= 1 or self.friction == 0 or len(slipping) == 0:
            regime = SLIP if self.friction == 0 and len(on) > 1 else STICK
            front = rho_c if regime == STICK else 0.0
            front_angle = self._contact_angle(st) if regime == STICK else 0.0
        else:
            k = int(slipping.min())
            regime = SLIP if k == 1 and len(slipping) == len(on) - 1 else PARTIAL
            front = 0.0 if k == 1 else 0.5 * (r[k - 1] + r[k])
            front_angle = 0.0 if k == 1 else 0.5 * (self.alpha[k - 1] + self.alpha[k])
        height = float(z[0]) if len(on) == 0 else st.h
        rho_eq = float(r[-1])
        prof = dict(alpha=am, stretch_meridional=l1, stretch_hoop=l2, rho=rm * sc, z=zm * sc, shear_traction=tau_m)
        return MeridianSolution(
            contact_angle=self._contact_angle(st), pressure=st.p * self.p_scale,
            volume=2.0 * self._volume(x)[0] * sc ** 3, plate_displacement=st.d * sc, plate_gap=2.0 * height * sc,
            plate_force=force * self.p_scale * sc ** 2, contact_radius=rho_c * sc, equator_radius=rho_eq * sc,
            profile=prof, friction=self.friction, regime=regime, front_angle=float(front_angle),
            front_radius=float(front * sc), min_tension=float(min(t1.min(), t2.min())))

    # ---- marches -----------------------------------------------------------------------
    def _march(self, travels, stop=None, on_state=None):
        states = [self._start]
        for d in travels:
            states.append(self._advance(states[-1], float(d) / self.r, states[-2] if len(states) > 1 else None))
            if on_state is not None:
                on_state(states[-1])
            if stop is not None and stop(states[-1]):
                break
        return states

    @staticmethod
    def _grid(travels):
        """The travels (m), sorted, with the first step halved eight times: the contact radius
        grows like √d from first touch, so equal steps would land many nodes at once there."""
        travels = np.unique(np.asarray(travels, float))
        return np.union1d(travels[0] * 0.5 ** np.arange(8, 0, -1), travels)

    def curve(self, max_displacement: float, n_steps: int = 200, on_step=None) -> list[MeridianSolution]:
        """States at ``n_steps`` equal steps of the plate travel up to ``max_displacement`` (m)
        (the first step cut into halves towards first touch)."""
        if not (max_displacement > 0 and math.isfinite(max_displacement)):
            raise ValueError(f"max_displacement must be finite and > 0 m, got {max_displacement}")
        out = []
        for st in self._march(self._grid(np.linspace(0.0, max_displacement, int(n_steps) + 1)[1:])):
            if st is self._start:
                continue
            out.append(self._to_solution(st))
            if on_step is not None:
                on_step(out[-1])
        return out

    def at(self, plate_displacements, n_steps: int = 200, on_step=None) -> list[MeridianSolution]:
        """States at the plate ``displacements`` (m), along one loading whose steps are
        ``n_steps`` equal steps up to the largest, with the displacements inserted;
        ``on_step(state)`` after each step."""
        targets = np.asarray(plate_displacements, float)
        if targets.size == 0:
            return []
        if not np.all(np.isfinite(targets)) or targets.min() <= 0:
            raise ValueError(f"plate displacements must be finite and > 0 m, got {targets}")
        grid = self._grid(np.concatenate([np.linspace(0.0, targets.max(), int(n_steps) + 1)[1:], targets]))
        states = self._march(grid, on_state=on_step)
        by_d = {round(st.d * self.r, 15): st for st in states[1:]}
        return [self._to_solution(by_d[round(float(t), 15)]) for t in targets]

    def at_contact_angle(self, angle: float, max_displacement: float | None = None,
                         n_steps: int = 200) -> MeridianSolution:
        """The state where the contact angle reaches ``angle`` (rad): equal travel steps
        (``n_steps`` up to ``max_displacement``, m; default the balloon's radius λ_s R),
        then secant steps on the travel inside the step that passes it, each from the
        state before (the history is that of the march)."""
        if not (0 < angle < 0.5 * np.pi):
            raise ValueError(f"contact angle must lie in (0, π/2) rad, got {angle}")
        d_max = self.stretch * self.r if max_displacement is None else float(max_displacement)
        states = self._march(self._grid(np.linspace(0.0, d_max, int(n_steps) + 1)[1:]),
                             stop=lambda st: self._contact_angle(st) >= angle)
        last = states[-1]
        if self._contact_angle(last) < angle:
            raise ValueError(f"contact angle {angle:.4g} rad not reached within {d_max:.4g} m of plate travel "
                             f"(reached {self._contact_angle(last):.4g} rad)")
        prev = states[-2]
        lo, hi = prev.d, last.d
        f_lo, f_hi = self._contact_angle(prev) - angle, self._contact_angle(last) - angle
        best = last
        for _ in range(30):
            dm = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
            if not (lo < dm < hi):
                dm = 0.5 * (lo + hi)
            best = self._advance(prev, dm, states[-3] if len(states) > 2 else None)
            f = self._contact_angle(best) - angle
            if abs(f) < 1e-10 or hi - lo < 1e-13:
                break
            if f < 0:
                lo, f_lo = dm, f
            else:
                hi, f_hi = dm, f
        return self._to_solution(best)
