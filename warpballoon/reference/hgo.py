"""Holzapfel–Gasser–Ogden (HGO) tube wall of seed 001 (Appendix 2) and its lumped ring law.

Each layer has an isotropic matrix W = c (Ī1 − 3) and two fibre families at ±β to the
axis, W_f = k1/(2 k2) Σ [exp(k2 (I4 − 1)²) − 1], I4 = λθ² cos²β + λz² sin²β (eq. 30 with
β measured so that cos β weighs the hoop stretch); fibres carry no compression (I4 > 1
only).  In an incompressible tube at axial stretch λz (eqs. 39–40)

    σθθ − σrr = 2 c (λθ² − λr²) + 4 k1 λθ² cos²β (I4 − 1) exp(k2 (I4 − 1)²),
    λr = 1 / (λθ λz).

:func:`bilayer_tube_pressure` is the thick-walled pressure–radius response of the dense
(urethral) and loose layers (eq. 41, radii by incompressibility).  :func:`ring_pressure`
is the lumped model: the dense layer alone as a thin ring in hoop tension, P = (σθθ − σrr)
t λr / (R λθ), whose small-strain stiffness is dP/dδ ≈ E t / R² with E the layer's
small-strain modulus; the loose layer (208× softer, seed 001) is left out.  Both are
written as increments from the modelled (pre-stretched) lumen at λθ = 1, the state the
paper's contact model starts from; circumferential residual stresses are neglected, as
in the paper.  Units: Pa, m.
"""

from __future__ import annotations

import numpy as np


from ..materials import URETHRA_AVERAGE, URETHRA_SAMPLE1, URETHRA_WALLS, HGOLayer, UrethraWall

__all__ = ["HGOLayer", "UrethraWall", "URETHRA_AVERAGE", "URETHRA_SAMPLE1", "URETHRA_WALLS", "tube_pressure",
           "prestretched_lumen_radius", "tube_radius_at", "bilayer_tube_pressure", "ring_pressure",
           "ring_stiffness"]


def _tube_pressure_absolute(wall: UrethraWall, lam_in: float, n: int = 400) -> float:
    lz = wall.axial_stretch
    r_in0 = wall.inner_radius
    r_in = lam_in * r_in0
    total = 0.0
    for layer, lo, hi in ((wall.dense, r_in0, r_in0 + wall.dense_thickness),
                          (wall.loose, r_in0 + wall.dense_thickness, wall.outer_radius)):
        big_r = np.linspace(lo, hi, n)
        # incompressible, axial stretch λz: π (r² − r_in²) λz = π (R² − R_in²)
        r = np.sqrt(r_in**2 + (big_r**2 - r_in0**2) / lz)
        lam_t = r / big_r
        integrand = layer.stress_difference(lam_t, lz) / r
        dr_dR = big_r / (lz * r)
        total += np.trapezoid(integrand * dr_dR, big_r)
    return float(total)


def _layer_integral(layer: HGOLayer, lz: float, r_in: float, big_r_in: float, lo: float, hi: float,
                    n: int) -> float:
    """∫ (σθθ − σrr)/r dr over the deformed image of reference radii [lo, hi] (Gauss–Legendre
    in the reference radius; the integrand is smooth within a layer)."""
    t, w = np.polynomial.legendre.leggauss(n)
    big_r = 0.5 * (hi - lo) * t + 0.5 * (hi + lo)
    r = np.sqrt(r_in**2 + (big_r**2 - big_r_in**2) / lz)
    return float(0.5 * (hi - lo) * np.sum(w * layer.stress_difference(r / big_r, lz) / r * big_r / (lz * r)))


def tube_pressure(wall: UrethraWall, r_in, n: int = 64) -> np.ndarray:
    """Lumen pressure (Pa) of the exact bilayer tube (eq. 41) at deformed inner radius
    ``r_in`` (m), at the wall's axial stretch λz, outer surface free.

    The reference (ex-vivo) geometry is the wall's: lumen ``inner_radius``, dense layer
    ``dense_thickness``, outer ``outer_radius``; incompressibility maps reference radius R
    to r² = r_in² + (R² − R_in²)/λz.  p = 0 at :func:`prestretched_lumen_radius`.
    """
    lz, r0 = wall.axial_stretch, wall.inner_radius
    rb = r0 + wall.dense_thickness
    vals = [_layer_integral(wall.dense, lz, v, r0, r0, rb, n) + _layer_integral(wall.loose, lz, v, r0, rb,
                                                                               wall.outer_radius, n)
            for v in np.atleast_1d(np.asarray(r_in, float))]
    return np.array(vals)


def prestretched_lumen_radius(wall: UrethraWall) -> float:
    """Inner radius (m) of the round tube after the axial pre-stretch λz with both surfaces
    free: the root of p(r_in) = 0.  Below R_in/√λz (the isotropic matrix's answer), because
    fibres stretched by λz (I4 = cos²β λθ² + sin²β λz² > 1) pull in the hoop direction."""
    from scipy.optimize import brentq

    upper = wall.inner_radius / np.sqrt(wall.axial_stretch)
    return float(brentq(lambda r: tube_pressure(wall, r)[0], 0.2 * upper, upper, xtol=1e-15, rtol=1e-14))


def tube_radius_at(wall: UrethraWall, pressure: float) -> float:
    """Deformed inner radius (m) of the exact tube at lumen pressure ``pressure`` (Pa, ≥ 0)."""
    from scipy.optimize import brentq

    r_pre = prestretched_lumen_radius(wall)
    if pressure <= 0.0:
        return r_pre
    hi = 2.0 * r_pre
    while tube_pressure(wall, hi)[0] < pressure:
        hi *= 2.0
    return float(brentq(lambda r: tube_pressure(wall, r)[0] - pressure, r_pre, hi, xtol=1e-15, rtol=1e-14))


def bilayer_tube_pressure(wall: UrethraWall, lam_in) -> np.ndarray:
    """Lumen pressure increment (Pa) of the thick bilayer tube (eq. 41) at inner hoop stretch λθ,
    written from the modelled lumen at λθ = 1 (the lumped wall's approximation: the exact
    pre-stretched state is :func:`prestretched_lumen_radius`, :func:`tube_pressure`)."""
    lam = np.atleast_1d(np.asarray(lam_in, float))
    p0 = _tube_pressure_absolute(wall, 1.0)
    return np.array([_tube_pressure_absolute(wall, v) - p0 for v in lam])


def ring_pressure(wall: UrethraWall, lam_t) -> np.ndarray:
    """Lumped law: pressure increment (Pa) of the dense layer as a thin ring at hoop stretch λθ."""
    lz = wall.axial_stretch
    radius = wall.inner_radius + 0.5 * wall.dense_thickness

    def absolute(lam):
        lam = np.asarray(lam, float)
        return wall.dense.stress_difference(lam, lz) * wall.dense_thickness / (lam * lz) / (radius * lam)

    return absolute(lam_t) - absolute(1.0)


def ring_stiffness(wall: UrethraWall) -> float:
    """Small-strain radial stiffness dP/dδ of the lumped ring at the lumen, Pa/m."""
    h = 1e-6
    return float((ring_pressure(wall, 1.0 + h) - ring_pressure(wall, 1.0 - h)) / (2 * h) / wall.inner_radius)
