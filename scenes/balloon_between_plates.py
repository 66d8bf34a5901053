"""Seed 000: an inflated Mooney–Rivlin balloon pressed between two rigid plates.

One octant of the sphere (symmetry planes x = 0, y = 0 and the equator z = 0); the upper
plate stands for both.  The balloon (r0 = 0.05 m, h = 0.3 mm, seed 000 Table 1) is first
inflated under volume control to stretch 3, then the gas is sealed (isothermal by default)
and the plate moves towards the equator by the plate displacement (each plate moves that
much; the gap shrinks by twice it), from first touch.

Material: seed 000 gives only E = 6 MPa.  For an incompressible Mooney–Rivlin solid
E = 6 (C10 + C01), so C10 + C01 = 1 MPa; we take C01/C10 = 1/9 (C10 = 0.9 MPa,
C01 = 0.1 MPa), a usual rubber ratio that keeps the p(λ) curve of the free balloon nearly
flat at λ = 3 (dp/dλ ≈ 39 Pa).

Membrane law: ``membrane_law=tension_field`` (default) relaxes the energy where the
membrane would go into compression (wrinkling), ``plain`` keeps the plain hyperelastic
law.  In this problem no element goes slack (the summary says how many wrinkle), so both
give the same results — see the closing notes of issue 3 for the measured difference.
``bending=true`` adds the discrete-shell hinge energy (off by default): with h = 0.3 mm
its bending length √(D/T) is about 0.1 mm, far below the element size, so it changes
the results by well under the discretisation error (tests/test_plates.py measures it).

Resolution: n = 40 divisions of an octant edge, graded towards the pole
(``pole_grading=0.4``: elements 0.6× as large at the pole, 1.4× at the equator), and a
contact penalty stiff enough for 0.2 % of the mean element size.  The contact patch is
then about 7 elements across in radius at 1 cm plate displacement, and the penalty's
boundary layer at the patch edge (width √(T δ / 2p), δ the allowed penetration: about
0.7 mm) lies well within an element.  With a uniform mesh and 1 % penetration the located
edge is biased outwards by up to half a percent of the radius and the force balance
misses 1 % at some steps.

The contact area is the patch where the contact traction exceeds half the gas pressure
(:func:`warpballoon.observables.contact_patch_area`), the contact radius √(A/π).

Gas: the sealed gas obeys p V^γ = const in the gauge pressure p by default;
``ambient_pressure`` = 101325 applies the law to the absolute pressure, (p + p_amb) V^γ =
const, which is what a real sealed balloon does (about 8× stiffer here, p ≈ 14 kPa).
``gas=constant`` holds p at its pre-squeeze value.  With the default material that is
ill-posed: λ = 3 lies 0.5 Pa above the minimum of the free balloon's p(λ) (14379.7 Pa at
λ = 2.974, dp/dλ = 39.5 Pa at λ = 3), so a plate push deflates the balloon instead of
loading it; the pressed equilibria end at the smaller free sphere of the same pressure
(λ = 2.948, a plate displacement of 2.58 mm) and beyond it there is none near the plates —
the balloon would collapse to λ = 1.22.  :func:`check` refuses such runs with that
explanation (:func:`constant_pressure_reach`).

Seed 000 Table 2 (issue 11): l is the equator displacement, l/r0 = ρ_eq/r0 − 1 (the paper's
"10.0 cm just in contact" is 0.15 − 0.05 m).  The row cannot be reached: a fixed gas volume
(``PlatesProblem(..., gas="adiabatic", gamma=inf)``), the stiffest gas a sealed balloon can have, bounds every
gas law at 2.020 / 2.099 / 2.273, below the paper's 2.05 / 2.18 / 2.34 at all three loads
(tests/test_table2.py checks the bound).  No modelling alternative we tried reproduces
the paper's theory row (2.05 / 2.18 / 2.34) within 1 %: gauge isothermal gives 2.011 /
2.049 / 2.121, adiabatic 2.013 / 2.062 / 2.159, a fixed gas volume (the stiffest gas
possible) 2.020 / 2.099 / 2.273, the absolute-pressure gas 2.019 / 2.092 / 2.250; other
C01/C10 ratios, neo-Hookean, no slip, and reading d as the total gap change move these by
less (or the wrong way); constant pressure is near-neutral (above).  The paper's row grows
linearly, l/r0 − 2 ≈ 0.4 d/r0 from the first point on, about the P2 shape mode of an
inextensible-volume sphere; every membrane model here starts at 0.09–0.16.
``table2.csv`` lists the run's l/r0, the ODE reference's and the paper's rows with the
relative difference.

``friction`` takes one coefficient or several (``0,0.1,0.3,0.5,inf``); with several, each
runs into its own sub-folder and the meridian profiles of all are drawn on one figure
(seed 000 Figs. 4 and 5).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.interpolate import interp1d
from tqdm import tqdm

from warpballoon import observables as obs
from warpballoon.colliders import Plane
from warpballoon.contact import SLIP, STICK, ContactTerm
from warpballoon.io import Recorder, write_table
from warpballoon.loads import GasLaw
from warpballoon.materials import make_material
from warpballoon.model import Control, Model
from warpballoon.plots import plot_curves, render_surface
from warpballoon.reference import PlatesProblem, StickSlipPlates, sphere_pressure
from warpballoon.papers import cite
from warpballoon.scene import Param, caution, check_accuracy, length, script_main
from warpballoon.setups import inflation, sphere_model
from warpballoon.solvers.loadstep import StepFailed, continuation

NAME = "balloon_between_plates"
DESCRIPTION = "inflated Mooney-Rivlin balloon squeezed between two plates, any friction (seed 000)"
PAPER_TABLE2 = {0.0063: (2.05, 2.08), 0.0213: (2.18, 2.25), 0.0425: (2.34, 2.50)}  # l/r0 theory, experiment
PARAMETERS = [
    Param("radius", 0.05, "m", "uninflated radius r0 (seed 000 Table 1)"),
    Param("thickness", 3e-4, "m", "wall thickness h"),
    Param("material", "mooney_rivlin", "-", "neo_hookean or mooney_rivlin"),
    Param("c10", 0.9e6, "Pa", "C10; E = 6 (C10 + C01) = 6 MPa"),
    Param("c01", 0.1e6, "Pa", "C01 (Mooney-Rivlin)"),
    Param("stretch", 3.0, "-", "stretch of the free balloon before contact"),
    Param("n", 40, "-", "mesh resolution: divisions of an octant edge"),
    Param("pole_grading", 0.4, "-", "mesh grading towards the pole, 0 (uniform) to <1"),
    Param("friction", (0.0,), "-", "Coulomb coefficient(s) mu; inf = no slip"),
    Param("gas", "isothermal", "-", "isothermal, adiabatic or constant (pressure)"),
    Param("gamma", 1.4, "-", "heat-capacity ratio of the adiabatic gas"),
    Param("ambient_pressure", 0.0, "Pa", "outside pressure the gas law adds: (p + p_amb) V^gamma = const; "
          "0 = gauge-pressure gas law, 101325 = a real sealed balloon in air"),
    Param("max_displacement", 0.0425, "m", "final plate displacement"),
    Param("steps", 17, "-", "uniform displacement steps (0.63, 2.13 and 4.25 cm are added)"),
    Param("profile_at", (), "m", "plate displacements with meridian profiles (none given: the Table 2 loads "
          "0.63, 2.13, 4.25 cm within max_displacement, else max_displacement)"),
    Param("plate_start_gap", 0.0, "m", "gap between the plate and the pole before the squeeze"),
    Param("penetration", 0.002, "-", "allowed penetration as a fraction of the element size"),
    Param("membrane_law", "tension_field", "-", "tension_field (wrinkling relaxation) or plain"),
    Param("bending", False, "-", "add the discrete-shell bending energy (plate stiffness of h)"),
    Param("preinflation_steps", 8, "-", "volume-control steps up to the stretch before contact"),
    Param("reference", True, "-", "compute the ODE references (frictionless, no-slip)"),
    Param("vtu", True, "-", "write the VTU time series"),
]


MATERIALS = ("neo_hookean", "mooney_rivlin")
GASES = ("isothermal", "adiabatic", "constant")


def _finite(p: dict, key: str) -> float:
    v = p[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ValueError(f"{key} must be a finite number, got {v!r}")
    return float(v)


def check(p: dict) -> None:
    """Every parameter, before anything is written: names the parameter, the value and what
    is allowed."""
    for key in ("radius", "thickness", "max_displacement", "c10", "stretch", "penetration", "pole_grading",
                "gamma", "plate_start_gap", "ambient_pressure", "c01"):
        _finite(p, key)
    length(p, "radius", "thickness")
    for key in ("max_displacement", "c10"):
        if p[key] <= 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    if p["thickness"] >= p["radius"]:
        raise ValueError(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    if p["material"] not in MATERIALS:
        raise ValueError(f"material must be one of {', '.join(MATERIALS)}, got {p['material']!r}")
    if p["material"] == "mooney_rivlin" and p["c01"] < 0:
        raise ValueError(f"c01 must be >= 0 for mooney_rivlin, got {p['c01']}")
    if p["stretch"] <= 1:
        raise ValueError(f"stretch before contact must exceed 1, got {p['stretch']}")
    if not 0 < p["penetration"] < 1:
        raise ValueError(f"penetration is a fraction of the element size, in (0, 1); got {p['penetration']}")
    if not 0 <= p["pole_grading"] < 1:
        raise ValueError(f"pole_grading must lie in [0, 1) (0 = uniform mesh), got {p['pole_grading']}")
    if not p["friction"] or any(not (m >= 0) for m in p["friction"]):
        raise ValueError(f"friction coefficients must be >= 0 (inf for no slip), got {p['friction']}")
    if p["plate_start_gap"] < 0:
        raise ValueError(f"plate_start_gap {p['plate_start_gap']} m < 0: the plates would start inside the balloon")
    reach = p["stretch"] * p["radius"] + p["plate_start_gap"]
    if not p["max_displacement"] < reach:
        raise ValueError(f"max_displacement {p['max_displacement']} m must stay below the inflated radius plus the "
                         f"start gap ({reach:.4g} m): the plates would meet at the equator")
    if not p["plate_start_gap"] < p["max_displacement"]:
        raise ValueError(f"plate_start_gap {p['plate_start_gap']} m: the plate never reaches the balloon within "
                         f"max_displacement = {p['max_displacement']} m")
    if p["gas"] not in GASES:
        raise ValueError(f"gas must be isothermal, adiabatic or constant, got {p['gas']!r}")
    if p["gas"] == "adiabatic" and not p["gamma"] > 1:
        raise ValueError(f"gamma must exceed 1 for gas=adiabatic (1.4 for air), got {p['gamma']}")
    if p["ambient_pressure"] < 0:
        raise ValueError(f"ambient_pressure must be >= 0 Pa (0 = gauge-pressure gas law), got {p['ambient_pressure']}")
    if p["membrane_law"] not in ("tension_field", "plain"):
        raise ValueError(f"membrane_law must be tension_field or plain, got {p['membrane_law']!r}")
    for key, low in (("n", 4), ("steps", 1), ("preinflation_steps", 1)):
        if isinstance(p[key], bool) or not isinstance(p[key], int) or p[key] < low:
            raise ValueError(f"{key} must be an integer >= {low}, got {p[key]!r}")
    bad = [d for d in profile_displacements(p) if not (0 <= d <= p["max_displacement"] + 1e-12)]
    if bad:
        raise ValueError(f"profile_at {bad} m must lie within [0, max_displacement = {p['max_displacement']}] m")
    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"])
    if p["gas"] == "constant":
        reach = constant_pressure_reach(mat, p)
        if reach is not None and p["max_displacement"] > reach["reach_m"]:
            raise ValueError(constant_pressure_message(p, reach))


def constant_pressure_reach(mat, p: dict) -> dict | None:
    """How far a plate can push the balloon with the pressure held at p_s = p(λ_s).

    Under constant pressure the pressed equilibria deflate the balloon; the ODE reference
    shows the branch from the free sphere λ_s ending at the next smaller free sphere λ2
    with p(λ2) = p_s, touching the plates at d = r0 (λ_s − λ2) (+ plate_start_gap).  None
    when p(λ) < p_s all the way down to λ = 1 past the limit point (no such λ2: the
    balloon deflates stably)."""
    r0, h, ls = p["radius"], p["thickness"], p["stretch"]
    lam = np.linspace(1.0 + 1e-6, ls, 20001)
    pr = sphere_pressure(mat, r0, h, lam)
    ps = float(sphere_pressure(mat, r0, h, ls))
    above = np.flatnonzero(pr[:-1] - ps >= 0)
    eps = 1e-4 * ls
    slope = float((sphere_pressure(mat, r0, h, ls + eps) - sphere_pressure(mat, r0, h, ls - eps)) / (2 * eps))
    top = int(np.argmax(pr))  # the limit point; the minimum lies beyond it
    k = top + int(np.argmin(pr[top:]))
    info = {"p_s": ps, "slope": slope, "lambda_min": float(lam[k]), "p_min": float(pr[k])}
    if slope <= 0:  # the free balloon itself is unstable under constant pressure
        info.update(lambda2=ls, reach_m=p["plate_start_gap"])
        return info
    if len(above) == 0:
        return None
    j = int(above[-1])  # p(λ) crosses p_s between lam[j] and lam[j+1]
    l2 = float(lam[j] + (ps - pr[j]) * (lam[j + 1] - lam[j]) / (pr[j + 1] - pr[j]))
    if ls - l2 < 1e-3:
        return None
    info.update(lambda2=l2, reach_m=p["plate_start_gap"] + r0 * (ls - l2))
    return info


def constant_pressure_message(p: dict, info: dict) -> str:
    return (f"gas=constant: with the pressure held at its pre-squeeze value p_s = {info['p_s']:.1f} Pa, this "
            f"{p['material']} balloon at stretch {p['stretch']:g} sits {info['p_s'] - info['p_min']:.3g} Pa above the "
            f"minimum of its free-sphere p(λ) curve ({info['p_min']:.1f} Pa at λ = {info['lambda_min']:.3f}; "
            f"dp/dλ = {info['slope']:.3g} Pa at λ = {p['stretch']:g}, (λ/p) dp/dλ = "
            f"{p['stretch'] * info['slope'] / info['p_s']:.2g}): a near-neutral state. A plate push deflates it "
            f"instead of loading it, and the pressed equilibria end at the smaller free sphere of the same pressure "
            f"(λ = {info['lambda2']:.4f}), i.e. a plate displacement of {1e3 * info['reach_m']:.2f} mm; beyond it "
            f"there is no stable equilibrium near the plates (the balloon would collapse to the small-stretch branch). "
            f"This is the physics, not the solver: max_displacement = {1e3 * p['max_displacement']:.2f} mm needs a "
            f"sealed gas — use gas=isothermal or gas=adiabatic — or max_displacement <= "
            f"{1e3 * info['reach_m']:.2f} mm.")


def kernels(p: dict) -> list:
    """The Warp kernels a run launches (Newton, the plate contact, bending if asked for),
    compiled before its clock starts."""
    from warpballoon import bending, colliders, contact

    extra = [bending.bending_forces_kernel] if p["bending"] else []
    return inflation("newton") + [contact.contact_forces_kernel, colliders.query_kernel] + extra


def size_estimate(p: dict) -> dict:
    """One octant of the sphere, n divisions of an edge (:func:`warpballoon.mesh.sphere`),
    pre-inflated, then squeezed once per friction value."""
    nodes = (p["n"] + 1) * (p["n"] + 2) // 2
    steps = p["preinflation_steps"] + len(p["friction"]) * (p["steps"] + 4)
    return {"nodes": nodes, "triangles": p["n"] ** 2, "node_steps": nodes * steps}


def profile_displacements(p: dict) -> tuple:
    """The plate displacements (m) of the meridian profiles: ``profile_at``, or where the
    user gave none the Table 2 loads within reach (the final displacement if none is)."""
    if p["profile_at"]:
        return p["profile_at"]
    return tuple(d for d in PAPER_TABLE2 if d <= p["max_displacement"] + 1e-12) or (p["max_displacement"],)


def schedule(p: dict) -> np.ndarray:
    d = np.linspace(0.0, p["max_displacement"], p["steps"] + 1)[1:]
    extra = [v for v in (*PAPER_TABLE2, *profile_displacements(p)) if v <= p["max_displacement"] + 1e-12]
    return np.unique(np.round(np.concatenate([d, extra]), 12))


class AmbientGas(GasLaw):
    """:class:`GasLaw` on the absolute pressure: (p + ambient) V^γ = const, p the gauge
    pressure the membrane carries (ambient = 0 is the plain gauge-pressure law)."""

    def __init__(self, kind: str = "isothermal", gamma: float = 1.4, ambient: float = 0.0):
        super().__init__(kind, gamma)
        self.ambient = float(ambient)

    def charge(self, pressure: float, volume: float) -> "AmbientGas":
        super().charge(pressure + self.ambient, volume)
        return self

    def pressure(self, volume: float) -> float:
        return super().pressure(volume) - self.ambient

    def volume_at(self, pressure: float) -> float:
        return super().volume_at(pressure + self.ambient)

    def dvolume_dp(self, pressure: float) -> float:
        return super().dvolume_dp(pressure + self.ambient)

    def invariant(self, pressure: float, volume: float) -> float:
        return super().invariant(pressure + self.ambient, volume)


def balloon_model(p: dict, mat, extra_terms=()) -> Model:
    """The octant balloon of the parameters, with ``extra_terms`` (the plate contact)."""
    return sphere_model(p["radius"], p["thickness"], mat, p["n"], octants=1,
                        tension_field=p["membrane_law"] == "tension_field", bending=p["bending"],
                        pole_grading=p["pole_grading"], extra_terms=extra_terms)


def preinflate(p: dict, record: dict | None = None, progress: bool = False):
    """The free balloon at the stretch before contact, under volume control (octant model)."""
    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"])
    model = balloon_model(p, mat)
    st = model.initial_state()
    v_end = st.volume * p["stretch"] ** 3
    loads = st.volume * np.linspace(1.0, p["stretch"], p["preinflation_steps"] + 1)[1:] ** 3
    loads[-1] = v_end
    with tqdm(total=len(loads), desc=f"{NAME} pre-inflation", disable=not progress, leave=False) as bar:
        st = continuation(model, st, "volume", loads, record=record, on_step=lambda k, s: bar.update(1))[-1]
    return mat, model, st


def meridian_profile(model: Model, state, r0: float, n_bins: int = 36) -> dict:
    """Stretches and radius against the reference polar angle α from the pole (bin means)."""
    x0 = model.mesh.vertices
    t = model.mesh.triangles
    c0 = x0[t].mean(1)
    alpha_t = np.arccos(np.clip(c0[:, 2] / np.linalg.norm(c0, axis=1), -1, 1))
    e_beta = np.stack([-c0[:, 1], c0[:, 0], np.zeros(len(c0))], 1)
    e_beta /= np.maximum(np.linalg.norm(e_beta, axis=1, keepdims=True), 1e-300)
    e_alpha = np.cross(e_beta, c0 / np.linalg.norm(c0, axis=1, keepdims=True))
    lam_a = obs.directional_stretches(model, state, e_alpha)
    lam_b = obs.directional_stretches(model, state, e_beta)
    alpha_n = np.arccos(np.clip(x0[:, 2] / r0, -1, 1))
    rho_n = np.linalg.norm(state.x[:, :2], axis=1)
    edges = np.linspace(0, np.pi / 2, n_bins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    cols = {"alpha_rad": mid, "stretch_meridional": [], "stretch_hoop": [], "rho_m": []}
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel_t = (alpha_t >= lo) & (alpha_t < hi)
        cols["stretch_meridional"].append(lam_a[sel_t].mean() if sel_t.any() else np.nan)
        cols["stretch_hoop"].append(lam_b[sel_t].mean() if sel_t.any() else np.nan)
    order = np.argsort(alpha_n, kind="stable")
    cols["rho_m"] = np.interp(mid, alpha_n[order], rho_n[order])
    return {k: np.asarray(v, float) for k, v in cols.items()}


def reference_kind(mu: float) -> str:
    """The ODE reference a run at friction ``mu`` is compared with."""
    return "frictionless" if mu == 0 else "no_slip" if np.isinf(mu) else "stick_slip"


class References:
    """The ODE references traced once and interpolated in plate displacement: frictionless,
    no slip (the bounds of every finite μ) and the stick–slip march of each finite μ.  The
    ODE counts the displacement from first touch; the scene's plate starts
    ``plate_start_gap`` above the pole, so every look-up is shifted by it (no reference
    before touch)."""

    STICK_SLIP_STEPS = 120  # the march's contact-angle steps per 0.9 rad

    def __init__(self, mat, p: dict, frictions, progress: bool = False):
        gas = dict(gas=p["gas"], gamma=p["gamma"], ambient=p["ambient_pressure"])
        prob = PlatesProblem(mat, p["radius"], p["thickness"], p["stretch"], **gas)
        self.offset = float(p["plate_start_gap"])
        self.curves, self.exact = {}, {}
        finite = sorted({m for m in frictions if 0 < m < np.inf})
        no_slip = any(m > 0 for m in frictions)
        angles = np.linspace(0.0, 1.0, 26)
        total = len(angles) + (90 if no_slip else 0)
        with tqdm(total=total, desc=f"{NAME} ODE references", disable=not progress, leave=False) as bar:
            self.curves["frictionless"] = prob.frictionless(angles, on_step=lambda s: bar.update(1))
            if no_slip:
                self.curves["no_slip"] = prob.no_slip(angle_max=0.9, n_steps=90, on_step=lambda s: bar.update(1))
            # the march costs ~0.2 s a step: trace it as far as the squeeze goes (the contact
            # angle of the frictionless curve at the last displacement, with a margin)
            reach = np.interp(p["max_displacement"] - self.offset, self.displacements("frictionless") - self.offset,
                              angles)
            angle_max = float(min(0.9, reach + 0.1))
            steps = max(30, round(self.STICK_SLIP_STEPS * angle_max / 0.9))
            bar.total += steps * len(finite)
            for mu in finite:
                ss = StickSlipPlates(mat, p["radius"], p["thickness"], p["stretch"], mu, **gas)
                try:
                    self.curves[("stick_slip", mu)] = ss.curve(angle_max=angle_max, n_steps=steps,
                                                               on_step=lambda s: bar.update(1))
                    # the profiles' states solved at their displacements, not the nearest step
                    wanted = [d - self.offset for d in profile_displacements(p) if d > self.offset]
                    self.exact[("stick_slip", mu)] = dict(zip(wanted, ss.at(wanted))) if wanted else {}
                except (RuntimeError, ValueError) as exc:
                    self.curves.pop(("stick_slip", mu), None)
                    caution(f"mu = {mu:g}: no stick-slip reference ({exc}); compared with its bounds only")

    def for_run(self, mu: float) -> dict:
        """{column label: curve key} of the references a run at friction ``mu`` reports."""
        keys = {"frictionless": "frictionless", "no_slip": "no_slip", "stick_slip": ("stick_slip", mu)}
        return {label: key for label, key in keys.items() if key in self.curves}

    def displacements(self, key) -> np.ndarray:
        """The scene's plate displacements (m) of the reference solutions of ``key``."""
        return np.array([s.plate_displacement for s in self.curves[key]]) + self.offset

    def at(self, key, displacement: float) -> dict:
        sols = self.curves[key]
        d = self.displacements(key)
        names = ["plate_force", "contact_radius", "equator_radius", "pressure", "volume"]
        if isinstance(key, tuple):
            names.append("front_radius")
        out = {}
        for name in names:
            v = np.array([getattr(s, name) for s in sols])
            # the front jumps where the slip starts or reaches the pole: a cubic would ring there
            kind = "linear" if name == "front_radius" else "cubic"
            out[name] = float(interp1d(d, v, kind=kind)(displacement)) if d[0] <= displacement <= d[-1] \
                else np.nan
        return out

    def profile(self, key, displacement: float) -> dict:
        exact = self.exact.get(key, {})
        for d, sol in exact.items():
            if abs(d + self.offset - displacement) < 1e-12:
                return sol.profile
        return self.curves[key][int(np.argmin(np.abs(self.displacements(key) - displacement)))].profile


