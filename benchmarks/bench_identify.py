"""Benchmark of the reverse identification: prints JSON.

On synthetic sensors of the catheter scene (12 wrinkles, 0.5 µm, continuum tissue, average
set, 0–3 kPa; ``--quick``: 0–1 kPa): the wall time of one forward run, of one forward run
with the path sensitivities in tissue_c, tissue_k1 and aspect (their ratio: the gradient's
cost relative to a forward run, measured in the same process), and of one three-parameter
identification from half the true values (its forward runs and iterations).

    python benchmarks/bench_identify.py [--quick] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from warpballoon.identify import fit
from warpballoon.measurement import Measurement
from warpballoon.scene import quiet_start, resolve
from warpballoon.scenes import catheter_wrinkled_lumen as sc

FIT = ("tissue_c", "tissue_k1", "aspect")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    quiet_start(False)
    p = resolve(sc.PARAMETERS, {"tissue": "continuum", "max_pressure": "1000" if a.quick else "3000",
                                "fine_step": "50"})
    sc.check(p)
    pressures = np.concatenate([[0.0], sc.schedule(p)])
    sc.simulate_sensors(p, pressures[:2])  # compile the kernels and solve the pre-stretch outside the timings
    t = time.perf_counter()
    data = sc.simulate_sensors(p, pressures)
    forward_s = time.perf_counter() - t
    # the perturbed pre-stretches are part of the gradient's cost: each forward run solves
    # them from its own sector (seed001.simulate_sensors), uncached
    t = time.perf_counter()
    sc.simulate_sensors(p, pressures, FIT)
    gradient_s = time.perf_counter() - t
    cols = sc.sensor_columns(p)
    meas = Measurement("pressure_Pa", pressures, data["strains"], tuple(cols[0]), data["contacts"], tuple(cols[1]))
    truth = {n: sc.parameter_value(p, n) for n in FIT}
    bounds = {n: sc.FIT_PARAMETERS[n](p) for n in FIT}

    def simulate(values):
        r = sc.simulate_sensors({**p, **values}, pressures, FIT)
        return r["strains"], r["jacobian"]

    t = time.perf_counter()
    res = fit(simulate, meas, list(FIT), {n: 0.5 * v for n, v in truth.items()}, bounds, progress=None)
    out = {"benchmark": "identify", "machine": platform.processor() or platform.machine(),
           "steps": int(len(pressures) - 1), "forward_run_s": forward_s, "forward_with_gradient_s": gradient_s,
           "gradient_cost_relative_to_forward": (gradient_s - forward_s) / forward_s,
           "identification": {"wall_s": time.perf_counter() - t, "forward_runs": res["forward_runs"],
                              "iterations": res["iterations"], "rms_misfit": res["rms_misfit"],
                              "relative_errors": {n: res["parameters"][n]["value"] / truth[n] - 1.0 for n in FIT}}}
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
