"""Dynamic bubble inflation (seed 002 section 5, Figs. 7-8): explicit Verlet under a pressure
history and under a control-volume gas source, on a coarse quarter disk."""

import importlib
import json
from pathlib import Path

import numpy as np
import pytest

from warpballoon.io import ObservablesCSV
from warpballoon.materials import NeoHookean
from warpballoon.reference.clamped_disk import DiskCurve
from warpballoon.solvers.dynamics import EnergyLedger
from warpballoon.studies import seed002
from warpballoon.studies.seed002 import compare_dynamic
from warpballoon.scene import execute, resolve

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("dynamic_bubble")


@pytest.fixture(scope="module")
def bubble():
    return importlib.import_module("warpballoon.scenes.bubble_inflation")


@pytest.fixture(scope="module")
def refs(bubble):
    return {c: DiskCurve(NeoHookean(c), 0.075, 1.57e-3) for c in (115590.0, 105010.0)}


def simulate(bubble, tmp_path, c10, ref=None, **over):
    p = resolve(bubble.PARAMETERS, {"vtu": False, "n_rings": 8, "c10": c10, **over})
    bubble.check(p)
    csv = ObservablesCSV(tmp_path / f"o_{len(list(tmp_path.iterdir()))}.csv")
    try:
        return seed002.dynamic_inflation(p, NeoHookean(c10), p["control"], csv, None, False, "t", ref)
    finally:
        csv.close()


def test_reference_maxima(refs):
    assert refs[115590.0].max_pressure == pytest.approx(9094, rel=2e-3)
    assert refs[105010.0].max_pressure == pytest.approx(8262, rel=2e-3)


@pytest.mark.slow
def test_slow_flow_follows_the_ode_curve_past_the_maximum(bubble, refs, tmp_path):
    ref = refs[115590.0]
    res = simulate(bubble, tmp_path, 115590.0, ref, control="flow", n_rings=12, mass_flow=1.2e-3, duration=1.5,
                   gas_law="isothermal")
    c = compare_dynamic(res["rows"], ref)
    assert c["points_compared"] > 100
    assert c["pressure_error_vs_ode"] < 0.01
    assert c["passed_maximum_height"]
    assert res["unstable"] is None and res["stop"] == "duration"
    rows = res["rows"]
    assert rows[-1]["gas_mass_kg"] > rows[0]["gas_mass_kg"]
    # past the maximum the gas pressure falls with the curve
    assert rows[-1]["pressure_Pa"] < c["max_pressure_Pa"] - 5.0


@pytest.mark.parametrize("mode, load", [("pressure_history", {"max_pressure": 8000.0, "rise_time": 0.1}),
                                        ("flow", {"mass_flow": 3e-3})])
def test_energy_balance(bubble, tmp_path, mode, load):
    res = simulate(bubble, tmp_path, 115590.0, control=mode, duration=0.2, damping=30.0, **load)
    rows = res["rows"]
    w = rows[-1]["work_in_J"]
    assert w > 0.5
    assert rows[-1]["dissipated_J"] > 0.0 and max(r["kinetic_energy_J"] for r in rows) > 0.0
    for r in rows[1:]:
        assert abs(r["work_in_J"] - r["strain_energy_J"] - r["kinetic_energy_J"] - r["dissipated_J"]) < 1e-3 * w


def test_halving_the_time_step_changes_the_pole_history_by_under_half_a_percent(bubble, tmp_path):
    kw = dict(control="pressure_history", max_pressure=8000.0, rise_time=0.15, duration=0.25, damping=30.0)
    a = simulate(bubble, tmp_path, 115590.0, dt_safety=0.5, **kw)
    b = simulate(bubble, tmp_path, 115590.0, dt_safety=0.25, **kw)
    assert b["dt_s"] == pytest.approx(0.5 * a["dt_s"], rel=0.05)
    ta, ha = (np.array([r[k] for r in a["rows"]]) for k in ("time_s", "pole_height_m"))
    tb, hb = (np.array([r[k] for r in b["rows"]]) for k in ("time_s", "pole_height_m"))
    assert np.allclose(ta, tb[:len(ta)]) and len(ta) == len(tb)
    hb_at_a = hb
    assert np.max(np.abs(ha - hb_at_a)) / np.max(ha) < 5e-3