def slip_front(contact: ContactTerm, x: np.ndarray, hist, before, contact_radius: float, r0: float) -> float | None:
    """The radius (m) of the innermost contact node that slid during the last step (its
    anchor moved since ``before``, the previous step's contact history): the front of the
    slip zone.  The contact radius while every node sticks, None before contact.  The
    status of the last friction pass would not do: a node that slid during the step ends
    it on or inside the cone (the anchor trails it by exactly the cap)."""
    if not np.any(hist.anchored):
        return None
    if before is None:
        return contact_radius
    both = (hist.anchored == 1) & (before.anchored == 1)
    slid = both & (np.linalg.norm(hist.anchor - before.anchor, axis=1) > 1e-9 * r0)
    if not slid.any():
        return contact_radius
    return float(np.linalg.norm(x[contact.nodes_np[slid], :2], axis=1).min())


def run_one(p: dict, mu: float, out: Path, refs: References | None, progress: bool) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    r0 = p["radius"]
    solver_records = {"preinflation": {}, "squeeze": {}}
    mat, free_model, st = preinflate(p, solver_records["preinflation"], progress)
    mesh = free_model.mesh
    z_pole = float(st.x[:, 2].max())  # first touch
    plate = Plane((0.0, 0.0, z_pole + p["plate_start_gap"]), (0.0, 0.0, -1.0))
    contact = ContactTerm(mesh, plate, friction=mu)
    e = mesh.edges()
    h_e = float(np.linalg.norm(st.x[e[:, 0]] - st.x[e[:, 1]], axis=1).mean())
    allowed = p["penetration"] * h_e
    p_s = st.pressure
    contact.calibrate(st.x, p_s, allowed)
    model = balloon_model(p, mat, [contact])
    st.load = 0.0  # the load parameter is now the plate displacement
    st.history = model.initial_history(st.x, Control(pressure=st.pressure), st.history)
    gas = None if p["gas"] == "constant" else AmbientGas(p["gas"], p["gamma"], p["ambient_pressure"]).charge(
        p_s, st.volume)
    invariant0 = gas.invariant(p_s, st.volume) if gas else p_s
    rows, profiles, anchors = [], {}, {}
    profile_at = profile_displacements(p)

    def on_step(k, s):
        d = float(s.load)
        hist = s.history["contact"]
        gap, _ = contact.gaps(s.x, d)
        f = contact.nodal_forces(s.x, Control(pressure=s.pressure, load=d), hist)
        force = 4.0 * float(np.sum(f @ plate.normal))
        traction = obs.nodal_traction(mesh, s.x, contact.nodes_np, f @ plate.normal)
        area = 4.0 * obs.contact_patch_area(mesh, s.x, traction, 0.5 * s.pressure)
        radius = float(np.sqrt(area / np.pi))
        pen = float(max(0.0, -gap.min()))
        wrinkled = obs.wrinkled_fraction(model, s)
        row = {"step": k, "plate_displacement_m": d, "plate_gap_m": 2.0 * (z_pole + p["plate_start_gap"] - d),
               "plate_force_N": force, "pressure_Pa": s.pressure, "volume_m3": 8.0 * s.volume,
               "contact_radius_m": radius, "contact_area_m2": area,
               "equator_radius_m": obs.equator_radius(model, s), "max_penetration_m": pen,
               "allowed_penetration_m": allowed, "gas_invariant_change": (gas.invariant(s.pressure, s.volume)
                                                                          if gas else s.pressure) / invariant0 - 1,
               "force_balance_error": force / (s.pressure * area) - 1.0 if area > 0 else None,
               "max_stick_drift_m": contact.stick_drift(s.x, d, hist), "stick_nodes": int(np.sum(hist.status == STICK)),
               "slip_nodes": int(np.sum(hist.status == SLIP)), "fire_fallbacks": s.extra.get("fire_fallbacks", 0),
               "predictor_discarded": s.extra.get("predictor_discarded", 0), "cutbacks": s.extra.get("cutbacks", 0),
               "wrinkled_fraction": wrinkled, "iterations": s.iterations}
        if mu > 0 and not np.isinf(mu):
            row["slip_front_radius_m"] = slip_front(contact, s.x, hist, anchors.get("last"), radius, r0)
            anchors["last"] = hist
        if refs is not None:
            for label, kind in refs.for_run(mu).items():
                ref = refs.at(kind, d) if d > 0 else None
                for key in ("plate_force", "contact_radius", "equator_radius", "pressure") + \
                        (("front_radius",) if label == "stick_slip" else ()):
                    unit = {"plate_force": "N", "pressure": "Pa"}.get(key, "m")
                    row[f"{label}_{key}_{unit}"] = ref[key] if ref else None
        rec.write(row, s, {"contact_status": hist.status.astype(float), "contact_force_N": f,
                          "contact_traction_Pa": traction})
        rows.append(row)
        for dp in profile_at:
            if abs(d - dp) < 1e-9:
                profiles[dp] = meridian_profile(model, s, r0)
                for label, kind in (refs.for_run(mu).items() if refs is not None else ()):
                    rp = refs.profile(kind, dp)
                    for key, ref_key in (("stretch_meridional", "stretch_meridional"), ("rho_m", "rho")):
                        profiles[dp][f"{label}_{key}"] = np.interp(profiles[dp]["alpha_rad"], rp["alpha"],
                                                                   rp[ref_key])
                write_table(out / f"profile_{100 * dp:.2f}cm.csv", profiles[dp])

    loads = schedule(p)
    t0 = time.perf_counter()
    rec = Recorder(out / "observables.csv", model, vtu=out / "vtu" if p["vtu"] else None, total=len(loads) + 1,
                   desc=f"{NAME} mu={mu:g}", progress=progress)
    try:
        on_step(0, st)
        try:
            final = continuation(model, st, "displacement", loads, gas=gas, on_step=lambda k, s: on_step(k + 1, s),
                                 record=solver_records["squeeze"])[-1]
        except StepFailed as exc:
            info = constant_pressure_reach(mat, p) if p["gas"] == "constant" else None
            if info is None:
                raise
            raise ValueError(f"{exc}. {constant_pressure_message(p, info)}") from exc
    finally:
        rec.close()
    wall = time.perf_counter() - t0
    lam = obs.stretches(model, final)[:, 0]
    render_surface(out / "final_shape.png", final.x, mesh.triangles, lam, "stretch_1", mirror=(True, True, True),
                   title=f"Balloon between plates, {p['material']}, mu = {mu:g}, plate displacement "
                         f"{100 * p['max_displacement']:.2f} cm",
                   bar_label="largest principal stretch λ1 [-]")
    _plot_run(out, p, mu, rows, refs)
    return {"friction": mu, "rows": rows, "profiles": profiles, "wall_time_s": wall,
            "max_penetration_m": max(r["max_penetration_m"] for r in rows), "allowed_penetration_m": allowed,
            "steps": len(rows) - 1, "newton_iterations": int(sum(r["iterations"] for r in rows[1:])),
            "solver": solver_records}


