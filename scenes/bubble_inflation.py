"""Bubble-inflation test of seed 002: a clamped circular sheet inflated past its pressure
maximum, quasi-static (volume or pressure control) against the axisymmetric ODE reference
(:class:`warpballoon.reference.clamped_disk.DiskCurve`), or dynamic (seed 002 section 5,
Figs. 7-8: explicit velocity Verlet, a pressure history or a control-volume gas source).

Defaults from seed 002: radius 0.075 m, sheet 1.57 mm, neo-Hookean C10 = 115590 and
105010 Pa (one curve each); the quarter disk uses two symmetry planes.  Outputs:
``observables.csv``, a VTU series per case, ``pressure_vs_pole_height.png`` and
``final_shape.png`` (dynamic: also ``pole_height_vs_time.png``).  The modes, their settings
and the instability test are described in ``docs/seed002.md``; a setting the chosen mode
would ignore is refused before anything is written (:func:`check_used`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from warpballoon import observables as obs
from warpballoon.io import ObservablesCSV, Recorder, read_time_series
from warpballoon.loads import ControlVolumeGas, GaugeGas
from warpballoon.materials import MAX_OGDEN_TERMS, Material, make_material
from warpballoon.plots import plot_curves, plot_panels, render_surface
from warpballoon.reference.clamped_disk import DiskCurve
from warpballoon.studies.seed002 import compare_dynamic, compare_quasi_static, dynamic_report, quasi_static_report
from warpballoon.scene import Param, ignored, length, script_main
from warpballoon.model import Control, State
from warpballoon.setups import clamped_disk_model, dome_guess, inflation
from warpballoon.solvers.dynamics import EnergyLedger, explicit_run, stable_time_step, verlet_init
from warpballoon.solvers.loadstep import continuation

NAME = "bubble_inflation"
DESCRIPTION = "clamped circular sheet (neo-Hookean, Mooney-Rivlin, Ogden) inflated past the pressure maximum (seed 002)"
MATERIALS = ("neo_hookean", "mooney_rivlin", "ogden")
DEFAULT_C10 = (115590.0, 105010.0)
PARAMETERS = [
    Param("radius", 0.075, "m", "sheet radius (clamped rim)"),
    Param("thickness", 1.57e-3, "m", "sheet thickness H"),
    Param("material", "neo_hookean", "-", "neo_hookean, mooney_rivlin or ogden"),
    Param("c10", DEFAULT_C10, "Pa", "C10 (neo_hookean, mooney_rivlin), one curve per value"),
    Param("c01", 0.0, "Pa", "C01 (mooney_rivlin only, > 0), the same for every C10"),
    Param("mu", (), "Pa", "Ogden mu_r (ogden only), one curve"),
    Param("alpha", (), "-", "Ogden alpha_r (ogden only), as many as mu"),
    Param("n_rings", 16, "-", "mesh resolution: rings of elements from centre to rim"),
    Param("control", "volume", "-", "volume (passes the maximum) or pressure (quasi-static); "
          "pressure_history, flow or both (dynamic)"),
    Param("max_volume", 2.5, "hemisphere volumes", "final volume (volume control), in units of 2/3 pi a^3"),
    Param("max_pressure", 8000.0, "Pa", "final pressure (pressure control only)"),
    Param("steps", 20, "-", "number of load steps"),
    Param("solver", "newton", "-", "newton or fire"),
    Param("tol", 0.0, "-", "residual tolerance relative to the pressure-force scale (0: solver default)"),
    Param("vtu", True, "-", "write the VTU time series"),
    # dynamic modes (control = pressure_history, flow, both)
    Param("density", 1040.0, "kg/m^3", "sheet density (dynamic modes; ABS 1040)"),
    Param("damping", 50.0, "1/s", "mass-proportional structural damping c (dynamic modes), >= 0"),
    Param("duration", 1.0, "s", "simulated time (dynamic modes)"),
    Param("rise_time", 0.6, "s", "ramp time to max_pressure (pressure_history without a table)"),
    Param("pressure_table", "", "-", "CSV with columns time_s, pressure_Pa (pressure_history; empty: ramp)"),
    Param("mass_flow", 2.0e-3, "kg/s", "gas mass inflow (flow mode; constant), >= 0"),
    Param("flow_table", "", "-", "CSV with columns time_s, mass_flow_kg_s (flow mode; empty: mass_flow)"),
    Param("gas_temperature", 293.15, "K", "inflow (and initial) gas temperature (flow mode)"),
    Param("gamma", 1.4, "-", "heat-capacity ratio of the gas (flow mode), > 1"),
    Param("gas_law", "adiabatic", "-", "adiabatic or isothermal (flow mode)"),
    Param("ambient_pressure", 101325.0, "Pa", "ambient (and initial gas) pressure (flow mode)"),
    Param("chamber_volume", 1.0e-3, "m^3", "gas volume below the sheet (flow mode), > 0"),
    Param("dt_safety", 0.5, "-", "time step = dt_safety * h_min / wave speed, in (0, 1]"),
    Param("output_dt", 5.0e-3, "s", "interval of the written steps (dynamic modes)"),
    Param("burst_stretch", 6.0, "-", "stop when the largest principal stretch exceeds this (> 1)"),
    Param("instability_margin", 0.02, "-", "runaway test: p > (1 + margin) p_ODE(h) beyond the maximum"),
]

DYNAMIC = ("pressure_history", "flow", "both")
QUASI_STATIC_ONLY = ("steps", "solver", "tol")
DYNAMIC_ONLY = ("density", "damping", "duration", "dt_safety", "output_dt", "burst_stretch", "instability_margin")
HISTORY_ONLY = ("rise_time", "pressure_table")
FLOW_ONLY = ("mass_flow", "flow_table", "gas_temperature", "gamma", "gas_law", "ambient_pressure", "chamber_volume")


def _values(p: dict, key: str) -> tuple:
    v = p[key]
    return tuple(v) if isinstance(v, (list, tuple, np.ndarray)) else (v,)


def _finite(key: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{key} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{key} must be finite, got {value!r}")
    return x


def check(p: dict) -> None:
    """Every parameter and combination, before anything is written; messages name the key."""
    for key in ("radius", "thickness", "max_volume", "max_pressure"):
        if _finite(key, p[key]) <= 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    length(p, "radius", "thickness")
    if not p["thickness"] < p["radius"]:
        raise ValueError(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    for key, low in (("steps", 1), ("n_rings", 2)):
        if isinstance(p[key], bool) or not isinstance(p[key], (int, np.integer)) or p[key] < low:
            raise ValueError(f"{key} must be an integer >= {low}, got {p[key]!r}")
    if p["control"] not in ("volume", "pressure") + DYNAMIC:
        raise ValueError(f"control must be 'volume' or 'pressure', got {p['control']!r} (quasi-static; the "
                         "dynamic modes are 'pressure_history', 'flow' and 'both')")
    check_used(p)
    if p["control"] in DYNAMIC:
        check_dynamic(p)
    if p["solver"] not in ("newton", "fire"):
        raise ValueError(f"solver must be newton or fire, got {p['solver']!r}")
    if _finite("tol", p["tol"]) < 0:
        raise ValueError(f"tol must be >= 0 (0: solver default), got {p['tol']}")
    name = p["material"]
    if name not in MATERIALS:
        raise ValueError(f"material must be one of {', '.join(MATERIALS)}, got {name!r}")
    c10, mu, alpha = _values(p, "c10"), _values(p, "mu"), _values(p, "alpha")
    c01 = _finite("c01", p["c01"])
    if name == "ogden":
        if c10 != DEFAULT_C10:
            raise ValueError(f"c10 = {','.join(map(str, c10))} does not apply to material=ogden (it takes mu "
                             "and alpha); set material=neo_hookean or mooney_rivlin to use c10")
        if c01 != 0.0:
            raise ValueError(f"c01 = {p['c01']} applies only to material=mooney_rivlin, not ogden")
        if not mu or len(mu) != len(alpha) or len(mu) > MAX_OGDEN_TERMS:
            raise ValueError(f"material=ogden needs mu and alpha of equal length, 1 to {MAX_OGDEN_TERMS} terms; "
                             f"got {len(mu)} mu and {len(alpha)} alpha")
        for r, (m, a) in enumerate(zip(mu, alpha)):
            m, a = _finite(f"mu[{r}]", m), _finite(f"alpha[{r}]", a)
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
            if _finite("c10", v) <= 0:
                raise ValueError(f"c10 values must be positive, got {v} (in c10 = {','.join(map(str, c10))})")
        if len(set(c10)) != len(c10):
            raise ValueError(f"c10 lists a value twice: {','.join(map(str, c10))}")
        if name == "mooney_rivlin" and c01 <= 0:
            raise ValueError(f"material=mooney_rivlin needs c01 > 0, got c01 = {p['c01']}")
        if name == "neo_hookean" and c01 != 0.0:
            raise ValueError(f"c01 = {p['c01']} applies only to material=mooney_rivlin, not neo_hookean")
    cases(p)


def check_used(p: dict) -> None:
    """Refuse a setting (one that differs from its default) that the run would ignore: the
    dynamic modes' under quasi-static control and conversely, the ramp's beside a
    ``pressure_table``, ``mass_flow`` beside a ``flow_table``, ``gamma`` of an isothermal gas."""
    control = p["control"]
    setting = f"control={control}"
    if control in DYNAMIC:
        ignored(p, PARAMETERS, QUASI_STATIC_ONLY + ("max_volume",), setting, "control=volume or pressure")
    else:
        ignored(p, PARAMETERS, DYNAMIC_ONLY + HISTORY_ONLY + FLOW_ONLY, setting,
                "control=pressure_history, flow or both")
    if control == "volume":
        ignored(p, PARAMETERS, ("max_pressure",), setting, "control=pressure, pressure_history or both")
    if control == "pressure":
        ignored(p, PARAMETERS, ("max_volume",), setting, "control=volume")
    if control == "flow":
        ignored(p, PARAMETERS, HISTORY_ONLY + ("max_pressure",), setting, "control=pressure_history or both")
    if control == "pressure_history":
        ignored(p, PARAMETERS, FLOW_ONLY, setting, "control=flow or both")
    if control in ("pressure_history", "both") and p["pressure_table"]:
        ignored(p, PARAMETERS, ("max_pressure", "rise_time"), f"pressure_table={p['pressure_table']}",
                "an empty pressure_table (the ramp)")
    if control in ("flow", "both") and p["flow_table"]:
        ignored(p, PARAMETERS, ("mass_flow",), f"flow_table={p['flow_table']}", "an empty flow_table")
    if control in ("flow", "both") and p["gas_law"] == "isothermal":
        ignored(p, PARAMETERS, ("gamma",), "gas_law=isothermal", "gas_law=adiabatic")


def size_estimate(p: dict) -> dict:
    """The quarter disk of ``n_rings`` rings (:func:`warpballoon.mesh.disk`), one inflation per case."""
    segments = [max(1, round(0.5 * math.pi * i)) for i in range(1, p["n_rings"] + 1)]
    nodes = 1 + sum(s + 1 for s in segments)
    n_cases = 1 if p["material"] == "ogden" else len(_values(p, "c10"))
    steps = p["steps"] + 1
    if p["control"] in DYNAMIC:
        # explicit steps: h_min ≈ 0.4 a / n_rings; one Verlet step costs ~1/500 of a Newton step
        c = math.sqrt(4.0 * 2.0 * max(map(float, _values(p, "c10")) or (1e5,)) / p["density"])
        dt = p["dt_safety"] * 0.4 * p["radius"] / p["n_rings"] / c
        steps = (p["duration"] / dt) * (2 if p["control"] == "both" else 1) / 500.0
    return {"nodes": nodes, "triangles": 2 * sum(segments) - segments[-1] + 1,
            "node_steps": nodes * steps * n_cases}


def kernels(p: dict) -> list:
    """The Warp kernels a run launches: :func:`warpballoon.kernels.preload` compiles their
    modules before the run's clock starts."""
    if p["control"] in DYNAMIC:
        from warpballoon import loads, membrane, model
        from warpballoon.solvers import dynamics

        return [membrane.membrane_forces_kernel, loads.volume_kernel, loads.pressure_forces_kernel,
                model.project_kernel, dynamics.half_kick_drift_kernel, dynamics.half_kick_kernel]
    return inflation(p["solver"])


