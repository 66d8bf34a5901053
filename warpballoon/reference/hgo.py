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

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HGOLayer:
    """Matrix stiffness c, fibre stiffness k1 (Pa), fibre exponent k2 (−), fibre angle β (rad)."""

    c: float
    k1: float
    k2: float
    beta: float = np.pi / 4

    def stress_difference(self, lam_t, lam_z: float):
        """σθθ − σrr (Pa) of the layer in a tube at hoop stretch λθ and axial stretch λz."""
        lam_t = np.asarray(lam_t, float)
        lam_r = 1.0 / (lam_t * lam_z)
        i4 = lam_t**2 * np.cos(self.beta) ** 2 + lam_z**2 * np.sin(self.beta) ** 2
        e = np.maximum(i4 - 1.0, 0.0)
        return 2.0 * self.c * (lam_t**2 - lam_r**2) + 4.0 * self.k1 * lam_t**2 * np.cos(self.beta) ** 2 * e \
            * np.exp(self.k2 * e**2)


@dataclass(frozen=True)
class UrethraWall:
    """Seed 001's bilayer: dense layer of thickness ``dense_thickness`` from the lumen
    (inner radius ``inner_radius``) and loose tissue out to ``outer_radius``, pre-stretched
    axially by ``axial_stretch``."""

    dense: HGOLayer
    loose: HGOLayer
    inner_radius: float = 1.111e-3
    dense_thickness: float = 0.25e-3
    outer_radius: float = 4.352e-3
    axial_stretch: float = 1.306


# seed 001 Table 2 (kPa → Pa): the averaged set of the FEM model and the stiffest sample, no. 1
URETHRA_AVERAGE = UrethraWall(HGOLayer(3.5735e3, 1.5966e3, 0.1711), HGOLayer(17.180, 7.6762, 0.1711))
URETHRA_SAMPLE1 = UrethraWall(HGOLayer(6.1164e3, 2.7763e3, 0.1495), HGOLayer(29.406, 13.348, 0.1495))
URETHRA_WALLS = {"average": URETHRA_AVERAGE, "sample1": URETHRA_SAMPLE1}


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


def bilayer_tube_pressure(wall: UrethraWall, lam_in) -> np.ndarray:
    """Lumen pressure increment (Pa) of the thick bilayer tube (eq. 41) at inner hoop stretch λθ."""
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
