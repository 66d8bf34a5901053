"""Seed 001: a PDMS balloon catheter inflated in a wrinkled, urethra-like lumen.

Geometry (seed 001 Appendix 1): the lumen is the polar curve
r(s) = meanR + aspectR·cos(wrinkles·s), meanR = 1.111 mm, extruded along the axis.  The
paper does not give aspectR; the default 0.1 mm (wrinkle depth 0.2 mm peak to valley,
18 % of the mean radius) gives star-shaped folds with valley radii of curvature below the
250 µm dense-layer thickness for 8–16 wrinkles, the regime in which the paper had to give
up parallel interface curves (its section 2.2.2).  The balloon is a cylinder of radius
meanR − aspectR − distance (eqs. 23–24), distance 1 µm, 4-term Ogden PDMS (Table 1).

Model: half a wrinkle of the cross-section, from a valley (θ = 0) to a tip (θ = π/N),
bounded by two symmetry planes, so any wrinkle count N ≥ 2 works (a quarter for a round
lumen, aspect 0, with N < 2); the mesh density ``n_theta`` counts elements per quarter
circumference.  One element long, with both ends on symmetry planes z = const (the axial ends held by symmetry: plane
strain, axial stretch 1).  The membrane is the balloon's mid-surface, so "outer balloon
surface" is that surface.  Frictionless contact (as in the paper) with the rigid lumen
(``tissue=rigid``, default).

Compliant tissue (``tissue=compliant``) — a lumped model, not a tissue simulation: the
lumen surface gives way radially under the contact pressure like a Winkler wall, each point
on its own.  The give δ is the radial gap r_lumen(θ) − ρ, and the wall pressure is the
pressure–radius response of the paper's HGO bilayer tube at hoop stretch 1 + δ/meanR
(``wall_law=tube``: dense 250 µm layer and loose tissue out to 4.352 mm, axial pre-stretch
1.306, fibres at 45°, seed 001 Appendix 2 eqs. 38–41 written as the increment from the
modelled lumen; :mod:`warpballoon.reference.hgo`).  Its small-strain stiffness is
2.6 MPa/m for the averaged parameters (Table 2, last row; ``tissue_set=average``) and
4.5 MPa/m for the stiffer sample 1 (``tissue_set=sample1``), and it stiffens with the
collagen fibre term: 15 kPa takes the lumen to about three times its radius.
``wall_law=ring`` uses the dense layer alone as a thin ring in hoop tension
(k ≈ E t/R²); it follows the thick tube within 8 % up to λθ = 1.5 and is more than twice
as stiff at λθ = 3 (tests/test_catheter.py).  What the lumped wall leaves out: coupling
along the wall (a pushed wrinkle tip does not pull its neighbours), the bending stiffness
of the folds, and the change of the wall's normal as it deforms.

Continuum tissue (``tissue=continuum``): the vessel wall as a solid
(:mod:`warpballoon.solid`): generalized plane strain at the axial stretch ``axial_stretch``
(1.306), the incompressible two-layer HGO law (dense layer ``dense_thickness`` from the
lumen, loose tissue out to ``outer_radius``, Table 2 parameters by ``tissue_set``), Q1/P0
mean-dilatation quadrilaterals graded towards the lumen, fibres along the Laplace
potential between the symmetry planes.  The modelled sector is half a wrinkle (valley at
θ = 0, tip at θ = π/N), so any wrinkle count ≥ 2 works (a round lumen with aspect 0).
The tissue is first pre-stretched from the ex-vivo mesh with both surfaces free (the lumen
shrinks: :func:`warpballoon.reference.hgo.prestretched_lumen_radius` for a round one), then
the balloon is placed ``distance`` inside the innermost pre-stretched lumen point and
inflated (Newton with cutbacks; a short FIRE relaxation, at most 2000 iterations, gets a
step past a contact node that chatters between two segments of the polyline)
in frictionless node-to-segment penalty contact (:mod:`warpballoon.node_segment`,
largest penetration ``penetration`` × the balloon's element size at ``max_pressure``),
one Newton system over both bodies (:mod:`warpballoon.vessel`).  Per step the CSV adds
the lumen perimeter and radii, the dense layer's largest σ1 and von Mises stress (element
values: the largest σ1 is a surface value of the folds' bending and grows under mesh
refinement, 43 → 57 → 73 kPa at 15 kPa for 2/4/8 elements across the layer) and its largest
through-thickness mean σ1 (which converges: 25.6 → 25.1 kPa), the largest fibre stress, the tissue's largest displacement from the pre-stretched state, the
tip's radial deflection and the largest |J̄ − 1|; ``direct_pressurisation.csv`` the same
tissue with the pressure on its lumen and no balloon, for Fig. 7d
(``fig7d_dense_stress.png``); with ``vtu`` the tissue's own series ``vtu_tissue/`` (σ1,
von Mises, fibre stretch, layer).  The lumped estimates' E_tiss true value is left empty
(a continuum has no single wall law).

Tissue constants: ``tissue_c``, ``tissue_k1``, ``tissue_k2`` override the dense layer's HGO
constants of ``tissue_set`` (compliant and continuum tissue); the loose layer follows with
seed 001's ratio (c and k1 a 208th of the dense layer's, the same k2).

Identification (``warpballoon identify``, :mod:`warpballoon.identify`): with continuum
tissue, :func:`simulate_sensors` gives the sensor strains on a pressure schedule and their
exact derivatives along the equilibrium path in any of :data:`FIT_PARAMETERS`
(:mod:`warpballoon.sensitivity`); :func:`lumped_identification` puts the Appendix 5
estimates of the same readings beside the identified values.

Pressure ramp: ``fine_step`` (10 Pa) steps up to ``fine_until`` (2 kPa), where the balloon is
compliant, then steps growing by ``growth`` per step to ``max_pressure`` (15 kPa); each
step converged by Newton with cutbacks; where Newton fails (the nearly stress-free
balloon first meeting the wrinkle tips has a near-singular tangent) a FIRE relaxation
gives it a start.  The free inflation of the same balloon runs on
the same schedule (``free_inflation.csv``) against the cylinder reference.

Virtual sensors (``sensors.csv``, seed 001 Fig. 11): the perimeter strain and a ring of
small arc segments with their strain and contact state; ``lumped_estimates.csv`` holds
the paper's lumped tissue stiffness (eqs. 45–48) from those readings next to the run's
true wall stiffness, and the summary the wrinkle-depth estimate (eq. 49) next to the
true depth.

Observables per step (``observables.csv``): CCF (eq. 12) with the contact area taken as the
sub-triangle area where the gap is negative; BAF (eq. 13, Appendix 4) as the perimeter
of the mid cross-section over the circle through the innermost contact point (empty
before contact), both as polylines of the same number of chords, so that a round balloon
in a round lumen has BAF = 1 and not the polygon's deficit (π/N)²/6; areas and perimeters are those of the whole circumference, per
modelled segment length.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from warpballoon import observables as obs
from functools import lru_cache

from warpballoon import solid, vessel
from warpballoon.colliders import WrinkledLumen
from warpballoon.contact import ContactTerm, WallLaw
from warpballoon.io import ObservablesCSV, Recorder, VTUSeries, write_table
from warpballoon.materials import HGOLayer, Ogden, UrethraWall
from warpballoon.model import Model
from warpballoon.plots import plot_curves, render_cross_sections
from warpballoon.reference import cylinder_hoop_stretch, cylinder_pressure
from warpballoon.reference.hgo import URETHRA_WALLS, bilayer_tube_pressure, ring_pressure
from warpballoon.papers import cite
from warpballoon.scene import Param, default_of, ignored, length, script_main
from warpballoon.sensing import StrainSensors, contact_measures, lumped_estimates, nodal_gaps
from warpballoon.setups import inflation, tube_mesh, tube_model
from warpballoon.solvers.loadstep import StepFailed, continuation

NAME = "catheter_wrinkled_lumen"
DESCRIPTION = "PDMS balloon catheter inflated 0-15 kPa in a wrinkled lumen: CCF, BAF (seed 001)"
QUARTER = 4.0
TISSUE_CONSTANTS = ("tissue_c", "tissue_k1", "tissue_k2")
# Newton iterations before FIRE takes over in the two-body runs: contact nodes entering and
# leaving the lumen's segments take Newton 70–120 iterations at 50–100 Pa steps, still 3–5×
# cheaper than the FIRE relaxation the default 60 would hand them to
CONTINUUM_NEWTON_ITER = 150
LOOSE_RATIO = 208.0  # dense over loose c and k1 in both Table 2 sets of seed 001
MAX_AXIAL_STRETCH = 3.0
PARAMETERS = [
    Param("mean_radius", 1.111e-3, "m", "mean inner lumen radius meanR"),
    Param("aspect", 0.1e-3, "m", "wrinkle amplitude aspectR (not given in the paper)"),
    Param("wrinkles", 12, "-", "number of wrinkles over 360° (any >= 2; a half-wrinkle sector is modelled)"),
    Param("distance", 1e-6, "m", "initial gap between balloon and wrinkle tips"),
    Param("thickness", 0.5e-6, "m", "balloon wall thickness BTh"),
    Param("mu", (0.291e6, 3.4e3, 2.01e-5, -1.15e4), "Pa", "Ogden mu_r (seed 001 Table 1)"),
    Param("alpha", (2.17, 9.06, 34.3, -5.4), "-", "Ogden alpha_r"),
    Param("n_theta", 96, "-", "mesh density: elements per quarter circumference (the sector takes its share)"),
    Param("max_pressure", 15e3, "Pa", "final pressure"),
    Param("fine_step", 10.0, "Pa", "pressure step in the compliant range"),
    Param("fine_until", 2e3, "Pa", "end of the compliant range"),
    Param("growth", 1.1, "-", "step growth factor above fine_until"),
    Param("penetration", 0.01, "-", "allowed penetration as a fraction of the element size (rigid)"),
    Param("tissue", "rigid", "-", "rigid, compliant (lumped HGO wall) or continuum (HGO bilayer solid), see the notes"),
    Param("tissue_set", "average", "-", "HGO parameters: average (seed 001 Table 2 last row) or sample1"),
    Param("tissue_c", 0.0, "Pa", "dense-layer HGO c overriding tissue_set (0: the set's; the loose layer's is c/208)"),
    Param("tissue_k1", 0.0, "Pa", "dense-layer HGO k1 overriding tissue_set (0: the set's; the loose layer's is k1/208)"),
    Param("tissue_k2", 0.0, "-", "HGO k2 of both layers overriding tissue_set (0: the set's)"),
    Param("axial_stretch", 1.306, "-", "continuum tissue: axial pre-stretch λz from the ex-vivo state"),
    Param("dense_thickness", 0.25e-3, "m", "continuum tissue: dense (urethral) layer thickness"),
    Param("outer_radius", 4.352e-3, "m", "continuum tissue: outer radius (ex vivo)"),
    Param("tissue_dense_elements", 4, "-", "continuum tissue: elements across the dense layer"),
    Param("tissue_loose_elements", 12, "-", "continuum tissue: elements across the loose layer (graded)"),
    Param("bulk_modulus", 50e6, "Pa", "continuum tissue: mean-dilatation penalty κ (J − 1 ≈ −p/κ)"),
    Param("wall_law", "tube", "-", "compliant wall law: tube (thick HGO bilayer, eq. 41) or ring (dense ring)"),
    Param("render_at", (100.0, 300.0, 500.0, 700.0), "Pa", "pressures of the cross-section renders"),
    Param("sensor_angles", (0.0, 7.5, 15.0, 22.5, 30.0, 37.5, 45.0, 52.5, 60.0, 67.5, 75.0, 82.5, 90.0), "deg",
          "centres of the small contact-strain sensors on the balloon (polar angle)"),
    Param("sensor_width", 3.0, "deg", "angular width of each contact-strain sensor"),
    Param("free_inflation", True, "-", "also run the free inflation of the same balloon"),
    Param("vtu", False, "-", "write the VTU time series"),
]


MAX_FINE_STEPS = 1e5
CONTINUUM_ONLY = ("axial_stretch", "dense_thickness", "outer_radius", "tissue_dense_elements", "tissue_loose_elements",
                  "bulk_modulus")


def check(p: dict) -> None:
    length(p, "mean_radius", "distance", "thickness")
    for key in ("max_pressure", "fine_step", "penetration"):
        if not p[key] > 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    if p["tissue"] != "continuum":
        ignored(p, PARAMETERS, CONTINUUM_ONLY, f"tissue={p['tissue']}", "tissue=continuum")
    if p["tissue"] != "compliant":
        ignored(p, PARAMETERS, ["wall_law"], f"tissue={p['tissue']}", "tissue=compliant")
    else:
        ignored(p, PARAMETERS, ["penetration"], "tissue=compliant (its wall law sets the give)",
                "tissue=rigid or tissue=continuum")
    if not 0 <= p["aspect"] < p["mean_radius"] - p["distance"]:
        raise ValueError(f"aspect must lie in [0, mean_radius - distance), got {p['aspect']} m")
    if p["tissue"] not in ("rigid", "compliant", "continuum"):
        raise ValueError(f"tissue must be rigid, compliant or continuum, got {p['tissue']!r}")
    if p["wrinkles"] < 0:
        raise ValueError(f"wrinkles must be >= 0, got {p['wrinkles']}")
    if p["wrinkles"] < 2 and p["aspect"] > 0:
        raise ValueError(f"wrinkles must be >= 2 (or aspect = 0 for a round lumen), got {p['wrinkles']}")
    if p["tissue"] == "continuum":
        if not 0 < p["axial_stretch"] <= MAX_AXIAL_STRETCH:
            raise ValueError(f"axial_stretch must be positive and at most {MAX_AXIAL_STRETCH:g} (the tissue "
                             f"parameters were fitted near 1.3), got {p['axial_stretch']}")
        if not p["dense_thickness"] > 0 or not p["bulk_modulus"] > 0:
            raise ValueError("dense_thickness and bulk_modulus must be positive")
        if not p["outer_radius"] > p["mean_radius"] + p["aspect"] + p["dense_thickness"]:
            raise ValueError(f"outer_radius {p['outer_radius']} m lies inside the dense layer (its outer edge "
                             f"reaches {p['mean_radius'] + p['aspect'] + p['dense_thickness']} m)")
        if p["aspect"] >= p["dense_thickness"]:
            raise ValueError(f"aspect {p['aspect']} m exceeds the dense layer ({p['dense_thickness']} m): the "
                             f"folds would reach through it (the lumen r(θ) > 0 is a polar curve and cannot "
                             f"cross itself while aspect < mean_radius - distance)")
        for key in ("tissue_dense_elements", "tissue_loose_elements"):
            if int(p[key]) < 1:
                raise ValueError(f"{key} must be >= 1, got {p[key]}")
        loose = p["outer_radius"] - (p["mean_radius"] + p["dense_thickness"])
        if loose <= p["dense_thickness"] / p["tissue_dense_elements"]:
            raise ValueError(f"the loose layer ({loose:.3g} m from the mean dense edge to outer_radius) is thinner "
                             f"than one dense-layer element: move outer_radius out")
    if p["tissue_set"] not in URETHRA_WALLS:
        raise ValueError(f"tissue_set must be one of {sorted(URETHRA_WALLS)}, got {p['tissue_set']!r}")
    for key in TISSUE_CONSTANTS:
        if not p[key] >= 0:
            raise ValueError(f"{key} must be positive (or 0 for the tissue_set value), got {p[key]}")
        if p[key] > 0 and p["tissue"] == "rigid":
            raise ValueError(f"{key} sets the tissue law: use it with tissue=compliant or tissue=continuum")
    if p["tissue"] == "rigid":
        ignored(p, PARAMETERS, ["tissue_set"], "tissue=rigid", "tissue=compliant or tissue=continuum")
    if p["wall_law"] not in ("tube", "ring"):
        raise ValueError(f"wall_law must be tube or ring, got {p['wall_law']!r}")
    if any(not 0.0 <= a <= 90.0 for a in p["sensor_angles"]) or not 0.0 < p["sensor_width"] <= 90.0:
        raise ValueError("sensor_angles must lie in [0, 90] deg (the quarter) and sensor_width in (0, 90] deg")
    if p["n_theta"] < 8 or p["growth"] <= 1.0:
        raise ValueError("n_theta must be >= 8 and growth > 1")
    fine_steps = min(p["fine_until"], p["max_pressure"]) / p["fine_step"]
    if fine_steps > MAX_FINE_STEPS:  # before the schedule is built: 1e-9 Pa asked for 14.6 TiB
        raise ValueError(f"fine_step {p['fine_step']} Pa makes {fine_steps:.3g} steps up to fine_until; "
                         f"at most {MAX_FINE_STEPS:g}")
    if not p["fine_until"] >= 0 or any(not v >= 0 for v in p["render_at"]):
        raise ValueError(f"fine_until and render_at must be >= 0 Pa, got {p['fine_until']} and {p['render_at']}")
    beyond = [v for v in p["render_at"] if v > p["max_pressure"]]
    if beyond and p["render_at"] != default_of(PARAMETERS, "render_at"):
        raise ValueError(f"render_at {beyond} Pa lies beyond max_pressure = {p['max_pressure']} Pa: never reached")
    Ogden(p["mu"], p["alpha"])
    if p["tissue"] == "continuum":  # last: it solves the pre-stretch (cached for the run)
        tip = float(prestretched_tissue(_tissue_key(p))[2].min())
        if not p["distance"] < 0.5 * tip:
            raise ValueError(f"distance {p['distance']} m leaves no room for the balloon: the pre-stretched lumen's "
                             f"innermost point is at {tip:.4g} m from the axis")


def kernels(p: dict) -> list:
    """The Warp kernels a run launches, compiled before its clock starts: the balloon's,
    and the lumen collider's contact or the tissue solid's (its FIRE rescue, for a contact
    node chattering between two lumen segments, loads when such a step comes)."""
    from warpballoon import colliders, contact

    if p["tissue"] == "continuum":
        return inflation("newton") + [solid.tissue_kernel]
    return inflation("newton") + [contact.contact_forces_kernel, colliders.query_kernel]


def size_estimate(p: dict) -> dict:
    """The sector's ring of elements, one element long (:func:`warpballoon.mesh.cylinder`),
    inflated on the pressure schedule in the lumen (and freely: the quarter ring), with the
    tissue's mapped mesh for continuum tissue."""
    n_s = sector_elements(p)
    nodes = 2 * (n_s + 1)
    steps = len(schedule(p)) * (2 if p["free_inflation"] else 1)
    triangles = 2 * n_s
    if p["tissue"] == "continuum":  # the sector's balloon and its tissue (one node row per radial element)
        nodes = 2 * (n_s + 1) + (n_s + 1) * (p["tissue_dense_elements"] + p["tissue_loose_elements"] + 1)
        triangles = 2 * n_s * (1 + p["tissue_dense_elements"] + p["tissue_loose_elements"])
    return {"nodes": nodes, "triangles": triangles, "node_steps": nodes * steps}