def _fmt(values) -> str:
    return ", ".join(f"{v:g}" for v in values)


def cases(p: dict) -> list[tuple[str, str, Material]]:
    """(case key, human-readable label, material) for every curve of the run."""
    name = p["material"]
    if name == "ogden":
        mu, alpha = _values(p, "mu"), _values(p, "alpha")
        return [("ogden", f"Ogden μ = ({_fmt(mu)}) Pa, α = ({_fmt(alpha)})",
                 make_material("ogden", mu=tuple(map(float, mu)), alpha=tuple(map(float, alpha))))]
    out = []
    for c10 in _values(p, "c10"):
        c10 = float(c10)
        if name == "neo_hookean":
            out.append((f"c10_{c10:g}", f"neo-Hookean C10 = {c10:g} Pa", make_material(name, c10=c10)))
        else:
            c01 = float(p["c01"])
            out.append((f"c10_{c10:g}_c01_{c01:g}", f"Mooney-Rivlin C10 = {c10:g} Pa, C01 = {c01:g} Pa",
                        make_material(name, c10=c10, c01=c01)))
    return out


def reference_curve(material, p: dict, progress: bool, case: str) -> DiskCurve:
    with tqdm(total=36, desc=f"{NAME} {case} reference", disable=not progress, leave=False) as bar:
        return DiskCurve(material, p["radius"], p["thickness"], callback=lambda: bar.update(1))


