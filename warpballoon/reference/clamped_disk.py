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

At the pole λ1 = λ2 = λ0 and both curvatures equal κ0 = p/(2 t0), so the shooting starts
at R = ε with φ = λ0 κ0 ε.  For a pole stretch λ0 the pressure is found by bisection so
that the rim stays clamped, λ2(a) = 1.  Parameterising by λ0 traces the curve through the
pressure maximum.  Units: m, Pa, m³.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from .ogden import MembraneEnergy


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


class ClampedDisk:
    """Shooting solver for the clamped disk; all quantities scaled by a and μ0 H internally."""

    def __init__(self, material, radius: float, thickness: float, rtol: float = 1e-10):
        self.w = MembraneEnergy.of(material)
        self.a, self.h, self.rtol = float(radius), float(thickness), rtol
        self.mu0 = self.w.shear_modulus
        self._mw = MembraneEnergy(self.w.mu / self.mu0, self.w.alpha)  # scaled W̃

    def _rhs(self, rr, y, p):
        l1, l2, phi = y[0], y[1], y[2]
        w = self._mw
        w1, w2, w11, w12 = w.w1(l1, l2), w.w2(l1, l2), w.w11(l1, l2), w.w12(l1, l2)
        t1, t2 = w1 / l2, w2 / l1
        r = l2 * rr
        sphi, cphi = np.sin(phi), np.cos(phi)
        dl2 = (l1 * cphi - l2) / rr
        dphi = l1 * (p - t2 * sphi / r) / t1
        dl1 = (w2 * cphi - w1 - rr * w12 * dl2) / (rr * w11)
        return [dl1, dl2, dphi, -l1 * sphi, np.pi * r * r * l1 * sphi]

    def _shoot(self, lam0, p, dense=False):
        eps = 1e-6
        t0 = self._mw.w1(lam0, lam0) / lam0
        y0 = [lam0, lam0, lam0 * p / (2 * t0) * eps, 0.0, 0.0]
        return solve_ivp(self._rhs, (eps, 1.0), y0, args=(p,), method="DOP853", rtol=self.rtol,
                         atol=1e-13, dense_output=dense)

    def _rim_mismatch(self, lam0, p):
        sol = self._shoot(lam0, p)
        if sol.status != 0:
            return -1.0
        return sol.y[1, -1] - 1.0

    def pressure_for_pole_stretch(self, lam0: float) -> float:
        """Scaled pressure p a/(μ0 H) for which a pole stretch λ0 keeps the rim clamped."""
        lo, hi = 1e-8, 0.5
        while self._rim_mismatch(lam0, hi) > 0:
            lo, hi = hi, hi * 2.0
            if hi > 1e4:
                raise ValueError(f"no clamped solution for pole stretch {lam0}")
        return brentq(lambda p: self._rim_mismatch(lam0, p), lo, hi, xtol=1e-14, rtol=1e-13)

    def solve(self, lam0: float, n_points: int = 201) -> DiskSolution:
        ps = self.pressure_for_pole_stretch(lam0)
        sol = self._shoot(lam0, ps, dense=True)
        rr = np.linspace(1e-6, 1.0, n_points)
        y = sol.sol(rr)
        height = -sol.y[3, -1]
        return DiskSolution(lam0, ps * self.mu0 * self.h / self.a, height * self.a,
                            sol.y[4, -1] * self.a ** 3, rr * self.a, y[1] * rr * self.a,
                            (height + y[3]) * self.a, y[0], y[1])

    def curve(self, pole_stretches) -> list[DiskSolution]:
        return [self.solve(float(s)) for s in pole_stretches]

    def pressure_maximum(self, max_pole_stretch: float = 3.0) -> DiskSolution:
        """The limit point: the largest pressure on the inflation curve (first maximum)."""
        s = np.linspace(1.02, max_pole_stretch, 25)
        p = np.array([self.pressure_for_pole_stretch(v) for v in s])
        k = int(np.argmax(p))
        if k == len(s) - 1:
            raise ValueError(f"no pressure maximum below pole stretch {max_pole_stretch}")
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
        g = lambda v: self.solve(v, 3).pole_height - pole_height  # noqa: E731
        hi = 1.5
        while g(hi) < 0:
            hi *= 1.3
        return self.solve(brentq(g, 1.0 + 1e-9, hi, xtol=1e-13))
