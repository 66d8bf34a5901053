"""Seed 001: a PDMS balloon catheter inflated in a wrinkled, urethra-like lumen.

The lumen r(θ) = meanR + aspectR·cos(wrinkles·θ) (Appendix 1) is extruded along the axis;
the balloon, 4-term Ogden PDMS (Table 1), is a cylinder ``distance`` inside its innermost
point, modelled by its mid-surface on half a wrinkle (valley to tip, between symmetry
planes: any wrinkle count ≥ 2, or a round lumen with aspect 0), one element long in plane
strain, and inflated to ``max_pressure`` (steps of ``fine_step`` up to ``fine_until``, then
growing by ``growth``).  The tissue is ``rigid`` (frictionless penalty contact),
``compliant`` (a lumped HGO wall, :func:`warpballoon.vessel.wall_law`) or ``continuum``
(the pre-stretched two-layer HGO wall as a solid in two-body contact,
:mod:`warpballoon.vessel`).  The seed-001 reading of the parameters, the figures, the
identification hooks and the sweep report are :mod:`warpballoon.studies.seed001`.

Outputs: ``observables.csv`` (per step CCF, BAF, contact area, perimeters, penetration;
with continuum tissue the lumen radii, dense-layer stresses, tip deflection),
``sensors.csv`` (virtual strain sensors, Fig. 11), ``free_inflation.csv`` (the same
balloon free, against the cylinder reference), ``lumped_estimates.csv`` (Appendix 5),
``maxima.csv``, ``baf_ccf.png`` (Fig. 5), ``cross_sections.png`` (Fig. 6) and
``free_inflation.png``; with continuum tissue ``direct_pressurisation.csv`` and
``fig7d_dense_stress.png``; with ``vtu`` the series ``vtu/`` (and ``vtu_tissue/``).
Sweeps add ``fig5_*.png``, ``fig7_maxima.png``, ``findings.md``, Fig. 9; see docs/seed001.md.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np

from warpballoon import observables as obs, solid, vessel
from warpballoon.colliders import WrinkledLumen, query_kernel
from warpballoon.contact import ContactTerm, contact_forces_kernel
from warpballoon.io import write_table
from warpballoon.materials import URETHRA_WALLS, Ogden
from warpballoon.cli import script_main
from warpballoon.scene import (CONTACT_PARAMETERS, Param, contact_enforcement, default_of, ignored, length,
                               ogden_parameters, one_of, positive, require)
from warpballoon.sensing import maxima
from warpballoon.setups import inflation, tube_mesh, tube_model
from warpballoon.solvers.loadstep import continuation
from warpballoon.studies import seed001
# of these names, FIT_PARAMETERS … sweep_report are the hooks the scene declares (warpballoon.protocol)
from warpballoon.studies.seed001 import (CONTINUUM_NEWTON_ITER, FIT_PARAMETERS, TISSUE_CONSTANTS,  # noqa: F401
                                         LumenSteps, balloon_radius, check_identification, continuum_results,
                                         data_columns, data_parameters, estimates, figures, parameter_value,
                                         prestretched, report_lines, run_free, sector_elements, sensor_columns,
                                         start_guess, sweep_report)

NAME = "catheter_wrinkled_lumen"
DESCRIPTION = "PDMS balloon catheter inflated 0-15 kPa in a wrinkled lumen: CCF, BAF (seed 001)"
MAX_AXIAL_STRETCH, MAX_FINE_STEPS = 3.0, 1e5  # the tissue parameters were fitted near λz = 1.3
CONTINUUM_ONLY = ("axial_stretch", "dense_thickness", "outer_radius", "tissue_dense_elements", "tissue_loose_elements",
                  "bulk_modulus", "lumen_curve", "contact_offset")
PARAMETERS = [
    Param("mean_radius", 1.111e-3, "m", "mean inner lumen radius meanR"),
    Param("aspect", 0.1e-3, "m", "wrinkle amplitude aspectR (not given in the paper)"),
    Param("wrinkles", 12, "-", "number of wrinkles over 360° (any >= 2; a half-wrinkle sector is modelled)"),
    Param("distance", 1e-6, "m", "initial gap between balloon and wrinkle tips"),
    Param("thickness", 0.5e-6, "m", "balloon wall thickness BTh"),
    *ogden_parameters(),
    Param("n_theta", 96, "-", "mesh density: elements per quarter circumference (the sector takes its share)"),
    Param("max_pressure", 15e3, "Pa", "final pressure"),
    Param("fine_step", 10.0, "Pa", "pressure step in the compliant range"),
    Param("fine_until", 2e3, "Pa", "end of the compliant range"),
    Param("growth", 1.1, "-", "step growth factor above fine_until"),
    Param("penetration", 0.01, "-", "allowed penetration as a fraction of the element size (rigid)"),
    *CONTACT_PARAMETERS,
    Param("tissue", "rigid", "-", "rigid, compliant (lumped HGO wall) or continuum (HGO bilayer solid)"),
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
    Param("lumen_curve", "polyline", "-", "continuum tissue: the lumen the balloon touches, polyline or spline (C1)"),
    Param("contact_offset", False, "-", "continuum tissue: contact on the balloon's outer face (mid-surface + h/2, "
          "h its current thickness), the outer face then distance inside the lumen"),
    Param("wall_law", "tube", "-", "compliant wall law: tube (thick HGO bilayer, eq. 41) or ring (dense ring)"),
    Param("render_at", (100.0, 300.0, 500.0, 700.0), "Pa", "pressures of the cross-section renders"),
    Param("sensor_angles", (0.0, 7.5, 15.0, 22.5, 30.0, 37.5, 45.0, 52.5, 60.0, 67.5, 75.0, 82.5, 90.0), "deg",
          "centres of the small contact-strain sensors on the balloon (polar angle)"),
    Param("sensor_width", 3.0, "deg", "angular width of each contact-strain sensor"),
    Param("free_inflation", True, "-", "also run the free inflation of the same balloon"),
    Param("vtu", False, "-", "write the VTU time series"),
]


def check(p: dict) -> None:
    length(p, "mean_radius", "distance", "thickness")
    positive(p, "max_pressure", "fine_step", "penetration")
    tissue = p["tissue"]
    if tissue != "continuum":
        ignored(p, PARAMETERS, CONTINUUM_ONLY, f"tissue={tissue}", "tissue=continuum")
    if tissue != "compliant":
        ignored(p, PARAMETERS, ["wall_law"], f"tissue={tissue}", "tissue=compliant")
    else:
        ignored(p, PARAMETERS, ["penetration", "contact", "contact_tolerance"],
                "tissue=compliant (its wall law sets the give)", "tissue=rigid or tissue=continuum")
    require(0 <= p["aspect"] < p["mean_radius"] - p["distance"],
             f"aspect must lie in [0, mean_radius - distance), got {p['aspect']} m")
    one_of(p, "tissue", ("rigid", "compliant", "continuum"))
    require(not p["wrinkles"] < 0, f"wrinkles must be >= 0, got {p['wrinkles']}")
    require(not (p["wrinkles"] < 2 and p["aspect"] > 0),
             f"wrinkles must be >= 2 (or aspect = 0 for a round lumen), got {p['wrinkles']}")
    if tissue == "continuum":
        seed001.check_continuum(p, MAX_AXIAL_STRETCH)
    one_of(p, "tissue_set", sorted(URETHRA_WALLS))
    for key in TISSUE_CONSTANTS:
        require(p[key] >= 0, f"{key} must be positive (or 0 for the tissue_set value), got {p[key]}")
        require(not (p[key] > 0 and tissue == "rigid"),
                 f"{key} sets the tissue law: use it with tissue=compliant or tissue=continuum")
    if tissue == "rigid":
        ignored(p, PARAMETERS, ["tissue_set"], "tissue=rigid", "tissue=compliant or tissue=continuum")
    one_of(p, "wall_law", ("tube", "ring"))
    require(all(0.0 <= a <= 90.0 for a in p["sensor_angles"]) and 0.0 < p["sensor_width"] <= 90.0,
             "sensor_angles must lie in [0, 90] deg (the quarter) and sensor_width in (0, 90] deg")
    require(not (p["n_theta"] < 8 or p["growth"] <= 1.0), "n_theta must be >= 8 and growth > 1")
    fine_steps = min(p["fine_until"], p["max_pressure"]) / p["fine_step"]
    require(not fine_steps > MAX_FINE_STEPS,  # before the schedule is built: 1e-9 Pa asked for 14.6 TiB
             f"fine_step {p['fine_step']} Pa makes {fine_steps:.3g} steps up to fine_until; at most {MAX_FINE_STEPS:g}")
    require(p["fine_until"] >= 0 and all(v >= 0 for v in p["render_at"]),
             f"fine_until and render_at must be >= 0 Pa, got {p['fine_until']} and {p['render_at']}")
    beyond = [v for v in p["render_at"] if v > p["max_pressure"]]
    require(not beyond or p["render_at"] == default_of(PARAMETERS, "render_at"),
             f"render_at {beyond} Pa lies beyond max_pressure = {p['max_pressure']} Pa: never reached")
    Ogden(p["mu"], p["alpha"])
    if tissue == "continuum":  # last: it solves the pre-stretch (cached for the run)
        tip = float(prestretched(p).lumen_radii.min())
        require(p["distance"] < 0.5 * tip, f"distance {p['distance']} m leaves no room for the balloon: the "
                 f"pre-stretched lumen's innermost point is at {tip:.4g} m from the axis")


def kernels(p: dict) -> list:
    """The Warp kernels a run launches, compiled before its clock starts: the balloon's, and the
    collider's contact or the tissue solid's (FIRE's, the rescue of a chattering contact node, load when needed)."""
    if p["tissue"] == "continuum":
        return inflation("newton") + [solid.tissue_kernel]
    return inflation("newton") + [contact_forces_kernel, query_kernel]


def size_estimate(p: dict) -> dict:
    """The sector's ring of elements, one element long (:func:`warpballoon.mesh.cylinder`),
    inflated on the pressure schedule in the lumen (and freely: the quarter ring), with the
    tissue's mapped mesh (one node row per radial element) for continuum tissue."""
    n_s, across = sector_elements(p), p["tissue_dense_elements"] + p["tissue_loose_elements"]
    nodes, triangles = 2 * (n_s + 1), 2 * n_s
    if p["tissue"] == "continuum":
        nodes, triangles = nodes + (n_s + 1) * (across + 1), 2 * n_s * (1 + across)
    return {"nodes": nodes, "triangles": triangles,
            "node_steps": nodes * (len(schedule(p)) * (2 if p["free_inflation"] else 1))}


def schedule(p: dict) -> np.ndarray:
    fine = np.arange(p["fine_step"], min(p["fine_until"], p["max_pressure"]) + 1e-9, p["fine_step"])
    coarse, v = [], fine[-1] if len(fine) else p["fine_step"]
    while v * p["growth"] < p["max_pressure"]:
        v *= p["growth"]
        coarse.append(v)
    return np.unique(np.round(np.concatenate([fine, coarse, [p["max_pressure"]]]), 9))


def build(p: dict, tissue=None):
    """The quarter balloon model (free), the half-wrinkle sector in contact with the lumen
    (rigid, lumped or continuum tissue: ``tissue``, default ``prestretched(p)``), the contact
    term, the lumen (the collider, or the tissue mesh) and the allowed penetration (m; None
    for the lumped wall)."""
    mat = Ogden(p["mu"], p["alpha"])
    r0, n_s = balloon_radius(p, tissue), sector_elements(p)
    length = 0.5 * np.sqrt(3.0) * 0.5 * np.pi * r0 / p["n_theta"]  # near-equilateral elements
    free = tube_model(r0, p["thickness"], mat, length, p["n_theta"], 1)
    if p["tissue"] == "continuum":
        tissue = tissue or prestretched(p)
        size = r0 * tissue.mesh.angle / n_s
        allowed = p["penetration"] * size
        model, contact = vessel.balloon_in_vessel(r0, p["thickness"], mat, length, n_s, tissue.mesh, tissue.wall,
                                                  p["max_pressure"] / allowed, p["bulk_modulus"],
                                                  curve=p["lumen_curve"], offset=p["contact_offset"],
                                                  **contact_enforcement(p, size))
        return mat, free, model, contact, tissue.mesh, allowed
    # with aspect 0 the count only sets the sector (a quarter below 2): the collider needs one
    lumen = WrinkledLumen(p["mean_radius"], p["aspect"], max(p["wrinkles"], 2),
                          distance="euclidean" if p["tissue"] == "rigid" else "radial")
    angle = solid.sector_angle(p["wrinkles"])
    sector = tube_mesh(r0, length, n_s, 1, angle)
    x = sector.vertices
    allowed = p["penetration"] * obs.mean_edge_length(sector, x)
    if p["tissue"] == "rigid":
        contact = ContactTerm(sector, lumen, friction=0.0, **contact_enforcement(p, obs.mean_edge_length(sector, x)))
        contact = contact.calibrated(x, p["max_pressure"], allowed)
    else:
        law = vessel.wall_law(seed001.tissue_wall(p), p["mean_radius"], p["wall_law"])
        contact, allowed = ContactTerm(sector, lumen, friction=0.0, wall=law), None
    model = tube_model(r0, p["thickness"], mat, length, n_s, 1, extra_terms=[contact], sector_angle=angle)
    return mat, free, model, contact, lumen, allowed


# the identification hooks that rebuild the scene at perturbed parameters
simulate_sensors = partial(seed001.simulate_sensors, build)
simulate_data = partial(seed001.simulate_data, build)
lumped_identification = partial(seed001.lumped_identification, build)


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat, free, model, contact, lumen, allowed = build(p)
    loads, continuum = schedule(p), p["tissue"] == "continuum"
    t0 = time.perf_counter()
    free_rows = run_free(p, mat, free, loads, out, progress, f"{NAME} free") if p["free_inflation"] else []
    t1, solver_record = time.perf_counter(), {}
    with LumenSteps(p, model, contact, lumen, allowed, out, len(loads) + 1, f"{NAME} lumen", progress) as steps:
        first = vessel.start(model, steps.x_pre) if continuum else model.initial_state()
        steps(0, first)
        guess = start_guess(model, mat, p, loads[0], limit=0.5 * p["distance"], state=first)
        continuation(model, guess, "pressure", loads, relax_iter=2000 if continuum else 20000,
                     max_iter=CONTINUUM_NEWTON_ITER if continuum else 60, on_step=lambda k, s: steps(k + 1, s),
                     record=solver_record, tol=vessel.TISSUE_TOL if continuum else None)
    t_lumen, rows = time.perf_counter() - t1, steps.rows
    summary = maxima(rows, free_rows)
    write_table(out / "maxima.csv", {k: [v] for k, v in summary.items()})
    summary.update({"steps": len(rows) - 1, "iterations": int(sum(r["iterations"] for r in rows[1:])),
                    "wall_time_lumen_s": t_lumen, "wall_time_free_s": t1 - t0,
                    "balloon_radius_m": balloon_radius(p), "solver": solver_record})
    if continuum:
        summary.update(continuum_results(p, loads, rows, model, contact, out))
    figures(out, p, rows, free_rows, steps.sections, model, lumen)
    if free_rows:
        summary.update(estimates(p, rows, free_rows, mat, contact, out))
    summary["report"] = report_lines(summary)
    return summary


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
