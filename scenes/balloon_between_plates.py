"""Seed 000: an inflated Mooney–Rivlin balloon pressed between two rigid plates.

One octant of the sphere (symmetry planes x = 0, y = 0 and z = 0; the upper plate stands
for both) of seed 000 Table 1 (r0 = 0.05 m, h = 0.3 mm, E = 6 MPa) is inflated under volume
control to stretch 3, the gas is sealed (isothermal by default; ``ambient_pressure`` puts
the gas law on the absolute pressure; ``gas=constant`` holds p, refused beyond the short
reach of the near-neutral pressed balloon) and the plate moves towards the equator by the
plate displacement (each plate moves that much) from first touch.  ``friction``: one
Coulomb coefficient or several (``0,0.1,0.5,inf``, one sub-folder ``mu_<μ>`` each); each
run is compared with its ODE reference, frictionless, no slip or the stick–slip march of
its μ (:class:`warpballoon.reference.PlatesReferences`).

Outputs of a run: ``observables.csv`` (per step: plate force N, pressure Pa, volume m³,
contact and equator radii m, contact area m², penetration m, gas-law drift, stick and slip
nodes, slip front m, the references' values), ``profile_<d>cm.csv`` (stretches and radius ρ
against the reference polar angle), ``vtu/``, ``final_shape.png``, ``<quantity>.png``; beside
the runs ``table2.csv`` (Table 2), ``profiles_<d>cm.png`` (Figs. 4, 5).  See docs/seed000.md.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from warpballoon import observables as obs
from warpballoon.bending import bending_forces_kernel
from warpballoon.colliders import query_kernel
from warpballoon.contact import SLIP, STICK, TANGENTIAL_PENALTY, contact_forces_kernel
from warpballoon.io import Recorder
from warpballoon.model import Control
from warpballoon.plots import render_surface
from warpballoon.reference import PlatesReferences
from warpballoon.cli import script_main
from warpballoon.scene import CONTACT_PARAMETERS, Param, length, one_of, positive, seed000_balloon
from warpballoon.setups import inflation
from warpballoon.solvers.loadstep import StepFailed, continuation
from warpballoon.studies import seed000
from warpballoon.studies.seed000 import profile_displacements, schedule
# FIT_PARAMETERS … simulate_data are the identification hooks the scene declares (warpballoon.protocol)
from warpballoon.studies.squeeze import (FIT_PARAMETERS, check_identification, data_columns,  # noqa: F401
                                         data_parameters, material_of, parameter_value, preinflate, simulate_data,
                                         squeeze)

NAME = "balloon_between_plates"
COUNTS = ("fire_fallbacks", "predictor_discarded", "cutbacks", "contact_passes")  # per step, from State.extra
DESCRIPTION = "inflated Mooney-Rivlin balloon squeezed between two plates, any friction (seed 000)"
PARAMETERS = [
    *seed000_balloon("neo_hookean or mooney_rivlin"),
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
    Param("profile_at_contact_angle", 0.0, "deg", "also a meridian profile where the contact angle reaches this "
          "(seed 000 Figs. 4, 5: 60), at each friction's own travel; 0 = none"),
    Param("plate_start_gap", 0.0, "m", "gap between the plate and the pole before the squeeze"),
    Param("penetration", 0.002, "-", "allowed penetration as a fraction of the element size"),
    *CONTACT_PARAMETERS,
    Param("tangential_penalty", TANGENTIAL_PENALTY, "-", "stick stiffness over the normal penalty stiffness at "
          "0 < friction < inf: a sticking node drifts up to friction/this times its penetration"),
    Param("membrane_law", "tension_field", "-", "tension_field (wrinkling relaxation) or plain"),
    Param("bending", False, "-", "add the discrete-shell bending energy (plate stiffness of h)"),
    Param("preinflation_steps", 8, "-", "volume-control steps up to the stretch before contact"),
    Param("reference", True, "-", "compute the ODE references (frictionless, no-slip)"),
    Param("vtu", True, "-", "write the VTU time series"),
]


def check(p: dict) -> None:
    """Every parameter, before anything is written (:func:`warpballoon.scene.resolve` has
    checked types and finiteness): names the parameter, the value and what is allowed."""
    length(p, "radius", "thickness")
    positive(p, "max_displacement", "c10", "tangential_penalty")
    if p["thickness"] >= p["radius"]:
        raise ValueError(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    if p["material"] not in ("neo_hookean", "mooney_rivlin"):
        raise ValueError(f"material must be one of neo_hookean, mooney_rivlin, got {p['material']!r}")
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
    one_of(p, "gas", ("isothermal", "adiabatic", "constant"))
    if p["gas"] == "adiabatic" and not p["gamma"] > 1:
        raise ValueError(f"gamma must exceed 1 for gas=adiabatic (1.4 for air), got {p['gamma']}")
    if p["ambient_pressure"] < 0:
        raise ValueError(f"ambient_pressure must be >= 0 Pa (0 = gauge-pressure gas law), got {p['ambient_pressure']}")
    one_of(p, "membrane_law", ("tension_field", "plain"))
    for key, low in (("n", 4), ("steps", 1), ("preinflation_steps", 1)):
        if p[key] < low:
            raise ValueError(f"{key} must be an integer >= {low}, got {p[key]!r}")
    bad = [d for d in profile_displacements(p) if not (0 <= d <= p["max_displacement"] + 1e-12)]
    if bad:
        raise ValueError(f"profile_at {bad} m must lie within [0, max_displacement = {p['max_displacement']}] m")
    mat = material_of(p)
    if p["gas"] == "constant":
        limit = seed000.constant_pressure_limit(mat, p)
        if limit is not None and p["max_displacement"] > limit[0]:
            raise ValueError(limit[1])
    seed000.check_contact_angle(mat, p)


def kernels(p: dict) -> list:
    """The Warp kernels a run launches (Newton, the plate contact, bending if asked for),
    compiled before its clock starts."""
    return inflation("newton") + [contact_forces_kernel, query_kernel] + ([bending_forces_kernel] if p["bending"] else [])


def size_estimate(p: dict) -> dict:
    """One octant of the sphere, n divisions of an edge (:func:`warpballoon.mesh.sphere`),
    pre-inflated, then squeezed once per friction value."""
    nodes = (p["n"] + 1) * (p["n"] + 2) // 2
    steps = p["preinflation_steps"] + len(p["friction"]) * len(schedule(p))
    return {"nodes": nodes, "triangles": p["n"] ** 2, "node_steps": nodes * steps}


def run_one(p: dict, mu: float, out: Path, refs: PlatesReferences | None, progress: bool) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    solver_records = {"preinflation": {}, "squeeze": {}}
    sq = squeeze(p, mu, solver_records["preinflation"], progress)
    mat, model, contact, plate, st, gas = sq.material, sq.model, sq.contact, sq.plate, sq.state, sq.gas
    mesh, z_pole, allowed = model.mesh, sq.z_pole, sq.allowed
    invariant = (lambda s: gas.invariant(s.pressure, s.volume)) if gas else (lambda s: s.pressure)
    invariant0 = invariant(st)
    profiles, before, r0 = {}, [None, 0.0], p["radius"]  # the previous step's contact history, displacement

    def measure(k, s):
        d = float(s.load)
        hist = s.history["contact"]
        f = contact.nodal_forces(s.x, Control(pressure=s.pressure, load=d), hist)
        penetration = float(max(0.0, -contact.gaps(s.x, d)[0].min()))
        c = obs.plate_contact(mesh, s.x, contact.nodes_np, f @ plate.normal, s.pressure, copies=4)
        row = {"step": k, "plate_displacement_m": d, "plate_gap_m": 2.0 * (z_pole + p["plate_start_gap"] - d),
               "plate_force_N": c["force"], "pressure_Pa": s.pressure, "volume_m3": 8.0 * s.volume,
               "contact_radius_m": c["radius"], "contact_area_m2": c["area"],
               "equator_radius_m": obs.equator_radius(model, s), "max_penetration_m": penetration,
               "allowed_penetration_m": allowed, "gas_invariant_change": invariant(s) / invariant0 - 1,
               "force_balance_error": c["force_balance_error"], "max_stick_drift_m": contact.stick_drift(s.x, d, hist),
               "stick_nodes": int(np.sum(hist.status == STICK)), "slip_nodes": int(np.sum(hist.status == SLIP)),
               **{key: s.extra.get(key, 0) for key in COUNTS},
               "wrinkled_fraction": obs.wrinkled_fraction(model, s), "iterations": s.iterations}
        if mu > 0 and not np.isinf(mu):
            row["slip_front_radius_m"] = obs.slip_front(s.x, contact.nodes_np, hist, before[0], c["radius"], r0)
        row.update(seed000.reference_columns(refs, mu, d, before[1]))
        before[:] = [hist, d]
        for dp in profile_displacements(p):
            if abs(d - dp) < 1e-9:
                profiles[dp] = seed000.write_profile(out, obs.meridian_profile(model, s, r0), refs, mu, dp)
        return row, {"contact_status": hist.status.astype(float), "contact_force_N": f,
                     "contact_traction_Pa": c["traction"]}

    loads = schedule(p)
    t0 = time.perf_counter()
    with Recorder(out / "observables.csv", model, measure, vtu=out / "vtu" if p["vtu"] else None,
                  total=len(loads) + 1, desc=f"{NAME} mu={mu:g}", progress=progress) as rec:
        rec.record(st)
        try:
            final = continuation(model, st, "displacement", loads, gas=gas, on_step=rec,
                                 record=solver_records["squeeze"])[-1]
        except StepFailed as exc:
            limit = seed000.constant_pressure_limit(mat, p) if p["gas"] == "constant" else None
            if limit is None:
                raise
            raise ValueError(f"{exc}. {limit[1]}") from exc
    rows, wall = rec.rows, time.perf_counter() - t0
    render_surface(out / "final_shape.png", final.x, mesh.triangles, obs.stretches(model, final)[:, 0], "stretch_1",
                   mirror=(True, True, True), bar_label="largest principal stretch λ1 [-]",
                   title=f"Balloon between plates, {p['material']}, mu = {mu:g}, plate displacement "
                         f"{100 * p['max_displacement']:.2f} cm")
    seed000.plot_run(out, p, mu, rows, refs)
    return {"friction": mu, "rows": rows, "profiles": profiles, "wall_time_s": wall,
            "max_penetration_m": max(r["max_penetration_m"] for r in rows), "allowed_penetration_m": allowed,
            "steps": len(rows) - 1, "newton_iterations": int(sum(r["iterations"] for r in rows[1:])),
            "solver": solver_records}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat = material_of(p)
    mus = p["friction"]
    at_angle = seed000.contact_angle_references(mat, p, mus) if p["profile_at_contact_angle"] else {}
    travel = {mu: s.plate_displacement + p["plate_start_gap"] for mu, s in at_angle.items()}
    refs = seed000.references(mat, seed000.with_profile_at(p, travel.values()), mus, progress,
                              f"{NAME} ODE references") if p["reference"] else None
    results = [run_one(seed000.with_profile_at(p, [travel[mu]] if mu in travel else []), mu,
                       out if len(mus) == 1 else out / f"mu_{mu:g}", refs, progress) for mu in mus]
    summary = seed000.summary(p, results, refs)
    seed000.table2(out, p, results)
    seed000.profile_figures(out, p, results, refs)
    if at_angle:
        summary["contact_angle_profiles"] = seed000.contact_angle_figures(out, p, results, at_angle, travel)
    return summary


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
