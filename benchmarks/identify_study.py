"""The identification study, end to end through the command line: synthetic
sensors from the catheter scene (12 wrinkles, 0.5 µm, continuum tissue, 0–3 kPa) for the
average set, sample 1 and two sets of our own (one fibre-dominated); tissue_c, tissue_k1 and aspect fitted from
0.5× and 2× their values (2×: with a profile scan of aspect first), clean and with 1 %
strain noise (σ = 0.01, seeded, from 0.5×); the wrinkle count picked out of 8, 10, 12, 14, 16
(from 0.5×).  Two commands at a time (two cores).  Prints JSON (one record per
fit: truth, start, fitted values, standard errors, misfit, forward runs, wall time) and
writes it with a markdown table to ``--out``.

    python benchmarks/identify_study.py --out results/identify_study [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

SCENE = "catheter_wrinkled_lumen"
DATA = ["tissue=continuum", "thickness=0.5e-6", "wrinkles=12", "max_pressure=3000", "fine_step=50"]
SETS = {  # name: extra --set of the synthetic run, and the truth of the fitted parameters
    "average": ([], {"tissue_c": 3573.5, "tissue_k1": 1596.6, "aspect": 1e-4}),
    "sample1": (["tissue_set=sample1"], {"tissue_c": 6116.4, "tissue_k1": 2776.3, "aspect": 1e-4}),
    # fibre-dominated (k1 > c): from 0.5× the local fit falls into the second valley
    "own": (["tissue_c=2500", "tissue_k1=4000", "tissue_k2=0.25", "aspect=0.12e-3"],
            {"tissue_c": 2500.0, "tissue_k1": 4000.0, "aspect": 1.2e-4}),
    "own2": (["tissue_c=5000", "tissue_k1=1200", "tissue_k2=0.2", "aspect=0.08e-3"],
             {"tissue_c": 5000.0, "tissue_k1": 1200.0, "aspect": 0.8e-4}),
}
FIT = ("tissue_c", "tissue_k1", "aspect")
# from twice the true amplitude a local fit stalls in a second valley (deeper folds, stiffer
# matrix, softer fibres): those fits profile the amplitude first, over a grid that does not
# hold the true values
SCAN = ["--scan", "aspect=0.04e-3:0.22e-3:5"]


def sh(args: list[str]) -> tuple[int, float, str]:
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "warpballoon.cli", *args], capture_output=True, text=True)
    return r.returncode, time.perf_counter() - t, r.stderr[-2000:]


def sets_args(sets: list[str]) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/identify_study")
    ap.add_argument("--quick", action="store_true", help="the average set only, no enumeration")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    names = ["average"] if a.quick else list(SETS)
    with ThreadPoolExecutor(2) as pool:
        for name, (rc, wall, err) in zip(names, pool.map(
                lambda n: sh(["run", SCENE, "--out", str(out / f"data_{n}"), "--no-progress", "--overwrite"]
                             + sets_args(DATA + SETS[n][0])), names)):
            if rc != 0:
                raise SystemExit(f"synthetic run {name} failed: {err}")
    jobs = []
    for name in names:
        extra, truth = SETS[name]
        # the model the data was taken with, less the fitted values (set as the start)
        model = [s for s in DATA + extra if s.split("=")[0] not in FIT]
        for factor in (0.5, 2.0):
            start = [f"{k}={factor * v!r}" for k, v in truth.items()]
            jobs.append((f"{name}_x{factor:g}", name, model + start, SCAN if factor > 1 else [], truth, factor))
        start = [f"{k}={0.5 * v!r}" for k, v in truth.items()]
        jobs.append((f"{name}_noise", name, model + start, ["--noise", "0.01", "--seed", "1"], truth, 0.5))
    if not a.quick:
        start = [f"{k}={0.5 * v!r}" for k, v in SETS["average"][1].items()]
        model = [s for s in DATA if not s.startswith("wrinkles=")]
        jobs.append(("average_wrinkles", "average", model + start,
                     ["--enumerate", "wrinkles=8,10,12,14,16"], SETS["average"][1], 0.5))

    def fit(job):
        tag, data, sets, more, truth, factor = job
        rc, wall, err = sh(["identify", SCENE, "--sensors", str(out / f"data_{data}" / "sensors.csv"),
                            "--fit", ",".join(FIT), "--out", str(out / tag), "--overwrite", "--no-progress",
                            *more] + sets_args(sets))
        rec = {"case": tag, "data": data, "start_factor": factor, "exit": rc, "wall_s": wall}
        found = out / tag / "identified.json"
        if not found.exists():  # a fit stopped by --max-runs (exit 1) still writes its best point
            return {**rec, "error": err}
        r = json.loads(found.read_text())
        rec["converged"] = r.get("converged", rc == 0)
        rec.update({n: {"true": truth[n], "fitted": r["parameters"][n]["value"],
                        "relative_error": r["parameters"][n]["value"] / truth[n] - 1.0,
                        "standard_error": r["parameters"][n]["standard_error"],
                        "z": (r["parameters"][n]["value"] - truth[n]) / r["parameters"][n]["standard_error"]
                        if r["parameters"][n]["standard_error"] > 0 else None} for n in FIT})
        rec.update(rms_misfit=r["rms_misfit"], noise_level=r["noise_level"], forward_runs=r.get("total_forward_runs", r["forward_runs"]),
                   iterations=r["iterations"], lumped=r.get("lumped_estimates"))
        if "enumerated" in r:
            rec["enumerated"] = r["enumerated"]
        return rec

    # two processes at a time on two cores: the plain fits in pairs, the scans and the
    # enumeration (each on two Dask workers) one after the other
    plain = [j for j in jobs if not j[3]]
    with ThreadPoolExecutor(2) as pool:
        records = list(pool.map(fit, plain))
    records += [fit(j) for j in jobs if j[3]]
    (out / "study.json").write_text(json.dumps(records, indent=1))
    lines = ["| case | exit | converged | c (rel. err, z) | k1 (rel. err, z) | aspect (rel. err, z) | rms misfit | "
             "forward runs | wall s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        cell = lambda n: "–" if n not in r else (f"{r[n]['fitted']:.5g} ({100 * r[n]['relative_error']:+.3f} %, "  # noqa: E731
                                                f"{r[n]['z']:+.2f})" if r[n]["z"] is not None else f"{r[n]['fitted']:.5g}")
        lines.append(f"| {r['case']} | {r['exit']} | {r.get('converged', '–')} | {cell('tissue_c')} | {cell('tissue_k1')} | {cell('aspect')} | "
                     f"{r.get('rms_misfit', float('nan')):.3g} | {r.get('forward_runs', '–')} | {r['wall_s']:.0f} |")
    (out / "study.md").write_text("\n".join(lines) + "\n")
    print(json.dumps(records, indent=1))


if __name__ == "__main__":
    main()
