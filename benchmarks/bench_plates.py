"""Plates benchmark: the default balloon_between_plates run (frictionless and μ = 0.3, the two
side by side on 2 cores, one process each), the cost of finite friction (the squeeze at
μ = 0.1, 0.3 and 1 over the no-slip squeeze, one after another in this process, at the
default travel and, with ``--deep``, to seed 000's 60° contact angle) and the contact
kernel's cost per node against a vectorised numpy baseline of the same plane-penalty force,
all measured in the same run.  Prints JSON; ``--out FILE`` also writes it.

    python benchmarks/bench_plates.py [--quick] [--deep] [--out bench_plates.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import warp as wp

from warpballoon.colliders import Plane, WrinkledLumen
from warpballoon.contact import ContactTerm
from warpballoon.model import Control
from warpballoon.mesh import cylinder



def numpy_plane_forces(x, k, z0):
    """Penalty force of a plate z = z0 (normal −z) on every node, numpy (baseline)."""
    d = z0 - x[:, 2]
    f = np.zeros_like(x)
    f[:, 2] = np.where(d < 0, k * d, 0.0)
    return f


def _best(fun, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t)
    return min(times)


def contact_kernel_cost(n_theta: int, repeat: int) -> dict:
    m = cylinder(1e-3, 1e-3, n_theta, n_theta // 2, "full")
    rng = np.random.default_rng(0)
    x = m.vertices * (1.0 + 0.15 * rng.random((m.n_nodes, 1)))
    xw = wp.array(x, dtype=wp.vec3d)
    f = wp.zeros(m.n_nodes, dtype=wp.vec3d)
    e = wp.zeros(1, dtype=wp.float64)
    out = {"nodes": m.n_nodes}
    k = np.full(m.n_nodes, 10.0)
    for name, col in (("plane", Plane((0, 0, 1.05e-3), (0, 0, -1.0))),
                      ("wrinkled_lumen", WrinkledLumen(1.111e-3, 0.25e-3, 12))):
        for mu in (0.0, 0.3):
            term = ContactTerm(m, col, friction=mu, stiffness=k)
            control = Control()
            history, _ = term.commit(x, control, term.initial_history(x, control))
            term.add_forces(xw, f, e, control, history)  # compile
            wp.synchronize()

            def run():
                f.zero_()
                term.add_forces(xw, f, e, control, history)
                wp.synchronize()

            out[f"{name}_mu{mu:g}_ns_per_node"] = 1e9 * _best(run, repeat) / m.n_nodes
    t_np = _best(lambda: numpy_plane_forces(x, k, 1.05e-3), repeat)
    out["numpy_plane_ns_per_node"] = 1e9 * t_np / m.n_nodes
    out["plane_speedup_vs_numpy"] = out["numpy_plane_ns_per_node"] / out["plane_mu0_ns_per_node"]
    return out


def _scene_run(args):
    import warpballoon.scenes.balloon_between_plates as plates
    from warpballoon.scene import execute

    mu, sets = args
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        s = execute(plates, [f"friction={mu}", "vtu=false", "reference=false"] + sets, tmp, progress=False)
        wall = time.perf_counter() - t
    run = s["runs"][0]
    return {"friction": mu, "wall_time_s": wall, "squeeze_time_s": run["wall_time_s"], "steps": run["steps"],
            "newton_iterations": run["newton_iterations"]}


def friction_cost(sets: list[str]) -> dict:
    """Squeeze time and Newton iterations at μ = 0.1, 0.3 and 1 against the no-slip run with
    the same ``sets`` (the baseline, run first and last: its mean)."""
    _scene_run((0.0, ["n=8", "steps=2", "preinflation_steps=2"]))  # compile outside the clock
    runs = [_scene_run((mu, sets)) for mu in (float("inf"), 0.1, 0.3, 1.0, float("inf"))]
    base = 0.5 * (runs[0]["squeeze_time_s"] + runs[-1]["squeeze_time_s"])
    its = runs[0]["newton_iterations"]
    return {"sets": sets, "no_slip_squeeze_s": [runs[0]["squeeze_time_s"], runs[-1]["squeeze_time_s"]],
            **{f"mu{r['friction']:g}": {"squeeze_s": r["squeeze_time_s"], "vs_no_slip": r["squeeze_time_s"] / base,
                                        "newton_iterations": r["newton_iterations"],
                                        "iterations_vs_no_slip": r["newton_iterations"] / its} for r in runs[1:-1]}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke test)")
    ap.add_argument("--deep", action="store_true", help="also the squeeze to a 60° contact angle (0.11 m, 40 steps)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    sets = ["n=16", "steps=4"] if a.quick else []
    result = {"benchmark": "plates", "machine": platform.processor() or platform.machine(),
              "contact_kernel": contact_kernel_cost(60 if a.quick else 600, 3 if a.quick else 7)}
    t = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        result["scene_runs"] = list(pool.map(_scene_run, [(0.0, sets), (0.3, sets)]))
    result["both_runs_wall_time_s_2_cores"] = time.perf_counter() - t
    result["friction_cost"] = [friction_cost(sets)] + ([friction_cost(["max_displacement=0.11", "steps=40"])]
                                                       if a.deep else [])
    text = json.dumps(result, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