def schedule(p: dict) -> np.ndarray:
    fine = np.arange(p["fine_step"], min(p["fine_until"], p["max_pressure"]) + 1e-9, p["fine_step"])
    coarse, v = [], fine[-1] if len(fine) else p["fine_step"]
    while v * p["growth"] < p["max_pressure"]:
        v *= p["growth"]
        coarse.append(v)
    return np.unique(np.round(np.concatenate([fine, coarse, [p["max_pressure"]]]), 9))


def balloon_radius(p: dict) -> float:
    """Reference mid-surface radius of the balloon (m): ``distance`` inside the innermost
    lumen point, which for continuum tissue is that of the pre-stretched lumen."""
    if p["tissue"] == "continuum":
        return float(prestretched_tissue(_tissue_key(p))[2].min()) - p["distance"]
    return p["mean_radius"] - p["aspect"] - p["distance"]


def copies(p: dict) -> float:
    """How many modelled segments make the whole circumference."""
    return 2.0 * max(p["wrinkles"], 2)


def sector_elements(p: dict) -> int:
    """Balloon (and tissue) elements around the continuum sector: the quarter's density."""
    return max(4, int(round(p["n_theta"] * solid.sector_angle(p["wrinkles"]) / (0.5 * np.pi))))


def tissue_layers(p: dict) -> UrethraWall:
    """The wall's HGO layers: ``tissue_set``'s, or the dense layer's ``tissue_c``,
    ``tissue_k1``, ``tissue_k2`` where given (> 0) with the loose layer's c and k1 a
    208th of the dense layer's (seed 001 Table 2) and the same k2."""
    base = URETHRA_WALLS[p["tissue_set"]]
    if not any(p.get(k, 0.0) > 0 for k in TISSUE_CONSTANTS):
        return base
    c, k1, k2 = (p[k] if p.get(k, 0.0) > 0 else getattr(base.dense, k.split("_")[1])
                 for k in TISSUE_CONSTANTS)
    return dataclasses.replace(base, dense=HGOLayer(c, k1, k2, base.dense.beta),
                               loose=HGOLayer(c / LOOSE_RATIO, k1 / LOOSE_RATIO, k2, base.loose.beta))


