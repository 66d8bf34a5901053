"""Closed-form inflation of a thin spherical balloon and of a long cylindrical tube.

Thin incompressible membrane of reference radius R and thickness H (m), pressure p (Pa).

Sphere, equibiaxial stretch λ: current radius λR, thickness H/λ², hoop Cauchy stress
σ = λ ∂W̃/∂λ1 (λ, λ); the Laplace law p = 2σh/r gives

    p(λ) = 2 H W̃₁(λ, λ) / (R λ²).

Tube with fixed axial stretch λz and hoop stretch λθ: thickness H/(λθ λz),
σθ = λθ W̃₁(λθ, λz), p = σθ h / r, so

    p(λθ) = H W̃₁(λθ, λz) / (R λθ λz).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from .ogden import MembraneEnergy


def sphere_pressure(material, radius: float, thickness: float, stretch):
    """p(λ) of a free spherical balloon, Pa."""
    w = MembraneEnergy.of(material)
    lam = np.asarray(stretch, float)
    return 2.0 * thickness * w.w1(lam, lam) / (radius * lam ** 2)


def sphere_volume(radius: float, stretch):
    return 4.0 / 3.0 * np.pi * (np.asarray(stretch, float) * radius) ** 3


def _first_maximum(fun, lo: float, hi: float, n: int = 2000) -> tuple[float, float] | None:
    s = np.linspace(lo, hi, n)
    v = fun(s)
    k = int(np.argmax(np.diff(v) < 0)) if np.any(np.diff(v) < 0) else -1
    if k <= 0:
        return None
    res = minimize_scalar(lambda t: -fun(t), bounds=(s[k - 1], s[k + 1]), method="bounded",
                          options={"xatol": 1e-12})
    return float(res.x), float(-res.fun)


def sphere_limit_point(material, radius: float, thickness: float, max_stretch: float = 10.0):
    """(λ, p) at the first pressure maximum of the sphere, or None if p rises monotonically."""
    return _first_maximum(lambda s: sphere_pressure(material, radius, thickness, s), 1.0 + 1e-9, max_stretch)


def cylinder_pressure(material, radius: float, thickness: float, hoop_stretch, axial_stretch: float = 1.0):
    """p(λθ) of a long tube held at axial stretch λz, Pa."""
    w = MembraneEnergy.of(material)
    lt = np.asarray(hoop_stretch, float)
    return thickness * w.w1(lt, axial_stretch) / (radius * lt * axial_stretch)


def cylinder_hoop_stretch(material, radius: float, thickness: float, pressure: float,
                          axial_stretch: float = 1.0, max_stretch: float = 20.0) -> float:
    """Smallest λθ with p(λθ) = pressure (inverse of :func:`cylinder_pressure`)."""
    from scipy.optimize import brentq

    s = np.linspace(1.0, max_stretch, 4000)
    v = cylinder_pressure(material, radius, thickness, s, axial_stretch) - pressure
    k = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
    if len(k) == 0:
        raise ValueError(f"pressure {pressure} Pa is not reached by the tube below stretch {max_stretch}")
    return brentq(lambda t: cylinder_pressure(material, radius, thickness, t, axial_stretch) - pressure,
                  s[k[0]], s[k[0] + 1], xtol=1e-14)
