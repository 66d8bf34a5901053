"""Free inflation of a spherical balloon through its pressure maximum, against p(λ) in closed form.

One octant of the sphere with three symmetry planes.  Volume control (default) traces the
curve through the limit point; λ is measured as (V/V0)^(1/3) of the discrete model.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from warpballoon import observables as obs
from warpballoon.io import Recorder
from warpballoon.materials import make_material
from warpballoon.plots import plot_curves, render_surface
from warpballoon.reference import sphere_limit_point, sphere_pressure
from warpballoon.cli import script_main
from warpballoon.scene import (SOLVER_PARAMETERS, Param, at_least, caution, check_accuracy, check_material, ignored,
                               length, ogden_parameters, one_of, positive, seed000_balloon)
from warpballoon.setups import inflation, sphere_model
from warpballoon.solvers.loadstep import continuation

NAME = "spherical_balloon"
DESCRIPTION = "spherical balloon inflated through its pressure maximum (closed-form reference)"
PARAMETERS = [
    *seed000_balloon("neo_hookean, mooney_rivlin or ogden"),
    *ogden_parameters(" (ogden)"),
    Param("n", 12, "-", "mesh resolution: divisions of an octant edge"),
    Param("control", "volume", "-", "volume or pressure"),
    Param("max_stretch", 3.0, "-", "final stretch (volume control)"),
    Param("max_pressure", 1000.0, "Pa", "final pressure (pressure control)"),
    Param("steps", 20, "-", "number of load steps"),
    *SOLVER_PARAMETERS,
]


MAX_STRETCH = 20.0
MAX_PRESSURE_ERROR = 0.02  # p(λ) further off the closed form: the mesh is too coarse (n = 12: 0.46 %)


def check(p: dict) -> None:
    length(p, "radius", "thickness")
    if not p["thickness"] < p["radius"]:
        raise ValueError(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    positive(p, "max_pressure")
    if not 1 < p["max_stretch"] <= MAX_STRETCH:
        raise ValueError(f"max_stretch must lie in (1, {MAX_STRETCH:g}], got {p['max_stretch']} (rubbers break "
                         f"below λ 10)")
    one_of(p, "control", ("volume", "pressure"))
    other = "pressure" if p["control"] == "volume" else "volume"
    ignored(p, PARAMETERS, ["max_pressure" if other == "pressure" else "max_stretch"], f"control={p['control']}",
            f"control={other}")
    at_least(p, "n", 1)
    at_least(p, "steps", 1)
    check_material(p, PARAMETERS)
    material(p)


def kernels(p: dict) -> list:
    """The Warp kernels a run launches, compiled before its clock starts."""
    return inflation(p["solver"])


def size_estimate(p: dict) -> dict:
    """One octant face of an octahedron subdivided n times (:func:`warpballoon.mesh.sphere`)."""
    nodes = (p["n"] + 1) * (p["n"] + 2) // 2
    return {"nodes": nodes, "triangles": p["n"] ** 2, "node_steps": nodes * (p["steps"] + 1)}


def material(p):
    return make_material(p["material"], c10=p["c10"], c01=p["c01"], mu=p["mu"], alpha=p["alpha"])


def run(p: dict, out: Path, progress: bool = True) -> dict:
    mat = material(p)
    model = sphere_model(p["radius"], p["thickness"], mat, p["n"], octants=1)
    state = model.initial_state()
    v0 = state.volume
    if p["control"] == "volume":
        loads = v0 * np.linspace(1.0, p["max_stretch"], p["steps"] + 1)[1:] ** 3
    else:
        loads = np.linspace(0.0, p["max_pressure"], p["steps"] + 1)[1:]

    def measure(k, st):
        lam = (st.volume / v0) ** (1.0 / 3.0)
        p_ref = float(sphere_pressure(mat, p["radius"], p["thickness"], lam))
        return {"step": k, "pressure_Pa": st.pressure, "volume_m3": 8.0 * st.volume,
                "stretch": lam, "equator_radius_m": obs.equator_radius(model, st),
                "pole_height_m": obs.pole_height(model, st),
                "max_principal_strain": obs.max_principal_strain(model, st),
                "reference_pressure_Pa": p_ref, "pressure_error": st.pressure / p_ref - 1.0 if k else None,
                "iterations": st.iterations, "residual": st.residual}

    t0 = time.perf_counter()
    with Recorder(out / "observables.csv", model, measure, out if p["vtu"] else None, len(loads) + 1, NAME,
                  progress) as rec:
        rec.record(state)
        final = continuation(model, state, p["control"], loads, solver=p["solver"], tol=p["tol"] or None,
                             on_step=rec)[-1]
    rows = rec.rows
    wall = time.perf_counter() - t0
    lam_ref = np.linspace(1.0, max(r["stretch"] for r in rows), 300)
    plot_curves(out / "pressure_vs_stretch.png", "stretch λ = r/R", "pressure [Pa]", [
        {"x": lam_ref, "y": sphere_pressure(mat, p["radius"], p["thickness"], lam_ref), "label": "closed form"},
        {"x": [r["stretch"] for r in rows], "y": [r["pressure_Pa"] for r in rows], "label": "warpballoon",
         "style": "points"}], f"Spherical balloon, {p['material']}")
    render_surface(out / "final_shape.png", final.x, model.mesh.triangles, obs.stretches(model, final)[:, 0],
                   "stretch_1", mirror=(True, True, True),
                   title=f"Spherical balloon, {p['material']}, {p['control']} control, final state",
                   bar_label="largest principal stretch λ1 [-]")
    errs = [abs(r["pressure_error"]) for r in rows[1:]]
    check_accuracy(max(errs), "the simulated p(λ)", MAX_PRESSURE_ERROR, f"use a larger n than {p['n']}")
    limit = sphere_limit_point(mat, p["radius"], p["thickness"])
    # past the maximum on the curve (a mesh's own maximum lies a little off the closed form's)
    if p["control"] == "pressure" and limit is not None and rows[-1]["stretch"] > limit[0]:
        caution(f"the pressure schedule (up to {p['max_pressure']:.6g} Pa) passes the closed-form pressure maximum "
                f"{limit[1]:.6g} Pa at λ = {limit[0]:.4f}: pressure control cannot follow the curve beyond it "
                f"(use control=volume)")
    return {"max_pressure_error": max(errs), "limit_point": limit, "simulation_wall_time_s": wall,
            "report": [f"{p['material']} sphere: largest p(λ) error {100 * max(errs):.3f} % over {len(errs)} steps "
                       f"up to λ = {rows[-1]['stretch']:.3f}" + (f"; limit point λ = {limit[0]:.4f}, "
                                                                 f"p = {limit[1]:.2f} Pa" if limit else "")]}


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