def inflate(p: dict, material, csv_writer, out: Path, progress: bool, case: str):
    """One inflation; ``material`` is a Material or a C10 value (built with p's material and c01)."""
    if not isinstance(material, Material):
        material = (make_material("mooney_rivlin", c10=float(material), c01=float(p["c01"]))
                    if p["material"] == "mooney_rivlin" else make_material("neo_hookean", c10=float(material)))
    model = clamped_disk_model(p["radius"], p["thickness"], material, p["n_rings"])
    v_hemi = 2.0 / 3.0 * np.pi * p["radius"] ** 3 / 4.0  # quarter model
    if p["control"] == "volume":
        loads = np.linspace(0, p["max_volume"] * v_hemi, p["steps"] + 1)[1:]
        guess_volume = loads[0]
    else:
        loads = np.linspace(0, p["max_pressure"], p["steps"] + 1)[1:]
        guess_volume = 0.02 * v_hemi
    state = model.initial_state()

    def measure(k, st):
        return {"case": case, "step": k, "pressure_Pa": st.pressure, "volume_m3": 4.0 * st.volume,
                "pole_height_m": obs.pole_height(model, st),
                "stretch": float(np.max(obs.stretches(model, st)[:, 0])),
                "max_principal_strain": obs.max_principal_strain(model, st),
                "iterations": st.iterations, "residual": st.residual}

    with Recorder(csv_writer, model, measure, out / case if p["vtu"] else None, len(loads) + 1, f"{NAME} {case}",
                  progress) as rec:
        rec.record(state)
        state.x = dome_guess(model, guess_volume)
        final = continuation(model, state, p["control"], loads, solver=p["solver"],
                             tol=p["tol"] or None, on_step=rec)[-1]
    rows = rec.rows
    return model, final, rows


