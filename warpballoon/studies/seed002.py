"""Seed 002 (the bubble-inflation test): a run's curve against the clamped disk's ODE
reference, the report lines of a case, and the paper's reproduction (:func:`plan`,
:func:`claims`).  Pressures in Pa, heights in m, times in s."""

from __future__ import annotations

import math

import numpy as np

from ..reference.clamped_disk import DiskCurve
from .plan import Claim, Sweep


def compare_quasi_static(rows: list[dict], ref: DiskCurve) -> dict:
    """Simulation against the reference: pressure maximum, pole height at the same pressure on the
    rising branch (below 0.95 of the reference maximum), pressure at the same pole height."""
    p = np.array([r["pressure_Pa"] for r in rows])
    h = np.array([r["pole_height_m"] for r in rows])
    k = int(np.argmax(p))
    p_top = ref.max_pressure
    rising = [i for i in range(1, k + 1) if p_top is None or p[i] <= 0.95 * p_top]
    h_err = [abs(h[i] / ref.height_at_pressure(p[i]) - 1.0) for i in rising]
    p_ref = [ref.pressure_at_height(v) for v in h[1:]]
    p_err = [abs(a / b - 1.0) for a, b in zip(p[1:], p_ref) if b is not None]
    return {"reference_max_pressure_Pa": p_top,
            "reference_pole_height_at_max_m": None if ref.top is None else ref.top.pole_height,
            "max_pressure_Pa": float(p[k]),
            "max_pressure_error": None if p_top is None else float(p[k] / p_top - 1.0),
            "pole_height_max_error_below_095pmax": float(max(h_err)) if h_err else None,
            "points_below_095pmax": len(rising),
            "pressure_max_error_at_same_pole_height": float(max(p_err)) if p_err else None,
            "passed_maximum": bool(k < len(p) - 1)}


def quasi_static_report(case: str, c: dict, t_sim: float) -> str:
    if c["reference_max_pressure_Pa"] is None:
        head = f"{case}: no reference pressure maximum below pole stretch 4.5; largest p {c['max_pressure_Pa']:.1f} Pa"
    else:
        head = (f"{case}: p_max {c['max_pressure_Pa']:.1f} Pa (reference {c['reference_max_pressure_Pa']:.1f} Pa, "
                f"error {100 * c['max_pressure_error']:+.2f} %)")
    return (head + f", pole height error below 0.95 p_max {100 * (c['pole_height_max_error_below_095pmax'] or 0):.2f} %"
            f", {t_sim:.1f} s")


def compare_dynamic(rows: list[dict], ref: DiskCurve, low: float = 0.3) -> dict:
    """The dynamic p(h) against the ODE curve: the largest |p/p_ODE(h) − 1| over the written
    steps with p_ODE(h) >= ``low`` · the ODE maximum, and whether the pole passed the height
    of the ODE maximum."""
    h_dense, p_dense = ref.dense(2000)
    top = ref.max_pressure or float(np.max(p_dense))
    errs = []
    for r in rows:
        h = r["pole_height_m"]
        if h is None or not math.isfinite(h) or h > h_dense[-1]:
            continue
        q = float(np.interp(h, h_dense, p_dense))
        if q >= low * top:
            errs.append(abs(r["pressure_Pa"] / q - 1.0))
    h_top = None if ref.top is None else ref.top.pole_height
    return {"pressure_error_vs_ode": max(errs) if errs else None, "points_compared": len(errs),
            "reference_max_pressure_Pa": ref.max_pressure, "reference_pole_height_at_max_m": h_top,
            "passed_maximum_height": bool(h_top is not None and max(r["pole_height_m"] for r in rows) > h_top),
            "max_pressure_Pa": max(r["pressure_Pa"] for r in rows),
            "max_pole_height_m": max(r["pole_height_m"] for r in rows)}


