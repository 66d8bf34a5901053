"""A pre-inflated spherical balloon pressed between two parallel rigid plates (seed 000).

Reference sphere of radius R and thickness H; material point at polar angle α ∈ [0, π/2]
from the pole that first touches the upper plate (the equator α = π/2 is the plane of
symmetry).  Deformed meridian ρ(α), z(α), tangent angle φ from the plate plane.
Stretches λ1 = |x'|/R (meridional), λ2 = ρ/(R sin α) (hoop); tensions per unit current
length t1 = H W̃₁/λ2, t2 = H W̃₂/λ1 from W̃(λ1, λ2) (incompressible, plane stress).

Meridional equilibrium without tangential load, in the material coordinate α
(reference hoop radius R sin α, reference arc R dα):

    d(sin α W̃₁)/dα = W̃₂ cos φ                      (⇒ dλ1/dα)
    dλ2/dα = (λ1 cos φ − λ2 cos α)/sin α            (from dρ/dα = R λ1 cos φ)

Normal equilibrium t1 dφ/ds + t2 sin φ/ρ = p off the plate; on the plate φ ≡ 0 and the
contact pressure equals p.  So the frictionless solution is one shooting from the pole:
flat contact zone 0 < α < α_c, then the free meridian with φ(α_c) = 0 (the membrane leaves
the plate tangentially), and the symmetry condition φ(π/2) = π/2 at the equator.  The
gas closes the system, p V^γ = p_s V_s^γ from the free sphere of stretch λ_s (γ = 1
isothermal; ``gas="constant"`` keeps p = p_s).  With ``ambient`` > 0 the gas law acts on the
absolute pressure, (p + p_amb) V^γ = const (p stays the gauge pressure the membrane carries).  Unknowns for a given contact angle α_c:
the pole stretch λ0 and p.  α_c = 0 is the free sphere.

No slip: material that touched the plate stays where it touched, so the stuck zone keeps
the radii it had when it arrived, ρ(α) = ρ_c(α) with dρ_c/dα_c = R λ1(α_c⁺) — the
meridional stretch just outside the contact edge.  The free meridian starts at the edge
from (ρ_c, λ1e, φ = 0); unknowns λ1e and p; the history ρ_c is integrated in α_c (Heun).

Plate force from the equilibrium of the upper half: F = p π ρ_eq² − 2π ρ_eq t1(π/2),
which for frictionless contact equals p π ρ_c².  Units: m, Pa, N, m³.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from .closed_form import sphere_pressure
from .ogden import MembraneEnergy


@dataclass
class PlatesSolution:
    contact_angle: float        # α_c, rad
    pressure: float             # Pa
    volume: float               # m³ (whole balloon)
    plate_displacement: float   # m, each plate, from first touch
    plate_gap: float            # m
    plate_force: float          # N
    contact_radius: float       # m
    equator_radius: float       # m
    profile: dict = field(default_factory=dict)  # alpha, stretch_meridional, stretch_hoop, rho, z


def _nan_if_astray(size: int):
    """A right-hand side that returns NaN where its plain-float arithmetic fails (a shot
    gone astray), as numpy's did, instead of raising out of the integrator."""
    def wrap(rhs):
        @functools.wraps(rhs)
        def guarded(*args):
            try:
                return rhs(*args)
            except (OverflowError, ZeroDivisionError, ValueError):
                return [math.nan] * size
        return guarded
    return wrap


def gas_exponent(gas: str, gamma: float, ambient: float) -> float:
    """The exponent γ of the sealed gas's law (1 isothermal), the gas, γ and the ambient
    pressure (Pa) checked; a reference's one reading of its gas arguments."""
    if gas not in ("isothermal", "adiabatic", "constant"):
        raise ValueError(f"gas must be 'isothermal', 'adiabatic' or 'constant', got {gas!r}")
    if not (np.isfinite(ambient) and ambient >= 0):
        raise ValueError(f"ambient pressure must be finite and >= 0 Pa, got {ambient}")
    exponent = 1.0 if gas == "isothermal" else float(gamma)
    if not exponent >= 1.0:
        raise ValueError(f"gamma must be >= 1 (inf: a fixed gas volume), got {gamma}")
    return exponent