# --- dynamic modes ------------------------------------------------------------------------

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
        if _finite(key, p[key]) <= 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    for key in ("damping", "mass_flow"):
        if _finite(key, p[key]) < 0:
            raise ValueError(f"{key} must be >= 0, got {p[key]}")
    if _finite("instability_margin", p["instability_margin"]) < 0:
        raise ValueError(f"instability_margin must be >= 0, got {p['instability_margin']}")
    if not 0.0 < _finite("dt_safety", p["dt_safety"]) <= 1.0:
        raise ValueError(f"dt_safety must be in (0, 1], got {p['dt_safety']}")
    if _finite("gamma", p["gamma"]) <= 1.0:
        raise ValueError(f"gamma must exceed 1, got {p['gamma']}")
    if _finite("burst_stretch", p["burst_stretch"]) <= 1.0:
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


def simulate(p: dict, material: Material, mode: str, csv_writer, out: Path | None, progress: bool, case: str,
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
                                        volume_factor=4.0), float(p["ambient_pressure"]),
                       float(p["chamber_volume"])).fill(state.volume)
        s = verlet_init(model, state, Control(), gas)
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
                    "gas_mass_kg": gas.gas.mass if gas is not None else None,
                    "gas_temperature_K": gas.gas.temperature if gas is not None else None,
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
    bar = tqdm(total=n_steps, desc=f"{NAME} {case} {mode}", disable=not progress, leave=False, mininterval=0.5)
    try:
        end = explicit_run(model, s, dt, n_steps, on_step, float(p["damping"]), pressure_at=p_of_t, gas=gas,
                            ledger=ledger)
    finally:
        bar.close()
        recorder.close()
        if recorder.vtu is not None:
            recorder.vtu.retime([r["time_s"] for r in rows])
    t_wall = time.perf_counter() - t_wall
    last = rows[-1]
    work = last["work_in_J"]
    return {"model": model, "rows": rows, "unstable": watch["unstable"], "stop": watch["stop"], "dt_s": dt,
            "time_step": step_info, "steps": end.k, "triangles": 4 * model.mesh.n_triangles, "wall_time_s": t_wall,
            "energy_balance_error": abs(last["energy_balance_J"]) / work if work > 0 else None,
            "max_energy_balance_error": (max(abs(r["energy_balance_J"]) for r in rows) / max(r["work_in_J"] for r in rows)
                                         if work > 0 else None),
            "final": State(x=s.x.numpy(), v=end.v, pressure=end.pressure, volume=end.volume)}


