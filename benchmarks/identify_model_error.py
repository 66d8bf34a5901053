"""Identification with model error, end to end through the command line: the data come
from a finer mesh (or another material law) than the model that is fitted, as real data
never come from the fitted model.

* bubble (seed 002): Mooney–Rivlin data (two sets) from ``n_rings`` 32 with 0.5 %
  seeded noise on each reading, C10 and C01 fitted on the default mesh (16) from 0.5× and
  2× the truth; Ogden data (three terms) fitted with Mooney–Rivlin, the bias a user
  should expect;
* plates (seed 000, frictionless): neo-Hookean C10, and Mooney–Rivlin C10 with C01, from
  plate force and pressure against travel, data from n = 60 fitted on the default n = 40.

Two commands at a time (two cores).  Prints JSON (one record per fit: truth, start, the
fitted values, standard errors, errors in % and in standard errors, misfit, forward runs,
wall time) and writes it with a markdown table to ``--out``.

    python benchmarks/identify_model_error.py --out results/identify_model_error [--only bubble|plates]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

BUBBLE = {  # name: (the data run's --set, the truth of the fitted constants or None: another law)
    "mr_a": (["material=mooney_rivlin", "c10=2.2e5", "c01=1.5e4"], {"c10": 2.2e5, "c01": 1.5e4}),
    "mr_b": (["material=mooney_rivlin", "c10=1.2e5", "c01=4.0e4"], {"c10": 1.2e5, "c01": 4.0e4}),
    "ogden": (["material=ogden", "mu=2.4e5,1.2e3,-6e3", "alpha=1.3,5.0,-2.0"], None),
}
PLATES = {
    "nh": (["material=neo_hookean", "c01=0"], {"c10": 0.9e6}),
    "mr": (["material=mooney_rivlin"], {"c10": 0.9e6, "c01": 0.1e6}),
}


def _cli(args: list[str]) -> tuple[int, float, str]:
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "warpballoon.cli", *args, "--no-progress"], capture_output=True,
                       text=True)
    return r.returncode, time.perf_counter() - t, (r.stdout + r.stderr)[-2000:]


def _subset(src: Path, dst: Path, columns: list[str]) -> Path:
    with open(src, newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(dst, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({c: r[c] for c in columns})
    return dst


def _fit(scene: str, data: Path, names: list[str], start: dict, sets: list[str], out: Path, extra=()) -> dict:
    args = ["identify", scene, "--data", str(data), "--fit", ",".join(names), "--out", str(out), "--overwrite",
            *[a for s in sets for a in ("--set", s)], *[a for n, v in start.items() for a in ("--set", f"{n}={v!r}")],
            *extra]
    rc, wall, tail = _cli(args)
    rec = json.loads((out / "identified.json").read_text()) if (out / "identified.json").exists() else None
    return {"rc": rc, "wall_s": wall, "record": rec, "tail": tail if rc else ""}


def bubble_jobs(root: Path):
    jobs = []
    for name, (sets, truth) in BUBBLE.items():
        data = root / f"bubble_{name}_data"
        jobs.append(("data", ["run", "bubble_inflation", "--out", str(data), "--overwrite", "--set", "n_rings=32",
                              "--set", "vtu=false", "--set", "steps=40", *[a for s in sets for a in ("--set", s)]]))
    fits = []
    for name, (sets, truth) in BUBBLE.items():
        data = root / f"bubble_{name}_data" / "observables.csv"
        model = ["material=mooney_rivlin"]
        ref = truth or {"c10": 1.2e5, "c01": 1.0e4}
        for factor in ((0.5, 2.0) if truth else (1.0,)):
            start = {n: v * factor for n, v in ref.items()}
            fits.append((f"bubble {name} from {factor:g}x", "bubble_inflation", data, ["c10", "c01"], start, model,
                         root / f"bubble_{name}_fit_{factor:g}", ["--noise", "0.005", "--seed", "1"], truth))
    return jobs, fits


def plates_jobs(root: Path):
    jobs, fits = [], []
    for name, (sets, truth) in PLATES.items():
        data = root / f"plates_{name}_data"
        jobs.append(("data", ["run", "balloon_between_plates", "--out", str(data), "--overwrite", "--set", "n=60",
                              "--set", "reference=false", "--set", "vtu=false",
                              *[a for s in sets for a in ("--set", s)]]))
        for factor in (0.5, 2.0):
            start = {n: v * factor for n, v in truth.items()}
            fits.append((f"plates {name} from {factor:g}x", "balloon_between_plates", data, list(truth), start, sets,
                         root / f"plates_{name}_fit_{factor:g}", [], truth))
    return jobs, fits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--only", choices=("bubble", "plates"), default=None)
    a = ap.parse_args()
    root = Path(a.out)
    root.mkdir(parents=True, exist_ok=True)
    jobs, fits = [], []
    for kind, make in (("bubble", bubble_jobs), ("plates", plates_jobs)):
        if a.only in (None, kind):
            j, f = make(root)
            jobs += j
            fits += f
    with ThreadPoolExecutor(2) as pool:
        for rc, wall, tail in pool.map(lambda job: _cli(job[1]), jobs):
            if rc:
                raise SystemExit(f"a data run failed:\n{tail}")

    def one(f):
        label, scene, data, names, start, sets, out, extra, truth = f
        if scene == "balloon_between_plates":  # the force and pressure only
            data = _subset(data / "observables.csv", data / "force_pressure.csv",
                           ["plate_displacement_m", "plate_force_N", "pressure_Pa"])
        r = _fit(scene, data, names, start, sets, out, extra)
        rec = r["record"] or {}
        row = {"fit": label, "rc": r["rc"], "wall_s": round(r["wall_s"], 1), "start": start, "truth": truth,
               "forward_runs": rec.get("total_forward_runs"), "rms_misfit": rec.get("rms_misfit"),
               "condition_number_JtJ": rec.get("condition_number_JtJ"), "failure": r["tail"]}
        for n in names:
            v = rec.get("parameters", {}).get(n)
            if v is None:
                continue
            row[n] = v["value"]
            row[f"{n}_se"] = v["standard_error"]
            if truth:
                row[f"{n}_error_pct"] = 100.0 * (v["value"] / truth[n] - 1.0)
                row[f"{n}_error_se"] = (v["value"] - truth[n]) / v["standard_error"] if v["standard_error"] else None
        return row

    with ThreadPoolExecutor(2) as pool:
        records = list(pool.map(one, fits))
    text = json.dumps(records, indent=1)
    print(text)
    (root / "identify_model_error.json").write_text(text + "\n")
    lines = ["| fit | C10 | C01 | rms misfit | forward runs | wall s |", "|---|---|---|---|---|---|"]
    for r in records:
        cells = []
        for n in ("c10", "c01"):
            if n not in r:
                cells.append("–")
            elif r["truth"]:
                cells.append(f"{r[n]:.5g} ({r[n + '_error_pct']:+.2f} %, {r[n + '_error_se']:+.2f} se)")
            else:
                cells.append(f"{r[n]:.5g} ± {r[n + '_se']:.2g}")
        lines.append(f"| {r['fit']} | {cells[0]} | {cells[1]} | {r['rms_misfit']:.3g} | {r['forward_runs']} | "
                     f"{r['wall_s']} |")
    (root / "identify_model_error.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
