"""Axisymmetric inflation of a clamped flat circular membrane (the bubble-inflation test).

Reference radius a, thickness H, material point at reference radius R ∈ [0, a].  The
deformed meridian is r(R), z(R) with φ the angle between its tangent and the r axis
(φ = 0 at the pole).  Principal stretches: meridional λ1 = ds/dR, hoop λ2 = r/R.  Tensions
per unit current length, from W̃(λ1, λ2) (incompressible, plane stress):

    t1 = H W̃₁/λ2,   t2 = H W̃₂/λ1.

Equilibrium of a membrane of revolution under uniform pressure p
(normal and meridional directions) written in the material coordinate R:

    dφ/dR  = λ1 (p − t2 sin φ / r) / t1
    d(R W̃₁)/dR = W̃₂ cos φ        (⇒ dλ1/dR)
    dλ2/dR = (λ1 cos φ − λ2)/R     (from dr/dR = λ1 cos φ)
    dz/dR  = −λ1 sin φ,  dV/dR = π r² λ1 sin φ

At the pole λ1 = λ2 = λ0 and both curvatures equal κ0 = p/(2 t0), so the integration
starts at R = ε with φ = λ0 κ0 ε.

One integration per pole stretch, no root finding: the equations are invariant under
R → cR, p → p/c (with z → cz, V → c³V), so for a pole stretch λ0 the system is integrated
outward at a trial pressure p̃ until the hoop stretch first returns to one, λ2(R*) = 1.
Rescaling by c = 1/R* puts that point on the clamped rim: the clamped disk with pole
stretch λ0 carries the pressure p̃ R* (scaled by μ0 H/a).  This is the same solution the
shooting-with-bisection formulation finds (p such that λ2(a) = 1), at a fraction of the
cost.  Parameterising by λ0 traces the curve through the pressure maximum.  Dimensionless
solutions depend only on the scaled energy W̃/μ0, so they are cached per scaled material
(the two neo-Hookean sheets of the demo share one curve).  Units: m, Pa, m³.

A failed integration (the step size collapses, a non-finite state, or λ2 never returns to
one) raises :class:`ShootingError`; it is never turned into a number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, minimize_scalar

from .ogden import MembraneEnergy

_EPS = 1e-6          # start of the integration, relative to the rim radius
_ATOL = 1e-13


class ShootingError(RuntimeError):
    """The ODE integration from the pole failed; the message says where and why."""


@dataclass
class DiskSolution:
    pole_stretch: float
    pressure: float        # Pa
    pole_height: float     # m
    volume: float          # m³ between the membrane and the base plane
    radius: np.ndarray     # reference radii R, m
    r: np.ndarray          # current radii, m
    z: np.ndarray          # current heights above the base plane, m
    stretch_meridional: np.ndarray
    stretch_hoop: np.ndarray


@dataclass(frozen=True)
class _Scaled:
    """A dimensionless solution: rim at R = 1, pressure p a/(μ0 H), lengths / a."""

    pressure: float
    pole_height: float
    volume: float
    rim: float             # R* of the integration (its rim); the profile at R is sol(R R*)
    sol: object            # dense output of the integration, in its own R


def _derivatives(mu, alpha):
    """Scalar (λ1, λ2) -> (W̃₁, W̃₂, W̃₁₁, W̃₁₂) of the Ogden sum, plain floats (the ODE hot path)."""
    return MembraneEnergy(mu, alpha).scalar_derivatives()


def _rhs_factory(mu, alpha):
    d = _derivatives(mu, alpha)
    sin, cos, pi = math.sin, math.cos, math.pi

    def rhs(rr, y, p):
        l1, l2, phi = y[0], y[1], y[2]
        w1, w2, w11, w12 = d(l1, l2)
        t1, t2 = w1 / l2, w2 / l1
        r = l2 * rr
        sphi, cphi = sin(phi), cos(phi)
        dl2 = (l1 * cphi - l2) / rr
        dphi = l1 * (p - t2 * sphi / r) / t1
        dl1 = (w2 * cphi - w1 - rr * w12 * dl2) / (rr * w11)
        return [dl1, dl2, dphi, -l1 * sphi, pi * r * r * l1 * sphi]

    return rhs


def _initial(d, lam0, p, eps):
    t0 = d(lam0, lam0)[0] / lam0
    return [lam0, lam0, lam0 * p / (2.0 * t0) * eps, 0.0, 0.0]


def _describe(mu, alpha):
    return "scaled Ogden terms " + ", ".join(f"(mu/mu0 = {m:.6g}, alpha = {a:.6g})" for m, a in zip(mu, alpha))


def _hoop_back_to_one(rr, y, p):
    return y[1] - 1.0


_hoop_back_to_one.terminal = True
_hoop_back_to_one.direction = -1


def _integrate_to_rim(mu, alpha, rtol, lam0, p, eps):
    """Integrate from the pole at trial pressure p until λ2 first returns to 1; raises on failure."""
    rhs = _rhs_factory(mu, alpha)
    d = _derivatives(mu, alpha)
    # R* ~ 1 for a good trial pressure; the span only has to contain the first return of λ2
    # (the integration stops there).
    span = (eps, 1e6)
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, span, _initial(d, lam0, p, eps), args=(p,), method="DOP853", rtol=rtol,
                        atol=_ATOL, dense_output=True, events=_hoop_back_to_one)
    where = f"pole stretch {lam0:.12g}, trial pressure p a/(mu0 H) = {p:.6g}, {_describe(mu, alpha)}"
    if sol.status == -1:
        raise ShootingError(f"clamped-disk shooting failed at R = {sol.t[-1]:.6g} ({where}): {sol.message}")
    if not np.all(np.isfinite(sol.y[:, -1])):
        raise ShootingError(f"clamped-disk shooting produced a non-finite state at R = {sol.t[-1]:.6g} ({where})")
    if sol.status != 1 or len(sol.t_events[0]) == 0:
        raise ShootingError(f"the hoop stretch never returned to 1 up to R = {sol.t[-1]:.6g} ({where}): "
                            "no clamped solution")
    return sol, float(sol.t_events[0][0]), sol.y_events[0][0]


@lru_cache(maxsize=512)
def _scaled_solution(mu, alpha, rtol, lam0, p_trial):
    if not (np.isfinite(lam0) and lam0 > 1.0):
        raise ValueError(f"pole stretch must be finite and > 1, got {lam0}")
    eps = _EPS
    for _ in range(3):
        sol, rim, y = _integrate_to_rim(mu, alpha, rtol, lam0, p_trial, eps)
        if eps <= 2.0 * _EPS * rim:   # the start is at most 2e-6 of the rim radius: done
            break
        p_trial, eps = p_trial * rim, _EPS  # R* -> 1 on the next pass
    else:  # pragma: no cover - the second pass lands on R* = 1 to rounding
        raise ShootingError(f"clamped-disk rim did not settle for pole stretch {lam0}")
    return _Scaled(p_trial * rim, -y[3] / rim, y[4] / rim ** 3, rim, sol.sol)


def _trial_pressure(lam0: float) -> float:
    """A rough p a/(μ0 H) at pole stretch λ0 (within a factor ~3 on the rising branch) so R* ~ 1."""
    return min(2.0, 8.0 * (lam0 - 1.0) ** 1.5)


class ClampedDisk:
    """Clamped-disk reference; all quantities scaled by a and μ0 H internally."""

    def __init__(self, material, radius: float, thickness: float, rtol: float = 1e-10):
        self.w = MembraneEnergy.of(material)
        self.a, self.h, self.rtol = float(radius), float(thickness), float(rtol)
        if not (np.isfinite(self.a) and self.a > 0 and np.isfinite(self.h) and self.h > 0):
            raise ValueError(f"radius and thickness must be positive and finite, got {radius}, {thickness}")
        self.mu0 = self.w.shear_modulus
        if not self.mu0 > 0:
            raise ValueError(f"the material's initial shear modulus must be positive, got {self.mu0}")
        self._mw = MembraneEnergy(self.w.mu / self.mu0, self.w.alpha)  # scaled W̃
        self._key = (tuple(float(v) for v in self._mw.mu), tuple(float(v) for v in self._mw.alpha))

    def _scaled(self, lam0: float) -> _Scaled:
        lam0 = float(lam0)
        return _scaled_solution(*self._key, self.rtol, lam0, _trial_pressure(lam0))

    def _rim_mismatch(self, lam0, p):
        """λ2(a) − 1 of a shot from the pole at scaled pressure p to the rim; raises on failure.

        Not used by the solver (see the module docstring); a check that a pressure keeps the
        rim clamped.
        """
        rhs, d = _rhs_factory(*self._key), _derivatives(*self._key)
        with np.errstate(all="ignore"):
            sol = solve_ivp(rhs, (_EPS, 1.0), _initial(d, lam0, p, _EPS), args=(p,), method="DOP853",
                            rtol=self.rtol, atol=_ATOL)
        if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
            raise ShootingError(f"clamped-disk shot failed at R/a = {sol.t[-1]:.6g} (pole stretch {lam0}, "
                                f"p a/(mu0 H) = {p:.6g}): {sol.message}")
        return float(sol.y[1, -1] - 1.0)

    def pressure_for_pole_stretch(self, lam0: float) -> float:
        """Scaled pressure p a/(μ0 H) for which a pole stretch λ0 keeps the rim clamped."""
        return self._scaled(lam0).pressure

    def solve(self, lam0: float, n_points: int = 201) -> DiskSolution:
        s = self._scaled(lam0)
        rr = np.linspace(_EPS, 1.0, n_points)
        y = s.sol(np.clip(rr * s.rim, s.sol.t_min, s.sol.t_max))
        z = (s.pole_height + y[3] / s.rim) * self.a
        return DiskSolution(float(lam0), s.pressure * self.mu0 * self.h / self.a, s.pole_height * self.a,
                            s.volume * self.a ** 3, rr * self.a, y[1] * rr * self.a, z, y[0], y[1])

    def curve(self, pole_stretches, callback=None) -> list[DiskSolution]:
        """Solutions at the given pole stretches; ``callback()`` after each (progress bars)."""
        out = []
        for s in pole_stretches:
            out.append(self.solve(float(s)))
            if callback is not None:
                callback()
        return out

    def pressure_maximum(self, max_pole_stretch: float = 3.0) -> DiskSolution:
        """The limit point: the first maximum of the pressure along the inflation curve."""
        s = np.linspace(1.02, max_pole_stretch, 25)
        p = np.array([self.pressure_for_pole_stretch(v) for v in s])
        falls = np.nonzero(np.diff(p) < 0)[0]
        if len(falls) == 0:
            raise ValueError(f"no pressure maximum below pole stretch {max_pole_stretch}")
        k = int(falls[0])
        if k == 0:
            raise ValueError(f"the pressure already falls at pole stretch {s[0]}: no rising branch resolved")
        res = minimize_scalar(lambda v: -self.pressure_for_pole_stretch(v), bounds=(s[k - 1], s[k + 1]),
                              method="bounded", options={"xatol": 1e-9})
        return self.solve(float(res.x))

    def at_pressure(self, pressure: float, before_maximum: bool = True) -> DiskSolution:
        """The state at ``pressure`` (Pa) on the rising branch (or the falling one)."""
        top = self.pressure_maximum()
        target = pressure * self.a / (self.mu0 * self.h)
        if target > top.pressure * self.a / (self.mu0 * self.h):
            raise ValueError(f"pressure {pressure} Pa exceeds the maximum {top.pressure:.6g} Pa")
        f = lambda v: self.pressure_for_pole_stretch(v) - target  # noqa: E731
        if before_maximum:
            lam = brentq(f, 1.0 + 1e-9, top.pole_stretch, xtol=1e-13)
        else:
            hi = top.pole_stretch * 1.5
            while f(hi) > 0:
                hi *= 1.5
            lam = brentq(f, top.pole_stretch, hi, xtol=1e-13)
        return self.solve(lam)

    def at_pole_height(self, pole_height: float) -> DiskSolution:
        """The state with the given pole height (m); pole height rises monotonically with λ0."""
        g = lambda v: self._scaled(v).pole_height * self.a - pole_height  # noqa: E731
        hi = 1.5
        while g(hi) < 0:
            hi *= 1.3
        return self.solve(brentq(g, 1.0 + 1e-9, hi, xtol=1e-13))


class DiskCurve:
    """The inflation curve of a clamped disk on a grid of pole stretches, splined for
    look-ups (pressures in Pa, pole heights in m).

    ``top`` is the pressure maximum (a :class:`DiskSolution`), None for a material whose
    pressure keeps rising up to pole stretch 4.5 (the end of the grid).  ``callback()``
    after each solution (progress bars).
    """

    def __init__(self, material, radius: float, thickness: float, n: int = 36, callback=None):
        disk = ClampedDisk(material, radius, thickness)
        try:
            self.top = disk.pressure_maximum(max_pole_stretch=4.5)
        except ValueError:
            self.top = None
        if self.top is not None:
            lam = np.concatenate([1.0 + np.geomspace(1e-3, self.top.pole_stretch - 1.0, n // 2)[:-1],
                                  np.linspace(self.top.pole_stretch, 4.5, n // 2)])
        else:
            lam = 1.0 + np.geomspace(1e-3, 3.5, n)
        sols = disk.curve(lam, callback=callback)
        self.lam = lam
        self.p = np.array([s.pressure for s in sols])
        self.h = np.array([s.pole_height for s in sols])
        self.v = np.array([s.volume for s in sols])
        self._p, self._h = CubicSpline(lam, self.p), CubicSpline(lam, self.h)

    @property
    def max_pressure(self) -> float | None:
        return None if self.top is None else self.top.pressure

    def dense(self, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """(pole height, pressure) on a fine grid for plotting."""
        lam = np.linspace(self.lam[0], self.lam[-1], n)
        return self._h(lam), self._p(lam)

    def height_at_pressure(self, p: float) -> float:
        """Pole height on the rising branch at pressure p (p below the maximum)."""
        hi = self.top.pole_stretch if self.top is not None else self.lam[-1]
        lam = brentq(lambda s: self._p(s) - p, 1.0, hi)
        return float(self._h(lam))

    def pressure_at_height(self, h: float) -> float | None:
        """Pressure at pole height h, None beyond the tabulated curve."""
        if not self.h[0] <= h <= self.h[-1]:
            return None
        lam = brentq(lambda s: self._h(s) - h, 1.0, self.lam[-1])
        return float(self._p(lam))