def test_ramp_to_8800_pa_runs_away_for_the_softer_sheet_only(bubble, refs, tmp_path):
    kw = dict(control="pressure_history", max_pressure=8800.0, rise_time=0.3, duration=0.6)
    stiff = simulate(bubble, tmp_path, 115590.0, refs[115590.0], **kw)
    soft = simulate(bubble, tmp_path, 105010.0, refs[105010.0], **kw)
    assert stiff["unstable"] is None and stiff["stop"] == "duration"
    u = soft["unstable"]
    assert u is not None
    assert refs[105010.0].max_pressure < u["pressure_Pa"] <= 8800.0
    assert u["pole_height_m"] > refs[105010.0].top.pole_height
    assert soft["rows"][-1]["time_s"] < 0.6  # burst (or diverged) before the end


def test_scene_writes_both_modes_figures_and_the_unstable_record(bubble, tmp_path):
    out = tmp_path / "run"
    s = execute(bubble, {"control": "both", "n_rings": 6, "duration": 0.08, "rise_time": 0.05,
                         "max_pressure": 9000.0, "mass_flow": 6e-3, "c10": "105010", "output_dt": 0.01}, out,
                progress=False)
    assert s["status"] == "ok"
    for f in ("observables.csv", "pole_height_vs_time.png", "pressure_vs_pole_height.png", "final_shape.png",
              "c10_105010_flow/series.pvd", "c10_105010_pressure_history/series.pvd"):
        assert (out / f).exists(), f
    saved = json.loads((out / "summary.json").read_text())
    cases = saved["cases"]
    assert set(cases) == {"c10_105010_flow", "c10_105010_pressure_history"}
    assert cases["c10_105010_flow"]["unstable"] is None
    u = cases["c10_105010_pressure_history"]["unstable"]
    assert u is not None and set(u) == {"time_s", "pressure_Pa", "pole_height_m"}
    assert "UNSTABLE" in s["report"][1] and "stable" in s["report"][0]
    assert cases["c10_105010_flow"]["time_step"]["dt_s"] > 0
    header = (out / "observables.csv").read_text().splitlines()[0].split(",")
    for col in ("time_s", "pressure_Pa", "pole_height_m", "volume_m3", "gas_mass_kg", "kinetic_energy_J",
                "strain_energy_J", "work_in_J"):
        assert col in header


@pytest.mark.parametrize("sets, key, used_by", [
    ({"duration": "2"}, "duration", "control=pressure_history, flow or both"),
    ({"mass_flow": "1e-3"}, "mass_flow", "control=pressure_history, flow or both"),
    ({"pressure_table": "p.csv"}, "pressure_table", "control=pressure_history, flow or both"),
    ({"flow_table": "f.csv"}, "flow_table", "control=pressure_history, flow or both"),
    ({"max_pressure": "9000"}, "max_pressure", "control=pressure, pressure_history or both"),
    ({"control": "pressure", "max_volume": "2"}, "max_volume", "control=volume"),
    ({"control": "pressure", "density": "900"}, "density", "control=pressure_history, flow or both"),
    ({"control": "flow", "steps": "5"}, "steps", "control=volume or pressure"),
    ({"control": "pressure_history", "solver": "fire"}, "solver", "control=volume or pressure"),
    ({"control": "both", "tol": "1e-6"}, "tol", "control=volume or pressure"),
    ({"control": "flow", "max_volume": "2"}, "max_volume", "control=volume or pressure"),
    ({"control": "flow", "max_pressure": "9000"}, "max_pressure", "control=pressure_history or both"),
    ({"control": "flow", "rise_time": "0.2"}, "rise_time", "control=pressure_history or both"),
    ({"control": "pressure_history", "mass_flow": "1e-3"}, "mass_flow", "control=flow or both"),
    ({"control": "pressure_history", "gas_law": "isothermal"}, "gas_law", "control=flow or both"),
    ({"control": "pressure_history", "pressure_table": "TABLE", "max_pressure": "9000"}, "max_pressure",
     "an empty pressure_table"),
    ({"control": "both", "pressure_table": "TABLE", "rise_time": "0.2"}, "rise_time", "an empty pressure_table"),
    ({"control": "flow", "flow_table": "TABLE", "mass_flow": "1e-3"}, "mass_flow", "an empty flow_table"),
    ({"control": "flow", "gas_law": "isothermal", "gamma": "1.3"}, "gamma", "gas_law=adiabatic"),
])
def test_a_setting_the_run_would_ignore_is_refused_before_anything_is_written(bubble, tmp_path, sets, key,
                                                                              used_by):
    table = _table(tmp_path / "t.csv", "time_s,pressure_Pa,mass_flow_kg_s", [(0, 0, 1e-3), (1, 8000, 1e-3)])
    sets = {k: table if v == "TABLE" else v for k, v in sets.items()}
    out = tmp_path / "never"
    with pytest.raises(ValueError) as e:
        execute(bubble, sets, out, progress=False)
    message = str(e.value)
    assert message.startswith(f"{key} is used only with {used_by}") and "\n" not in message
    assert not out.exists()