def _tissue_key(p: dict) -> tuple:
    return tuple(p[k] for k in ("mean_radius", "aspect", "wrinkles", "axial_stretch", "dense_thickness",
                                "outer_radius", "n_theta", "tissue_dense_elements", "tissue_loose_elements",
                                "bulk_modulus")) + (tissue_layers(p),)


@lru_cache(maxsize=16)
def prestretched_tissue(key: tuple):
    """The tissue sector mesh, the wall, and the lumen radii and node positions after the
    axial pre-stretch (both surfaces free)."""
    mean_r, aspect, wrinkles, lz, dense, outer, n_theta, nd, nl, kappa, layers = key
    wall = dataclasses.replace(layers, inner_radius=mean_r, dense_thickness=dense, outer_radius=outer,
                               axial_stretch=lz)
    n_s = sector_elements({"n_theta": n_theta, "wrinkles": wrinkles})
    tm = solid.tissue_sector(mean_r, aspect, wrinkles, dense, outer, n_s, nd, nl)
    st = vessel.prestretch(tm, wall, 1.0, kappa)
    radii, x = vessel.lumen_radii(tm, st.x), st.x
    for a in (radii, x):  # shared by every run of this process: a write would corrupt the next
        a.setflags(write=False)
    return tm, wall, radii, x