def dynamic_report(case: str, mode: str, res: dict, c: dict) -> str:
    u = res["unstable"]
    flag = ("UNSTABLE at t = {:.3f} s, p = {:.0f} Pa, pole height {} m".format(
        u["time_s"], u["pressure_Pa"], "n/a" if u["pole_height_m"] is None else f"{u['pole_height_m']:.4f}")
        if u else "stable")
    err = c["pressure_error_vs_ode"]
    return (f"{case} {mode}: {flag}; t_end {res['rows'][-1]['time_s']:.3f} s ({res['stop']}), "
            f"dt {res['dt_s']:.3g} s, {res['steps']} steps, max pole height {c['max_pole_height_m']:.4f} m, "
            f"max p {c['max_pressure_Pa']:.0f} Pa (ODE max {c['reference_max_pressure_Pa'] or float('nan'):.0f} Pa), "
            f"p vs ODE p(h) {'n/a' if err is None else f'{100 * err:.2f} %'}, "
            f"energy balance {100 * (res['energy_balance_error'] or 0):.3f} % of the work in, "
            f"{res['wall_time_s']:.1f} s")


# --- the reproduction (warpballoon reproduce seed002) ----------------------------------------

RUNAWAY_PRESSURE = 8700.0  # Pa: above the softer sheet's maximum (8262 Pa, ODE), below the stiffer's (9094 Pa)


def plan(quick: bool) -> list[Sweep]:
    """Fig. 3's quasi-static curves (volume control through the maximum), and Figs. 7-8's
    pair: a gas source and a pressure history that rises past the softer sheet's maximum
    (the paper's history is not given; ours ramps to :data:`RUNAWAY_PRESSURE` in 0.6 s)."""
    mesh = ["n_rings=8"] if quick else []
    return [Sweep("quasi_static", "bubble_inflation", ["control=volume"], mesh + ["vtu=false"]),
            Sweep("dynamic", "bubble_inflation", ["control=both"],
                  mesh + ["vtu=false", f"max_pressure={RUNAWAY_PRESSURE:g}"] + (["duration=0.8"] if quick else []))]


def claims(runs: dict[str, dict], out) -> list[Claim]:
    qs = runs.get("quasi_static/control=volume")
    dyn = runs.get("dynamic/control=both")
    found = []
    if qs is None:
        found.append(Claim("Fig. 3", "pressure maximum", "-", "run failed", "not reproducible", "the run failed"))
    else:
        for case, c in qs["cases"].items():
            a = qs["parameters"]["radius"]
            ratio = c["reference_pole_height_at_max_m"] / a
            found.append(Claim(
                "Fig. 3", f"{c['label']}: at the pressure maximum the bubble height is of the order of the radius; "
                          "beyond it the height rises while the pressure falls",
                "h ≈ a (no number)",
                f"p_max {c['max_pressure_Pa']:.0f} Pa (ODE {c['reference_max_pressure_Pa']:.0f} Pa, "
                f"{100 * c['max_pressure_error']:+.2f} %) at h = {ratio:.2f} a; "
                f"{'passed' if c['passed_maximum'] else 'did not pass'} the maximum",
                "reproduced" if 0.5 < ratio < 2.0 and c["passed_maximum"] else "differs"))
    if dyn is None:
        found.append(Claim("Figs. 7-8", "dynamic pair", "-", "run failed", "not reproducible", "the run failed"))
        return found
    cases = dyn["cases"]
    stiff, soft = sorted({k.rsplit("_", 1)[0].removesuffix("_pressure") for k in cases},
                         key=lambda k: -float(k.split("_")[1]))
    for sheet, fig in ((stiff, "Fig. 7"), (soft, "Fig. 8")):
        gas, hist = cases[f"{sheet}_flow"], cases[f"{sheet}_pressure_history"]
        ours = (f"gas source: {_stability(gas)}; pressure history: {_stability(hist)} "
                f"(max pole height {gas['max_pole_height_m']:.3f} / {hist['max_pole_height_m']:.3f} m)")
        if fig == "Fig. 7":
            both = not gas["unstable"] and not hist["unstable"]
            found.append(Claim(fig, f"{gas['label']}: both formulations give the same, stable inflation",
                               "stable, alike", ours, "reproduced" if both else "differs",
                               "stability compared; the heights are not, our gas inflow is not matched to the "
                               "pressure history" if both else ""))
        else:
            ok = hist["unstable"] is not None and not gas["unstable"]
            found.append(Claim(fig, f"{gas['label']}: the pressure boundary condition becomes unstable, the gas "
                                    "(ALE) solution does not", "unstable after t = 0.6 s", ours,
                               "reproduced" if ok else "differs",
                               "onset time set by our pressure history, not the paper's" if ok else ""))
    return found


def _stability(c: dict) -> str:
    u = c["unstable"]
    return "stable" if u is None else f"unstable from t = {u['time_s']:.3f} s"