def test_the_cli_refuses_an_ignored_setting_with_one_line_and_exit_2(tmp_path, capsys):
    from warpballoon.cli import main

    out = tmp_path / "never"
    assert main(["run", "bubble_inflation", "--set", "duration=2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: duration is used only with") and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("sets", [
    {"duration": "1.0", "max_pressure": "8000", "solver": "newton"},  # defaults, spelled out
    {"control": "both", "max_pressure": "9000", "rise_time": "0.2", "mass_flow": "1e-3", "gamma": "1.3"},
    {"control": "pressure", "max_pressure": "6000", "steps": "8"},
])
def test_settings_the_run_uses_and_defaults_pass(bubble, sets):
    bubble.check(resolve(bubble.PARAMETERS, sets))


def _covered(fig) -> list[str]:
    """The curves (sampled densely along each segment, in pixels) that a legend of ``fig``
    covers, and the legends that reach outside the figure."""
    renderer = fig.canvas.get_renderer()
    out = []
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        if not fig.bbox.contains(box.x0, box.y0) or not fig.bbox.contains(box.x1, box.y1):
            out.append(f"legend of {ax.get_title()!r} reaches outside the figure")
        for line in ax.get_lines():
            xy = ax.transData.transform(np.column_stack(line.get_data()).astype(float))
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if len(xy) > 1:
                s = np.linspace(0.0, 1.0, 25)[:, None, None]
                xy = (xy[:-1] * (1 - s) + xy[1:] * s).reshape(-1, 2)
            inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
            if inside.any():
                out.append(f"legend of {ax.get_title()!r} covers {line.get_label()!r}")
    return out


def test_the_dynamic_figures_legends_cover_no_curve(bubble, tmp_path, monkeypatch):
    import matplotlib.figure

    saved = {}
    real = matplotlib.figure.Figure.savefig

    def savefig(fig, path, *a, **k):
        real(fig, path, *a, **k)
        saved[Path(path).name] = _covered(fig)  # while the figure still has its canvas

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    execute(bubble, {"control": "both", "n_rings": 4, "duration": 0.3, "rise_time": 0.2, "max_pressure": 9000.0,
                     "mass_flow": 6e-3, "vtu": False}, tmp_path / "run", progress=False)
    for name in ("pressure_vs_pole_height.png", "pole_height_vs_time.png"):
        assert saved[name] == [], name


def _table(path, head, rows):
    path.write_text(head + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return str(path)


@pytest.mark.parametrize("sets, match", [
    ({"control": "flow", "mass_flow": "-1e-3"}, r"mass_flow must be >= 0, got -0.001"),
    ({"control": "flow", "mass_flow": "nan"}, r"mass_flow must be( a)? finite"),
    ({"control": "pressure_history", "density": "-1"}, r"density must be positive, got -1"),
    ({"control": "pressure_history", "density": "nan"}, r"density must be( a)? finite"),
    ({"control": "flow", "duration": "0"}, r"duration must be positive, got 0"),
    ({"control": "flow", "duration": "nan"}, r"duration must be( a)? finite"),
    ({"control": "pressure_history", "damping": "-5"}, r"damping must be >= 0, got -5"),
    ({"control": "pressure_history", "damping": "nan"}, r"damping must be( a)? finite"),
    ({"control": "pressure_history", "dt_safety": "2"}, r"dt_safety must be in \(0, 1\]"),
    ({"control": "flow", "gamma": "1"}, r"gamma must exceed 1"),
    ({"control": "flow", "gas_law": "polytropic"}, r"gas_law must be 'adiabatic' or 'isothermal'"),
    ({"control": "flow", "burst_stretch": "1"}, r"burst_stretch must exceed 1"),
    ({"control": "dynamic"}, r"control must be 'volume' or 'pressure', got 'dynamic'.*pressure_history"),
])
def test_bad_dynamic_parameters_raise_before_anything_is_written(bubble, tmp_path, sets, match):
    out = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        execute(bubble, sets, out, progress=False)
    assert not out.exists()


@pytest.mark.parametrize("key, head, rows, match", [
    ("pressure_table", "time_s,pressure_Pa", [(0, 0), (0.2, 100), (0.1, 200)], r"increase strictly \(line 4\)"),
    ("pressure_table", "time_s,pressure_Pa", [(0, 0), (0.1, 100), (0.1, 200)], r"increase strictly"),
    ("pressure_table", "time_s,pressure_Pa", [(0, 0), (0.1, "nan")], r"NaN"),
    ("pressure_table", "time,p", [(0, 0), (0.1, 1)], r"needs the columns time_s and pressure_Pa"),
    ("flow_table", "time_s,mass_flow_kg_s", [(0, 1e-3), ("nan", 1e-3)], r"NaN"),
    ("flow_table", "time_s,mass_flow_kg_s", [(0, 1e-3), (0.1, -1e-3)], r"mass_flow_kg_s must be >= 0"),
    ("flow_table", "time_s,mass_flow_kg_s", [(0.2, 1e-3), (0.1, 1e-3)], r"increase strictly"),
])
def test_bad_tables_raise_before_anything_is_written(bubble, tmp_path, key, head, rows, match):
    f = _table(tmp_path / "t.csv", head, rows)
    out = tmp_path / "never"
    control = "pressure_history" if key == "pressure_table" else "flow"
    with pytest.raises(ValueError, match=match) as e:
        execute(bubble, {"control": control, key: f}, out, progress=False)
    assert key in str(e.value)
    assert not out.exists()
    with pytest.raises(ValueError, match="cannot be read"):
        execute(bubble, {"control": control, key: str(tmp_path / "missing.csv")}, out, progress=False)


def test_tables_drive_the_run(bubble, tmp_path):
    """A measured pressure history and a flow table give the same run as the equivalent
    ramp / constant flow."""
    p = resolve(bubble.PARAMETERS, {"max_pressure": 8000.0, "rise_time": 0.1})
    ramp = seed002.pressure_history(p)
    t = np.linspace(0.0, 0.1, 201)
    f = _table(tmp_path / "p.csv", "time_s,pressure_Pa", [(a, ramp(a)) for a in t])
    a = simulate(bubble, tmp_path, 115590.0, control="pressure_history", pressure_table=f, duration=0.05, n_rings=5)
    b = simulate(bubble, tmp_path, 115590.0, control="pressure_history", max_pressure=8000.0, rise_time=0.1,
                 duration=0.05, n_rings=5)
    ha, hb = a["rows"][-1]["pole_height_m"], b["rows"][-1]["pole_height_m"]
    assert ha == pytest.approx(hb, rel=2e-3)
    g = _table(tmp_path / "m.csv", "time_s,mass_flow_kg_s", [(0.0, 3e-3), (1.0, 3e-3)])
    a = simulate(bubble, tmp_path, 115590.0, control="flow", flow_table=g, duration=0.05, n_rings=5)
    b = simulate(bubble, tmp_path, 115590.0, control="flow", mass_flow=3e-3, duration=0.05, n_rings=5)
    assert a["rows"][-1]["gas_mass_kg"] == pytest.approx(b["rows"][-1]["gas_mass_kg"], rel=1e-12)
    assert a["rows"][-1]["pole_height_m"] == pytest.approx(b["rows"][-1]["pole_height_m"], rel=1e-9)


def test_the_ledger_sees_the_velocities_at_both_ends_of_each_step(bubble, tmp_path, monkeypatch):
    """Warp's CPU ``numpy()`` is a view of the velocity array the next step overwrites: the
    ledger must get the start and end velocities as distinct arrays, not one array twice
    (the damping loss would then be dt·c·Σ m v1² instead of (dt/4) c Σ m |v0 + v1|²)."""
    seen = []
    real = EnergyLedger.step

    def step(self, dt, p0, p1, v0, v1, vel0, vel1):
        seen.append(not np.shares_memory(vel0, vel1) and not np.array_equal(vel0, vel1))
        return real(self, dt, p0, p1, v0, v1, vel0, vel1)

    monkeypatch.setattr(EnergyLedger, "step", step)
    simulate(bubble, tmp_path, 115590.0, control="pressure_history", max_pressure=4000.0, rise_time=0.02,
             duration=0.01, damping=30.0)
    assert len(seen) > 10 and all(seen[1:])