def build(p: dict):
    """The quarter balloon model (free), the half-wrinkle sector in contact with the lumen
    (rigid, lumped or continuum tissue), the contact term, the lumen (the collider, or the
    tissue mesh) and the allowed penetration (m; None for the lumped wall)."""
    mat = Ogden(p["mu"], p["alpha"])
    r0 = balloon_radius(p)
    length = 0.5 * np.sqrt(3.0) * 0.5 * np.pi * r0 / p["n_theta"]  # near-equilateral elements
    free = tube_model(r0, p["thickness"], mat, length, p["n_theta"], 1)
    if p["tissue"] == "continuum":
        tm, wall, _, x_pre = prestretched_tissue(_tissue_key(p))
        h_e = r0 * tm.angle / sector_elements(p)
        allowed = p["penetration"] * h_e
        model, contact = vessel.balloon_in_vessel(r0, p["thickness"], mat, length, sector_elements(p), tm, wall,
                                                  p["max_pressure"] / allowed, p["bulk_modulus"])
        return mat, free, model, contact, tm, allowed
    # with aspect 0 the count only sets the sector (a quarter below 2): the collider needs one
    lumen = WrinkledLumen(p["mean_radius"], p["aspect"], max(p["wrinkles"], 2),
                          distance="euclidean" if p["tissue"] == "rigid" else "radial")
    angle, n_s = solid.sector_angle(p["wrinkles"]), sector_elements(p)
    sector = tube_mesh(r0, length, n_s, 1, angle)
    x = sector.vertices
    e = sector.edges()
    h_e = float(np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1).mean())
    allowed = p["penetration"] * h_e
    if p["tissue"] == "rigid":
        contact = ContactTerm(sector, lumen, friction=0.0)
        contact.calibrate(x, p["max_pressure"], allowed)
    else:
        contact = ContactTerm(sector, lumen, friction=0.0, wall=wall_law(p))
        allowed = None
    model = tube_model(r0, p["thickness"], mat, length, n_s, 1, extra_terms=[contact], sector_angle=angle)
    return mat, free, model, contact, lumen, allowed


def wall_law(p: dict, samples: int = 4001, max_stretch: float = 5.0) -> WallLaw:
    """The compliant lumen: contact pressure against radial give δ of the wall, from the
    HGO bilayer's pressure–radius response at hoop stretch 1 + δ/meanR."""
    wall = tissue_layers(p)
    delta = np.linspace(0.0, (max_stretch - 1.0) * p["mean_radius"], samples)
    law = bilayer_tube_pressure if p["wall_law"] == "tube" else ring_pressure
    return WallLaw(delta[1], law(wall, 1.0 + delta / p["mean_radius"]))


def start_guess(model: Model, mat, p: dict, first_pressure: float, limit: float = np.inf, state=None):
    """The undeformed state (or ``state``) with the balloon's nodes moved out radially to
    the free cylinder's stretch at the first pressure (at most by ``limit``, m): a
    stress-free tube has no stiffness against inextensional ovalisation, and a
    hoop-stretched guess has."""
    st = state.copy() if state is not None else model.initial_state()
    r0 = balloon_radius(p)
    lam = cylinder_hoop_stretch(mat, r0, p["thickness"], first_pressure)
    lam = min(lam, 1.0 + limit / r0)
    st.x[model.body().nodes, :2] *= lam
    return st


def true_wall_modulus(p: dict, law: WallLaw | None):
    """The run's true lumped tissue modulus at the innermost contact radius (Pa; inf for a
    rigid lumen): the lumped wall's secant q/(δ/meanR); None for continuum tissue, which has
    no single wall law."""
    if p["tissue"] == "continuum":
        return None

    def modulus(r_min: float) -> float:
        give = r_min - (p["mean_radius"] - p["aspect"])
        if law is None or give <= 0:
            return np.inf
        return float(law.pressure_at(give) / (give / p["mean_radius"]))

    return modulus


def run_free(p: dict, mat, free: Model, loads: np.ndarray, out: Path, progress: bool) -> list[dict]:
    """Free inflation on the same schedule, against the cylinder reference."""
    r0, ring = balloon_radius(p), free.mesh.node_sets["end_0"]

    def measure(k, s):
        lam = obs.mean_radial_position(free, s) / r0
        ref = float(cylinder_pressure(mat, r0, p["thickness"], lam))
        return {"pressure_Pa": s.pressure, "perimeter_m": QUARTER * obs.cross_section_perimeter(s.x, ring),
                "hoop_stretch": lam, "reference_pressure_Pa": ref, "pressure_error": s.pressure / ref - 1.0,
                "iterations": s.iterations}

    with Recorder(out / "free_inflation.csv", free, measure, total=len(loads), desc=f"{NAME} free",
                  progress=progress) as rec:
        continuation(free, start_guess(free, mat, p, loads[0]), "pressure", loads, on_step=rec)
    return rec.rows


