"""Seed 002 (the bubble-inflation test): a run's curve against the clamped disk's ODE
reference, the report lines of a case, and the paper's reproduction (:func:`plan`,
:func:`claims`).  Pressures in Pa, heights in m, times in s."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import observables as obs
from ..io import Recorder, read_time_series
from ..loads import ControlVolumeGas, GaugeGas
from ..materials import MAX_OGDEN_TERMS, Material, make_material
from ..model import Control, State
from ..plots import plot_panels
from ..protocol import DataColumns
from ..scene import ignored
from ..reference.clamped_disk import DiskCurve
from ..setups import clamped_disk_model
from ..solvers.dynamics import EnergyLedger, explicit_run, stable_time_step, verlet_init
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


# --- the scene's cases and settings -----------------------------------------------------

MATERIALS = ("neo_hookean", "mooney_rivlin", "ogden")
DYNAMIC = ("pressure_history", "flow", "both")
QUASI_STATIC_ONLY = ("steps", "solver", "tol")
DYNAMIC_ONLY = ("density", "damping", "duration", "dt_safety", "output_dt", "burst_stretch", "instability_margin")
HISTORY_ONLY = ("rise_time", "pressure_table")
FLOW_ONLY = ("mass_flow", "flow_table", "gas_temperature", "gamma", "gas_law", "ambient_pressure", "chamber_volume")


def values_of(p: dict, key: str) -> tuple:
    v = p[key]
    return tuple(v) if isinstance(v, (list, tuple, np.ndarray)) else (v,)


def _fmt(values) -> str:
    return ", ".join(f"{v:g}" for v in values)


def cases(p: dict) -> list[tuple[str, str, Material]]:
    """(case key, human-readable label, material) for every curve of the run."""
    name = p["material"]
    if name == "ogden":
        mu, alpha = values_of(p, "mu"), values_of(p, "alpha")
        return [("ogden", f"Ogden μ = ({_fmt(mu)}) Pa, α = ({_fmt(alpha)})",
                 make_material("ogden", mu=tuple(map(float, mu)), alpha=tuple(map(float, alpha))))]
    out = []
    for c10 in values_of(p, "c10"):
        c10 = float(c10)
        if name == "neo_hookean":
            out.append((f"c10_{c10:g}", f"neo-Hookean C10 = {c10:g} Pa", make_material(name, c10=c10)))
        else:
            c01 = float(p["c01"])
            out.append((f"c10_{c10:g}_c01_{c01:g}", f"Mooney-Rivlin C10 = {c10:g} Pa, C01 = {c01:g} Pa",
                        make_material(name, c10=c10, c01=c01)))
    return out


def check_cases(p: dict, default_c10: tuple) -> None:
    """The material of the bubble scene's parameters ``p``: one Ogden case (``mu``, ``alpha``)
    or a list of C10 values (with one ``c01`` for Mooney-Rivlin), no constant the material
    ignores (``default_c10`` is the scene's default list)."""
    name = p["material"]
    if name not in MATERIALS:
        raise ValueError(f"material must be one of {', '.join(MATERIALS)}, got {name!r}")
    c10, mu, alpha = values_of(p, "c10"), values_of(p, "mu"), values_of(p, "alpha")
    c01 = float(p["c01"])
    if name == "ogden":
        if c10 != default_c10:
            raise ValueError(f"c10 = {','.join(map(str, c10))} does not apply to material=ogden (it takes mu "
                             "and alpha); set material=neo_hookean or mooney_rivlin to use c10")
        if c01 != 0.0:
            raise ValueError(f"c01 = {p['c01']} applies only to material=mooney_rivlin, not ogden")
        if not mu or len(mu) != len(alpha) or len(mu) > MAX_OGDEN_TERMS:
            raise ValueError(f"material=ogden needs mu and alpha of equal length, 1 to {MAX_OGDEN_TERMS} terms; "
                             f"got {len(mu)} mu and {len(alpha)} alpha")
        for r, (m, a) in enumerate(zip(mu, alpha)):
            m, a = float(m), float(a)
            if a == 0.0 or m * a <= 0.0:
                raise ValueError(f"Ogden term {r}: mu = {m:g} Pa, alpha = {a:g} must have mu*alpha > 0 "
                                 "(alpha non-zero, mu of the sign of alpha)")
    else:
        for key, v in (("mu", mu), ("alpha", alpha)):
            if v:
                raise ValueError(f"{key} = {','.join(map(str, v))} applies only to material=ogden, "
                                 f"not {name}")
        if not c10:
            raise ValueError(f"c10 needs at least one value for material={name}")
        for v in c10:
            if v <= 0:
                raise ValueError(f"c10 values must be positive, got {v} (in c10 = {','.join(map(str, c10))})")
        if len(set(c10)) != len(c10):
            raise ValueError(f"c10 lists a value twice: {','.join(map(str, c10))}")
        if name == "mooney_rivlin" and c01 <= 0:
            raise ValueError(f"material=mooney_rivlin needs c01 > 0, got c01 = {p['c01']}")
        if name == "neo_hookean" and c01 != 0.0:
            raise ValueError(f"c01 = {p['c01']} applies only to material=mooney_rivlin, not neo_hookean")
    cases(p)


def check_used(p: dict, parameters: list) -> None:
    """Refuse a setting (one that differs from its default) that the run would ignore: the
    dynamic modes' under quasi-static control and conversely, the ramp's beside a
    ``pressure_table``, ``mass_flow`` beside a ``flow_table``, ``gamma`` of an isothermal gas."""
    control = p["control"]
    setting = f"control={control}"
    if control in DYNAMIC:
        ignored(p, parameters, QUASI_STATIC_ONLY + ("max_volume",), setting, "control=volume or pressure")
    else:
        ignored(p, parameters, DYNAMIC_ONLY + HISTORY_ONLY + FLOW_ONLY, setting,
                "control=pressure_history, flow or both")
    if control == "volume":
        ignored(p, parameters, ("max_pressure",), setting, "control=pressure, pressure_history or both")
    if control == "pressure":
        ignored(p, parameters, ("max_volume",), setting, "control=volume")
    if control == "flow":
        ignored(p, parameters, HISTORY_ONLY + ("max_pressure",), setting, "control=pressure_history or both")
    if control == "pressure_history":
        ignored(p, parameters, FLOW_ONLY, setting, "control=flow or both")
    if control in ("pressure_history", "both") and p["pressure_table"]:
        ignored(p, parameters, ("max_pressure", "rise_time"), f"pressure_table={p['pressure_table']}",
                "an empty pressure_table (the ramp)")
    if control in ("flow", "both") and p["flow_table"]:
        ignored(p, parameters, ("mass_flow",), f"flow_table={p['flow_table']}", "an empty flow_table")
    if control in ("flow", "both") and p["gas_law"] == "isothermal":
        ignored(p, parameters, ("gamma",), "gas_law=isothermal", "gas_law=adiabatic")



# --- the dynamic runs (seed 002 section 5) -------------------------------------------

TABLE_COLUMNS = {"pressure_table": "pressure_Pa", "flow_table": "mass_flow_kg_s"}


def read_table(path: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, values) of a ``pressure_table`` or ``flow_table`` (flows >= 0)."""
    t, v = read_time_series(path, TABLE_COLUMNS[key], key)
    if key == "flow_table" and np.any(v < 0):
        raise ValueError(f"{key} = {path!r}: {TABLE_COLUMNS[key]} must be >= 0 (no outflow), got {v.min():g}")
    return t, v


def check_dynamic(p: dict) -> None:
    """The dynamic modes' parameters (called by :func:`check`)."""
    for key in ("density", "duration", "rise_time", "gas_temperature", "ambient_pressure", "chamber_volume",
                "output_dt"):
        if float(p[key]) <= 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    for key in ("damping", "mass_flow"):
        if float(p[key]) < 0:
            raise ValueError(f"{key} must be >= 0, got {p[key]}")
    if float(p["instability_margin"]) < 0:
        raise ValueError(f"instability_margin must be >= 0, got {p['instability_margin']}")
    if not 0.0 < float(p["dt_safety"]) <= 1.0:
        raise ValueError(f"dt_safety must be in (0, 1], got {p['dt_safety']}")
    if float(p["gamma"]) <= 1.0:
        raise ValueError(f"gamma must exceed 1, got {p['gamma']}")
    if float(p["burst_stretch"]) <= 1.0:
        raise ValueError(f"burst_stretch must exceed 1, got {p['burst_stretch']}")
    if p["gas_law"] not in ("adiabatic", "isothermal"):
        raise ValueError(f"gas_law must be 'adiabatic' or 'isothermal', got {p['gas_law']!r}")
    for key in TABLE_COLUMNS:
        if not isinstance(p[key], str):
            raise ValueError(f"{key} must be a file name, got {p[key]!r}")
        if p[key]:
            read_table(p[key], key)


def pressure_history(p: dict):
    """p(t) in Pa: the table's, or the smooth ramp to max_pressure over rise_time."""
    if p["pressure_table"]:
        t, v = read_table(p["pressure_table"], "pressure_table")
        return lambda s: float(np.interp(s, t, v))
    pmax, rise = float(p["max_pressure"]), float(p["rise_time"])
    return lambda s: pmax * 0.5 * (1.0 - math.cos(math.pi * min(s / rise, 1.0)))


def mass_flow(p: dict):
    """ṁ(t) in kg/s: the table's or the constant."""
    if p["flow_table"]:
        t, v = read_table(p["flow_table"], "flow_table")
        return lambda s: float(np.interp(s, t, v))
    return float(p["mass_flow"])


def dynamic_inflation(p: dict, material: Material, mode: str, csv_writer, out: Path | None, progress: bool, case: str,
             ref: DiskCurve | None = None) -> dict:
    """One explicit run (``mode`` pressure_history or flow); returns its rows and records.

    Written every ``output_dt``: time, pressure (gauge), pole height, volume, gas mass,
    kinetic, strain and dissipated energy and the work in (whole sheet, J).  ``ref`` (the
    ODE curve) gives the instability test."""
    model = clamped_disk_model(p["radius"], p["thickness"], material, p["n_rings"], density=float(p["density"]))
    step_info = stable_time_step(model, float(p["dt_safety"]))
    # the largest dt below the stable one that divides output_dt: written steps at k·output_dt
    every = max(1, int(math.ceil(float(p["output_dt"]) / step_info["dt_s"] - 1e-9)))
    dt = float(p["output_dt"]) / every
    step_info["dt_s"] = dt
    n_steps = int(math.ceil(float(p["duration"]) / dt - 1e-9))
    recorder = Recorder(csv_writer, model, vtu=out / case if (p["vtu"] and out is not None) else None, progress=False)
    pole = model.mesh.node_sets["pole"][0]
    state = model.initial_state()
    gas = p_of_t = None
    if mode == "flow":
        gas = GaugeGas(ControlVolumeGas(mass_flow(p), float(p["gas_temperature"]), p["gas_law"], float(p["gamma"]),
                                        volume_factor=4.0), float(p["ambient_pressure"]), float(p["chamber_volume"]))
        s = verlet_init(model, state, Control(), gas, gas.fill(state.volume))
    else:
        p_of_t = pressure_history(p)
        s = verlet_init(model, state, Control(pressure=p_of_t(0.0)))
    ledger = EnergyLedger(model, float(p["damping"]), scale=4.0)
    if ref is not None and ref.top is not None:
        h_top = ref.top.pole_height
        h_dense, p_dense = ref.dense(2000)
    else:
        h_top = None
    margin = float(p["instability_margin"])
    rows, watch = [], {"unstable": None, "stop": "duration"}

    def row_of(k, x, vel, vol, pressure):
        st = State(x=x, v=vel, pressure=pressure, volume=vol)
        energy = float(s.e.numpy()[0])
        lam1 = float(np.max(obs.stretches(model, st)[:, 0]))
        kin = ledger.kinetic(vel)
        strain = 4.0 * (energy + pressure * vol)
        return st, {"case": case, "mode": mode, "step": k, "time_s": s.time, "pressure_Pa": pressure,
                    "pole_height_m": float(x[pole, 2]), "volume_m3": 4.0 * vol,
                    "gas_mass_kg": s.gas.mass if gas is not None else None,
                    "gas_temperature_K": s.gas.temperature if gas is not None else None,
                    "kinetic_energy_J": kin, "strain_energy_J": strain, "work_in_J": ledger.work_in,
                    "dissipated_J": ledger.dissipated,
                    "energy_balance_J": ledger.work_in - strain - kin - ledger.dissipated,
                    "stretch": lam1}

    def on_step(f) -> bool:
        written = f.k % every == 0 or f.k == n_steps
        x = f.positions() if (written or not f.finite or h_top is not None) else None
        if x is not None and f.finite and watch["unstable"] is None and h_top is not None:
            h = float(x[pole, 2])
            if h > h_top and f.pressure > (1.0 + margin) * float(np.interp(h, h_dense, p_dense)):
                watch["unstable"] = {"time_s": f.time, "pressure_Pa": f.pressure, "pole_height_m": h}
        if not f.finite:
            watch["stop"] = "diverged (non-finite state)"
            watch["unstable"] = watch["unstable"] or {"time_s": f.time, "pressure_Pa": f.pressure,
                                                      "pole_height_m": None}
            return True
        # a runaway bursts within a few written steps
        burst = watch["unstable"] is not None and x is not None and \
            float(np.max(obs.stretches(model, State(x=x, v=f.v))[:, 0])) > float(p["burst_stretch"])
        if written or burst:
            st, row = row_of(f.k, x, f.v, f.volume, f.pressure)
            recorder.write(row, st)
            rows.append(row)
            bar.update(every)
            if row["stretch"] > float(p["burst_stretch"]):
                watch["stop"] = f"burst (largest principal stretch {row['stretch']:.3g} > {p['burst_stretch']:g})"
                return True
        return False

    st, row = row_of(0, s.x.numpy(), s.v.numpy().copy(), model.pressure.volume(s.x), float(s.control.pressure))
    recorder.write(row, st)
    rows.append(row)
    t_wall = time.perf_counter()
    bar = tqdm(total=n_steps, desc=f"bubble_inflation {case} {mode}", disable=not progress, leave=False, mininterval=0.5)
    try:
        end = explicit_run(model, s, dt, n_steps, on_step, float(p["damping"]), pressure_at=p_of_t, gas=gas,
                            ledger=ledger)
    finally:
        bar.close()
        recorder.close()
    t_wall = time.perf_counter() - t_wall
    last = rows[-1]
    work = last["work_in_J"]
    return {"model": model, "rows": rows, "unstable": watch["unstable"], "stop": watch["stop"], "dt_s": dt,
            "time_step": step_info, "steps": end.k, "triangles": 4 * model.mesh.n_triangles, "wall_time_s": t_wall,
            "energy_balance_error": abs(last["energy_balance_J"]) / work if work > 0 else None,
            "max_energy_balance_error": (max(abs(r["energy_balance_J"]) for r in rows) / max(r["work_in_J"] for r in rows)
                                         if work > 0 else None),
            "final": State(x=s.x.numpy(), v=end.v, pressure=end.pressure, volume=end.volume)}

def dynamic_summary(res: dict, ref: DiskCurve, label: str, mode: str) -> dict:
    """A dynamic run's entry of ``summary.json``: its comparison with the ODE curve and its records."""
    rows = res["rows"]
    c = compare_dynamic(rows, ref)
    c.update(label=label, mode=mode, unstable=res["unstable"], stop=res["stop"], time_step=res["time_step"],
             dt_s=res["dt_s"], steps=res["steps"], triangles=res["triangles"],
             simulation_wall_time_s=res["wall_time_s"], steps_per_s=res["steps"] / max(res["wall_time_s"], 1e-12),
             end_time_s=rows[-1]["time_s"], energy_balance_error=res["energy_balance_error"],
             max_energy_balance_error=res["max_energy_balance_error"], work_in_J=rows[-1]["work_in_J"],
             dissipated_J=rows[-1]["dissipated_J"])
    return c


class DynamicFigures:
    """Figs. 7-8 as the runs come: pole height against time (a panel per sheet) and
    pressure against pole height over the ODE curves."""

    def __init__(self):
        self.panels, self.pv_curves = [], []

    def reference(self, ref: DiskCurve, label: str) -> None:
        h_ref, p_ref = ref.dense()
        colour = f"C{len(self.panels) % 10}"
        self.pv_curves.append({"x": h_ref, "y": p_ref, "label": f"ODE, {label}", "color": colour, "lw": 5.0,
                               "alpha": 0.3})
        self.panels.append({"title": label, "curves": []})
        if ref.top is not None:
            self.panels[-1]["hlines"] = [(ref.top.pole_height, "height at the ODE pressure maximum")]

    def run(self, res: dict, label: str, mode: str) -> None:
        rows, u, panel = res["rows"], res["unstable"], self.panels[-1]
        style = "-" if mode == "flow" else "--"
        name = "gas source (control volume)" if mode == "flow" else "pressure history"
        panel["curves"].append({"x": [r["time_s"] for r in rows], "y": [r["pole_height_m"] for r in rows],
                                "label": name, "color": f"C{len(panel['curves'])}", "linestyle": style,
                                "marker_at": None if u is None else (u["time_s"], u["pole_height_m"])})
        self.pv_curves.append({"x": [r["pole_height_m"] for r in rows], "y": [r["pressure_Pa"] for r in rows],
                               "label": f"{name}, {label}", "color": f"C{(len(self.panels) - 1) % 10}",
                               "linestyle": style, "lw": 1.2,
                               "marker_at": None if u is None else (u["pole_height_m"], u["pressure_Pa"])})

    def write(self, out: Path) -> None:
        plot_panels(out / "pole_height_vs_time.png", self.panels, "time [s]", "pole height [m]",
                    "Pole height against time (cf. seed 002 Figs. 7-8)")
        plot_panels(out / "pressure_vs_pole_height.png",
                    [{"title": "", "curves": self.pv_curves, "legend_below": True,
                      "ylim": (0.0, 1.25 * max(max(c["y"]) for c in self.pv_curves))}],
                    "pole height [m]", "pressure [Pa]",
                    "Dynamic runs (thin) over the quasi-static ODE curve (thick, pale)")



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


# ---- identification: material constants from pressure against pole height ----------------
def _ogden_names(kind: str) -> dict:
    return {f"{kind}_{r + 1}": r for r in range(MAX_OGDEN_TERMS)}


def _bounds(name: str):
    """The physical range of one fitted constant: positive, or of the sign of its start
    (an Ogden term keeps mu·alpha > 0); ValueError for a constant the material does not take."""
    def bounds(p: dict):
        v = parameter_value(p, name)
        return (0.0, math.inf) if v > 0 else (-math.inf, 0.0)
    return bounds


FIT_PARAMETERS = {name: _bounds(name) for name in ("c10", "c01", *_ogden_names("mu"), *_ogden_names("alpha"))}


def parameter_value(p: dict, name: str) -> float:
    """The value a run uses for ``name``: ``c10`` (the one curve's), ``c01``, ``mu_r`` and
    ``alpha_r`` (the r-th Ogden term, from 1).  ValueError for one the material lacks."""
    kind, _, r = name.partition("_")
    if name == "c10" and p["material"] != "ogden":
        return float(values_of(p, "c10")[0])
    if name == "c01" and p["material"] == "mooney_rivlin":
        return float(p["c01"])
    if kind in ("mu", "alpha") and p["material"] == "ogden" and int(r) <= len(values_of(p, kind)):
        return float(values_of(p, kind)[int(r) - 1])
    raise ValueError(f"{name} is not a constant of material={p['material']} with these parameters "
                     f"(c10 and c01: neo_hookean, mooney_rivlin; mu_r, alpha_r: the r-th term of ogden)")


def with_parameters(p: dict, values: dict) -> dict:
    """``p`` with fitted constants set: c10 as the one curve's, mu_r / alpha_r into their tuples."""
    q = dict(p)
    for name, v in values.items():
        kind, _, r = name.partition("_")
        if kind in ("mu", "alpha"):
            terms = list(values_of(q, kind))
            terms[int(r) - 1] = float(v)
            q[kind] = tuple(terms)
        else:
            q[name] = (float(v),) if name == "c10" else float(v)
    return q


def check_identification(p: dict) -> None:
    """The fit's runs are quasi-static under volume control (they pass the pressure
    maximum), of one material curve."""
    if p["control"] != "volume":
        raise ValueError(f"identification runs the bubble under volume control (control=volume, the default), "
                         f"got control={p['control']}")
    if p["material"] != "ogden" and len(values_of(p, "c10")) != 1:
        raise ValueError(f"identification fits one curve: give one c10 (the start), got c10 = "
                         f"{','.join(map(str, values_of(p, 'c10')))}")
    if p["solver"] != "newton":
        raise ValueError("identification needs solver=newton (its tangent gives the sensitivities)")


def data_columns(p: dict) -> DataColumns:
    """What ``identify`` reads: the pressure (and, where the file has it, the volume)
    against the pole height, as the scene's ``observables.csv`` of one case holds them."""
    return DataColumns("pole_height_m", ("pressure_Pa",), optional=("volume_m3",),
                       ignored=("stretch", "max_principal_strain", "iterations", "residual"),
                       noise="relative", scale="max")


def simulate_data(p: dict, meas, fit=(), rel_step: float = 1e-4) -> dict:
    """The pressure (and volume) at the data's pole heights, and their derivatives in the
    ``fit`` constants along the equilibrium path.

    The run inflates under volume control (past the maximum) to 1.25 times the volume of
    the spherical cap of the data's last pole height, in max(``steps``, 20) equal steps;
    at each step the bordered tangent gives dx/dθ and dp/dθ
    (:func:`warpballoon.sensitivity.equilibrium_derivatives`, the explicit ∂f/∂θ from the
    disk rebuilt at θ(1 ± ``rel_step``)).  The readings at the data's pole heights are then
    the cubic spline through the steps (:func:`warpballoon.measurement.curve_at`).
    Returns {"values": (S, m), "jacobian": (S, m, k)}; rows at pole height 0 read 0."""
    from ..linalg import make_solver
    from ..measurement import curve_at
    from ..sensitivity import Perturbation, equilibrium_derivatives
    from ..setups import dome_guess
    from ..solvers.loadstep import continuation

    check_identification(p)
    a = p["radius"]
    model_of = lambda q: clamped_disk_model(a, q["thickness"], cases(q)[0][2], q["n_rings"])  # noqa: E731
    model = model_of(p)
    perts = []
    for name in fit:
        v = parameter_value(p, name)
        h = rel_step * abs(v)
        plus, minus = (model_of(with_parameters(p, {name: v + s * h})) for s in (1.0, -1.0))
        perts.append(Perturbation(name, h, plus, minus, None, None))
    pole = model.mesh.node_sets["pole"][0]
    h_last = float(meas.abscissa[-1])
    v_end = 1.25 * math.pi * h_last * (3 * a * a + h_last * h_last) / 6.0 / 4.0  # quarter model
    loads = np.linspace(0.0, v_end, max(p["steps"], 20) + 1)[1:]
    knots = {"h": [0.0], "p": [0.0], "v": [0.0], "dh": [np.zeros(len(fit))], "dp": [np.zeros(len(fit))]}

    def on_step(k, s):
        knots["h"].append(float(s.x[pole, 2]))
        knots["p"].append(s.pressure)
        knots["v"].append(4.0 * s.volume)
        if perts:
            dx, dp = equilibrium_derivatives(model, s, perts, Control(volume=loads[k], pressure=s.pressure), solver)
            knots["dh"].append(dx[:, pole, 2])
            knots["dp"].append(dp)
        else:
            knots["dh"].append(np.zeros(0))
            knots["dp"].append(np.zeros(0))

    state = model.initial_state()
    state.x = dome_guess(model, loads[0])
    solver = make_solver() if perts else None  # one for the run: its symbolic analysis serves every step
    try:
        continuation(model, state, "volume", loads, on_step=on_step)
    finally:
        for m in [model] + [q for pt in perts for q in (pt.plus, pt.minus)]:
            m.close()
        if solver is not None:
            solver.close()
    y = np.column_stack([knots[{"pressure_Pa": "p", "volume_m3": "v"}[c]] for c in meas.columns])
    dy = np.stack([np.array(knots["dp"]) if c == "pressure_Pa" else np.zeros((len(knots["h"]), len(fit)))
                   for c in meas.columns], axis=1)  # volume control: the steps' volumes do not move
    values, jac = curve_at(np.array(knots["h"]), y, np.array(knots["dh"]).reshape(len(knots["h"]), len(fit)), dy,
                           meas.abscissa)
    return {"values": values, "jacobian": jac}