class PlatesProblem:
    """Reference solutions for ``gas`` in {"isothermal", "adiabatic", "constant"}.

    With ``"constant"`` pressure a Mooney–Rivlin balloon near the minimum of its p(λ) curve
    (the seed-000 default: λ = 3 is 0.5 Pa above the minimum at λ = 2.974, dp/dλ ≈ 39 Pa)
    deflates when pressed; its pressed branch ends at the smaller free sphere of the same
    pressure (λ = 2.948) and the shooting loses it near α_c ≈ 0.0085, where α_c turns back:
    the solver then reports that it did not converge.

    ``ambient`` (Pa, default 0) is the absolute pressure outside: the sealed gas then obeys
    (p + ambient) V^γ = const, p the gauge pressure; 0 is the gauge-pressure gas law.
    ``gamma=inf`` (adiabatic) is a fixed gas volume, the stiffest a sealed balloon can have.
    """

    def __init__(self, material, radius: float, thickness: float, stretch: float, gas: str = "isothermal",
                 gamma: float = 1.4, rtol: float = 1e-10, ambient: float = 0.0):
        self.w = MembraneEnergy.of(material)
        self.mu0 = self.w.shear_modulus
        self._mw = MembraneEnergy(self.w.mu / self.mu0, self.w.alpha)
        self._d = self._mw.scalar_derivatives()
        self.r, self.h, self.stretch, self.rtol = float(radius), float(thickness), float(stretch), rtol
        self.gas, self.gamma = gas, gas_exponent(gas, gamma, ambient)
        self.p_scale = self.mu0 * self.h / self.r
        self.p_s = sphere_pressure(material, radius, thickness, stretch) / self.p_scale
        self.v_s = 4.0 / 3.0 * np.pi * self.stretch ** 3  # scaled by R³
        self.p_amb = float(ambient) / self.p_scale

    # ---- meridian ODEs (scaled: R = 1, μ0 H = 1) ---------------------------------------
    # (plain floats and math: these run ~10⁵ times per reference curve)
    @_nan_if_astray(5)
    def _free_rhs(self, a, y, p):
        rho, l1, phi = float(y[0]), float(y[1]), float(y[2])
        sa, ca = math.sin(a), math.cos(a)
        l2 = rho / sa
        w1, w2, w11, w12 = self._d(l1, l2)
        sphi, cphi = math.sin(phi), math.cos(phi)
        dl2 = (l1 * cphi - l2 * ca) / sa
        dl1 = (w2 * cphi - ca * w1 - sa * w12 * dl2) / (sa * w11)
        t1, t2 = w1 / l2, w2 / l1
        dphi = l1 * (p - t2 * sphi / rho) / t1
        return [l1 * cphi, dl1, dphi, -l1 * sphi, math.pi * rho * rho * l1 * sphi]

    @_nan_if_astray(2)
    def _contact_rhs(self, a, y):
        rho, l1 = float(y[0]), float(y[1])
        sa, ca = math.sin(a), math.cos(a)
        l2 = rho / sa
        dl2 = (l1 - l2 * ca) / sa
        w1, w2, w11, w12 = self._d(l1, l2)
        dl1 = (w2 - ca * w1 - sa * w12 * dl2) / (sa * w11)
        return [l1, dl1]

    def _integrate(self, fun, span, y0, args=(), dense=False):
        return solve_ivp(fun, span, y0, args=args, method="DOP853", rtol=self.rtol, atol=1e-12,
                         dense_output=dense)

    def _frictionless(self, alpha_c, lam0, p, dense=False):
        eps = 1e-6
        if alpha_c <= eps:
            t0 = self._mw.w1(lam0, lam0) / lam0
            y0 = [lam0 * np.sin(eps), lam0, lam0 * p / (2 * t0) * eps, 0.0, 0.0]
            return None, self._integrate(self._free_rhs, (eps, np.pi / 2), y0, (p,), dense)
        cz = self._integrate(self._contact_rhs, (eps, alpha_c), [lam0 * np.sin(eps), lam0], dense=dense)
        if cz.status != 0:
            return cz, None
        y0 = [cz.y[0, -1], cz.y[1, -1], 0.0, 0.0, 0.0]
        return cz, self._integrate(self._free_rhs, (alpha_c, np.pi / 2), y0, (p,), dense)

    def _closure(self, free, p):
        """(φ(π/2) − π/2, gas-law mismatch) of a free-meridian solution."""
        if free is None or free.status != 0 or not np.all(np.isfinite(free.y[:, -1])):
            return np.array([10.0, 10.0])
        volume = 2.0 * free.y[4, -1]
        if self.gas == "constant":
            gas = p / self.p_s - 1.0
        else:
            # the γ-th root of (p + p_amb) V^γ = const: as well conditioned for a stiff gas as
            # for a soft one, and γ = inf is a fixed volume (V^γ itself overflows long before)
            ratio = (p + self.p_amb) / (self.p_s + self.p_amb)
            gas = (ratio ** (1.0 / self.gamma) if ratio > 0 else ratio) * volume / self.v_s - 1.0
        return np.array([free.y[2, -1] - np.pi / 2, gas])

    def _solution(self, alpha_c, p, free, stuck=None, n_points=181):
        y = free.y[:, -1]
        rho_eq, l1_eq = y[0], y[1]
        t1_eq = self._mw.w1(l1_eq, rho_eq) / rho_eq
        force = p * np.pi * rho_eq ** 2 - 2 * np.pi * rho_eq * t1_eq
        height = -y[3]
        rho_c = free.y[0, 0]
        a_free = np.linspace(max(alpha_c, 1e-6), np.pi / 2, n_points)
        yf = free.sol(a_free)
        prof = dict(alpha=[a_free], stretch_meridional=[yf[1]], rho=[yf[0]], z=[yf[3] + height])
        if stuck is not None:
            a_c, rho_s, l1_s = stuck
            prof["alpha"].insert(0, a_c)
            prof["stretch_meridional"].insert(0, l1_s)
            prof["rho"].insert(0, rho_s)
            prof["z"].insert(0, np.full_like(a_c, height))
        prof = {k: np.concatenate(v) for k, v in prof.items()}
        prof["stretch_hoop"] = prof["rho"] / np.sin(np.maximum(prof["alpha"], 1e-12))
        prof["rho"] = prof["rho"] * self.r
        prof["z"] = prof["z"] * self.r
        return PlatesSolution(
            contact_angle=float(alpha_c), pressure=float(p * self.p_scale),
            volume=float(2 * y[4] * self.r ** 3),
            plate_displacement=float((self.stretch - height) * self.r), plate_gap=float(2 * height * self.r),
            plate_force=float(force * self.p_scale * self.r ** 2), contact_radius=float(rho_c * self.r),
            equator_radius=float(rho_eq * self.r), profile=prof)

    # ---- frictionless ------------------------------------------------------------------
    def _frictionless_one(self, a, guess):
        """Solve for (λ0, p) at contact angle a from ``guess``; returns them and the solution."""
        sol, info, ok, msg = fsolve(lambda u: self._closure(self._frictionless(a, u[0], u[1])[1], u[1]),
                                    guess, full_output=True, xtol=1e-12)
        if np.max(np.abs(info["fvec"])) > 1e-8:
            raise RuntimeError(f"plates reference did not converge at contact angle {a:.4g}: {msg}")
        cz, free = self._frictionless(a, sol[0], sol[1], dense=True)
        stuck = None
        if cz is not None:
            a_c = np.linspace(1e-6, a, 60)
            yc = cz.sol(a_c)
            stuck = (a_c, yc[0], yc[1])
        return sol, self._solution(a, sol[1], free, stuck)

    def frictionless(self, contact_angles, on_step=None) -> list[PlatesSolution]:
        """Frictionless solutions at increasing contact angles α_c (rad), by continuation;
        ``on_step(solution)`` is called after each."""
        guess = np.array([self.stretch, self.p_s])
        out = []
        for a in np.asarray(contact_angles, float):
            guess, s = self._frictionless_one(a, guess)
            out.append(s)
            if on_step is not None:
                on_step(s)
        return out

    def frictionless_at(self, plate_displacements, angle_max: float = 1.3) -> list[PlatesSolution]:
        """Frictionless solutions at given plate displacements (m), by root finding on α_c."""
        grid = np.linspace(0.0, angle_max, 14)
        guesses, curve = [], []
        guess = np.array([self.stretch, self.p_s])
        for a in grid:
            guess, s = self._frictionless_one(a, guess)
            guesses.append(guess)
            curve.append(s)
        d = np.array([c.plate_displacement for c in curve])
        out = []
        for target in np.asarray(plate_displacements, float):
            k = int(np.searchsorted(d, target))
            if k == 0 or k >= len(d):
                raise ValueError(f"plate displacement {target} m outside the traced range 0..{d[-1]:.4g} m")
            g = guesses[k - 1]
            a = brentq(lambda a: self._frictionless_one(a, g)[1].plate_displacement - target,
                       grid[k - 1], grid[k], xtol=1e-12)
            out.append(self._frictionless_one(a, g)[1])
        return out

    # ---- no slip -----------------------------------------------------------------------
    def _free_from_edge(self, a, rho_c, l1e, p, dense=False):
        return self._integrate(self._free_rhs, (a, np.pi / 2), [rho_c, l1e, 0.0, 0.0, 0.0], (p,), dense)

    def no_slip(self, angle_max: float = 1.2, n_steps: int = 240, start_angle: float = 0.02, on_step=None):
        """No-slip solutions for contact angles up to ``angle_max`` (rad), marched in α_c.

        Below ``start_angle`` the stuck disk is taken from the frictionless solution (the
        two differ at second order in the contact angle).  Returns the list of solutions
        at every marching step; ``on_step(solution)`` is called after each.
        """
        first = self.frictionless(np.linspace(0.0, start_angle, 5))[-1]
        prof = first.profile
        inside = prof["alpha"] <= start_angle
        hist_a = list(prof["alpha"][inside])
        hist_rho = list(prof["rho"][inside] / self.r)
        hist_l1 = list(prof["stretch_meridional"][inside])
        a = start_angle
        rho_c = first.contact_radius / self.r
        guess = np.array([prof["stretch_meridional"][inside][-1], first.pressure / self.p_scale])
        da = (angle_max - start_angle) / n_steps

        def solve_edge(a, rho_c, guess):
            def res(u):
                if u[0] <= 0 or u[1] <= 0:
                    return np.array([10.0, 10.0])
                return self._closure(self._free_from_edge(a, rho_c, u[0], u[1]), u[1])
            sol, info, ok, msg = fsolve(res, guess, full_output=True, xtol=1e-12)
            if np.max(np.abs(info["fvec"])) > 1e-8:
                raise RuntimeError(f"no-slip reference did not converge at contact angle {a:.4g}: {msg}")
            return sol

        out = []
        sol = solve_edge(a, rho_c, guess)
        for _ in range(n_steps):
            # Heun step of dρ_c/dα_c = λ1e(α_c)
            rho_pred = rho_c + da * sol[0]
            sol_pred = solve_edge(a + da, rho_pred, sol)
            rho_c = rho_c + 0.5 * da * (sol[0] + sol_pred[0])
            a += da
            sol = solve_edge(a, rho_c, sol_pred)
            hist_a.append(a)
            hist_rho.append(rho_c)
            hist_l1.append(sol[0])  # the stuck zone keeps its arrival stretch λ1 = dρ_c/dα_c
            free = self._free_from_edge(a, rho_c, sol[0], sol[1], dense=True)
            stuck = (np.array(hist_a[:-1]), np.array(hist_rho[:-1]), np.array(hist_l1[:-1]))
            out.append(self._solution(a, sol[1], free, stuck))
            if on_step is not None:
                on_step(out[-1])
        return out