def tissue_measures(model: Model, x: np.ndarray, x_pre: np.ndarray, n_copies: float, st: dict) -> dict:
    """Per-step quantities of the continuum tissue (whole circumference for the perimeter;
    stresses ``st`` (:meth:`~warpballoon.solid.TissueTerm.stresses`) in the dense layer;
    displacement from the pre-stretched state)."""
    tissue = model.body("tissue")
    term = model.term("tissue")
    xt = x[tissue.nodes]
    lumen = xt[term.tm.lumen][:, :2]
    radii = np.linalg.norm(lumen, axis=1)
    dense = st["layer"] == 0
    return {"lumen_perimeter_m": n_copies * float(np.linalg.norm(np.diff(lumen, axis=0), axis=1).sum()),
            "lumen_min_radius_m": float(radii.min()), "lumen_max_radius_m": float(radii.max()),
            "tissue_max_principal_stress_Pa": float(st["sigma1"][dense].max()),
            "tissue_max_von_mises_Pa": float(st["von_mises"][dense].max()),
            # the dense layer's σ1 averaged across its thickness (element rows), largest around the sector:
            # unlike the element maximum (a surface value of the folds' bending), it converges under refinement
            "tissue_mean_principal_stress_Pa": float(st["sigma1"][dense].reshape(-1, len(term.tm.lumen) - 1)
                                                     .mean(axis=0).max()),
            "fibre_stress_max_Pa": float(st["fibre_stress"].max()),
            "tissue_max_displacement_m": float(np.linalg.norm(xt - x_pre, axis=1).max()),
            "tip_radial_deflection_m": float(radii[-1] - np.linalg.norm(x_pre[term.tm.lumen[-1], :2])),
            "tissue_max_J_error": float(np.abs(term.mean_dilatation(xt) - 1.0).max())}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat, free, model, contact, lumen, allowed = build(p)
    loads = schedule(p)
    ring = model.body().mesh.node_sets["end_0"]
    continuum = p["tissue"] == "continuum"
    n_copies = copies(p)
    x_pre = prestretched_tissue(_tissue_key(p))[3] if continuum else None
    t0 = time.perf_counter()
    free_rows = run_free(p, mat, free, loads, out, progress) if p["free_inflation"] else []
    t_free = time.perf_counter() - t0
    rec = Recorder(out / "observables.csv", model, vtu=out / "vtu" if p["vtu"] else None, total=len(loads) + 1,
                   desc=f"{NAME} lumen", progress=progress)
    tissue_vtu = VTUSeries(out / "vtu_tissue", lumen.quads, "quad") if p["vtu"] and continuum else None
    rows, sections = [], {}
    render_at = sorted(p["render_at"])
    sensors = _sensors(p, model)
    sensor_writer = ObservablesCSV(out / "sensors.csv")

    def on_step(k, s):
        gap = nodal_gaps(model, contact, s.x)
        tissue = model.term("tissue").stresses(s.x[model.body("tissue").nodes]) if continuum else None
        extra = tissue_measures(model, s.x, x_pre, n_copies, tissue) if continuum else {}
        row = {"step": k, **contact_measures(model, s, ring, gap, n_copies), **extra, "allowed_penetration_m": allowed,
               "iterations": s.iterations, "fire_fallbacks": s.extra.get("fire_fallbacks", 0),
               "predictor_discarded": s.extra.get("predictor_discarded", 0)}
        reading = sensors.read(s.x, gap < 0.0)
        sensor_writer.write({"step": k, "pressure_Pa": s.pressure, **reading})
        rec.write(row, s)
        rows.append({**row, **reading})
        if tissue_vtu is not None:
            xt = s.x[model.body("tissue").nodes]
            tissue_vtu.write(float(k), xt, {"displacement_from_prestretch_m": xt - x_pre},
                             {"sigma1_Pa": tissue["sigma1"], "von_mises_Pa": tissue["von_mises"],
                              "fibre_stretch": tissue["fibre_stretch"], "layer": tissue["layer"]})
        for pr in render_at:
            if pr not in sections and s.pressure >= pr - 1e-9:
                sections[pr] = (s.pressure, s.x.copy(), obs.cauchy_stresses(model, s)[:, 0],
                                tissue["sigma1"] if continuum else None)

    t1 = time.perf_counter()
    solver_record = {}
    try:
        first = vessel.start(model, x_pre) if continuum else model.initial_state()
        on_step(0, first)
        guess = start_guess(model, mat, p, loads[0], limit=0.5 * p["distance"], state=first)
        continuation(model, guess, "pressure", loads, relax_iter=2000 if continuum else 20000,
                     max_iter=CONTINUUM_NEWTON_ITER if continuum else 60, on_step=lambda k, s: on_step(k + 1, s),
                     record=solver_record, tol=vessel.TISSUE_TOL if continuum else None)
    finally:
        rec.close()
        sensor_writer.close()
    t_lumen = time.perf_counter() - t1
    direct, direct_error = [], None
    if continuum:  # a secondary run: its failure is recorded, the main run's results stay
        try:
            direct = run_direct(p, loads, max(r["tip_radial_deflection_m"] for r in rows), out)
        except (StepFailed, ValueError) as exc:
            direct_error = f"{type(exc).__name__}: {exc}"
    maxima = summarize(rows, free_rows)
    summary = dict(maxima)
    summary.update({"steps": len(rows) - 1, "iterations": int(sum(r["iterations"] for r in rows[1:])),
                    "wall_time_lumen_s": t_lumen, "wall_time_free_s": t_free,
                    "balloon_radius_m": balloon_radius(p), "solver": solver_record})
    if continuum:
        if direct_error:
            summary["direct_pressurisation_error"] = direct_error
        radii = prestretched_tissue(_tissue_key(p))[2]
        summary.update({"lumen_prestretched_radius_m": float(radii.min()),
                        "lumen_prestretched_max_radius_m": float(radii.max()),
                        "unknowns": int(model.bc.reduced_basis().shape[1]),
                        "contact_time_s": contact.time_s,
                        "max_tissue_J_error": float(max(r["tissue_max_J_error"] for r in rows)),
                        "max_tissue_principal_stress_Pa": float(max(r["tissue_max_principal_stress_Pa"] for r in rows)),
                        "max_tissue_mean_principal_stress_Pa":
                            float(max(r["tissue_mean_principal_stress_Pa"] for r in rows))})
    _figures(out, p, rows, free_rows, sections, model, lumen, maxima)
    if continuum:
        plot_dense_stress(out / "fig7d_dense_stress.png", p, rows, direct)
    if free_rows:
        est = lumped_estimates(rows, free_rows, balloon_radius(p), p["thickness"], p["wrinkles"], mat.shear_modulus,
                               true_wall_modulus(p, None if continuum else contact.wall))
        write_table(out / "lumped_estimates.csv", {k: [np.nan if e[k] is None else e[k] for e in est["table"]]
                                                   for k in est["table"][0]})
        summary.update(wrinkle_depth_estimate_m=est["wrinkle_depth_estimate_m"], wrinkle_depth_true_m=2.0 * p["aspect"])
    summary["report"] = [
        f"max BAF {summary['max_baf']:.4f} at {summary['pressure_at_max_baf_Pa']:.0f} Pa, "
        f"max CCF {summary['max_ccf']:.3f} at {summary['pressure_at_max_ccf_Pa']:.0f} Pa, "
        f"final BAF {summary['final_baf']:.4f}, CCF {summary['final_ccf']:.3f}",
        f"{summary['steps']} steps, {summary['iterations']} solver iterations (Newton and FIRE), "
        f"{t_lumen:.1f} s in the lumen, {t_free:.1f} s free"]
    if free_rows:
        summary["report"].append(f"free inflation vs cylinder reference: largest pressure error "
                                 f"{100 * summary['free_max_pressure_error']:.3f} %")
    return summary


# continuous parameters the sensor read-out can be differentiated in (warpballoon.identify),
# each with its physical range (lower, upper; the upper may depend on the others)
FIT_PARAMETERS = {
    "tissue_c": lambda p: (0.0, np.inf), "tissue_k1": lambda p: (0.0, np.inf),
    "tissue_k2": lambda p: (0.0, np.inf), "thickness": lambda p: (0.0, np.inf),
    "aspect": lambda p: (0.0, min(p["dense_thickness"], p["mean_radius"] - p["distance"])),
    "mean_radius": lambda p: (p["aspect"] + p["distance"], p["outer_radius"] - p["aspect"] - p["dense_thickness"]),
}


def check_identification(p: dict) -> None:
    """What an identification needs beyond :func:`check`: the sensitivities exist for
    continuum tissue (a rigid lumen has no tissue to identify, and the lumped wall's
    tabulated law is not differentiated)."""
    if p["tissue"] != "continuum":
        raise ValueError(f"identification needs tissue=continuum (got tissue={p['tissue']}): add --set tissue=continuum")


def parameter_value(p: dict, name: str) -> float:
    """The value a run uses for ``name`` (a tissue constant left at 0 reads its set's)."""
    if name in TISSUE_CONSTANTS and not p[name] > 0:
        return float(getattr(tissue_layers(p).dense, name.split("_")[1]))
    return float(p[name])


