"""Seed 001's study of a balloon catheter in a wrinkled lumen (docs/seed001.md), from the
parameters of the scene ``catheter_wrinkled_lumen``: what they mean to the library's parts
(the sector, the balloon's radius, the pre-stretched tissue, the free inflation), the
continuum tissue's direct pressurisation, the run's figures and report, the hooks of
``warpballoon identify`` and the sweep report with the paper's findings.  SI units: m, Pa.

The functions that need the scene's model take its ``build(p, tissue=None)`` as their
first argument (a study does not import a scene; the scene binds it; ``tissue`` is a
pre-stretched sector to use instead of ``prestretched(p)``).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .. import observables as obs
from .. import solid, vessel
from ..io import ObservablesCSV, Recorder, VTUSeries, write_table
from ..linalg import make_solver
from ..materials import tissue_layers
from ..model import Model
from ..node_segment import CURVES
from ..papers import cite
from ..plots import plot_curves, plot_panels, render_cross_sections
from ..reference import cylinder_hoop_stretch, cylinder_pressure
from ..protocol import DataColumns
from ..scene import BadInput, one_of, require
from ..sensing import StrainSensors, contact_measures, lumped_estimates, nodal_contact, nodal_gaps, tissue_measures
from ..sensitivity import Perturbation, path_sensitivities
from ..solvers.loadstep import StepFailed, continuation
from .plan import Claim, Sweep

QUARTER = 4.0  # the free inflation models a quarter of the tube
TISSUE_CONSTANTS = ("tissue_c", "tissue_k1", "tissue_k2")
# Newton iterations before FIRE takes over in the two-body runs: contact nodes entering and
# leaving the lumen's segments take Newton 70–120 iterations at 50–100 Pa steps, still 3–5×
# cheaper than the FIRE relaxation the default 60 would hand them to
CONTINUUM_NEWTON_ITER = 150


# ---- the scene's parameters as the library's arguments -------------------------------------
def tissue_wall(p: dict):
    """The HGO layers that ``tissue_set``, ``tissue_c``, ``tissue_k1`` and ``tissue_k2`` name
    (:func:`warpballoon.materials.tissue_layers`)."""
    return tissue_layers(p["tissue_set"], *(p[k] for k in TISSUE_CONSTANTS))


def copies(p: dict) -> float:
    """How many modelled segments make the whole circumference."""
    return 2.0 * max(p["wrinkles"], 2)


def sector_elements(p: dict) -> int:
    """Balloon (and tissue) elements around the half-wrinkle sector: the quarter's density."""
    return max(4, int(round(p["n_theta"] * solid.sector_angle(p["wrinkles"]) / (0.5 * np.pi))))


def prestretched(p: dict, near: vessel.PrestretchedTissue | None = None) -> vessel.PrestretchedTissue:
    """The run's tissue sector after the axial pre-stretch, from :data:`warpballoon.vessel.PRESTRETCHED`
    (``near``: started from that sector, uncached; see :class:`warpballoon.vessel.PrestretchCache`)."""
    return vessel.PRESTRETCHED.get(p["mean_radius"], p["aspect"], p["wrinkles"], p["dense_thickness"],
                                   p["outer_radius"], sector_elements(p), p["tissue_dense_elements"],
                                   p["tissue_loose_elements"], tissue_wall(p), p["axial_stretch"], p["bulk_modulus"],
                                   near)


def balloon_radius(p: dict, tissue: vessel.PrestretchedTissue | None = None) -> float:
    """Reference mid-surface radius of the balloon (m): ``distance`` inside the innermost
    lumen point, which for continuum tissue is that of the pre-stretched lumen (and with
    ``contact_offset`` the outer face is ``distance`` inside, the mid-surface half the
    thickness more; ``tissue``: that pre-stretched sector, default :func:`prestretched`)."""
    if p["tissue"] == "continuum":
        face = 0.5 * p["thickness"] if p["contact_offset"] else 0.0
        return float((tissue or prestretched(p)).lumen_radii.min()) - p["distance"] - face
    return p["mean_radius"] - p["aspect"] - p["distance"]


def start_guess(model: Model, mat, p: dict, first_pressure: float, limit: float = np.inf, state=None):
    """The undeformed state (or ``state``) with the balloon's nodes moved out radially to
    the free cylinder's stretch at the first pressure (Pa; at most by ``limit``, m): a
    stress-free tube has no stiffness against inextensional ovalisation, and a
    hoop-stretched guess has."""
    st = state.copy() if state is not None else model.initial_state()
    r0 = balloon_radius(p)
    lam = cylinder_hoop_stretch(mat, r0, p["thickness"], first_pressure)
    lam = min(lam, 1.0 + limit / r0)
    st.x[model.body().nodes, :2] *= lam
    return st


def run_free(p: dict, mat, free: Model, loads: np.ndarray, out: Path, progress: bool,
             desc: str = "free inflation") -> list[dict]:
    """The free inflation of the same balloon on the pressure schedule ``loads`` (Pa)
    against the cylinder reference (``free_inflation.csv``, the progress bar ``desc``)."""
    r0, ring = balloon_radius(p), free.mesh.node_sets["end_0"]

    def measure(k, s):
        lam = obs.mean_radial_position(free, s) / r0
        ref = float(cylinder_pressure(mat, r0, p["thickness"], lam))
        return {"pressure_Pa": s.pressure, "perimeter_m": QUARTER * obs.cross_section_perimeter(s.x, ring),
                "hoop_stretch": lam, "reference_pressure_Pa": ref, "pressure_error": s.pressure / ref - 1.0,
                "iterations": s.iterations}

    with Recorder(out / "free_inflation.csv", free, measure, total=len(loads), desc=desc, progress=progress) as rec:
        continuation(free, start_guess(free, mat, p, loads[0]), "pressure", loads, on_step=rec)
    return rec.rows