def _plot_run(out, p, mu, rows, refs):
    d = [100 * r["plate_displacement_m"] for r in rows]
    for key, label, unit in (("plate_force", "plate force", "N"), ("equator_radius", "equator radius", "m"),
                             ("contact_radius", "contact radius", "m"), ("pressure", "pressure", "Pa")):
        curves = [{"x": d, "y": [r[f"{key}_{unit}"] for r in rows], "label": f"warpballoon, mu = {mu:g}",
                   "style": "points"}]
        if refs is not None:
            for label, kind in refs.for_run(mu).items():
                curves.append({"x": 100 * refs.displacements(kind), "y": [getattr(s, key) for s in refs.curves[kind]],
                               "label": f"ODE reference, {label.replace('_', '-')}" +
                                        (f", mu = {mu:g}" if label == "stick_slip" else "")})
        plot_curves(out / f"{key}.png", "plate displacement [cm]", f"{label} [{unit}]", curves,
                    f"Balloon between plates, {p['gas']} gas")


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"])
    mus = list(p["friction"])
    refs = References(mat, p, mus, progress=progress) if p["reference"] else None
    results = []
    for mu in mus:
        sub = out if len(mus) == 1 else out / f"mu_{mu:g}"
        results.append(run_one(p, mu, sub, refs, progress))
    report, summary = [], {"runs": []}
    for res in results:
        rows = [r for r in res["rows"] if r["plate_displacement_m"] > 0]
        entry = {k: res[k] for k in ("friction", "wall_time_s", "max_penetration_m", "allowed_penetration_m",
                                     "steps", "newton_iterations", "solver")}
        kind = reference_kind(res["friction"])
        if refs is not None and kind in refs.for_run(res["friction"]):
            errs = {}
            for key, unit in (("plate_force", "N"), ("contact_radius", "m"), ("equator_radius", "m"),
                              ("pressure", "Pa")):
                e = [r[f"{key}_{unit}"] / r[f"{kind}_{key}_{unit}"] - 1 for r in rows
                     if r[f"{kind}_{key}_{unit}"] is not None and np.isfinite(r[f"{kind}_{key}_{unit}"])]
                errs[key] = float(np.max(np.abs(e))) if e else None
            entry[f"max_error_vs_{kind}"] = errs
            # global measures (the contact radius is off by up to an element where the patch starts)
            for key, limit in (("equator_radius", 0.01), ("pressure", 0.01), ("plate_force", 0.05)):
                if errs[key] is not None:
                    check_accuracy(errs[key], f"mu = {res['friction']:g}: the {key.replace('_', ' ')}", limit,
                                   f"use a larger n than {p['n']}")
            report.append(f"mu = {res['friction']:g}: largest deviation from the {kind.replace('_', '-')} reference: "
                          + ", ".join(f"{k} {100 * v:.2f} %" for k, v in errs.items() if v is not None))
        fb = [abs(r["force_balance_error"]) for r in rows if r["force_balance_error"] is not None]
        entry["max_force_balance_error"] = max(fb) if fb else None
        entry["max_gas_invariant_change"] = max(abs(r["gas_invariant_change"]) for r in res["rows"])
        summary["runs"].append(entry)
        report.append(f"mu = {res['friction']:g}: {entry['steps']} steps in {res['wall_time_s']:.1f} s, "
                      f"max penetration {1e3 * entry['max_penetration_m']:.3f} mm "
                      f"(allowed {1e3 * entry['allowed_penetration_m']:.3f} mm), "
                      f"force balance {100 * (entry['max_force_balance_error'] or 0):.2f} %, "
                      f"p V^gamma drift {100 * entry['max_gas_invariant_change']:.4f} %")
    _table2(out, p, results, refs)
    _profile_figures(out, p, results, refs)
    summary["report"] = report
    summary["profile_displacements_m"] = list(profile_displacements(p))
    return summary