def sensor_columns(p: dict) -> tuple[list[str], list[str]]:
    """The strain columns and the contact columns of ``sensors.csv`` for parameters ``p``."""
    strains = ["perimeter_strain"] + [f"sensor_{a:g}deg_strain" for a in p["sensor_angles"]]
    return strains, [f"sensor_{a:g}deg_contact" for a in p["sensor_angles"]]


def _sensors(p: dict, model: Model) -> StrainSensors:
    return StrainSensors(model.mesh.vertices, model.body().mesh.node_sets["end_0"], p["sensor_angles"],
                         p["sensor_width"], np.degrees(solid.sector_angle(p["wrinkles"])))


def _readings(columns: tuple, sensors: StrainSensors, x: np.ndarray, touching: np.ndarray):
    """The strain and the contact readings at positions x, in ``columns``' order."""
    row = sensors.read(x, touching)
    return tuple(np.array([row[c] for c in cols], float) for cols in columns)


def simulate_sensors(p: dict, pressures, fit=(), rel_step: float = 1e-4) -> dict:
    """The continuum run's sensor strains at ``pressures`` (Pa, increasing; rows at 0 Pa
    read the reference, 0) and their derivatives in the ``fit`` parameters
    (:data:`FIT_PARAMETERS`) along the equilibrium path (:mod:`warpballoon.sensitivity`,
    each parameter's explicit dependence by rebuilding the scene at θ(1 ± ``rel_step``),
    the balloon's radius and the tissue's pre-stretch included).

    Returns {"strains": (S, m), "jacobian": (S, m, k) per parameter unit, "contacts":
    (S, c) 0/1, "columns": the strain column names}.  Raises StepFailed (or ValueError past a
    pressure maximum) when a step does not converge."""
    from warpballoon.sensitivity import Perturbation, path_sensitivities

    check_identification(p)
    pressures = np.asarray(pressures, float)
    mat, _, model, contact, _, _ = build(p)
    columns = sensor_columns(p)
    no_touch = np.zeros(model.n_nodes, bool)

    def strain_reader(m: Model):
        sensors = _sensors(p, m)
        return lambda x: _readings(columns, sensors, x, no_touch)[0]

    perts = []
    for name in fit:
        v = parameter_value(p, name)
        h = rel_step * abs(v)
        plus, minus = (build({**p, name: v + s * h})[2] for s in (1.0, -1.0))
        perts.append(Perturbation(name, h, plus, minus, strain_reader(plus), strain_reader(minus)))
    sensors = _sensors(p, model)
    strains = np.zeros((len(pressures), len(columns[0])))
    jac = np.zeros(strains.shape + (len(fit),))
    contacts = np.zeros((len(pressures), len(columns[1])))
    loaded = np.flatnonzero(pressures > 0)

    def on_step(k, s):
        i = loaded[k]
        strains[i], contacts[i] = _readings(columns, sensors, s.x, nodal_gaps(model, contact, s.x) < 0.0)
        if perts:
            jac[i] = path_sensitivities(model, s, perts)

    x_pre = prestretched_tissue(_tissue_key(p))[3]
    guess = start_guess(model, mat, p, pressures[loaded[0]], limit=0.5 * p["distance"], state=vessel.start(model, x_pre))
    continuation(model, guess, "pressure", pressures[loaded], relax_iter=2000, max_iter=CONTINUUM_NEWTON_ITER,
                 on_step=on_step, tol=vessel.TISSUE_TOL)
    return {"strains": strains, "jacobian": jac, "contacts": contacts, "columns": columns[0]}


def lumped_identification(p: dict, meas, sensors_path: Path, out: Path, record: dict) -> dict:
    """Seed 001 Appendix 5 on the same readings, beside an identification: E_tiss (eq. 48)
    per pressure from the touching sensors and the free inflation of the same balloon
    (``free_inflation.csv``), and the wrinkle depth (eq. 49) when the run's
    ``observables.csv`` (its BAF) sits beside the sensors file; written to
    ``lumped_estimates.csv``.  Next to them: the identified dense layer's small-strain
    Young's modulus 3·2c and wrinkle depth 2·aspect."""
    import csv

    mat, free = build(p)[:2]
    loaded = meas.pressures[meas.loaded]
    free_rows = run_free(p, mat, free, loaded, out, False)
    baf = {}
    try:
        with open(sensors_path.parent / "observables.csv", newline="") as fh:
            baf = {round(float(r["pressure_Pa"]), 6): (float(r["baf"]) if r["baf"] else None) for r in csv.DictReader(fh)}
    except (OSError, KeyError, ValueError):
        pass
    rows = [{"pressure_Pa": float(pr), **dict(zip(meas.strain_columns, s)), **dict(zip(meas.contact_columns, c)),
             "baf": baf.get(round(float(pr), 6)), "min_contact_radius_m": None}
            for pr, s, c in zip(meas.pressures, meas.strains, meas.contacts)]
    if meas.pressures[0] > 0:  # lumped_estimates reads from the second row on
        rows.insert(0, {**rows[0], "pressure_Pa": 0.0})
    est = lumped_estimates(rows, free_rows, balloon_radius(p), p["thickness"], p["wrinkles"], mat.shear_modulus)
    table = est["table"]
    write_table(out / "lumped_estimates.csv", {k: [np.nan if e[k] is None else e[k] for e in table] for k in table[0]
                                               if k != "E_tiss_true_Pa"})
    fitted = record["parameters"]
    c = fitted["tissue_c"]["value"] if "tissue_c" in fitted else parameter_value(p, "tissue_c")
    aspect = fitted["aspect"]["value"] if "aspect" in fitted else p["aspect"]
    at = lambda target: min(table, key=lambda e: abs(e["pressure_Pa"] - target))  # noqa: E731
    return {"E_tiss_estimate_Pa_at": {f"{at(t)['pressure_Pa']:g}": at(t)["E_tiss_estimate_Pa"] for t in (435.0, 1800.0)},
            "identified_dense_young_modulus_Pa": 6.0 * c,
            "wrinkle_depth_estimate_m": est["wrinkle_depth_estimate_m"],
            "identified_wrinkle_depth_m": 2.0 * aspect,
            "note": "E_tiss (eq. 48) per pressure in lumped_estimates.csv; the wrinkle depth (eq. 49) needs the "
                    "run's BAF (observables.csv beside the sensors file)"}


class _FarEnough(Exception):
    pass


def run_direct(p: dict, loads: np.ndarray, deflection: float, out: Path) -> list[dict]:
    """The same pre-stretched tissue with the pressure on its lumen and no balloon (seed 001
    Fig. 7d's "direct tissue pressurisation"), on the same schedule until the tip has
    deflected as far as the balloon took it (``deflection``, m); ``direct_pressurisation.csv``."""
    tm, wall, _, x_pre = prestretched_tissue(_tissue_key(p))
    model = vessel.tissue_model(tm, wall, 1.0, p["bulk_modulus"])
    st = model.initial_state()
    st.x = x_pre.copy()
    st.volume = model.volume(st.x)
    rows = []
    writer = ObservablesCSV(out / "direct_pressurisation.csv")

    def on_step(k, s):
        m = tissue_measures(model, s.x, x_pre, copies(p), model.term("tissue").stresses(s.x))
        row = {"pressure_Pa": s.pressure, **m, "iterations": s.iterations}
        writer.write(row)
        rows.append(row)
        if m["tip_radial_deflection_m"] >= deflection:
            raise _FarEnough

    try:
        continuation(model, st, "pressure", loads, tol=vessel.TISSUE_TOL, on_step=on_step)
    except _FarEnough:
        pass
    finally:
        writer.close()
    return rows