def run_dynamic(p: dict, out: Path, progress: bool = True) -> dict:
    t0 = time.perf_counter()
    modes = ("flow", "pressure_history") if p["control"] == "both" else (p["control"],)
    cases_, report, panels, pv_curves = {}, [], [], []
    csv_writer = ObservablesCSV(out / "observables.csv")
    try:
        for n, (case, label, material) in enumerate(cases(p)):
            ref = reference_curve(material, p, progress, case)
            h_ref, p_ref = ref.dense()
            pv_curves.append({"x": h_ref, "y": p_ref, "label": f"ODE, {label}", "color": f"C{n % 10}", "lw": 5.0,
                              "alpha": 0.3})
            panel = {"title": label, "curves": []}
            for j, mode in enumerate(modes):
                key = case if len(modes) == 1 else f"{case}_{mode}"
                res = simulate(p, material, mode, csv_writer, out, progress, key, ref)
                c = compare_dynamic(res["rows"], ref)
                rows = res["rows"]
                c.update(label=label, mode=mode, unstable=res["unstable"], stop=res["stop"],
                         time_step=res["time_step"], dt_s=res["dt_s"], steps=res["steps"],
                         triangles=res["triangles"], simulation_wall_time_s=res["wall_time_s"],
                         steps_per_s=res["steps"] / max(res["wall_time_s"], 1e-12),
                         end_time_s=rows[-1]["time_s"], energy_balance_error=res["energy_balance_error"],
                         max_energy_balance_error=res["max_energy_balance_error"],
                         work_in_J=rows[-1]["work_in_J"], dissipated_J=rows[-1]["dissipated_J"])
                cases_[key] = c
                report.append(dynamic_report(case, mode, res, c))
                style = "-" if mode == "flow" else "--"
                name = "gas source (control volume)" if mode == "flow" else "pressure history"
                panel["curves"].append({"x": [r["time_s"] for r in rows], "y": [r["pole_height_m"] for r in rows],
                                        "label": name, "color": f"C{j}", "linestyle": style,
                                        "marker_at": None if res["unstable"] is None else
                                        (res["unstable"]["time_s"], res["unstable"]["pole_height_m"])})
                pv_curves.append({"x": [r["pole_height_m"] for r in rows], "y": [r["pressure_Pa"] for r in rows],
                                  "label": f"{name}, {label}", "color": f"C{n % 10}", "linestyle": style,
                                  "lw": 1.2, "marker_at": None if res["unstable"] is None else
                                  (res["unstable"]["pole_height_m"], res["unstable"]["pressure_Pa"])})
                if n == 0 and j == len(modes) - 1:
                    fin = res["final"]
                    render_surface(out / "final_shape.png", fin.x, res["model"].mesh.triangles,
                                   obs.stretches(res["model"], fin)[:, 0], "stretch_1", mirror=(True, True, False),
                                   title=f"Clamped disk, {label}, {mode}, t = {rows[-1]['time_s']:.3f} s",
                                   bar_label="largest principal stretch λ1 [-]")
            if ref.top is not None:
                panel["hlines"] = [(ref.top.pole_height, "height at the ODE pressure maximum")]
            panels.append(panel)
    finally:
        csv_writer.close()
    plot_panels(out / "pole_height_vs_time.png", panels, "time [s]", "pole height [m]",
                "Pole height against time (cf. seed 002 Figs. 7-8)")
    plot_panels(out / "pressure_vs_pole_height.png",
                [{"title": "", "curves": pv_curves, "legend_below": True,
                  "ylim": (0.0, 1.25 * max(max(c["y"]) for c in pv_curves))}],
                "pole height [m]", "pressure [Pa]", "Dynamic runs (thin) over the quasi-static ODE curve (thick, pale)")
    unstable = {k: c["unstable"] for k, c in cases_.items() if c["unstable"] is not None}
    return {"cases": cases_, "report": report, "unstable": unstable or None,
            "total_wall_time_s": time.perf_counter() - t0}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    if p["control"] in DYNAMIC:
        return run_dynamic(p, out, progress)
    t0 = time.perf_counter()
    cases_, report, curves = {}, [], []
    todo = cases(p)
    csv_writer = ObservablesCSV(out / "observables.csv")
    try:
        for n, (case, label, material) in enumerate(todo):
            colour = f"C{n % 10}"
            t_ref = time.perf_counter()
            ref = reference_curve(material, p, progress, case)
            t_ref = time.perf_counter() - t_ref
            t_sim = time.perf_counter()
            model, final, rows = inflate(p, material, csv_writer, out, progress, case)
            t_sim = time.perf_counter() - t_sim
            cmp_ = compare_quasi_static(rows, ref)
            cmp_.update(label=label, simulation_wall_time_s=t_sim, reference_wall_time_s=t_ref,
                        iterations=int(sum(r["iterations"] for r in rows)), triangles=model.mesh.n_triangles * 4)
            cases_[case] = cmp_
            report.append(quasi_static_report(case, cmp_, t_sim))
            h_ref, p_ref = ref.dense()
            curves.append({"x": h_ref, "y": p_ref, "label": f"ODE reference, {label}", "color": colour})
            curves.append({"x": [r["pole_height_m"] for r in rows], "y": [r["pressure_Pa"] for r in rows],
                           "label": f"warpballoon, {label}", "style": "points", "color": colour})
            if n == 0:
                lam = obs.stretches(model, final)
                render_surface(out / "final_shape.png", final.x, model.mesh.triangles, lam[:, 0],
                               "stretch_1", mirror=(True, True, False),
                               title=f"Clamped disk, {label}, final state",
                               bar_label="largest principal stretch λ1 [-]")
    finally:
        csv_writer.close()
    plot_curves(out / "pressure_vs_pole_height.png", "pole height [m]", "pressure [Pa]", curves,
                "Clamped disk inflation: simulation (points) vs ODE reference (lines)")
    return {"cases": cases_, "report": report, "total_wall_time_s": time.perf_counter() - t0}


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