def _table2(out, p, results, refs):
    cols = {"plate_displacement_m": [], "friction": [], "equator_radius_over_r0": [], "l_over_r0": [],
            "reference_l_over_r0": [], "paper_theory_l_over_r0": [], "paper_experiment_l_over_r0": [],
            "vs_paper_theory": [], "ambient_pressure_Pa": []}
    for res in results:
        for r in res["rows"]:
            for d, (th, ex) in PAPER_TABLE2.items():
                if abs(r["plate_displacement_m"] - d) < 1e-9:
                    ref = r.get(f"{reference_kind(res['friction'])}_equator_radius_m")
                    cols["plate_displacement_m"].append(d)
                    cols["friction"].append(res["friction"])
                    cols["equator_radius_over_r0"].append(r["equator_radius_m"] / p["radius"])
                    cols["l_over_r0"].append(r["equator_radius_m"] / p["radius"] - 1.0)
                    cols["reference_l_over_r0"].append(ref / p["radius"] - 1.0 if ref else np.nan)
                    cols["paper_theory_l_over_r0"].append(th)
                    cols["paper_experiment_l_over_r0"].append(ex)
                    cols["vs_paper_theory"].append(cols["l_over_r0"][-1] / th - 1.0)
                    cols["ambient_pressure_Pa"].append(p["ambient_pressure"])
    if cols["friction"]:
        write_table(out / "table2.csv", cols)


