"""Catheter benchmark (seed 001): one inflation sequence 0–15 kPa (0.5 µm, 12 wrinkles,
default resolution) and the full sweep of 5 thicknesses × 3 lumens on 2 Dask workers.

The baseline measured in the same run is the serial cost of the sweep (the sum of the
runs' own wall times): the JSON gives the sweep's speed-up over it with 2 workers, next
to the wall time, steps and iterations of every run.  The paper's COMSOL runs took 5–74 h
per inflation sequence on 24 cores.  ``--tissue continuum`` runs the two-body model (the
HGO bilayer solid): the single run also reports its unknowns and Newton's time split
(forces and Hessian assembly, of which the two-body contact, factorization, solves).  Prints JSON; ``--out FILE`` also writes it.

    python benchmarks/bench_catheter.py [--quick] [--tissue rigid|compliant|continuum] [--out bench_catheter.json]
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import tempfile
import time
from pathlib import Path

from warpballoon.scenes import load_scene
from warpballoon.scene import execute
from warpballoon.sweep import sweep


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 2 × 1 sweep up to 2 kPa (a smoke test)")
    ap.add_argument("--tissue", default="rigid", choices=("rigid", "compliant", "continuum"))
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    base = [f"tissue={a.tissue}", "vtu=false"] + (["max_pressure=2000"] if a.quick else [])
    thick = "0.5e-6,1.5e-6" if a.quick else "0.5e-6,1.0e-6,1.5e-6,2.0e-6,2.5e-6"
    lumens = "12" if a.quick else "8,12,16"
    result = {"benchmark": "catheter", "machine": platform.processor() or platform.machine(), "tissue": a.tissue}
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        s = execute(load_scene("catheter_wrinkled_lumen"), base + ["thickness=0.5e-6", "wrinkles=12"],
                    Path(tmp) / "single", progress=False)
        result["single_run"] = {"wall_time_s": time.perf_counter() - t, "steps": s["steps"],
                                "iterations": s["iterations"], "lumen_time_s": s["wall_time_lumen_s"],
                                "free_inflation_time_s": s["wall_time_free_s"], "max_baf": s["max_baf"],
                                "unknowns": s["solver"].get("unknowns"), "fire_fallbacks": s["solver"].get("fire_fallbacks"),
                                "newton_time_split_s": s["solver"].get("newton"),
                                "contact_s_within_forces_and_hessian": s.get("contact_time_s")}
        t = time.perf_counter()
        table = sweep("catheter_wrinkled_lumen", [f"thickness={thick}", f"wrinkles={lumens}"], Path(tmp) / "sweep",
                      base, workers=2, progress=False)
        wall = time.perf_counter() - t
        with open(Path(tmp) / "sweep" / "sweep.csv") as fh:
            rows = list(csv.DictReader(fh))
    runs = [{"folder": r["folder"], "status": r["status"],
             "wall_time_s": float(r["wall_time_s"]) if r.get("wall_time_s") else None,
             "steps": int(float(r["steps"])) if r.get("steps") else None,
             "iterations": int(float(r["iterations"])) if r.get("iterations") else None} for r in rows]
    serial = sum(r["wall_time_s"] or 0.0 for r in runs)
    result["sweep"] = {"runs": len(table), "failed": sum(r["status"] != "ok" for r in table),
                       "wall_time_s_2_workers": wall, "serial_sum_of_runs_s": serial,
                       "speedup_vs_serial": serial / wall, "per_run": runs}
    text = json.dumps(result, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