def plot_dense_stress(path: Path, p: dict, rows: list[dict], direct: list[dict]) -> None:
    """Seed 001 Fig. 7d: the dense layer's largest σ1 against the tip's radial deflection
    over its pre-stretched radius, balloon-induced and by direct lumen pressure."""
    r_tip = float(prestretched_tissue(_tissue_key(p))[2][-1])
    curves = [{"x": [r["tip_radial_deflection_m"] / r_tip for r in rs],
               "y": [r["tissue_max_principal_stress_Pa"] / 1e3 for r in rs], "label": label}
              for rs, label in ((rows, f"balloon-induced (BTh {p['thickness'] * 1e6:g} µm)"),
                                (direct, "direct lumen pressurisation"))]
    plot_curves(path, "tip deflection / pre-stretched tip radius [-]", "dense-layer σ1 max [kPa]", curves,
                f"Dense-layer stress, {p['wrinkles']} wrinkles, {p['tissue_set']} tissue\n{cite('001', 'Fig. 7d')}")


def summarize(rows: list[dict], free_rows: list[dict]) -> dict:
    """Maxima of BAF and CCF and the pressures at which they occur (seed 001 Fig. 7)."""
    baf = np.array([np.nan if r["baf"] is None else r["baf"] for r in rows])
    ccf = np.array([r["ccf"] for r in rows])
    pres = np.array([r["pressure_Pa"] for r in rows])
    out = {"max_baf": None, "pressure_at_max_baf_Pa": None, "final_baf": None,
           "max_ccf": float(ccf.max()), "pressure_at_max_ccf_Pa": float(pres[int(np.argmax(ccf))]),
           "final_ccf": float(ccf[-1]), "max_penetration_m": float(max(r["max_penetration_m"] for r in rows)),
           "max_principal_strain": float(rows[-1]["max_principal_strain"])}
    if np.isfinite(baf).any():
        i = int(np.nanargmax(baf))
        out.update(max_baf=float(baf[i]), pressure_at_max_baf_Pa=float(pres[i]), final_baf=float(baf[-1]))
    if free_rows:
        out["free_max_pressure_error"] = float(max(abs(r["pressure_error"]) for r in free_rows))
    return out


def _figures(out: Path, p: dict, rows, free_rows, sections, model, lumen, maxima: dict) -> None:
    pk = [r["pressure_Pa"] / 1e3 for r in rows]
    label = f"BTh {p['thickness'] * 1e6:g} µm, {p['wrinkles']} wrinkles"
    plot_curves(out / "baf_ccf.png", "inflation pressure [kPa]", "BAF, CCF [-]",
                [{"x": pk, "y": [np.nan if r["baf"] is None else r["baf"] for r in rows], "label": "BAF " + label},
                 {"x": pk, "y": [r["ccf"] for r in rows], "label": "CCF " + label}],
                f"Balloon in a wrinkled lumen\n{cite('001', 'Fig. 5')}")
    if free_rows:
        plot_curves(out / "free_inflation.png", "hoop stretch [-]", "pressure [kPa]",
                    [{"x": [r["hoop_stretch"] for r in free_rows], "y": [r["pressure_Pa"] / 1e3 for r in free_rows],
                      "label": "warpballoon, free", "style": "points"},
                     {"x": [r["hoop_stretch"] for r in free_rows],
                      "y": [r["reference_pressure_Pa"] / 1e3 for r in free_rows], "label": "cylinder reference"}],
                    "Free inflation of the same balloon")
    if sections:
        render_sections(out / "cross_sections.png", sections, model, lumen, p)
    write_table(out / "maxima.csv", {k: [v] for k, v in maxima.items()})


def render_sections(path: Path, sections: dict, model: Model, lumen, p: dict) -> None:
    """Mid cross-sections coloured by the first principal Cauchy stress (seed 001 Fig. 6):
    the balloon, and the rigid lumen's curve or the deformed continuum tissue."""
    balloon = model.body()
    t = balloon.mesh.triangles
    in_ring = np.isin(t, balloon.mesh.node_sets["end_0"])
    edge_tri = np.flatnonzero(in_ring.sum(axis=1) == 2)
    edges = np.array([t[k][in_ring[k]] for k in edge_tri])
    continuum = p["tissue"] == "continuum"
    angle = solid.sector_angle(p["wrinkles"])
    panels = []
    for target, (pressure, x, sigma, tissue_sigma) in sorted(sections.items()):
        sec = {"pressure": pressure, "balloon": x[edges][:, :, :2], "balloon_sigma1": sigma[edge_tri]}
        if continuum:
            xt = x[model.body("tissue").nodes]
            sec.update(tissue=xt[lumen.quads][:, :, :2], tissue_sigma1=tissue_sigma, wall=xt[lumen.lumen][:, :2])
        else:
            th = np.linspace(0.0, angle, 361)
            sec["wall"] = lumen.curve(th)[:, :2]
        panels.append(sec)
    render_cross_sections(path, panels, angle, f"{p['tissue']} tissue, BTh {p['thickness'] * 1e6:g} µm, "
                                               f"{p['wrinkles']} wrinkles")


def sweep_report(out: Path, table: list[dict]) -> None:
    """Sweep figures: BAF and CCF against pressure for every thickness, one figure per
    lumen (seed 001 Fig. 5), and the maxima against thickness with their pressures (Fig. 7)."""
    import csv
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = []
    for r in table:
        folder = out / r["folder"]
        if r["status"] != "ok" or not (folder / "observables.csv").exists():
            continue
        params = json.loads((folder / "summary.json").read_text())["parameters"]
        with open(folder / "observables.csv") as fh:
            rows = list(csv.DictReader(fh))
        runs.append((params, rows, r))
    if not runs:
        return
    lumen_of = lambda prm: (prm["wrinkles"], prm["aspect"], tissue_label(prm))
    groups = {}
    for prm, rows, r in runs:
        groups.setdefault(lumen_of(prm), []).append((prm, rows, r))
    for (wrinkles, aspect, tissue), members in sorted(groups.items()):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=120)
        for prm, rows, _ in sorted(members, key=lambda m: m[0]["thickness"]):
            pk = [float(x["pressure_Pa"]) / 1e3 for x in rows]
            lab = f"BTh {prm['thickness'] * 1e6:g} µm"
            axes[0].plot(pk, [float(x["baf"]) if x["baf"] else np.nan for x in rows], "-", label=lab)
            axes[1].plot(pk, [float(x["ccf"]) for x in rows], "-", label=lab)
        for ax, name in zip(axes, ("BAF", "CCF")):
            ax.set_xlabel("inflation pressure [kPa]")
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"{wrinkles} wrinkles, aspectR {aspect * 1e3:g} mm, {tissue} tissue\n{cite('001', 'Fig. 5')}")
        fig.tight_layout()
        fig.savefig(out / f"fig5_{wrinkles}wrinkles_{tissue.replace(' ', '_')}.png")
        plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), dpi=120)
    colours = {}
    for (wrinkles, aspect, tissue), members in sorted(groups.items()):
        members = sorted(members, key=lambda m: m[0]["thickness"])
        th = [m[0]["thickness"] * 1e6 for m in members]
        colour = colours.setdefault(wrinkles, f"C{len(colours)}")
        style = {"rigid": "--", "compliant": "-"}.get(tissue.split()[0], ":")
        lab = f"{wrinkles} wrinkles, {tissue}"
        get = lambda key: [np.nan if m[2].get(key) in (None, "") else float(m[2][key]) for m in members]
        axes[0].plot(th, get("max_baf"), "o" + style, color=colour, label=lab)
        axes[1].plot(th, get("max_ccf"), "o" + style, color=colour, label=lab)
        axes[2].plot(th, np.array(get("pressure_at_max_baf_Pa")) / 1e3, "o" + style, color=colour,
                     label="BAF, " + lab)
        axes[2].plot(th, np.array(get("pressure_at_max_ccf_Pa")) / 1e3, "s" + style, color=colour, mfc="none",
                     label="CCF, " + lab)
    for ax, name in zip(axes, ("max BAF", "max CCF", "pressure at the maximum [kPa]")):
        ax.set_xlabel("balloon thickness [µm]")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Maxima of BAF and CCF against balloon thickness\n{cite('001', 'Fig. 7')}")
    fig.tight_layout()
    fig.savefig(out / "fig7_maxima.png")
    plt.close(fig)
    (out / "findings.md").write_text(findings(groups))
    compare_tissues(out, runs)


