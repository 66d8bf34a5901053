"""Incompressible hyperelastic membrane materials (plane stress), SI units (Pa).

Each material is a strain-energy density W(λ1, λ2, λ3) per unit reference volume with
λ3 = 1/(λ1 λ2).  Every material here is an Ogden sum

    W = Σ_r μ_r/α_r (λ1^α_r + λ2^α_r + λ3^α_r − 3),

exactly: neo-Hookean is (μ = 2 C10, α = 2), Mooney–Rivlin adds (μ = −2 C01, α = −2).
:meth:`Material.ogden_terms` gives that form; the reference solutions use it, and the
Warp kernels use the cheaper invariant form for neo-Hookean and Mooney–Rivlin.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

MAX_OGDEN_TERMS = 8

# Kernel identifiers (see warpballoon.membrane)
NEO_HOOKEAN, MOONEY_RIVLIN, OGDEN = 0, 1, 2


class Material:
    kind: int

    def ogden_terms(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def shear_modulus(self) -> float:
        """Small-strain shear modulus μ0 = ½ Σ μ_r α_r, Pa."""
        mu, alpha = self.ogden_terms()
        return 0.5 * float(np.sum(mu * alpha))

    def energy_density(self, l1, l2):
        """W(λ1, λ2, 1/(λ1 λ2)), J/m^3 of reference volume."""
        mu, alpha = self.ogden_terms()
        l1, l2 = np.asarray(l1, float)[..., None], np.asarray(l2, float)[..., None]
        return np.sum(mu / alpha * (l1 ** alpha + l2 ** alpha + (l1 * l2) ** -alpha - 3), -1)

    def cauchy_stress(self, l1, l2):
        """In-plane principal Cauchy stresses (σ1, σ2) with σ3 = 0 (plane stress), Pa.

        σ_i = λ_i ∂W/∂λ_i − λ3 ∂W/∂λ3 = Σ_r μ_r (λ_i^α_r − λ3^α_r).
        """
        mu, alpha = self.ogden_terms()
        l1, l2 = np.asarray(l1, float)[..., None], np.asarray(l2, float)[..., None]
        l3 = 1.0 / (l1 * l2)
        return (np.sum(mu * (l1 ** alpha - l3 ** alpha), -1),
                np.sum(mu * (l2 ** alpha - l3 ** alpha), -1))


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value}")
    return value


@dataclass(frozen=True)
class NeoHookean(Material):
    """W = C10 (I1 − 3); shear modulus 2 C10."""

    c10: float
    kind = NEO_HOOKEAN

    def __post_init__(self):
        _positive("neo-Hookean C10", self.c10)

    def ogden_terms(self):
        return np.array([2.0 * self.c10]), np.array([2.0])


@dataclass(frozen=True)
class MooneyRivlin(Material):
    """W = C10 (I1 − 3) + C01 (I2 − 3); shear modulus 2 (C10 + C01).

    C01 may be zero or negative as long as the shear modulus stays positive.
    """

    c10: float
    c01: float
    kind = MOONEY_RIVLIN

    def __post_init__(self):
        if not (np.isfinite(self.c10) and np.isfinite(self.c01)):
            raise ValueError("Mooney-Rivlin constants must be finite")
        if self.c10 + self.c01 <= 0:
            raise ValueError(f"Mooney-Rivlin shear modulus 2(C10 + C01) must be positive, got "
                             f"C10 = {self.c10}, C01 = {self.c01}")

    def ogden_terms(self):
        return np.array([2.0 * self.c10, -2.0 * self.c01]), np.array([2.0, -2.0])


@dataclass(frozen=True)
class Ogden(Material):
    """W = Σ μ_r/α_r (λ1^α_r + λ2^α_r + λ3^α_r − 3), 1 to 8 terms, μ_r in Pa."""

    mu: tuple
    alpha: tuple
    kind = OGDEN

    def __post_init__(self):
        mu, alpha = np.atleast_1d(np.asarray(self.mu, float)), np.atleast_1d(np.asarray(self.alpha, float))
        if mu.shape != alpha.shape or not 1 <= len(mu) <= MAX_OGDEN_TERMS:
            raise ValueError(f"Ogden needs 1 to {MAX_OGDEN_TERMS} pairs (mu_r, alpha_r) of equal "
                             f"length, got {len(mu)} mu and {len(alpha)} alpha")
        if not (np.all(np.isfinite(mu)) and np.all(np.isfinite(alpha))) or np.any(alpha == 0):
            raise ValueError("Ogden constants must be finite and every alpha_r non-zero")
        object.__setattr__(self, "mu", tuple(mu))
        object.__setattr__(self, "alpha", tuple(alpha))
        if self.shear_modulus <= 0:
            raise ValueError("Ogden set has a non-positive initial shear modulus "
                             f"½ Σ mu_r alpha_r = {self.shear_modulus:g} Pa")

    def ogden_terms(self):
        return np.array(self.mu), np.array(self.alpha)


#: 4-term Ogden fit of PDMS Sylgard 184 (10:1), seed 001 Table 1 (Bernardi et al. 2017).
PDMS_SYLGARD184 = Ogden(mu=(0.291e6, 3.40e3, 2.01e-5, -1.15e4), alpha=(2.17, 9.06, 34.3, -5.4))


def make_material(name: str, **p) -> Material:
    """Build a material from a scene's parameters: name in {neo_hookean, mooney_rivlin, ogden}."""
    if name == "neo_hookean":
        return NeoHookean(p["c10"])
    if name == "mooney_rivlin":
        return MooneyRivlin(p["c10"], p["c01"])
    if name == "ogden":
        return Ogden(p["mu"], p["alpha"])
    raise ValueError(f"unknown material {name!r}; choose neo_hookean, mooney_rivlin or ogden")