def balloon_sensors(p: dict, model: Model) -> StrainSensors:
    """The run's virtual strain sensors on the balloon of ``model``."""
    return StrainSensors.on_balloon(model, p["sensor_angles"], p["sensor_width"],
                                    np.degrees(solid.sector_angle(p["wrinkles"])))


class LumenSteps:
    """The record of the balloon's inflation in the lumen (the scene's ``build``: ``model``,
    ``contact``, ``lumen``, ``allowed`` penetration in m), called as ``steps(k, state)``
    with k = 0 for the first state: per step a row of ``observables.csv``
    (:func:`~warpballoon.sensing.contact_measures`, with continuum tissue
    :func:`~warpballoon.sensing.tissue_measures`) and of ``sensors.csv``, with ``vtu`` the
    frames of ``vtu/`` and ``vtu_tissue/``, and the first states at or past the ``render_at``
    pressures (:attr:`sections`, for :func:`figures`).  :attr:`rows` holds every step's row
    with its sensor readings.  As a context manager it closes its files also when the run
    fails: every step recorded is on disk."""

    def __init__(self, p: dict, model: Model, contact, lumen, allowed, out: Path, total: int, desc: str,
                 progress: bool):
        self.model, self.contact, self.allowed = model, contact, allowed
        self.continuum = p["tissue"] == "continuum"
        self.x_pre = prestretched(p).x if self.continuum else None
        self.ring, self.n_copies = model.body().mesh.node_sets["end_0"], copies(p)
        self.render_at = sorted(p["render_at"])
        self.rec = Recorder(out / "observables.csv", model, vtu=out / "vtu" if p["vtu"] else None, total=total,
                            desc=desc, progress=progress)
        self.tissue_vtu = VTUSeries(out / "vtu_tissue", lumen.quads, "quad") if p["vtu"] and self.continuum else None
        self.sensors, self.sensor_csv = balloon_sensors(p, model), ObservablesCSV(out / "sensors.csv")
        self.rows, self.sections = [], {}

    def __call__(self, k: int, s) -> None:
        model = self.model
        gap, level, pressure = nodal_contact(model, self.contact, s)
        xt = s.x[model.body("tissue").nodes] if self.continuum else None
        tissue = model.term("tissue").stresses(xt) if self.continuum else None
        extra = tissue_measures(model, s.x, self.x_pre, self.n_copies, tissue) if self.continuum else {}
        row = {"step": k, **contact_measures(model, s, self.ring, gap, self.n_copies, level), **extra,
               "allowed_penetration_m": self.allowed, "contact_tolerance_m": self.contact.tolerance,
               "iterations": s.iterations, "contact_passes": s.extra.get("contact_passes", 0),
               "fire_fallbacks": s.extra.get("fire_fallbacks", 0),
               "predictor_discarded": s.extra.get("predictor_discarded", 0)}
        reading = self.sensors.read(s.x, level > 0.0, pressure)
        self.sensor_csv.write({"step": k, "pressure_Pa": s.pressure, **reading})
        self.rec.write(row, s, {"contact_pressure_Pa": pressure[model.body().nodes]})
        self.rows.append({**row, **reading})
        if self.tissue_vtu is not None:
            self.tissue_vtu.write(float(k), xt, {"displacement_from_prestretch_m": xt - self.x_pre},
                                  {"sigma1_Pa": tissue["sigma1"], "von_mises_Pa": tissue["von_mises"],
                                   "fibre_stretch": tissue["fibre_stretch"], "layer": tissue["layer"]})
        for pr in self.render_at:
            if pr not in self.sections and s.pressure >= pr - 1e-9:
                self.sections[pr] = (s.pressure, s.x.copy(), obs.cauchy_stresses(model, s)[:, 0],
                                     tissue["sigma1"] if self.continuum else None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.rec.close()
        self.sensor_csv.close()


# ---- continuum tissue: its summary and the direct pressurisation (Fig. 7d) ----------------
class _FarEnough(Exception):
    pass


def run_direct(p: dict, loads: np.ndarray, deflection: float, out: Path) -> list[dict]:
    """The same pre-stretched tissue with the pressure on its lumen and no balloon (seed 001
    Fig. 7d's "direct tissue pressurisation"), on the same schedule (Pa) until the tip has
    deflected as far as the balloon took it (``deflection``, m); ``direct_pressurisation.csv``."""
    tissue = prestretched(p)
    model = vessel.tissue_model(tissue.mesh, tissue.wall, 1.0, p["bulk_modulus"])
    st = model.initial_state()
    st.x = tissue.x.copy()
    st.volume = model.volume(st.x)

    def on_step(k, s):
        m = tissue_measures(model, s.x, tissue.x, copies(p), model.term("tissue").stresses(s.x))
        rec.write({"pressure_Pa": s.pressure, **m, "iterations": s.iterations}, s)
        if m["tip_radial_deflection_m"] >= deflection:
            raise _FarEnough

    with Recorder(out / "direct_pressurisation.csv", model, progress=False) as rec:
        try:
            continuation(model, st, "pressure", loads, tol=vessel.TISSUE_TOL, on_step=on_step)
        except _FarEnough:
            pass
    return rec.rows


def continuum_results(p: dict, loads: np.ndarray, rows: list[dict], model: Model, contact, out: Path) -> dict:
    """The continuum tissue's part of a run's summary after its balloon run (``rows``), and
    its secondary run, the direct pressurisation (:func:`run_direct`), drawn beside the
    balloon's in ``fig7d_dense_stress.png``.  That run's failure is recorded
    (``direct_pressurisation_error``); the main run's results stay."""
    summary, direct = {}, []
    try:
        direct = run_direct(p, loads, max(r["tip_radial_deflection_m"] for r in rows), out)
    except (StepFailed, ValueError) as exc:
        summary["direct_pressurisation_error"] = f"{type(exc).__name__}: {exc}"
    radii = prestretched(p).lumen_radii
    summary.update({"lumen_prestretched_radius_m": float(radii.min()),
                    "lumen_prestretched_max_radius_m": float(radii.max()),
                    "unknowns": int(model.bc.reduced_basis().shape[1]),
                    "contact_time_s": contact.time_s,
                    "max_tissue_J_error": float(max(r["tissue_max_J_error"] for r in rows)),
                    "max_tissue_principal_stress_Pa": float(max(r["tissue_max_principal_stress_Pa"] for r in rows)),
                    "max_tissue_mean_principal_stress_Pa": float(max(r["tissue_mean_principal_stress_Pa"]
                                                                     for r in rows))})
    curves = [{"x": [r["tip_radial_deflection_m"] / float(radii[-1]) for r in rs],
               "y": [r["tissue_max_principal_stress_Pa"] / 1e3 for r in rs], "label": label}
              for rs, label in ((rows, f"balloon-induced (BTh {p['thickness'] * 1e6:g} µm)"),
                                (direct, "direct lumen pressurisation"))]
    plot_curves(out / "fig7d_dense_stress.png", "tip deflection / pre-stretched tip radius [-]",
                "dense-layer σ1 max [kPa]", curves,
                f"Dense-layer stress, {p['wrinkles']} wrinkles, {p['tissue_set']} tissue\n{cite('001', 'Fig. 7d')}")
    return summary


# ---- a run's figures, estimates and report ----------------------------------------------
def figures(out: Path, p: dict, rows: list[dict], free_rows: list[dict], sections: dict, model: Model,
            lumen) -> None:
    """BAF and CCF against pressure (``baf_ccf.png``, seed 001 Fig. 5), the free inflation
    against its reference (``free_inflation.png``) and the mid cross-sections at the
    ``sections`` {target: (pressure, x, balloon σ1, tissue σ1 or None)} coloured by the first
    principal Cauchy stress (``cross_sections.png``, Fig. 6): the balloon, and the rigid
    lumen's curve (``lumen`` a collider) or the deformed continuum tissue (a tissue mesh)."""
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
    if not sections:
        return
    t = model.body().mesh.triangles
    in_ring = np.isin(t, model.body().mesh.node_sets["end_0"])
    edge_tri = np.flatnonzero(in_ring.sum(axis=1) == 2)
    edges = np.array([t[k][in_ring[k]] for k in edge_tri])
    angle = solid.sector_angle(p["wrinkles"])
    panels = []
    for target, (pressure, x, sigma, tissue_sigma) in sorted(sections.items()):
        sec = {"pressure": pressure, "balloon": x[edges][:, :, :2], "balloon_sigma1": sigma[edge_tri]}
        if p["tissue"] == "continuum":
            xt = x[model.body("tissue").nodes]
            sec.update(tissue=xt[lumen.quads][:, :, :2], tissue_sigma1=tissue_sigma, wall=xt[lumen.lumen][:, :2])
        else:
            sec["wall"] = lumen.curve(np.linspace(0.0, angle, 361))[:, :2]
        panels.append(sec)
    render_cross_sections(out / "cross_sections.png", panels, angle,
                          f"{p['tissue']} tissue, BTh {p['thickness'] * 1e6:g} µm, {p['wrinkles']} wrinkles")


def estimates(p: dict, rows: list[dict], free_rows: list[dict], mat, contact, out: Path) -> dict:
    """Seed 001 Appendix 5 from a run's sensor readings (``rows``, :class:`LumenSteps`) and
    its free inflation, beside the lumped wall's true modulus (none for continuum tissue,
    which has no single wall law) in ``lumped_estimates.csv``; returns the wrinkle-depth
    estimate (eq. 49) and the true depth 2·aspect (m) for the summary."""
    wall = None if p["tissue"] == "continuum" else vessel.wall_modulus(contact.wall, p["mean_radius"],
                                                                      p["mean_radius"] - p["aspect"])
    est = lumped_estimates(rows, free_rows, balloon_radius(p), p["thickness"], p["wrinkles"], mat.shear_modulus, wall)
    write_estimates(out / "lumped_estimates.csv", est["table"])
    return {**wrinkle_depth(est["wrinkle_depth_estimate_m"], p), "wrinkle_depth_true_m": 2.0 * p["aspect"]}


def wrinkle_depth(depth: float | None, p: dict) -> dict:
    """The eq. 49 wrinkle depth (m), withheld (None, with the reason under
    ``wrinkle_depth_estimate_note``) where it is deeper than the lumen's radius: a thin
    plate's small-deflection law gives hundreds of metres for a 0.5 µm membrane, which has
    no bending stiffness to make it a plate."""
    if depth is None or depth <= p["mean_radius"]:
        return {"wrinkle_depth_estimate_m": depth}
    return {"wrinkle_depth_estimate_m": None,
            "wrinkle_depth_estimate_note": f"eq. 49 (a thin plate, CF = 1) gives {depth:.3g} m, deeper than the "
                                           f"lumen's radius {p['mean_radius']:.3g} m: the plate law does not describe "
                                           f"a {p['thickness'] * 1e6:g} µm balloon; withheld"}


def write_estimates(path: Path, table: list[dict], drop=()) -> None:
    """The lumped estimates' table (:func:`warpballoon.sensing.lumped_estimates`) as a CSV
    file, empty values as nan, without the columns ``drop``."""
    write_table(path, {k: [np.nan if e[k] is None else e[k] for e in table] for k in table[0] if k not in drop})


def report_lines(summary: dict) -> list[str]:
    """The run's result in a few lines, from its summary."""
    lines = [f"max BAF {summary['max_baf']:.4f} at {summary['pressure_at_max_baf_Pa']:.0f} Pa, "
             f"max CCF {summary['max_ccf']:.3f} at {summary['pressure_at_max_ccf_Pa']:.0f} Pa, "
             f"final BAF {summary['final_baf']:.4f}, CCF {summary['final_ccf']:.3f}",
             f"{summary['steps']} steps, {summary['iterations']} solver iterations (Newton and FIRE), "
             f"{summary['wall_time_lumen_s']:.1f} s in the lumen, {summary['wall_time_free_s']:.1f} s free"]
    if "free_max_pressure_error" in summary:
        lines.append(f"free inflation vs cylinder reference: largest pressure error "
                     f"{100 * summary['free_max_pressure_error']:.3f} %")
    if "wrinkle_depth_estimate_note" in summary:
        lines.append("wrinkle depth: " + summary["wrinkle_depth_estimate_note"])
    return lines


# ---- identification (warpballoon identify) -------------------------------------------------
# continuous parameters the sensor read-out can be differentiated in (warpballoon.identify),
# each with its physical range (lower, upper; the upper may depend on the others)
FIT_PARAMETERS = {
    "tissue_c": lambda p: (0.0, np.inf), "tissue_k1": lambda p: (0.0, np.inf),
    "tissue_k2": lambda p: (0.0, np.inf), "thickness": lambda p: (0.0, np.inf),
    "aspect": lambda p: (0.0, min(p["dense_thickness"], p["mean_radius"] - p["distance"])),
    "mean_radius": lambda p: (p["aspect"] + p["distance"], p["outer_radius"] - p["aspect"] - p["dense_thickness"]),
}


def check_continuum(p: dict, max_axial_stretch: float) -> None:
    """The continuum tissue's parameters (``tissue=continuum``), before anything runs:
    ValueError naming the parameter, its value and what is allowed."""
    require(0 < p["axial_stretch"] <= max_axial_stretch, f"axial_stretch must be positive and at most "
             f"{max_axial_stretch:g} (the tissue parameters were fitted near 1.3), got {p['axial_stretch']}")
    one_of(p, "lumen_curve", CURVES)
    require(p["dense_thickness"] > 0 and p["bulk_modulus"] > 0,
             "dense_thickness and bulk_modulus must be positive")
    edge = p["mean_radius"] + p["aspect"] + p["dense_thickness"]
    require(p["outer_radius"] > edge,
             f"outer_radius {p['outer_radius']} m lies inside the dense layer (its outer edge reaches {edge} m)")
    require(not p["aspect"] >= p["dense_thickness"], f"aspect {p['aspect']} m exceeds the dense layer "
             f"({p['dense_thickness']} m): the folds would reach through it (the lumen r(θ) > 0 is a polar curve "
             f"and cannot cross itself while aspect < mean_radius - distance)")
    for key in ("tissue_dense_elements", "tissue_loose_elements"):
        require(not int(p[key]) < 1, f"{key} must be >= 1, got {p[key]}")
    loose = p["outer_radius"] - (p["mean_radius"] + p["dense_thickness"])
    require(not loose <= p["dense_thickness"] / p["tissue_dense_elements"],
             f"the loose layer ({loose:.3g} m from the mean dense edge to outer_radius) is thinner than one "
             f"dense-layer element: move outer_radius out")


def check_identification(p: dict) -> None:
    """What an identification needs beyond the scene's check: the sensitivities exist for
    continuum tissue (a rigid lumen has no tissue to identify, and the lumped wall's
    tabulated law is not differentiated), with penalty contact (the multipliers of
    contact=augmented are a history whose sensitivity is not carried)."""
    if p["tissue"] != "continuum":
        raise ValueError(f"identification needs tissue=continuum (got tissue={p['tissue']}): add --set tissue=continuum")
    if p["contact"] != "penalty" or p["contact_offset"]:
        raise ValueError(f"identification needs contact=penalty and no contact_offset (got contact={p['contact']}, "
                         f"contact_offset={p['contact_offset']}): its sensitivities do not follow the multipliers of "
                         f"exact contact or the lagged offsets yet")


def parameter_value(p: dict, name: str) -> float:
    """The value a run uses for ``name`` (a tissue constant left at 0 reads its set's)."""
    if name in TISSUE_CONSTANTS and not p[name] > 0:
        return float(getattr(tissue_wall(p).dense, name.split("_")[1]))
    return float(p[name])


def sensor_columns(p: dict) -> tuple[list[str], list[str]]:
    """The strain columns and the contact columns of ``sensors.csv`` for parameters ``p``."""
    strains = ["perimeter_strain"] + [f"sensor_{a:g}deg_strain" for a in p["sensor_angles"]]
    return strains, [f"sensor_{a:g}deg_contact" for a in p["sensor_angles"]]


def data_columns(p: dict) -> DataColumns:
    """What ``identify`` reads from a ``sensors.csv``: the strains against the pressure (each
    step's pressure is a load step of the fit's runs), the contact flags reported beside
    them; the sensors' contact pressures may be there and are not read."""
    strains, contacts = sensor_columns(p)
    return DataColumns("pressure_Pa", tuple(strains), reported=tuple(contacts),
                       ignored_endings=("_contact_pressure_Pa",), noise="absolute", scale="unit")


def data_parameters(p: dict, sets: list[str], meas) -> list[str]:
    """The model's ``max_pressure`` is the data's last pressure (it sets the contact
    penalty); a different ``--set max_pressure`` is refused."""
    last = float(meas.abscissa[-1])
    if any(s.partition("=")[0].strip() == "max_pressure" for s in sets) and p["max_pressure"] != last:
        raise BadInput(f"--set max_pressure={p['max_pressure']:g} differs from the sensors file's last pressure "
                       f"{last:g} Pa, which is the model's max_pressure (it sets the contact penalty): leave it out")
    return [f"max_pressure={last!r}"]


def simulate_data(build, p: dict, meas, fit=()) -> dict:
    """The sensor strains at the data's pressures and their path derivatives
    (:func:`simulate_sensors`), as ``identify`` takes them."""
    r = simulate_sensors(build, p, meas.abscissa, fit)
    return {"values": r["strains"], "jacobian": r["jacobian"]}


def simulate_sensors(build, p: dict, pressures, fit=(), rel_step: float = 1e-4) -> dict:
    """The continuum run's sensor strains at ``pressures`` (Pa, increasing; rows at 0 Pa
    read the reference, 0) and their derivatives in the ``fit`` parameters
    (:data:`FIT_PARAMETERS`) along the equilibrium path (:mod:`warpballoon.sensitivity`,
    each parameter's explicit dependence by rebuilding the scene (``build``) at
    θ(1 ± ``rel_step``), the balloon's radius and the tissue's pre-stretch included).

    Returns {"strains": (S, m), "jacobian": (S, m, k) per parameter unit, "contacts":
    (S, c) 0/1, "columns": the strain column names}.  Raises StepFailed (or ValueError past a
    pressure maximum) when a step does not converge."""
    check_identification(p)
    pressures = np.asarray(pressures, float)
    mat, free, model, contact, _, _ = build(p)
    built = [free, model]  # closed at the end: a fit builds four more per parameter for every forward run
    columns = sensor_columns(p)
    no_touch = np.zeros(model.n_nodes, bool)

    def strain_reader(m: Model):
        sensors = balloon_sensors(p, m)
        return lambda x: sensors.read_columns(columns, x, no_touch)[0]

    perts, own = [], prestretched(p)
    for name in fit:
        v = parameter_value(p, name)
        h = rel_step * abs(v)
        # each perturbed tissue pre-stretched from this run's own: a few iterations, not the ramp
        (_, f_plus, plus, *_), (_, f_minus, minus, *_) = (
            build(q, prestretched(q, near=own)) for q in ({**p, name: v + s * h} for s in (1.0, -1.0)))
        built += [f_plus, plus, f_minus, minus]
        perts.append(Perturbation(name, h, plus, minus, strain_reader(plus), strain_reader(minus)))
    sensors = balloon_sensors(p, model)
    strains = np.zeros((len(pressures), len(columns[0])))
    jac = np.zeros(strains.shape + (len(fit),))
    contacts = np.zeros((len(pressures), len(columns[1])))
    loaded = np.flatnonzero(pressures > 0)

    def on_step(k, s):
        i = loaded[k]
        strains[i], contacts[i] = sensors.read_columns(columns, s.x, nodal_gaps(model, contact, s.x) < 0.0)
        if perts:
            jac[i] = path_sensitivities(model, s, perts, solver)

    guess = start_guess(model, mat, p, pressures[loaded[0]], limit=0.5 * p["distance"],
                        state=vessel.start(model, own.x))
    solver = make_solver() if perts else None  # one for the run: its symbolic analysis serves every step
    try:
        # the data's pressures are further apart than the scene's steps: the tissue's bulk
        # penalty is continued where Newton is slow at full κ
        continuation(model, guess, "pressure", pressures[loaded], relax_iter=2000, max_iter=CONTINUUM_NEWTON_ITER,
                     on_step=on_step, tol=vessel.TISSUE_TOL, bulk_continuation=True)
    finally:
        for m in built:
            m.close()
        if solver is not None:
            solver.close()
    return {"strains": strains, "jacobian": jac, "contacts": contacts, "columns": columns[0]}


def lumped_identification(build, p: dict, meas, sensors_path: Path, out: Path, record: dict) -> dict:
    """Seed 001 Appendix 5 on the same readings, beside an identification: E_tiss (eq. 48)
    per pressure from the touching sensors and the free inflation of the same balloon
    (the scene's ``build``; ``free_inflation.csv``), and the wrinkle depth (eq. 49) when the
    run's ``observables.csv`` (its BAF) sits beside the sensors file; written to
    ``lumped_estimates.csv``.  Next to them: the identified dense layer's small-strain
    Young's modulus 3·2c (Pa) and wrinkle depth 2·aspect (m)."""
    mat, free = build(p)[:2]
    loaded = meas.abscissa[meas.loaded]
    free_rows = run_free(p, mat, free, loaded, out, False)
    baf = {}
    try:
        with open(sensors_path.parent / "observables.csv", newline="") as fh:
            baf = {round(float(r["pressure_Pa"]), 6): (float(r["baf"]) if r["baf"] else None) for r in csv.DictReader(fh)}
    except (OSError, KeyError, ValueError):
        pass
    rows = [{"pressure_Pa": float(pr), **dict(zip(meas.columns, s)), **dict(zip(meas.reported_columns, c)),
             "baf": baf.get(round(float(pr), 6)), "min_contact_radius_m": None}
            for pr, s, c in zip(meas.abscissa, meas.values, meas.reported)]
    if meas.abscissa[0] > 0:  # lumped_estimates reads from the second row on
        rows.insert(0, {**rows[0], "pressure_Pa": 0.0})
    est = lumped_estimates(rows, free_rows, balloon_radius(p), p["thickness"], p["wrinkles"], mat.shear_modulus)
    table = est["table"]
    write_estimates(out / "lumped_estimates.csv", table, drop=("E_tiss_true_Pa",))
    fitted = record["parameters"]
    c = fitted["tissue_c"]["value"] if "tissue_c" in fitted else parameter_value(p, "tissue_c")
    aspect = fitted["aspect"]["value"] if "aspect" in fitted else p["aspect"]
    at = lambda target: min(table, key=lambda e: abs(e["pressure_Pa"] - target))  # noqa: E731
    return {"E_tiss_estimate_Pa_at": {f"{at(t)['pressure_Pa']:g}": at(t)["E_tiss_estimate_Pa"] for t in (435.0, 1800.0)},
            "identified_dense_young_modulus_Pa": 6.0 * c,
            **wrinkle_depth(est["wrinkle_depth_estimate_m"], p),
            "identified_wrinkle_depth_m": 2.0 * aspect,
            "note": "E_tiss (eq. 48) per pressure in lumped_estimates.csv; the wrinkle depth (eq. 49) needs the "
                    "run's BAF (observables.csv beside the sensors file)"}


# ---- sweeps: the paper's figures across runs and its findings -----------------------------
def _number(row: dict, key: str) -> float:
    """A cell of a sweep's table as a float (nan where empty or missing)."""
    return float(row[key]) if row.get(key) not in (None, "") else np.nan


def _series(rows: list[dict], key: str) -> list[float]:
    """A column of a run's ``observables.csv`` rows as floats (nan where empty)."""
    return [float(x[key]) if x[key] else np.nan for x in rows]


def _pressures_kpa(rows: list[dict]) -> list[float]:
    return [float(x["pressure_Pa"]) / 1e3 for x in rows]


def sweep_report(out: Path, table: list[dict]) -> None:
    """Sweep figures: BAF and CCF against pressure for every thickness, one figure per
    lumen (seed 001 Fig. 5), the maxima against thickness with their pressures (Fig. 7),
    the findings (``findings.md``, :func:`findings`) and the tissue models compared
    (:func:`compare_tissues`)."""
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
    groups = {}
    for prm, rows, r in runs:
        groups.setdefault((prm["wrinkles"], prm["aspect"], tissue_label(prm)), []).append((prm, rows, r))
    maxima, colours = [[], [], []], {}
    for (wrinkles, aspect, tissue), members in sorted(groups.items()):
        members = sorted(members, key=lambda m: m[0]["thickness"])
        panels = [{"ylabel": name, "curves": [{"x": _pressures_kpa(rows), "y": _series(rows, key),
                                               "label": f"BTh {prm['thickness'] * 1e6:g} µm"}
                                              for prm, rows, _ in members]}
                  for name, key in (("BAF", "baf"), ("CCF", "ccf"))]
        plot_panels(out / f"fig5_{wrinkles}wrinkles_{tissue.replace(' ', '_')}.png", panels,
                    "inflation pressure [kPa]", "", f"{wrinkles} wrinkles, aspectR {aspect * 1e3:g} mm, {tissue} "
                                                    f"tissue\n{cite('001', 'Fig. 5')}")
        th = [m[0]["thickness"] * 1e6 for m in members]
        style = {"color": colours.setdefault(wrinkles, f"C{len(colours)}"), "marker": "o",
                 "linestyle": {"rigid": "--", "compliant": "-"}.get(tissue.split()[0], ":")}
        lab = f"{wrinkles} wrinkles, {tissue}"
        get = lambda key: [_number(m[2], key) for m in members]  # noqa: E731
        maxima[0].append({"x": th, "y": get("max_baf"), "label": lab, **style})
        maxima[1].append({"x": th, "y": get("max_ccf"), "label": lab, **style})
        maxima[2] += [{"x": th, "y": np.array(get("pressure_at_max_baf_Pa")) / 1e3, "label": "BAF, " + lab, **style},
                      {"x": th, "y": np.array(get("pressure_at_max_ccf_Pa")) / 1e3, "label": "CCF, " + lab,
                       **style, "marker": "s", "mfc": "none"}]
    plot_panels(out / "fig7_maxima.png",
                [{"ylabel": name, "curves": curves}
                 for name, curves in zip(("max BAF", "max CCF", "pressure at the maximum [kPa]"), maxima)],
                "balloon thickness [µm]", "",
                f"Maxima of BAF and CCF against balloon thickness\n{cite('001', 'Fig. 7')}")
    (out / "findings.md").write_text(findings(groups))
    compare_tissues(out, runs)


def tissue_label(prm: dict) -> str:
    """The tissue model of a run as the sweep figures name it ("rigid", "compliant sample1" …)."""
    tissue = prm.get("tissue", "rigid")
    return tissue if tissue == "rigid" else f"{tissue} {prm.get('tissue_set', 'average')}"


def _curves(rows, label: str, colour: str) -> list[dict]:
    pk = _pressures_kpa(rows)
    return [{"x": pk, "y": _series(rows, "baf"), "label": "BAF " + label, "color": colour},
            {"x": pk, "y": _series(rows, "ccf"), "label": "CCF " + label, "color": colour, "linestyle": "--"}]


def compare_tissues(out: Path, runs: list) -> None:
    """Sweep figures across tissue models at equal lumen and thickness: rigid, lumped and
    continuum tissue (``fig_tissue_models.png``), and seed 001 Fig. 9, sample 1 against the
    average parameters with the relative differences of the maxima (``fig9_tissue_sets.png``,
    ``fig9_relative_differences.csv``).  ``runs``: (parameters, observables rows, sweep row)."""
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
                    a, b = (_number(pair[s][2], key) for s in ("average", "sample1"))
                    row[f"{key}_average"], row[f"{key}_sample1"] = a, b
                    row[f"{key}_relative_difference"] = (b - a) / a if a else np.nan
                diffs.append(row)
    if models:
        plot_panels(out / "fig_tissue_models.png", models, "inflation pressure [kPa]", "BAF, CCF [-]",
                    "Rigid, lumped (compliant) and continuum tissue, average parameters")
    if sets:
        plot_panels(out / "fig9_tissue_sets.png", sets, "inflation pressure [kPa]", "BAF, CCF [-]",
                    f"Sample 1 against the average tissue parameters\n{cite('001', 'Fig. 9')}")
        with open(out / "fig9_relative_differences.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(diffs[0]))
            w.writeheader()
            w.writerows(diffs)


def findings(groups: dict) -> str:
    """The paper's semi-quantitative findings (section 4.1) checked on every lumen of a sweep
    (``groups``: {(wrinkles, aspect, tissue label): [(parameters, rows, sweep row)]}): the
    BAF peak below 2 kPa and its return towards 1, thinner balloons peaking higher (with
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
        low = all(_number(r, "pressure_at_max_baf_Pa") < 2000 for r in res)
        back = all(_number(r, "final_baf") - 1 < 0.5 * (_number(r, "max_baf") - 1) for r in res)
        peaks = [_number(r, "max_baf") for r in res]
        thinner = all(a > b for a, b in zip(peaks, peaks[1:]))
        n = baf_exponent([m[0]["thickness"] for m in members], peaks)
        n_fit = f"{n:.2f}" if math.isfinite(n) else "–"
        full = [f"{m[0]['thickness'] * 1e6:g} µm" for m, r in zip(members, res) if _number(r, "max_ccf") >= 0.99]
        top = _number(res[0], "max_ccf")
        fall = _number(res[0], "final_ccf") / top if top else np.nan
        yes = lambda v: "yes" if v else "no"  # noqa: E731
        lines.append(f"| {wrinkles} wrinkles, aspectR {aspect * 1e3:g} mm, {tissue} | {yes(low)} | {yes(back)} | "
                     f"{yes(thinner)} ({', '.join(f'{v:.4f}' for v in peaks)}) | {n_fit} | "
                     f"{', '.join(full) or 'none'} | {fall:.2f} |")
    return "\n".join(lines) + "\n"


# --- the reproduction (warpballoon reproduce seed001) ----------------------------------------

THICKNESSES = ("0.5e-6", "1e-6", "1.5e-6", "2e-6", "2.5e-6")  # m, seed 001's BTh


def plan(quick: bool) -> list[Sweep]:
    """The paper's continuum runs: five thicknesses in the 8-, 12- and 16-wrinkle lumens
    (Figs. 5, 7 and the findings of section 4.1), and sample 1 beside the average
    parameters at 0.5 and 1.5 µm in the 12-wrinkle lumen (Fig. 9; its two average runs
    repeat two of the first sweep's, so that the sweep's report can pair them).  Quick:
    the 0.5 µm balloon in the 12-wrinkle lumen with both tissue sets, on a coarse mesh."""
    if quick:
        return [Sweep("continuum", "catheter_wrinkled_lumen", ["tissue_set=average,sample1"],
                      ["tissue=continuum", "wrinkles=12", "n_theta=48", "fine_step=80", "max_pressure=6000",
                       "render_at=100", "free_inflation=false"])]
    sets = ["tissue=continuum"]
    return [Sweep("continuum", "catheter_wrinkled_lumen", [f"thickness={','.join(THICKNESSES)}", "wrinkles=8,12,16"],
                  sets),
            Sweep("tissue_sets", "catheter_wrinkled_lumen", ["thickness=0.5e-6,1.5e-6", "tissue_set=average,sample1"],
                  sets + ["wrinkles=12"])]


def _lumens(runs: dict, sweep: str) -> dict:
    """{wrinkles: [summaries by thickness]} of one sweep's runs with the average tissue set."""
    found = {}
    for name, s in runs.items():
        if name.startswith(sweep + "/") and s["parameters"]["tissue_set"] == "average":
            found.setdefault(s["parameters"]["wrinkles"], []).append(s)
    return {w: sorted(v, key=lambda s: s["parameters"]["thickness"]) for w, v in sorted(found.items())}


def baf_exponent(thicknesses, max_bafs) -> float:
    """n of a least-squares fit max BAF − 1 ∝ BThⁿ (nan with fewer than two peaks above 1)."""
    th, excess = np.asarray(thicknesses, float), np.asarray(max_bafs, float) - 1.0
    ok = excess > 0
    return float(np.polyfit(np.log(th[ok]), np.log(excess[ok]), 1)[0]) if ok.sum() >= 2 else math.nan


def claims(runs: dict[str, dict], out) -> list[Claim]:
    lumens = _lumens(runs, "continuum")
    if not lumens:
        return [Claim("Figs. 5, 7", "BAF and CCF of the continuum runs", "-", "no run finished", "not reproducible",
                      "the runs failed")]
    every = [s for members in lumens.values() for s in members]
    um = lambda s: f"{s['parameters']['thickness'] * 1e6:g} µm"  # noqa: E731
    peaks = "; ".join(f"{w} wrinkles: " + ", ".join(f"{s['pressure_at_max_baf_Pa'] / 1e3:.2f}" for s in m)
                      for w, m in lumens.items())
    found = [Claim("Fig. 5a, c, e", "the maximum BAF is reached in the high-compliant range, up to about 2 kPa",
                   "≤ ≈ 2 kPa", f"pressure at max BAF [kPa], thin to thick: {peaks}",
                   "reproduced" if all(s["pressure_at_max_baf_Pa"] <= 2000.0 for s in every) else "differs")]
    back = all(s["final_baf"] - 1.0 < 0.5 * (s["max_baf"] - 1.0) for s in every)
    found.append(Claim("§ 4.1", "at higher pressures the balloon returns to a more cylindrical shape, for every "
                       "balloon and lumen", "BAF falls back towards 1",
                       "final BAF − 1 below half of max BAF − 1 in " + ("every run" if back else "not every run"),
                       "reproduced" if back else "differs"))
    several = all(len(m) >= 2 for m in lumens.values())
    one = "one thickness only (--quick)"
    thinner = all(a["max_baf"] > b["max_baf"] for m in lumens.values() for a, b in zip(m, m[1:]))
    found.append(Claim("Fig. 7a", "thinner balloons reach a higher maximum BAF", "monotonic in BTh",
                       "; ".join(f"{w} wrinkles: " + ", ".join(f"{s['max_baf']:.4f}" for s in m)
                                 for w, m in lumens.items()),
                       "not reproducible" if not several else "reproduced" if thinner else "differs",
                       "" if several else one))
    n = {w: baf_exponent([s["parameters"]["thickness"] for s in m], [s["max_baf"] for s in m])
         for w, m in lumens.items()}
    cubic = all(2.5 <= abs(v) <= 3.5 for v in n.values())
    found.append(Claim("Fig. 7a", "max BAF against BTh: a cubic relation, as a thin plate's", "n = 3 (plate theory)",
                       "fit of max BAF − 1 ∝ BThⁿ: " + ", ".join(f"{w} wrinkles n = {v:.2f}" for w, v in n.items()),
                       "not reproducible" if not several else "reproduced" if cubic else "differs",
                       one if not several else "" if cubic else
                       "a membrane of 0.5-2.5 µm has no bending stiffness to make a plate's law"))
    falls = {w: m[0]["final_ccf"] / m[0]["max_ccf"] for w, m in lumens.items() if w >= 12 and m[0]["max_ccf"] > 0}
    found.append(Claim("Fig. 5d, f", "for intermediate and high aspect ratios the CCF of a high-compliant balloon "
                       "decreases as it inflates further", "final CCF < max CCF",
                       "thinnest balloon, final / max CCF: " + ", ".join(f"{w} wrinkles {v:.2f}" for w, v in falls.items()),
                       "reproduced" if falls and all(v < 0.99 for v in falls.values()) else "differs",
                       "CCF still depends on the contact penalty (exact contact is open work)"))
    full = {w: [um(s) for s in m if s["max_ccf"] >= 0.99] for w, m in lumens.items()}
    low, high = min(full), max(full)
    found.append(Claim("§ 4.1", "full contact is obtained only for tissue of lower aspect ratio", "fewer wrinkles",
                       "max CCF ≥ 0.99: " + "; ".join(f"{w} wrinkles: {', '.join(v) or 'none'}" for w, v in full.items()),
                       "not reproducible" if len(full) == 1 else "reproduced" if full[low] and not full[high]
                       else "differs",
                       "" if len(full) > 1 else "one lumen only (--quick)"))
    sets = {}
    for s in runs.values():  # any sweep's runs of both sets at one thickness in the 12-wrinkle lumen
        if s["parameters"]["wrinkles"] == 12:
            sets.setdefault(s["parameters"]["thickness"], {})[s["parameters"]["tissue_set"]] = s
    pairs = {th: (v["average"]["max_baf"], v["sample1"]["max_baf"]) for th, v in sorted(sets.items())
             if {"average", "sample1"} <= set(v)}
    if pairs:
        rel = [(b - a) / a for a, b in pairs.values()]
        higher = all(r > 0 for r in rel)
        ok = higher and len(rel) >= 2 and all(x > y for x, y in zip(rel, rel[1:]))
        found.append(Claim("Fig. 9a", "a stiffer tissue (sample 1) gives a higher BAF, by less as BTh grows",
                           "higher, the difference falling with BTh",
                           "max BAF average / sample 1: " + "; ".join(
                               f"{th * 1e6:g} µm {a:.4f} / {b:.4f} ({100 * (b - a) / a:+.2f} %)"
                               for th, (a, b) in pairs.items()),
                           "reproduced" if ok else "differs" if not higher or len(rel) >= 2 else "not reproducible",
                           "" if len(rel) >= 2 else f"higher: {'yes' if higher else 'no'}; the fall with BTh needs "
                                                    f"two thicknesses (--quick)"))
    return found