def tissue_label(prm: dict) -> str:
    """The tissue model of a run as the sweep figures name it ("rigid", "compliant sample1" …)."""
    tissue = prm.get("tissue", "rigid")
    return tissue if tissue == "rigid" else f"{tissue} {prm.get('tissue_set', 'average')}"


def _curves(rows, label: str, colour: str) -> list[dict]:
    pk = [float(x["pressure_Pa"]) / 1e3 for x in rows]
    return [{"x": pk, "y": [float(x["baf"]) if x["baf"] else np.nan for x in rows], "label": "BAF " + label,
             "color": colour},
            {"x": pk, "y": [float(x["ccf"]) for x in rows], "label": "CCF " + label, "color": colour,
             "linestyle": "--"}]


def compare_tissues(out: Path, runs: list) -> None:
    """Sweep figures across tissue models at equal lumen and thickness: rigid, lumped and
    continuum tissue (``fig_tissue_models.png``), and seed 001 Fig. 9, sample 1 against the
    average parameters with the relative differences of the maxima (``fig9_tissue_sets.png``,
    ``fig9_relative_differences.csv``)."""
    from warpballoon.plots import plot_panels

    by_case = {}
    for prm, rows, r in runs:
        by_case.setdefault((prm["wrinkles"], prm["aspect"], prm["thickness"]), []).append((prm, rows, r))
    models, sets, diffs = [], [], []
    for (wrinkles, aspect, th), members in sorted(by_case.items()):
        title = f"{wrinkles} wrinkles, BTh {th * 1e6:g} µm"
        kinds = {m[0].get("tissue", "rigid"): m for m in members
                 if m[0].get("tissue", "rigid") == "rigid" or m[0].get("tissue_set", "average") == "average"}
        if len(kinds) > 1:
            models.append({"title": title, "curves": [c for k, (name, (prm, rows, _)) in enumerate(sorted(kinds.items()))
                                                      for c in _curves(rows, name, f"C{k}")]})
        for tissue in ("compliant", "continuum"):
            pair = {m[0].get("tissue_set"): m for m in members if m[0].get("tissue") == tissue}
            if {"average", "sample1"} <= set(pair):
                sets.append({"title": f"{title}, {tissue}",
                             "curves": _curves(pair["average"][1], "average", "C0")
                             + _curves(pair["sample1"][1], "sample 1", "C3")})
                row = {"wrinkles": wrinkles, "thickness_m": th, "tissue": tissue}
                for key in ("max_baf", "max_ccf"):
                    a, b = (float(pair[s][2][key]) if pair[s][2].get(key) not in (None, "") else np.nan
                            for s in ("average", "sample1"))
                    row[f"{key}_average"], row[f"{key}_sample1"] = a, b
                    row[f"{key}_relative_difference"] = (b - a) / a if a else np.nan
                diffs.append(row)
    if models:
        plot_panels(out / "fig_tissue_models.png", models, "inflation pressure [kPa]", "BAF, CCF [-]",
                    "Rigid, lumped (compliant) and continuum tissue, average parameters")
    if sets:
        plot_panels(out / "fig9_tissue_sets.png", sets, "inflation pressure [kPa]", "BAF, CCF [-]",
                    f"Sample 1 against the average tissue parameters\n{cite('001', 'Fig. 9')}")
        import csv

        with open(out / "fig9_relative_differences.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(diffs[0]))
            w.writeheader()
            w.writerows(diffs)


def findings(groups: dict) -> str:
    """The paper's semi-quantitative findings (section 4.1) checked on every lumen of a sweep:
    the BAF peak below 2 kPa and its return towards 1, thinner balloons peaking higher (with
    the exponent n of a least-squares fit of max BAF − 1 ∝ BThⁿ; the paper suggests a cubic
    dependence), full contact, and whether CCF falls after its maximum for the thinnest
    balloon (final CCF over max CCF)."""
    lines = ["# Seed 001 findings on this sweep", "",
             "| lumen | max BAF below 2 kPa | BAF falls back (final − 1 < ½ (max − 1)) | thinner → higher max BAF "
             "| fitted n, max BAF − 1 ∝ BThⁿ | full contact (max CCF ≥ 0.99) | thinnest: final CCF / max CCF |",
             "|---|---|---|---|---|---|---|"]
    for (wrinkles, aspect, tissue), members in sorted(groups.items()):
        # one run per thickness (a grid over tissue_set repeats the rigid lumen, which ignores it)
        members = list({m[0]["thickness"]: m for m in sorted(members, key=lambda m: m[0]["thickness"])}.values())
        res = [m[2] for m in members]
        num = lambda r, k: float(r[k]) if r.get(k) not in (None, "") else np.nan
        low = all(num(r, "pressure_at_max_baf_Pa") < 2000 for r in res)
        back = all(num(r, "final_baf") - 1 < 0.5 * (num(r, "max_baf") - 1) for r in res)
        peaks = [num(r, "max_baf") for r in res]
        thinner = all(a > b for a, b in zip(peaks, peaks[1:]))
        th = np.array([m[0]["thickness"] for m in members])
        excess = np.array(peaks) - 1.0
        ok = np.isfinite(excess) & (excess > 0)
        n_fit = f"{np.polyfit(np.log(th[ok]), np.log(excess[ok]), 1)[0]:.2f}" if ok.sum() >= 2 else "–"
        full = [f"{m[0]['thickness'] * 1e6:g} µm" for m, r in zip(members, res) if num(r, "max_ccf") >= 0.99]
        top = num(res[0], "max_ccf")
        fall = num(res[0], "final_ccf") / top if top else np.nan
        yes = lambda v: "yes" if v else "no"
        lines.append(f"| {wrinkles} wrinkles, aspectR {aspect * 1e3:g} mm, {tissue} | {yes(low)} | {yes(back)} | "
                     f"{yes(thinner)} ({', '.join(f'{v:.4f}' for v in peaks)}) | {n_fit} | "
                     f"{', '.join(full) or 'none'} | {fall:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
