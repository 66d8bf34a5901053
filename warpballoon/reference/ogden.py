"""Membrane strain energy W̃(λ1, λ2) = W(λ1, λ2, 1/(λ1 λ2)) of an Ogden sum and its derivatives.

Independent of the simulator: plain numpy on the Ogden constants (μ_r in Pa, α_r), which
represent neo-Hookean (μ = 2 C10, α = 2) and Mooney–Rivlin (add μ = −2 C01, α = −2) exactly.
"""

from __future__ import annotations

import numpy as np

NAN4 = (float("nan"),) * 4


class MembraneEnergy:
    def __init__(self, mu, alpha):
        self.mu = np.atleast_1d(np.asarray(mu, float))
        self.alpha = np.atleast_1d(np.asarray(alpha, float))

    @classmethod
    def of(cls, material) -> "MembraneEnergy":
        """From anything with ``ogden_terms()`` (the package's materials) or a (μ, α) pair."""
        if hasattr(material, "ogden_terms"):
            return cls(*material.ogden_terms())
        return cls(*material)

    @property
    def shear_modulus(self) -> float:
        return 0.5 * float(np.sum(self.mu * self.alpha))

    def _terms(self, l1, l2):
        l1 = np.asarray(l1, float)[..., None]
        l2 = np.asarray(l2, float)[..., None]
        return l1, l2, self.mu, self.alpha

    def w(self, l1, l2):
        l1, l2, mu, a = self._terms(l1, l2)
        return np.sum(mu / a * (l1 ** a + l2 ** a + (l1 * l2) ** -a - 3.0), -1)

    def w1(self, l1, l2):
        """∂W̃/∂λ1."""
        l1, l2, mu, a = self._terms(l1, l2)
        return np.sum(mu * (l1 ** (a - 1) - l1 ** (-a - 1) * l2 ** -a), -1)

    def w2(self, l1, l2):
        return self.w1(l2, l1)

    def w11(self, l1, l2):
        l1, l2, mu, a = self._terms(l1, l2)
        return np.sum(mu * ((a - 1) * l1 ** (a - 2) + (a + 1) * l1 ** (-a - 2) * l2 ** -a), -1)

    def w12(self, l1, l2):
        l1, l2, mu, a = self._terms(l1, l2)
        return np.sum(mu * a * l1 ** (-a - 1) * l2 ** (-a - 1), -1)

    def scalar_derivatives(self):
        """A function of scalar (λ1, λ2) -> (W̃₁, W̃₂, W̃₁₁, W̃₁₂) in plain floats, for the
        meridian ODEs' right-hand sides (numpy on 0-d arrays costs ~10× as much there)."""
        terms = tuple(zip(map(float, self.mu), map(float, self.alpha)))

        def d(l1, l2):
            # a shot gone astray reads as NaN, as it did in numpy (no complex powers of a
            # negative stretch, no exception out of the integrator)
            if not (l1 > 0.0 and l2 > 0.0):
                return NAN4
            w1 = w2 = w11 = w12 = 0.0
            l12 = l1 * l2
            try:
                for m, a in terms:
                    p1, p2, p3 = l1 ** a, l2 ** a, l12 ** -a
                    w1 += m * (p1 - p3) / l1
                    w2 += m * (p2 - p3) / l2
                    w11 += m * ((a - 1.0) * p1 + (a + 1.0) * p3) / (l1 * l1)
                    w12 += m * a * p3 / l12
            except (OverflowError, ZeroDivisionError):
                return NAN4
            return w1, w2, w11, w12

        return d
