"""Bubble-inflation test of seed 002: a clamped circular sheet inflated past its pressure
maximum, quasi-static (volume or pressure control) against the axisymmetric ODE reference
(:class:`warpballoon.reference.clamped_disk.DiskCurve`), or dynamic (seed 002 section 5,
Figs. 7-8: explicit velocity Verlet, a pressure history or a control-volume gas source).

Defaults from seed 002: radius 0.075 m, sheet 1.57 mm, neo-Hookean C10 = 115590 and
105010 Pa (one curve each); the quarter disk uses two symmetry planes.  Outputs:
``observables.csv``, a VTU series per case, ``pressure_vs_pole_height.png`` and
``final_shape.png`` (dynamic: also ``pole_height_vs_time.png``).  The modes, their settings
and the instability test are described in ``docs/seed002.md``; a setting the chosen mode
would ignore is refused before anything is written (:func:`check_used`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from warpballoon import observables as obs
from warpballoon.io import ObservablesCSV, Recorder
from warpballoon.materials import Material, make_material
from warpballoon.plots import plot_curves, render_surface
from warpballoon.reference.clamped_disk import DiskCurve
# FIT_PARAMETERS … simulate_data are the identification hooks the scene declares (warpballoon.protocol)
from warpballoon.studies.seed002 import (DYNAMIC, FIT_PARAMETERS, DynamicFigures, cases, check_cases,  # noqa: F401
                                         check_dynamic, check_identification, check_used, compare_quasi_static,
                                         data_columns, dynamic_inflation, dynamic_report, dynamic_summary,
                                         parameter_value, quasi_static_report, simulate_data, values_of,
                                         with_parameters)
from warpballoon.cli import script_main
from warpballoon.scene import SOLVER_PARAMETERS, Param, length, positive
from warpballoon.setups import clamped_disk_model, dome_guess, inflation
from warpballoon.solvers.loadstep import continuation

NAME = "bubble_inflation"
DESCRIPTION = "clamped circular sheet (neo-Hookean, Mooney-Rivlin, Ogden) inflated past the pressure maximum (seed 002)"
DEFAULT_C10 = (115590.0, 105010.0)
PARAMETERS = [
    Param("radius", 0.075, "m", "sheet radius (clamped rim)"),
    Param("thickness", 1.57e-3, "m", "sheet thickness H"),
    Param("material", "neo_hookean", "-", "neo_hookean, mooney_rivlin or ogden"),
    Param("c10", DEFAULT_C10, "Pa", "C10 (neo_hookean, mooney_rivlin), one curve per value"),
    Param("c01", 0.0, "Pa", "C01 (mooney_rivlin only, > 0), the same for every C10"),
    Param("mu", (), "Pa", "Ogden mu_r (ogden only), one curve"),
    Param("alpha", (), "-", "Ogden alpha_r (ogden only), as many as mu"),
    Param("n_rings", 16, "-", "mesh resolution: rings of elements from centre to rim"),
    Param("control", "volume", "-", "volume (passes the maximum) or pressure (quasi-static); "
          "pressure_history, flow or both (dynamic)"),
    Param("max_volume", 2.5, "hemisphere volumes", "final volume (volume control), in units of 2/3 pi a^3"),
    Param("max_pressure", 8000.0, "Pa", "final pressure (pressure control only)"),
    Param("steps", 20, "-", "number of load steps"),
    *SOLVER_PARAMETERS,
    # dynamic modes (control = pressure_history, flow, both)
    Param("density", 1040.0, "kg/m^3", "sheet density (dynamic modes; ABS 1040)"),
    Param("damping", 50.0, "1/s", "mass-proportional structural damping c (dynamic modes), >= 0"),
    Param("duration", 1.0, "s", "simulated time (dynamic modes)"),
    Param("rise_time", 0.6, "s", "ramp time to max_pressure (pressure_history without a table)"),
    Param("pressure_table", "", "-", "CSV with columns time_s, pressure_Pa (pressure_history; empty: ramp)"),
    Param("mass_flow", 2.0e-3, "kg/s", "gas mass inflow (flow mode; constant), >= 0"),
    Param("flow_table", "", "-", "CSV with columns time_s, mass_flow_kg_s (flow mode; empty: mass_flow)"),
    Param("gas_temperature", 293.15, "K", "inflow (and initial) gas temperature (flow mode)"),
    Param("gamma", 1.4, "-", "heat-capacity ratio of the gas (flow mode), > 1"),
    Param("gas_law", "adiabatic", "-", "adiabatic or isothermal (flow mode)"),
    Param("ambient_pressure", 101325.0, "Pa", "ambient (and initial gas) pressure (flow mode)"),
    Param("chamber_volume", 1.0e-3, "m^3", "gas volume below the sheet (flow mode), > 0"),
    Param("dt_safety", 0.5, "-", "time step = dt_safety * h_min / wave speed, in (0, 1]"),
    Param("output_dt", 5.0e-3, "s", "interval of the written steps (dynamic modes)"),
    Param("burst_stretch", 6.0, "-", "stop when the largest principal stretch exceeds this (> 1)"),
    Param("instability_margin", 0.02, "-", "runaway test: p > (1 + margin) p_ODE(h) beyond the maximum"),
]

def check(p: dict) -> None:
    """Every parameter and combination, before anything is written; messages name the key."""
    positive(p, "max_volume", "max_pressure")
    length(p, "radius", "thickness")
    if not p["thickness"] < p["radius"]:
        raise ValueError(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    for key, low in (("steps", 1), ("n_rings", 2)):
        if isinstance(p[key], bool) or not isinstance(p[key], (int, np.integer)) or p[key] < low:
            raise ValueError(f"{key} must be an integer >= {low}, got {p[key]!r}")
    if p["control"] not in ("volume", "pressure") + DYNAMIC:
        raise ValueError(f"control must be 'volume' or 'pressure', got {p['control']!r} (quasi-static; the "
                         "dynamic modes are 'pressure_history', 'flow' and 'both')")
    check_used(p, PARAMETERS)
    if p["control"] in DYNAMIC:
        check_dynamic(p)
    if p["solver"] not in ("newton", "fire"):
        raise ValueError(f"solver must be newton or fire, got {p['solver']!r}")
    if p["tol"] < 0:
        raise ValueError(f"tol must be >= 0 (0: solver default), got {p['tol']}")
    check_cases(p, DEFAULT_C10)


def size_estimate(p: dict) -> dict:
    """The quarter disk of ``n_rings`` rings (:func:`warpballoon.mesh.disk`), one inflation per case."""
    segments = [max(1, round(0.5 * math.pi * i)) for i in range(1, p["n_rings"] + 1)]
    nodes = 1 + sum(s + 1 for s in segments)
    n_cases = 1 if p["material"] == "ogden" else len(values_of(p, "c10"))
    steps = p["steps"] + 1
    if p["control"] in DYNAMIC:
        # explicit steps: h_min ≈ 0.4 a / n_rings; one Verlet step costs ~1/500 of a Newton step
        c = math.sqrt(4.0 * 2.0 * max(map(float, values_of(p, "c10")) or (1e5,)) / p["density"])
        dt = p["dt_safety"] * 0.4 * p["radius"] / p["n_rings"] / c
        steps = (p["duration"] / dt) * (2 if p["control"] == "both" else 1) / 500.0
    return {"nodes": nodes, "triangles": 2 * sum(segments) - segments[-1] + 1,
            "node_steps": nodes * steps * n_cases}


def kernels(p: dict) -> list:
    """The Warp kernels a run launches: :func:`warpballoon.kernels.preload` compiles their
    modules before the run's clock starts."""
    if p["control"] in DYNAMIC:
        from warpballoon import loads, membrane, model
        from warpballoon.solvers import dynamics

        return [membrane.membrane_forces_kernel, loads.volume_kernel, loads.pressure_forces_kernel,
                model.project_kernel, dynamics.half_kick_drift_kernel, dynamics.half_kick_kernel]
    return inflation(p["solver"])


