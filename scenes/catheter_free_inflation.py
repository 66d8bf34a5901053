"""Free inflation of the PDMS catheter balloon of seed 001 (its Fig. 3), against the tube reference.

A quarter of a long cylindrical balloon (symmetry planes at both ends: axial stretch
held at 1) of 4-term Ogden PDMS, inflated 0 → 15 kPa for each wall thickness.  Reports the
pressure at which the largest principal strain reaches 140 % (the tensile limit of
Sylgard 184 quoted by the paper).  The default radius, 1.01 mm, is the balloon of the
wrinkled-lumen scene: mean lumen radius 1.111 mm − wrinkle amplitude 0.1 mm − gap 1 µm.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from warpballoon import observables as obs
from warpballoon.io import ObservablesCSV, Recorder
from warpballoon.materials import Ogden
from warpballoon.plots import plot_curves, render_surface
from warpballoon.reference import cylinder_hoop_stretch, cylinder_pressure
from warpballoon.papers import cite
from warpballoon.cli import script_main
from warpballoon.scene import SOLVER_PARAMETERS, Param, at_least, check_accuracy, length, ogden_parameters, positive
from warpballoon.setups import inflation, tube_model
from warpballoon.solvers.loadstep import continuation

NAME = "catheter_free_inflation"
DESCRIPTION = "free inflation of PDMS catheter balloons, 0.5-2.5 um walls, 0-15 kPa (seed 001 Fig. 3)"
PARAMETERS = [
    Param("radius", 1.01e-3, "m", "balloon radius"),
    Param("thicknesses", (0.5e-6, 1.0e-6, 1.5e-6, 2.0e-6, 2.5e-6), "m", "wall thicknesses, one curve each"),
    *ogden_parameters(),
    Param("length", 0.5e-3, "m", "axial length of the modelled segment"),
    Param("n_theta", 24, "-", "elements around the quarter circumference"),
    Param("n_z", 4, "-", "elements along the axis"),
    Param("max_pressure", 15e3, "Pa", "final pressure"),
    Param("steps", 30, "-", "number of load steps"),
    Param("strain_limit", 1.4, "-", "principal strain whose pressure is reported (1.4 = 140 %)"),
    *SOLVER_PARAMETERS,
]


def check(p: dict) -> None:
    length(p, "radius", "length", "thicknesses")
    if not max(p["thicknesses"]) < p["radius"]:
        raise ValueError(f"thicknesses {p['thicknesses']} m must be far below the radius {p['radius']} m (a membrane)")
    positive(p, "max_pressure", "strain_limit")
    at_least(p, "n_theta", 2)
    at_least(p, "n_z", 1)
    at_least(p, "steps", 1)
    Ogden(p["mu"], p["alpha"])


def kernels(p: dict) -> list:
    """The Warp kernels a run launches, compiled before its clock starts."""
    return inflation(p["solver"])


def size_estimate(p: dict) -> dict:
    """One quarter tube (:func:`warpballoon.mesh.cylinder`) at a time, one per thickness."""
    nodes = (p["n_theta"] + 1) * (p["n_z"] + 1)
    return {"nodes": nodes, "triangles": 2 * p["n_theta"] * p["n_z"],
            "node_steps": nodes * (p["steps"] + 1) * len(p["thicknesses"])}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat = Ogden(p["mu"], p["alpha"])
    loads = np.linspace(0.0, p["max_pressure"], p["steps"] + 1)[1:]
    csv_writer = ObservablesCSV(out / "observables.csv")
    cases, curves, report = {}, [], []
    t0 = time.perf_counter()
    try:
        for h in p["thicknesses"]:
            case = f"h_{h * 1e6:g}um"
            model = tube_model(p["radius"], h, mat, p["length"], p["n_theta"], p["n_z"])

            def measure(k, st):
                lam = obs.mean_radial_position(model, st) / p["radius"]
                p_ref = float(cylinder_pressure(mat, p["radius"], h, lam))
                return {"case": case, "thickness_m": h, "step": k, "pressure_Pa": st.pressure,
                        "volume_m3": 4.0 * st.volume, "stretch": lam,
                        "equator_radius_m": lam * p["radius"], "max_principal_strain": obs.max_principal_strain(model, st),
                        "reference_pressure_Pa": p_ref, "pressure_error": st.pressure / p_ref - 1.0 if k else None,
                        "iterations": st.iterations, "residual": st.residual}

            with Recorder(csv_writer, model, measure, out / case if p["vtu"] else None, len(loads) + 1,
                          f"{NAME} {case}", progress) as rec:
                state = model.initial_state()
                rec.record(state)
                final = continuation(model, state, "pressure", loads, solver=p["solver"], tol=p["tol"] or None,
                                     on_step=rec)[-1]
            rows = rec.rows
            strain = np.array([r["max_principal_strain"] for r in rows])
            pres = np.array([r["pressure_Pa"] for r in rows])
            at_limit = float(np.interp(p["strain_limit"], strain, pres)) if strain[-1] >= p["strain_limit"] else None
            ref_limit = float(cylinder_pressure(mat, p["radius"], h, 1.0 + p["strain_limit"]))
            cases[case] = {"pressure_at_strain_limit_Pa": at_limit, "reference_pressure_at_strain_limit_Pa": ref_limit,
                           "max_pressure_error": max(abs(r["pressure_error"]) for r in rows[1:]),
                           "final_hoop_stretch": rows[-1]["stretch"],
                           "reference_final_hoop_stretch": cylinder_hoop_stretch(mat, p["radius"], h, p["max_pressure"])}
            reached = (f"at {at_limit:.0f} Pa" if at_limit is not None else
                       f"not reached up to {p['max_pressure']:.0f} Pa (largest {100 * strain[-1]:.0f} %)")
            report.append(f"{case}: strain {100 * p['strain_limit']:.0f} % {reached} (reference {ref_limit:.0f} Pa); "
                          f"largest p error {100 * cases[case]['max_pressure_error']:.3f} %")
            check_accuracy(cases[case]["max_pressure_error"], f"{case}: the simulated p(λ)", 0.02,
                           f"use a larger n_theta than {p['n_theta']}")
            curves.append({"x": [r["max_principal_strain"] * 100 for r in rows], "y": pres / 1e3,
                           "label": f"{h * 1e6:g} µm", "style": "points", "color": f"C{len(cases) - 1}"})
            lam_ref = np.linspace(1.0, max(rows[-1]["stretch"], 1.01), 200)
            curves.append({"x": (lam_ref - 1) * 100, "y": cylinder_pressure(mat, p["radius"], h, lam_ref) / 1e3,
                           "label": f"{h * 1e6:g} µm reference", "color": f"C{len(cases) - 1}"})
    finally:
        csv_writer.close()
    plot_curves(out / "pressure_vs_strain.png", "hoop strain [%]", "pressure [kPa]", curves,
                f"PDMS catheter balloon, free inflation\n{cite('001', 'Fig. 3')}")
    render_surface(out / "final_shape.png", final.x, model.mesh.triangles, obs.cauchy_stresses(model, final)[:, 0],
                   "cauchy_stress_1_Pa", mirror=(True, True, False),
                   title=f"PDMS tube, wall {1e6 * h:g} µm, {final.pressure:.0f} Pa",
                   bar_label="largest principal Cauchy stress σ1 [Pa]")
    return {"cases": cases, "report": report, "simulation_wall_time_s": time.perf_counter() - t0}


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