# ---- soft tissue (seed 001): the incompressible HGO layers of the continuum tissue -------
@dataclass(frozen=True)
class HGOLayer:
    """One Holzapfel–Gasser–Ogden layer: W = c (Ī1 − 3) + Σ k1/(2 k2) [exp(k2 (I4 − 1)²) − 1] over
    two fibre families at ±β to the axis (fibres in tension only).  Matrix stiffness c,
    fibre stiffness k1 (Pa), fibre exponent k2 (−), fibre angle β (rad).  The shear
    modulus is 2c (seed 001 eqs. 39–40: σ = −P + 2cλ² + …)."""

    c: float
    k1: float
    k2: float
    beta: float = np.pi / 4

    @property
    def shear_modulus(self) -> float:
        """Small-strain shear modulus of the matrix, 2c (Pa)."""
        return 2.0 * self.c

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

    @property
    def shear_modulus(self) -> float:
        """The dense layer's small-strain shear modulus 2c (Pa), the stiffer of the two."""
        return self.dense.shear_modulus


# seed 001 Table 2 (kPa → Pa): the averaged set of the FEM model and the stiffest sample, no. 1
URETHRA_AVERAGE = UrethraWall(HGOLayer(3.5735e3, 1.5966e3, 0.1711), HGOLayer(17.180, 7.6762, 0.1711))
URETHRA_SAMPLE1 = UrethraWall(HGOLayer(6.1164e3, 2.7763e3, 0.1495), HGOLayer(29.406, 13.348, 0.1495))
URETHRA_WALLS = {"average": URETHRA_AVERAGE, "sample1": URETHRA_SAMPLE1}


LOOSE_RATIO = 208.0  # dense over loose c and k1 in both Table 2 sets of seed 001


def tissue_layers(tissue_set: str = "average", c: float = 0.0, k1: float = 0.0, k2: float = 0.0) -> UrethraWall:
    """Seed 001's bilayer ``tissue_set`` (a key of :data:`URETHRA_WALLS`) with the dense
    layer's HGO c, k1 (Pa) and k2 (−) replaced where given (> 0; 0 keeps the set's).  The
    loose layer follows with seed 001's ratio: its c and k1 a 208th of the dense layer's,
    the same k2."""
    base = URETHRA_WALLS[tissue_set]
    if not (c > 0 or k1 > 0 or k2 > 0):
        return base
    c, k1, k2 = (v if v > 0 else getattr(base.dense, name) for v, name in ((c, "c"), (k1, "k1"), (k2, "k2")))
    return replace(base, dense=HGOLayer(c, k1, k2, base.dense.beta),
                   loose=HGOLayer(c / LOOSE_RATIO, k1 / LOOSE_RATIO, k2, base.loose.beta))