def reference_curve(material, p: dict, progress: bool, case: str) -> DiskCurve:
    with tqdm(total=36, desc=f"{NAME} {case} reference", disable=not progress, leave=False) as bar:
        return DiskCurve(material, p["radius"], p["thickness"], callback=lambda: bar.update(1))


def inflate(p: dict, material, csv_writer, out: Path, progress: bool, case: str):
    """One inflation; ``material`` is a Material or a C10 value (built with p's material and c01)."""
    if not isinstance(material, Material):
        material = (make_material("mooney_rivlin", c10=float(material), c01=float(p["c01"]))
                    if p["material"] == "mooney_rivlin" else make_material("neo_hookean", c10=float(material)))
    model = clamped_disk_model(p["radius"], p["thickness"], material, p["n_rings"])
    v_hemi = 2.0 / 3.0 * np.pi * p["radius"] ** 3 / 4.0  # quarter model
    if p["control"] == "volume":
        loads = np.linspace(0, p["max_volume"] * v_hemi, p["steps"] + 1)[1:]
        guess_volume = loads[0]
    else:
        loads = np.linspace(0, p["max_pressure"], p["steps"] + 1)[1:]
        guess_volume = 0.02 * v_hemi
    state = model.initial_state()

    def measure(k, st):
        return {"case": case, "step": k, "pressure_Pa": st.pressure, "volume_m3": 4.0 * st.volume,
                "pole_height_m": obs.pole_height(model, st),
                "stretch": float(np.max(obs.stretches(model, st)[:, 0])),
                "max_principal_strain": obs.max_principal_strain(model, st),
                "iterations": st.iterations, "residual": st.residual}

    with Recorder(csv_writer, model, measure, out / case if p["vtu"] else None, len(loads) + 1, f"{NAME} {case}",
                  progress) as rec:
        rec.record(state)
        state.x = dome_guess(model, guess_volume)
        final = continuation(model, state, p["control"], loads, solver=p["solver"],
                             tol=p["tol"] or None, on_step=rec)[-1]
    rows = rec.rows
    return model, final, rows


