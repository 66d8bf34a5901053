"""Finite (Coulomb) friction between the balloon and the plates of seed 000: stick–slip.

Same balloon, scaling, free meridian and gas laws as :mod:`.plates` (R = 1, μ0 H = 1 inside).
On the plate the membrane is flat (φ = 0), so the contact pressure is the gas pressure p and
the plate's shear traction τ on the membrane (radial, Pa per current area, + outward) obeys
|τ| ≤ μ p.  Radial equilibrium of the flat ring between α and α + dα, per radian of β: the
meridional force R sin α H W̃₁ (= ρ t1), the hoop resultant R H W̃₂ dα (= t2 · R λ1 dα),
the traction τ ρ · R λ1 dα:

    d(sin α W̃₁)/dα = W̃₂ − τ ρ λ1 R / H              (τ = 0: the frictionless contact zone)

(dt1/dρ + (t1 − t2)/ρ = −τ in current terms).  The traction is bounded, so the meridional
force, and with ρ also λ1, are continuous across any stick–slip front.

Stuck material keeps the radius where it stuck, so its stretches are frozen and so is the
shear it needs, τ_req(α) from the equation above with λ1 = dρ/dα of the frozen radii; only
the bound μ p moves.  The loading is marched in the contact angle α_c:

* stick (the no-slip march of plates.py): arriving material sticks at ρ_c, dρ_c/dα_c = R λ1e,
  integrated by a fourth-order implicit multistep rule; unknowns (λ1e, p).  It lasts while
  the arriving material needs |τ_req| ≤ μ p.
* partial slip, from the angle α* where the arrival reaches |τ_req| = μ p: a stuck core
  α < α_f, frozen as it was at α*, and a slipping annulus α_f < α < α_c with τ = s μ p
  (s the sign of τ_req at α*, the slip runs along −s); the annulus starts from the core's
  (ρ, λ1) at α_f.  Unknowns (α_f, p): given the frozen core the state needs no further history.
* full slip, once the front reaches the pole: τ = s μ p over the whole contact, unknowns (λ0, p).

For seed 000's balloon s = +1: the arriving material needs an outward shear (it would slide
towards the pole without friction), the front starts at the contact edge and runs to the
pole (as Kumar & DasGupta 2013 report), and along the no-slip march the arrival never needs
more than 0.2668 p (at α_c = 0.35 rad; α_c ≤ 1.3 rad), so there every μ ≥ 0.267 sticks
throughout: the no-slip solution.

Every state is checked against the assumptions: the stuck core needs |τ_req| ≤ μ p, the
slipping material moves along −s between steps, the front only moves towards the pole.  A
violation raises (RuntimeError) instead of returning a state that is not a Coulomb solution;
what is not modelled is what would come next: material re-sticking inside a slip zone and
slip reversing (seed 000's balloon at μ = 0.2 from α_c ≈ 0.53 rad), slip inside a stuck core
when the pressure falls.

Plate force F = p π ρ_eq² − 2π ρ_eq t1(π/2) (vertical equilibrium of the upper half; the
friction is radial and cancels), which equals p π ρ_c² since the contact pressure is p.
:class:`PlatesReferences` traces the frictionless, no-slip and stick–slip references of one
squeeze together and interpolates them in plate displacement.  Units: m, Pa, N, m³, rad.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, interp1d
from scipy.optimize import brentq, fsolve

from .meridian import PARTIAL, SLIP, STICK, MeridianPlates
from .plates import PlatesProblem, PlatesSolution, _nan_if_astray

_EPS = 1e-6  # the pole's axis singularity: integrations start at α = ε with ρ = λ0 sin ε


@dataclass
class StickSlipSolution(PlatesSolution):
    """A :class:`PlatesSolution` with the stick–slip state of the contact zone.

    ``front_radius`` (m) is the innermost slipping radius ρ(α_f): the contact radius while
    everything sticks (an empty slip zone at the edge), 0 once the slip reaches the pole.
    ``profile["shear_traction"]`` is τ (Pa, + outward on the membrane, 0 off the plate).
    """
    friction: float = 0.0
    regime: str = STICK           # "stick", "partial" or "slip"
    front_angle: float = 0.0      # α_f, rad (material angle of the front)
    front_radius: float = 0.0     # m


class _Core:
    """The frozen stuck core ρ_h(α), λ1_h(α) on 0 < α ≤ α_end: the frictionless disk of the
    start (τ_req = 0 there by construction), then the no-slip arrivals of the march.

    λ1_h is a cubic spline of the arrival stretches and ρ_h its integral, so that ρ_h' = λ1_h
    exactly and λ1_h' is smooth: an annulus starting at any α_f starts tangent to the core,
    and the closures vary smoothly with α_f (a C¹ interpolant makes them ragged).
    """

    def __init__(self, start_sol, start_angle, a, rho, l1):
        self.start_sol, self.a0 = start_sol, start_angle
        self.a = np.asarray(a, float)
        self.end = float(self.a[-1])
        if len(self.a) > 1:
            self.l1 = CubicSpline(self.a, l1)
            self._int = self.l1.antiderivative()
            self._rho0 = float(rho[0]) - float(self._int(self.a[0]))

    def __call__(self, alpha):
        if alpha <= self.a0 or len(self.a) == 1:
            y = self.start_sol(max(alpha, _EPS))
            return float(y[0]), float(y[1])
        return self._rho0 + float(self._int(alpha)), float(self.l1(alpha))

    def dl1(self, alpha):
        """dλ1_h/dα, with NaN on the frictionless disk (whose τ_req is zero)."""
        alpha = np.asarray(alpha, float)
        if len(self.a) == 1:
            return np.full_like(alpha, np.nan)
        return np.where(alpha <= self.a0, np.nan, self.l1(alpha, 1))


@dataclass
class _State:
    """A marched state in scaled units; ``mode`` is the regime the next step continues in."""
    mode: str
    regime: str
    a: float                 # α_c
    u: np.ndarray            # the unknowns: (λ1e, p) stick, (α_f, p) partial, (λ0, p) slip
    core: _Core
    hist: tuple              # the stick march: lists α_c, ρ_c, λ1e, p, arrival τ_req
    s: float                 # +1: the plate pushes the slipping material outwards, it slides inwards
    front: float             # α_f: α_c while all sticks, 0 once all slips
    last: tuple = None       # (α_c, u) of the state before, in the same regime
    cz: object = None        # dense contact-zone solution of the slipping part
    free: object = None      # dense free-meridian solution

    @property
    def p(self):
        return float(self.u[1])


class StickSlipPlates(PlatesProblem):
    """Coulomb stick–slip reference, beside :class:`PlatesProblem` (whose frictionless and
    no-slip solutions are its μ → 0 and μ → ∞ limits).

    ``friction`` μ ≥ 0 (dimensionless); the other arguments as for :class:`PlatesProblem`.
    ``start_angle`` (rad): the march starts from the frictionless state at this contact angle
    (a small disk that sticks and slips alike at first order; its τ_req is zero).
    """

    def __init__(self, material, radius: float, thickness: float, stretch: float, friction: float,
                 gas: str = "isothermal", gamma: float = 1.4, ambient: float = 0.0, rtol: float = 1e-10,
                 start_angle: float = 1e-3):
        friction = float(friction)
        if not (friction >= 0.0):  # also NaN
            raise ValueError(f"friction coefficient must be a number >= 0, got {friction}")
        if not (0.0 < start_angle < 0.1):
            raise ValueError(f"start_angle must lie in (0, 0.1) rad, got {start_angle}")
        super().__init__(material, radius, thickness, stretch, gas=gas, gamma=gamma, rtol=rtol, ambient=ambient)
        self.friction = friction
        self.start_angle = float(start_angle)
        self._jac = {}  # the last Jacobian of each closure: Broyden's start (not the answer)

    # ---- contact zone with a shear traction τ (scaled by μ0 H / R) ----------------------
    @_nan_if_astray(2)
    def _traction_rhs(self, a, y, tau):
        rho, l1 = float(y[0]), float(y[1])
        sa, ca = math.sin(a), math.cos(a)
        l2 = rho / sa
        dl2 = (l1 - l2 * ca) / sa
        w1, w2, w11, w12 = self._d(l1, l2)
        dl1 = (w2 - tau * rho * l1 - ca * w1 - sa * w12 * dl2) / (sa * w11)
        return [l1, dl1]

    def _required_traction(self, alpha, rho, l1, dl1):
        """τ_req (scaled) that holds a flat ring with the given ρ, λ1 and dλ1/dα."""
        alpha, rho, l1, dl1 = np.broadcast_arrays(*map(lambda v: np.asarray(v, float), (alpha, rho, l1, dl1)))
        out = np.empty(alpha.shape)
        for i in np.ndindex(alpha.shape):
            sa, ca = math.sin(alpha[i]), math.cos(alpha[i])
            l2 = rho[i] / sa
            w1, w2, w11, w12 = self._d(float(l1[i]), l2)
            dl2 = (l1[i] - l2 * ca) / sa
            out[i] = (w2 - ca * w1 - sa * (w11 * dl1[i] + w12 * dl2)) / (rho[i] * l1[i])
        return out

    # ---- the three closures (each: two unknowns, the residual of plates._closure) -------
    def _stick_res(self, a, rho_c, u):
        if u[0] <= 0 or u[1] <= 0:
            return np.array([10.0, 10.0])
        return self._closure(self._free_from_edge(a, rho_c, u[0], u[1]), u[1])

    def _partial_shot(self, a, a_f, p, core, s, dense=False):
        cz = self._integrate(self._traction_rhs, (a_f, a), list(core(a_f)), (s * self.friction * p,), dense)
        if cz.status != 0 or not np.all(np.isfinite(cz.y[:, -1])):
            return cz, None
        return cz, self._free_from_edge(a, cz.y[0, -1], cz.y[1, -1], p, dense)

    def _partial_res(self, a, u, core, s):
        if not (_EPS <= u[0] <= core.end and u[0] < a and u[1] > 0):
            return np.array([10.0, 10.0])
        return self._closure(self._partial_shot(a, u[0], u[1], core, s)[1], u[1])

    def _slip_shot(self, a, lam0, p, s, dense=False):
        y0 = [lam0 * math.sin(_EPS), lam0]
        cz = self._integrate(self._traction_rhs, (_EPS, a), y0, (s * self.friction * p,), dense)
        if cz.status != 0 or not np.all(np.isfinite(cz.y[:, -1])):
            return cz, None
        return cz, self._free_from_edge(a, cz.y[0, -1], cz.y[1, -1], p, dense)

    def _slip_res(self, a, u, s):
        if u[0] <= 0 or u[1] <= 0:
            return np.array([10.0, 10.0])
        return self._closure(self._slip_shot(a, u[0], u[1], s)[1], u[1])

    def _solve(self, res, guess, what, key):
        """Root of a two-unknown closure: Broyden's method from the last Jacobian of the same
        closure ``key`` (a shot costs milliseconds and fsolve's fresh difference Jacobian
        doubles the shots per step), fsolve where that fails."""
        x = np.array(guess, float)
        f = res(x)
        jac = self._jac.get(key)
        fresh = jac is None
        if fresh:
            jac = self._fd_jacobian(res, x, f)
        for _ in range(20):
            if np.max(np.abs(f)) < 1e-10:
                self._jac[key] = jac
                return x
            try:
                dx = -np.linalg.solve(jac, f)
            except np.linalg.LinAlgError:
                break
            x_new = x + dx
            f_new = res(x_new)
            if not np.max(np.abs(f_new)) < np.max(np.abs(f)):
                if fresh:
                    break
                jac, fresh = self._fd_jacobian(res, x, f), True
                continue
            jac = jac + np.outer(f_new - f - jac @ dx, dx) / (dx @ dx)
            x, f, fresh = x_new, f_new, False
        sol, info, ok, msg = fsolve(res, guess, full_output=True, xtol=1e-12)
        if np.max(np.abs(info["fvec"])) > 1e-8:
            raise RuntimeError(f"stick–slip reference ({what}) did not converge: {msg}")
        self._jac.pop(key, None)
        return sol

    @staticmethod
    def _fd_jacobian(res, x, f):
        jac = np.empty((2, 2))
        for j in range(2):
            h = 1e-7 * max(1.0, abs(x[j]))
            e = np.zeros(2)
            e[j] = h
            jac[:, j] = (res(x + e) - f) / h
        return jac

    # ---- marching ----------------------------------------------------------------------
    def _stick_step(self, prev, a):
        """ρ_c(a) = ρ_c + ∫ λ1e dα_c over the step, the integrand the cubic through the last
        arrivals and the new one (an implicit multistep rule of fourth order), predicted by
        extrapolating the arrivals and corrected once; returns (ρ_c, (λ1e, p)) at a."""
        A, RHO, L1, P = prev.hist[:4]
        what = f"stick, α_c = {a:.4g}"
        n = min(len(A), 4)
        u = np.array([np.polyval(np.polyfit(A[-n:], Y[-n:], n - 1), a) for Y in (L1, P)]) if n > 1 else prev.u

        def rho_of(l1e):
            if len(A) == 1:
                return RHO[-1] + 0.5 * (a - A[-1]) * (L1[-1] + l1e)
            return RHO[-1] + float(CubicSpline(A[-3:] + [a], L1[-3:] + [l1e]).integrate(A[-1], a))
        for _ in range(2):  # the cubic predictor's local error is O(h⁵) already: one correction
            rho = rho_of(u[0])
            u = self._solve(lambda v: self._stick_res(a, rho, v), u, what, STICK)
        return rho, u

    def _arrival_traction(self, core, alpha):
        """τ_req (scaled) of the material that arrived at the edge at contact angle α."""
        rho, l1 = core(alpha)
        return float(self._required_traction(alpha, rho, l1, core.dl1(alpha)))

    def _stuck_state(self, prev, a, rho, u, tau):
        A, RHO, L1, P, TAU = prev.hist
        hist = (A + [a], RHO + [rho], L1 + [float(u[0])], P + [float(u[1])], TAU + [tau])
        core = _Core(prev.core.start_sol, self.start_angle, *hist[:3])
        return _State(STICK, STICK, a, u, core, hist, prev.s, a)

    def _advance(self, prev, a):
        """The state(s) from ``prev`` to contact angle a: one, or two where a regime ends."""
        if prev.mode == STICK:
            rho, u = self._stick_step(prev, a)
            trial = self._stuck_state(prev, a, rho, u, 0.0)
            tau = self._arrival_traction(trial.core, a)
            if abs(tau) <= self.friction * u[1]:
                trial.hist[4][-1] = tau
                return [trial]
            # the arriving material needs more than μ p: the edge starts slipping at α*
            p_of = CubicSpline(trial.hist[0], trial.hist[3]) if len(prev.hist[0]) > 1 else (lambda x: u[1])
            excess = lambda x: abs(self._arrival_traction(trial.core, x)) - self.friction * p_of(x)
            out = []
            star = prev
            if len(prev.hist[0]) > 1 and excess(prev.a) < 0:
                a_star = brentq(excess, prev.a, a, xtol=1e-14)
                rho_s, u_s = self._stick_step(prev, a_star)
                star = self._stuck_state(prev, a_star, rho_s, u_s, 0.0)
                star.hist[4][-1] = math.copysign(self.friction * u_s[1], tau)
                out.append(star)
            # from α* on the core is frozen; the annulus slips against the sign of τ_req
            star = _State(PARTIAL, star.regime, star.a, np.array([star.a, star.u[1]]), star.core, star.hist,
                          math.copysign(1.0, tau), star.a)
            return out + self._advance(star, a)
        if prev.mode == PARTIAL:
            guess = self._front_guess(prev, a)
            pole = None
            if guess[0] <= 2 * _EPS:  # the front heads for the pole within this step
                pole = self._front_at_pole(prev, a)
                if pole is not None and pole.a <= a * (1 + 1e-9):
                    return [pole] + ([] if pole.a >= a else self._advance(pole, a))
                guess[0] = prev.front * (0.5 if pole is None else (pole.a - a) / (pole.a - prev.a))
            nxt = self._partial_step(prev, a, guess)
            if nxt is not None:
                return [nxt]
            pole = pole or self._front_at_pole(prev, a)
            if pole is None or pole.a > a:
                raise RuntimeError(f"stick–slip reference: the front was lost between contact angles "
                                   f"{prev.a:.4g} and {a:.4g} rad")
            return [pole] + ([] if pole.a >= a else self._advance(pole, a))
        guess = prev.u
        if prev.last is not None:
            (a1, u1), a2, u2 = prev.last, prev.a, prev.u
            guess = u2 + (a - a2) / (a2 - a1) * (u2 - u1)
        u = self._solve(lambda v: self._slip_res(a, v, prev.s), guess, f"full slip, α_c = {a:.4g}", SLIP)
        return [_State(SLIP, SLIP, a, u, prev.core, prev.hist, prev.s, 0.0, (prev.a, prev.u))]

    def _front_guess(self, prev, a):
        if prev.regime == PARTIAL and prev.last is not None:
            (a1, u1), a2, u2 = prev.last, prev.a, prev.u
            return u2 + (a - a2) / (a2 - a1) * (u2 - u1)
        # the residual is flat in α_f at α_f = α* (the annulus departs from the core at second
        # order): start the front off it, as far in as the edge moves out
        end = prev.core.end
        return np.array([max(end - (a - end), 0.5 * end), prev.p])

    def _partial_step(self, prev, a, guess):
        """The partial-slip state at a, or None where it is not found."""
        core = prev.core
        guess = np.array([min(guess[0], core.end), guess[1]])
        try:
            u = self._solve(lambda v: self._partial_res(a, v, core, prev.s), guess, f"partial slip, α_c = {a:.4g}",
                            PARTIAL)
        except RuntimeError:
            return None
        if u[0] <= 2 * _EPS:
            return None
        return _State(PARTIAL, PARTIAL, a, u, core, prev.hist, prev.s, float(u[0]), (prev.a, prev.u))

    def _front_at_pole(self, prev, a):
        """The state where the front reaches the pole, at or after prev.a (None if not found
        within three steps' length)."""
        guess = np.array([a, prev.p])
        if prev.regime == PARTIAL and prev.last is not None:
            (a1, u1), a2, u2 = prev.last, prev.a, prev.u
            t = -u2[0] / (u2[0] - u1[0])
            guess = np.array([a2 + t * (a2 - a1), u2[1] + t * (u2[1] - u1[1])])
        core, reach = prev.core, a + 2 * (a - prev.a)

        def res(v):
            if not (prev.a < v[0] <= reach and v[1] > 0):
                return np.array([10.0, 10.0])
            return self._closure(self._partial_shot(v[0], _EPS, v[1], core, prev.s)[1], v[1])
        try:
            v = self._solve(res, np.clip(guess, [prev.a * (1 + 1e-9), 0], [reach, np.inf]), "front at the pole",
                            "pole")
        except RuntimeError:
            return None
        u = np.array([core(_EPS)[1], v[1]])
        return _State(SLIP, SLIP, float(v[0]), u, core, prev.hist, prev.s, 0.0)

    def _finish(self, st):
        """Attach the dense contact and free solutions to a state."""
        if st.regime == STICK:
            st.free = self._free_from_edge(st.a, st.hist[1][-1], st.u[0], st.p, dense=True)
        elif st.regime == PARTIAL:
            st.cz, st.free = self._partial_shot(st.a, st.u[0], st.p, st.core, st.s, dense=True)
        else:
            st.cz, st.free = self._slip_shot(st.a, st.u[0], st.p, st.s, dense=True)
        return st

    def _rho(self, st, alpha):
        """ρ(α) (scaled) in the contact zone of a state."""
        alpha = np.atleast_1d(alpha)
        out = np.empty(alpha.shape)
        for i, x in enumerate(alpha):
            out[i] = st.core(x)[0] if (st.regime == STICK or x <= st.front) else st.cz.sol(x)[0]
        return out

    def _check(self, prev, st):
        """Raise where a state breaks the Coulomb assumptions it was built on."""
        A, TAU = np.array(st.hist[0]), np.abs(np.array(st.hist[4]))
        need = TAU[A <= st.front * (1 + 1e-12)]
        if len(need) and need.max() > self.friction * st.p * (1 + 1e-9):
            raise RuntimeError(f"stick–slip reference: at contact angle {st.a:.4g} rad the stuck core needs a "
                               f"shear {need.max() / st.p:.4g} p above μ p (the pressure fell); slip inside the "
                               f"stuck core is not modelled")
        if st.regime == PARTIAL and prev.regime == PARTIAL and st.front > prev.front * (1 + 1e-9):
            raise RuntimeError(f"stick–slip reference: the front moves back towards the edge at contact angle "
                               f"{st.a:.4g} rad (re-sticking of slipped material is not modelled)")
        if st.regime != STICK:
            lo = max(st.front, _EPS)
            x = np.linspace(lo, prev.a, 25)[1:] if prev.a > lo else np.empty(0)
            slip = st.s * (self._rho(st, x) - self._rho(prev, x))
            if len(x) and slip.max() > 1e-8:
                raise RuntimeError(f"stick–slip reference: at contact angle {st.a:.4g} rad slipping material "
                                   f"moves along the friction it feels (by {slip.max() * self.r:.3g} m); a "
                                   f"reversed slip is not modelled")

    def _march(self, angles, on_state=None, stop=None):
        """Finished, checked internal states from start_angle through the increasing contact
        angles ``angles`` (rad), regime changes inserted; ``stop(state)`` ends the march early."""
        a0 = self.start_angle
        lam0, p0 = self._frictionless_one(a0, np.array([self.stretch, self.p_s]))[0]
        disk, _ = self._frictionless(a0, lam0, p0, dense=True)
        hist = ([a0], [float(disk.y[0, -1])], [float(disk.y[1, -1])], [p0], [0.0])
        core = _Core(disk.sol, a0, *hist[:3])
        if self.friction == 0.0:
            st = _State(SLIP, SLIP, a0, np.array([lam0, p0]), core, hist, 1.0, 0.0)
        else:
            st = _State(STICK, STICK, a0, np.array([hist[2][0], p0]), core, hist, 1.0, a0)
        states = [self._finish(st)]
        for a in np.asarray(angles, float):
            if a <= states[-1].a:
                continue
            for nxt in self._advance(states[-1], a):
                self._finish(nxt)
                self._check(states[-1], nxt)
                states.append(nxt)
                if on_state is not None:
                    on_state(nxt)
            if stop is not None and stop(states[-1]):
                break
        return states

    # ---- results -----------------------------------------------------------------------
    def _contact_profile(self, st):
        """(α, ρ, λ1, τ) in the contact zone ε ≤ α < α_c, scaled."""
        stuck_end = st.a if st.regime == STICK else st.front
        parts = []
        if stuck_end > 0:
            a_disk = np.linspace(_EPS, min(self.start_angle, stuck_end), 20)
            y = st.core.start_sol(a_disk)
            parts.append((a_disk, y[0], y[1], np.zeros_like(a_disk)))
            A = st.core.a
            a_arr = np.append(A[(A > self.start_angle) & (A < stuck_end)], stuck_end)
            if stuck_end > self.start_angle:
                rho, l1 = np.vectorize(st.core)(a_arr)
                parts.append((a_arr, rho, l1, self._required_traction(a_arr, rho, l1, st.core.dl1(a_arr))))
        if st.regime != STICK:
            a_sl = np.linspace(max(st.front, _EPS), st.a, 80)
            y = st.cz.sol(a_sl)
            parts.append((a_sl, y[0], y[1], np.full_like(a_sl, st.s * self.friction * st.p)))
        a, rho, l1, tau = (np.concatenate(v) for v in zip(*parts))
        keep = np.concatenate([[True], np.diff(a) > 1e-12]) & (a < st.a)
        return a[keep], rho[keep], l1[keep], tau[keep]

    def _to_solution(self, st) -> StickSlipSolution:
        a, rho, l1, tau = self._contact_profile(st)
        base = self._solution(st.a, st.p, st.free, (a, rho, l1))
        n_free = len(base.profile["alpha"]) - len(a)
        base.profile["shear_traction"] = np.concatenate([tau, np.zeros(n_free)]) * self.p_scale
        if st.regime == STICK:
            front_radius = base.contact_radius
        elif st.regime == PARTIAL:
            front_radius = st.core(st.front)[0] * self.r
        else:
            front_radius = 0.0
        return StickSlipSolution(**vars(base), friction=self.friction, regime=st.regime,
                                 front_angle=float(st.front), front_radius=float(front_radius))

    def _grid(self, angle_max, n_steps):
        if not (self.start_angle < angle_max < np.pi / 2):
            raise ValueError(f"angle_max must lie in ({self.start_angle}, π/2) rad, got {angle_max}")
        # steps grow like √α: the arrival shear grows steeply from the first touch, and small
        # friction coefficients start slipping there
        u = np.linspace(0.0, 1.0, int(n_steps) + 1)[1:]
        return self.start_angle + (angle_max - self.start_angle) * u ** 2

    def curve(self, angle_max: float = 0.9, n_steps: int = 120, on_step=None) -> list[StickSlipSolution]:
        """Stick–slip states from the start angle up to the contact angle ``angle_max`` (rad),
        marched in ``n_steps`` steps (finer near the first touch) with the states where the
        edge starts slipping and where the front reaches the pole inserted.  Returns the list
        of :class:`StickSlipSolution`; ``on_step(solution)`` is called after each."""
        out = []

        def emit(st):
            out.append(self._to_solution(st))
            if on_step is not None:
                on_step(out[-1])
        self._march(self._grid(angle_max, n_steps), emit)
        return out

    def at(self, plate_displacements, n_steps: int = 120, angle_max: float = 1.3) -> list[StickSlipSolution]:
        """Stick–slip states at the given plate displacements (m, each plate, from first touch),
        along one loading from first touch: the march of :meth:`curve` (its grid up to
        ``angle_max``, stopped past the largest displacement), then a root find in α_c inside
        the step that brackets each displacement."""
        targets = np.asarray(plate_displacements, float)
        if targets.size == 0:
            return []
        if not np.all(np.isfinite(targets)) or targets.min() <= 0:
            raise ValueError(f"plate displacements must be finite and > 0 m, got {targets}")
        height = lambda st: -float(st.free.y[3, -1])
        disp = lambda st: (self.stretch - height(st)) * self.r
        states = self._march(self._grid(angle_max, n_steps), stop=lambda st: disp(st) >= targets.max())
        d = np.array([disp(st) for st in states])
        if d[-1] < targets.max():
            raise ValueError(f"plate displacement {targets.max()} m beyond the traced range "
                             f"0..{d[-1]:.4g} m (contact angle {angle_max} rad)")
        out = []
        for target in targets:
            k = int(np.searchsorted(d, target))
            if k == 0:
                raise ValueError(f"plate displacement {target} m is below the start state's {d[0]:.3g} m")
            prev = states[k - 1]
            if d[k] == target:
                out.append(self._to_solution(states[k]))
                continue

            def state_at(a):
                if a <= prev.a:
                    return prev
                if a >= states[k].a:
                    return states[k]
                nxt = self._advance(prev, a)
                if len(nxt) != 1 or nxt[0].regime != prev.mode:
                    raise RuntimeError(f"stick–slip reference: the regime changes inside the step at "
                                       f"contact angle {a:.4g} rad (it did not in the march)")
                self._check(prev, self._finish(nxt[0]))
                return nxt[0]
            state_at = functools.lru_cache(maxsize=4)(state_at)
            out.append(self._to_solution(self._root(lambda a: disp(state_at(a)) - target, prev.a, states[k].a,
                                                    d[k - 1] - target, d[k] - target, state_at)))
        return out

    @staticmethod
    def _root(fun, lo, hi, f_lo, f_hi, state_at, tol=5e-12):
        """The state at the root of fun(α_c) (a plate displacement, m, minus its target) in
        [lo, hi]: secant steps kept inside the bracket, bisection where they stall (each
        evaluation is a solved state; brentq spends about twice as many).  ``tol`` (m) sits
        just above the displacement's own noise, ~2e-12 m at rtol 1e-10; where the noise
        is larger the best of a dozen evaluations within 1e-10 m is taken."""
        x0, f0, x1, f1 = lo, f_lo, hi, f_hi
        best = (math.inf, None)
        for _ in range(12):
            x = x1 - f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
            if not (lo < x < hi):
                x = 0.5 * (lo + hi)
            fx = fun(x)
            best = min(best, (abs(fx), x))
            if abs(fx) < tol:
                return state_at(x)
            if (fx < 0) == (f_lo < 0):
                lo, f_lo = x, fx
            else:
                hi, f_hi = x, fx
            x0, f0, x1, f1 = x1, f1, x, fx
        if best[0] < 1e-10:
            return state_at(best[1])
        raise RuntimeError(f"stick–slip reference: the plate displacement was matched to {best[0]:.2g} m only")


def reference_kind(mu: float) -> str:
    """The ODE reference a run at friction ``mu`` is compared with: ``frictionless`` (μ = 0),
    ``no_slip`` (μ = inf) or ``stick_slip``."""
    return "frictionless" if mu == 0 else "no_slip" if np.isinf(mu) else "stick_slip"


class PlatesReferences:
    """The references of a squeeze traced once and interpolated in plate displacement: the
    frictionless and no-slip ODEs (the bounds of every finite μ) and, for each finite μ in
    ``frictions``, the meridian-element solution of :class:`.MeridianPlates` (it follows any
    history: re-sticking and reversed slip too), as far as ``max_displacement`` (m) goes.

    The references count the displacement from first touch; a plate that starts ``start_gap``
    (m) above the pole touches after that much travel, so every look-up is shifted by it (no
    reference before touch).  ``exact_at``: plate displacements (m, with the gap) where the
    stick–slip states are solved at the displacement itself, not taken from the nearest
    step (the meridian profiles).  ``on_step(total)`` is called after each solution with the
    number of solutions planned so far.  A reference that fails is left out; ``failed``
    holds {μ: why}.
    """

    MERIDIAN_ELEMENTS = 400   # force within 5e-5 of the mesh limit (docs/seed000.md)
    MERIDIAN_STEP = 5e-4      # m of plate travel per step (converged to 1e-5)

    def __init__(self, material, radius: float, thickness: float, stretch: float, frictions,
                 max_displacement: float, *, gas: str = "isothermal", gamma: float = 1.4, ambient: float = 0.0,
                 start_gap: float = 0.0, exact_at=(), on_step=None):
        kw = dict(gas=gas, gamma=gamma, ambient=ambient)
        prob = PlatesProblem(material, radius, thickness, stretch, **kw)
        self.offset = float(start_gap)
        self.curves, self.exact, self.failed = {}, {}, {}
        self._fits = {}  # key -> (displacements, {quantity: interpolant}), built on first use
        finite = sorted({m for m in frictions if 0 < m < np.inf})
        no_slip = any(m > 0 for m in frictions)
        travel = max_displacement - self.offset
        # the frictionless curve to the contact angle the squeeze reaches (a deep one: 60° is
        # about 0.1 m for seed 000's balloon), the no-slip march that far with a margin
        top = 1.0 if travel < 0.95 * prob.frictionless([1.0])[0].plate_displacement else 1.3
        angles = np.linspace(0.0, top, 26 if top == 1.0 else 34)
        steps = max(2, math.ceil(travel / self.MERIDIAN_STEP))
        planned = [len(angles) + len(finite) * steps]
        tick = (lambda s: on_step(planned[0])) if on_step is not None else None
        self.curves["frictionless"] = prob.frictionless(angles, on_step=tick)
        if no_slip:
            reach = float(np.interp(travel, self.displacements("frictionless") - self.offset, angles))
            angle_max = min(1.3, reach + 0.1)
            planned[0] += round(90 * angle_max / 0.9)
            self.curves["no_slip"] = prob.no_slip(angle_max=angle_max, n_steps=round(90 * angle_max / 0.9),
                                                  on_step=tick)
        wanted = sorted(d - self.offset for d in exact_at if d > self.offset)
        grid = np.union1d(np.linspace(0.0, travel, steps + 1)[1:], wanted)
        for mu in finite:
            try:
                sols = MeridianPlates(material, radius, thickness, stretch, mu, n_elements=self.MERIDIAN_ELEMENTS,
                                      **kw).at(grid, n_steps=1, on_step=tick)
            except (RuntimeError, ValueError) as exc:
                self.failed[mu] = str(exc)
                continue
            self.curves[("stick_slip", mu)] = sols
            self.exact[("stick_slip", mu)] = {w: sols[int(np.searchsorted(grid, w))] for w in wanted}

    def for_run(self, mu: float) -> dict:
        """{column label: curve key} of the references a run at friction ``mu`` reports."""
        keys = {"frictionless": "frictionless", "no_slip": "no_slip", "stick_slip": ("stick_slip", mu)}
        return {label: key for label, key in keys.items() if key in self.curves}

    def displacements(self, key) -> np.ndarray:
        """The plate displacements (m, with the start gap) of the reference solutions of ``key``."""
        return np.array([s.plate_displacement for s in self.curves[key]]) + self.offset

    def at(self, key, displacement: float) -> dict:
        """plate_force (N), contact_radius, equator_radius (m), pressure (Pa), volume (m³)
        and, for a stick–slip key, front_radius (m) at the plate ``displacement`` (m); nan
        outside the traced range."""
        if key not in self._fits:  # a run asks at every load step: the interpolants once per curve
            sols = self.curves[key]
            names = ["plate_force", "contact_radius", "equator_radius", "pressure", "volume"]
            if isinstance(key, tuple):
                names.append("front_radius")
            d = self.displacements(key)
            # the front jumps where the slip starts or reaches the pole: a cubic would ring there
            self._fits[key] = d, {name: interp1d(d, np.array([getattr(s, name) for s in sols]),
                                                 kind="linear" if name == "front_radius" else "cubic")
                                  for name in names}
        d, fits = self._fits[key]
        inside = d[0] <= displacement <= d[-1]
        return {name: float(fit(displacement)) if inside else np.nan for name, fit in fits.items()}

    def swept_front(self, key, start: float, end: float) -> float:
        """The innermost slip front (m) of stick–slip ``key`` over the plate displacements
        from ``start`` to ``end`` (m): a point at that radius slid at some time between, so
        it is what an incremental step from start to end reports as its innermost sliding
        node (a front that moves outwards, as the stick zone regrows from the pole, is
        swept from where it was at the step's start).  The contact radius at ``end`` where
        nothing slides in the step (the convention of :attr:`MeridianSolution.front_radius`);
        nan outside the traced range."""
        last = self.at(key, end)
        if not np.isfinite(last["front_radius"]):
            return np.nan
        sliding = lambda r: r["front_radius"] < r["contact_radius"] * (1.0 - 1e-6)
        fronts = [r["front_radius"] for r in ([self.at(key, start)] if start > 0 else []) + [last] if sliding(r)]
        d = self.displacements(key)
        fronts += [s.front_radius for s, di in zip(self.curves[key], d) if start < di < end and s.regime != STICK]
        return float(min(fronts)) if fronts else last["front_radius"]

    def profile(self, key, displacement: float) -> dict:
        """The meridian profile (:attr:`PlatesSolution.profile`) at the plate ``displacement``
        (m): the exact state where one was solved there, else the nearest traced one."""
        exact = self.exact.get(key, {})
        for d, sol in exact.items():
            if abs(d + self.offset - displacement) < 1e-12:
                return sol.profile
        return self.curves[key][int(np.argmin(np.abs(self.displacements(key) - displacement)))].profile