def constant_pressure_reach(material, radius: float, thickness: float, stretch: float,
                            start_gap: float = 0.0) -> dict | None:
    """How far a plate can push the balloon with the pressure held at p_s = p(λ_s).

    Under constant pressure the pressed equilibria deflate the balloon; the ODE reference
    shows the branch from the free sphere λ_s ending at the next smaller free sphere λ2
    with p(λ2) = p_s, touching the plates at d = r0 (λ_s − λ2) (+ ``start_gap``, m, between
    plate and pole before the squeeze).  Returns {p_s (Pa), slope dp/dλ at λ_s (Pa),
    lambda_min and p_min (Pa) of the free sphere's minimum past its limit point, lambda2,
    reach_m (m)}; None when p(λ) < p_s all the way down to λ = 1 past the limit point (no
    such λ2: the balloon deflates stably)."""
    r0, h, ls = radius, thickness, stretch
    lam = np.linspace(1.0 + 1e-6, ls, 20001)
    pr = sphere_pressure(material, r0, h, lam)
    ps = float(sphere_pressure(material, r0, h, ls))
    above = np.flatnonzero(pr[:-1] - ps >= 0)
    eps = 1e-4 * ls
    slope = float((sphere_pressure(material, r0, h, ls + eps) - sphere_pressure(material, r0, h, ls - eps)) / (2 * eps))
    top = int(np.argmax(pr))  # the limit point; the minimum lies beyond it
    k = top + int(np.argmin(pr[top:]))
    info = {"p_s": ps, "slope": slope, "lambda_min": float(lam[k]), "p_min": float(pr[k])}
    if slope <= 0:  # the free balloon itself is unstable under constant pressure
        info.update(lambda2=ls, reach_m=start_gap)
        return info
    if len(above) == 0:
        return None
    j = int(above[-1])  # p(λ) crosses p_s between lam[j] and lam[j+1]
    l2 = float(lam[j] + (ps - pr[j]) * (lam[j + 1] - lam[j]) / (pr[j + 1] - pr[j]))
    if ls - l2 < 1e-3:
        return None
    info.update(lambda2=l2, reach_m=start_gap + r0 * (ls - l2))
    return info


def describe_constant_pressure(info: dict, stretch: float, balloon: str = "balloon") -> str:
    """Why a plate cannot push far under constant pressure, in words, from the ``info`` of
    :func:`constant_pressure_reach` for the ``balloon`` (its name in the text) at ``stretch``."""
    return (f"with the pressure held at its pre-squeeze value p_s = {info['p_s']:.1f} Pa, this "
            f"{balloon} at stretch {stretch:g} sits {info['p_s'] - info['p_min']:.3g} Pa above the "
            f"minimum of its free-sphere p(λ) curve ({info['p_min']:.1f} Pa at λ = {info['lambda_min']:.3f}; "
            f"dp/dλ = {info['slope']:.3g} Pa at λ = {stretch:g}, (λ/p) dp/dλ = "
            f"{stretch * info['slope'] / info['p_s']:.2g}): a near-neutral state. A plate push deflates it "
            f"instead of loading it, and the pressed equilibria end at the smaller free sphere of the same pressure "
            f"(λ = {info['lambda2']:.4f}), i.e. a plate displacement of {1e3 * info['reach_m']:.2f} mm; beyond it "
            f"there is no stable equilibrium near the plates (the balloon would collapse to the small-stretch branch).")