# --- dynamic modes ------------------------------------------------------------------------

def run_dynamic(p: dict, out: Path, progress: bool = True) -> dict:
    t0 = time.perf_counter()
    modes = ("flow", "pressure_history") if p["control"] == "both" else (p["control"],)
    cases_, report, figures = {}, [], DynamicFigures()
    csv_writer = ObservablesCSV(out / "observables.csv")
    try:
        for n, (case, label, material) in enumerate(cases(p)):
            ref = reference_curve(material, p, progress, case)
            figures.reference(ref, label)
            for j, mode in enumerate(modes):
                key = case if len(modes) == 1 else f"{case}_{mode}"
                res = dynamic_inflation(p, material, mode, csv_writer, out, progress, key, ref)
                cases_[key] = dynamic_summary(res, ref, label, mode)
                report.append(dynamic_report(case, mode, res, cases_[key]))
                figures.run(res, label, mode)
                if n == 0 and j == len(modes) - 1:
                    fin, rows = res["final"], res["rows"]
                    render_surface(out / "final_shape.png", fin.x, res["model"].mesh.triangles,
                                   obs.stretches(res["model"], fin)[:, 0], "stretch_1", mirror=(True, True, False),
                                   title=f"Clamped disk, {label}, {mode}, t = {rows[-1]['time_s']:.3f} s",
                                   bar_label="largest principal stretch λ1 [-]")
    finally:
        csv_writer.close()
    figures.write(out)
    unstable = {k: c["unstable"] for k, c in cases_.items() if c["unstable"] is not None}
    return {"cases": cases_, "report": report, "unstable": unstable or None,
            "total_wall_time_s": time.perf_counter() - t0}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    if p["control"] in DYNAMIC:
        return run_dynamic(p, out, progress)
    t0 = time.perf_counter()
    cases_, report, curves = {}, [], []
    todo = cases(p)
    csv_writer = ObservablesCSV(out / "observables.csv")
    try:
        for n, (case, label, material) in enumerate(todo):
            colour = f"C{n % 10}"
            t_ref = time.perf_counter()
            ref = reference_curve(material, p, progress, case)
            t_ref = time.perf_counter() - t_ref
            t_sim = time.perf_counter()
            model, final, rows = inflate(p, material, csv_writer, out, progress, case)
            t_sim = time.perf_counter() - t_sim
            cmp_ = compare_quasi_static(rows, ref)
            cmp_.update(label=label, simulation_wall_time_s=t_sim, reference_wall_time_s=t_ref,
                        iterations=int(sum(r["iterations"] for r in rows)), triangles=model.mesh.n_triangles * 4)
            cases_[case] = cmp_
            report.append(quasi_static_report(case, cmp_, t_sim))
            h_ref, p_ref = ref.dense()
            curves.append({"x": h_ref, "y": p_ref, "label": f"ODE reference, {label}", "color": colour})
            curves.append({"x": [r["pole_height_m"] for r in rows], "y": [r["pressure_Pa"] for r in rows],
                           "label": f"warpballoon, {label}", "style": "points", "color": colour})
            if n == 0:
                lam = obs.stretches(model, final)
                render_surface(out / "final_shape.png", final.x, model.mesh.triangles, lam[:, 0],
                               "stretch_1", mirror=(True, True, False),
                               title=f"Clamped disk, {label}, final state",
                               bar_label="largest principal stretch λ1 [-]")
    finally:
        csv_writer.close()
    plot_curves(out / "pressure_vs_pole_height.png", "pole height [m]", "pressure [Pa]", curves,
                "Clamped disk inflation: simulation (points) vs ODE reference (lines)")
    return {"cases": cases_, "report": report, "total_wall_time_s": time.perf_counter() - t0}


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
