"""Cost growth with mesh size: the plates scene and the free sphere under volume control.

For each n (divisions of an octant edge):

* ``plates``: the default ``balloon_between_plates`` run (frictionless, 8 displacement
  steps, no reference, no VTU): unknowns, Newton iterations (and how many reused the
  factorized tangent: chord steps), the time per iteration split into forces, Hessian,
  factorization and solves, the contact phase and the whole run.  The runs are repeated
  (``--repeat``, default 3; the sizes in turn) and the median contact phase reported with
  its range: on a shared 2-core machine single timings scatter by ±10 %.
* ``sphere``: the free Mooney–Rivlin octant inflated under volume control to stretch 3 in
  8 steps, with the same split.
* ``old_path``: on the sphere's final bordered tangent [Kₜ −b; −bᵀ 0], the solve as it was
  before the solver-core issue (the bordered matrix built with a dense row and column and
  handed to SuperLU with COLAMD, refactored from scratch) against the current one
  (factorization with the symbolic analysis reused, Schur complement on the border),
  both timed here on the same matrix.

Then the fitted cost exponents (time ∝ unknowns^k) of the contact phase, the whole runs,
the factorization and the old solve.  Prints JSON; ``--quick`` stops at n = 80.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import warp as wp

wp.config.log_level = wp.LOG_WARNING

from warpballoon import linalg  # noqa: E402
from warpballoon.materials import MooneyRivlin  # noqa: E402
from warpballoon.model import Control  # noqa: E402
from warpballoon.scene import execute  # noqa: E402
from warpballoon.scenes import balloon_between_plates as plates  # noqa: E402
from warpballoon.setups import sphere_model  # noqa: E402
from warpballoon.solvers.loadstep import continuation  # noqa: E402


def per_iteration(record: dict) -> dict:
    nw = record["newton"]
    it = max(nw["iterations"], 1)
    return {"unknowns": record["unknowns"], "newton_iterations": nw["iterations"],
            "factorizations": nw["factorizations"], "chord_steps": nw["chord_steps"],
            "symbolic_analyses": record["symbolic_analyses"],
            **{f"{k[:-2]}_ms_per_iteration": 1e3 * nw[k] / it for k in ("forces_s", "hessian_s", "factorize_s",
                                                                       "solve_s")}}


def plates_once(n: int) -> tuple[dict, float]:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        summary = execute(plates, {"n": n, "steps": 8, "reference": False, "vtu": False}, d, progress=False)
        return summary["runs"][0], time.perf_counter() - t0


def bench_plates(sizes: list[int], repeat: int) -> list[dict]:
    """The plates rows, the sizes taken in turn ``repeat`` times (so that a slow spell of
    the machine falls on all of them), with the median contact phase and its range."""
    runs = {n: [] for n in sizes}
    for _ in range(repeat):
        for n in sizes:
            runs[n].append(plates_once(n))
    rows = []
    for n in sizes:
        phases = [run["wall_time_s"] for run, _ in runs[n]]
        run = runs[n][-1][0]
        sq = run["solver"]["squeeze"]
        rows.append({"n": n, **per_iteration(sq), "contact_phase_s": float(np.median(phases)),
                     "contact_phase_range_s": [min(phases), max(phases)],
                     "whole_run_s": float(np.median([t for _, t in runs[n]])),
                     "soft_contact_starts": sq["soft_contact_starts"],
                     "preinflation_newton_iterations": run["solver"]["preinflation"]["newton"]["iterations"],
                     "max_force_balance_error": run["max_force_balance_error"], "linear_solver": sq["linear_solver"]})
    return rows


def bench_sphere(n: int) -> tuple[dict, tuple]:
    model = sphere_model(0.05, 3e-4, MooneyRivlin(0.9e6, 0.1e6), n, octants=1, pole_grading=0.4)
    st = model.initial_state()
    loads = st.volume * np.linspace(1.0, 3.0, 9)[1:] ** 3
    record = {}
    t0 = time.perf_counter()
    final = continuation(model, st, "volume", loads, record=record)[-1]
    wall = time.perf_counter() - t0
    # the final bordered system, for the old-path comparison
    t = model.bc.reduced_basis()
    a = (t.T @ model.hessian(final.x, Control(pressure=final.pressure), final.history) @ t).tocsc()  # full
    b = t.T @ model.volume_gradient(final.x).ravel()
    _, f = model.energy_forces(final.x, Control(pressure=final.pressure), final.history)
    rhs = np.append(t.T @ f.ravel() + 1e-3 * b, 1e-3 * final.volume)
    return {"n": n, **per_iteration(record), "whole_run_s": wall, "pressure_Pa": final.pressure}, (a, b, rhs)


def best(fun, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t)
    return min(times), out


def bench_old_path(n: int, system) -> dict:
    a, b, rhs = system
    bc = sp.csc_matrix(b[:, None])

    def old():
        m = sp.bmat([[a, -bc], [-bc.T, None]], format="csc")
        return spla.spsolve(m, rhs)

    solver = linalg.make_solver()
    upper = sp.triu(a, format="csr")  # what the model assembles
    solver.factorize(upper)  # the symbolic analysis, once per pattern as in a run

    def new():
        solver.factorize(upper)
        dq, dp = linalg.solve_bordered(solver, b, 0.0, rhs[:-1], rhs[-1])
        return np.append(dq, dp)

    t_old, x_old = best(old)
    t_new, x_new = best(new)
    m = sp.bmat([[a, -bc], [-bc.T, None]], format="csr")
    res = lambda x: float(np.linalg.norm(m @ x - rhs) / np.linalg.norm(rhs))
    return {"n": n, "unknowns": a.shape[0] + 1, "old_superlu_colamd_s": t_old, "new_s": t_new,
            "speedup": t_old / t_new, "old_residual": res(x_old), "new_residual": res(x_new),
            "new_solver": solver.name}


def exponent(rows, key, size="unknowns") -> float | None:
    pts = [(r[size], r[key]) for r in rows if r.get(key)]
    if len(pts) < 2:
        return None
    u, t = np.log(np.array(pts)).T
    return float(np.polyfit(u, t, 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n = 20, 40, 80 only")
    ap.add_argument("--sizes", default=None, help="comma-separated n (default 20,40,80,160,240)")
    ap.add_argument("--repeat", type=int, default=3, help="plates runs per size (median reported)")
    ap.add_argument("--plates-only", action="store_true", help="skip the sphere and the old-path solve")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args(argv)
    sizes = [int(v) for v in a.sizes.split(",")] if a.sizes else ([20, 40, 80] if a.quick else [20, 40, 80, 160, 240])
    result = {"benchmark": "scaling", "machine": platform.machine(), "linear_solver": linalg.default_name(),
              "plates": [], "sphere": [], "old_path": []}
    if a.repeat < 1:
        ap.error("--repeat must be >= 1")
    result["plates"] = bench_plates(sizes, a.repeat)
    for n in [] if a.plates_only else sizes:
        row, system = bench_sphere(n)
        result["sphere"].append(row)
        result["old_path"].append(bench_old_path(n, system))
    pl = result["plates"]
    result["exponents"] = {
        "plates_contact_phase": exponent(pl, "contact_phase_s"), "plates_whole_run": exponent(pl, "whole_run_s"),
        "plates_factorize_per_iteration": exponent(pl, "factorize_ms_per_iteration"),
        "sphere_whole_run": exponent(result["sphere"], "whole_run_s"),
        "old_solve": exponent(result["old_path"], "old_superlu_colamd_s"),
        "new_solve": exponent(result["old_path"], "new_s")}
    by_n = {r["n"]: r for r in pl}
    if 40 in by_n and 160 in by_n:
        result["plates_contact_phase_160_over_40"] = by_n[160]["contact_phase_s"] / by_n[40]["contact_phase_s"]
        # the least favourable pairing of the repeats: slowest n = 160 over fastest n = 40
        result["plates_contact_phase_160_over_40_worst"] = (by_n[160]["contact_phase_range_s"][1]
                                                            / by_n[40]["contact_phase_range_s"][0])
    text = json.dumps(result, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
