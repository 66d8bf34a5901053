"""Mesh study of the catheter scene with continuum tissue (seed 001 Appendix 3 style).

Three resolutions, each twice as fine as the last in every direction (balloon and tissue
elements around the sector, elements across the dense and the loose layer): max BAF, max
CCF, the dense layer's largest element σ1 and its largest through-thickness mean σ1 over
the 0–15 kPa sequence (0.5 µm, 12 wrinkles,
average tissue), the observed order of convergence p = log2(|f1 − f2| / |f2 − f3|), and
each level's difference from the Richardson estimate f3 + (f3 − f2)/(2^p − 1).  The cost
is given as the ratio of each run's wall time to the coarsest run's, measured in the
same invocation.  Prints JSON; ``--out FILE`` also writes it.

    python benchmarks/mesh_study_catheter.py [--levels 48,96,192] [--set contact=augmented ...] [--out mesh_study.json]

Each run also reports its FIRE fallbacks and its solves (``contact_passes``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from warpballoon.scenes import load_scene
from warpballoon.scene import execute

QUANTITIES = ("max_baf", "max_ccf", "max_tissue_principal_stress_Pa", "max_tissue_mean_principal_stress_Pa")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="48,96,192", help="n_theta of the three levels (elements per quarter)")
    ap.add_argument("--set", action="append", default=[], help="further scene parameters, key=value")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    levels = [int(v) for v in a.levels.split(",")]
    if len(levels) != 3:
        raise SystemExit("give three levels")
    scene = load_scene("catheter_wrinkled_lumen")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in levels:
            f = n / levels[1]  # the middle level is the scene's default resolution
            sets = ["tissue=continuum", "free_inflation=false", f"n_theta={n}",
                    f"tissue_dense_elements={max(1, round(4 * f))}", f"tissue_loose_elements={max(1, round(12 * f))}",
                    *a.set]
            t = time.perf_counter()
            s = execute(scene, sets, Path(tmp) / f"n{n}", progress=False)
            runs.append({"n_theta": n, "unknowns": s["unknowns"], "steps": s["steps"],
                         "fire_fallbacks": s["solver"]["fire_fallbacks"], "contact_passes": s["contact_passes"],
                         "wall_time_s": time.perf_counter() - t, **{q: s[q] for q in QUANTITIES},
                         "pressure_at_max_baf_Pa": s["pressure_at_max_baf_Pa"]})
    for r in runs:
        r["time_vs_coarsest"] = r["wall_time_s"] / runs[0]["wall_time_s"]
    study = {}
    for q in QUANTITIES:
        f1, f2, f3 = (r[q] for r in runs)
        entry = {"values": [f1, f2, f3]}
        if abs(f2 - f3) > 0 and abs(f1 - f2) > 0 and np.sign(f1 - f2) == np.sign(f2 - f3):
            p = float(np.log2(abs(f1 - f2) / abs(f2 - f3)))
            extrapolated = f3 + (f3 - f2) / (2.0**p - 1.0) if p > 0 else None
            entry.update(observed_order=p, richardson=extrapolated,
                         relative_error=[None if extrapolated is None else abs(v / extrapolated - 1.0)
                                         for v in (f1, f2, f3)])
        else:
            entry["observed_order"] = None  # not monotone: no asymptotic estimate
            entry["relative_change_fine"] = abs(f3 / f2 - 1.0)
        study[q] = entry
    text = json.dumps({"benchmark": "mesh_study_catheter", "runs": runs, "convergence": study}, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