def _profile_figures(out, p, results, refs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for dp in profile_displacements(p):
        have = [r for r in results if dp in r["profiles"]]
        if not have:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=120)
        for res in have:
            prof = res["profiles"][dp]
            axes[0].plot(prof["alpha_rad"], prof["stretch_meridional"], "o-", ms=3, label=f"mu = {res['friction']:g}")
            axes[1].plot(prof["alpha_rad"], prof["rho_m"] / p["radius"], "o-", ms=3, label=f"mu = {res['friction']:g}")
        if refs is not None:
            kinds = {kind: label for res in have for label, kind in refs.for_run(res["friction"]).items()}
            for kind, label in kinds.items():
                rp = refs.profile(kind, dp)
                name = f"ODE {label.replace('_', '-')}" + (f", mu = {kind[1]:g}" if isinstance(kind, tuple) else "")
                axes[0].plot(rp["alpha"], rp["stretch_meridional"], "-", lw=1.2, label=name)
                axes[1].plot(rp["alpha"], rp["rho"] / p["radius"], "-", lw=1.2, label=name)
        axes[0].set_ylabel("meridian stretch λα")
        axes[1].set_ylabel("ρ / r0")
        for ax in axes:
            ax.set_xlabel("reference polar angle α [rad]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"Meridian profiles at plate displacement {100 * dp:.2f} cm\n{cite('000', 'Figs. 4, 5')}", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / f"profiles_{100 * dp:.2f}cm.png")
        plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
