"""Scenes run from the CLI and from their scripts, and write what the README promises."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import warp as wp

from warpballoon.cli import main
from warpballoon.materials import NeoHookean
from warpballoon.setups import sphere_model
from warpballoon.model import Control
from warpballoon.solvers.dynamics import kinetic_energy, verlet_init, verlet_step

ROOT = Path(__file__).resolve().parents[1]


def test_list_shows_scenes_and_units(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    for name in ("bubble_inflation", "spherical_balloon", "catheter_free_inflation"):
        assert name in text
    assert "[Pa]" in text and "[m]" in text


def test_run_writes_csv_summary_vtu_and_pictures(tmp_path):
    out = tmp_path / "sph"
    assert main(["run", "spherical_balloon", "--no-progress", "--out", str(out),
                 "--set", "n=4", "--set", "steps=4", "--set", "material=neo_hookean"]) == 0
    rows = list(csv.DictReader(open(out / "observables.csv")))
    assert len(rows) == 5
    for col in ("step", "pressure_Pa", "volume_m3", "pole_height_m", "equator_radius_m", "stretch",
                "max_principal_strain", "iterations", "residual"):
        assert col in rows[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["parameters"]["n"] == 4 and "warp" in summary["versions"]
    frames = sorted((out / "vtu").glob("*.vtu"))
    assert len(frames) == 5
    m = meshio.read(frames[-1])
    assert {"stretch_1", "thickness_m", "cauchy_stress_1_Pa"} <= set(m.cell_data)
    for png in ("final_shape.png", "pressure_vs_stretch.png"):
        assert (out / png).stat().st_size > 10_000


def test_script_entry_point_and_bad_key(tmp_path):
    script = ROOT / "scenes" / "catheter_free_inflation.py"
    ok = subprocess.run([sys.executable, str(script), "--no-progress", "--out", str(tmp_path / "c"),
                         "--set", "thicknesses=1e-6", "--set", "steps=5", "--set", "n_theta=6",
                         "--set", "vtu=false"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "c" / "observables.csv").exists()
    bad = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "d"), "--set", "bogus=1"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown parameter 'bogus'" in bad.stderr


def test_reference_command_writes_curve(tmp_path):
    f = tmp_path / "ref.csv"
    assert main(["reference", "sphere", "--set", "c10=1e6", "--set", "points=50", "--out", str(f)]) == 0
    rows = list(csv.DictReader(open(f)))
    assert len(rows) == 50 and float(rows[0]["pressure_Pa"]) == 0.0


def test_verlet_conserves_energy_and_damping_removes_it():
    model = sphere_model(0.05, 3e-4, NeoHookean(1e5), 4, octants=1)
    st = model.initial_state()
    st.x = st.x * 1.05  # released from a uniformly stretched shape
    s = verlet_init(model, st, Control(pressure=0.0))
    e0 = s.e.numpy()[0]
    dt = 2e-7
    for _ in range(400):
        verlet_step(model, s, dt)
    total = s.e.numpy()[0] + kinetic_energy(model, s)
    assert abs(total / e0 - 1) < 1e-3
    s = verlet_init(model, st, Control(pressure=0.0))
    for _ in range(4000):
        verlet_step(model, s, dt, damping=2e4)
    assert s.e.numpy()[0] + kinetic_energy(model, s) < 0.05 * e0


def test_script_refuses_an_earlier_run_unless_overwrite(tmp_path):
    script = ROOT / "scenes" / "catheter_free_inflation.py"
    cmd = [sys.executable, str(script), "--no-progress", "--out", str(tmp_path / "c"), "--set", "thicknesses=1e-6",
           "--set", "steps=2", "--set", "n_theta=6", "--set", "vtu=false"]
    assert subprocess.run(cmd, capture_output=True, text=True).returncode == 0
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "--overwrite" in again.stderr
    assert subprocess.run(cmd + ["--overwrite"], capture_output=True, text=True).returncode == 0
    assert "CUDA driver" not in again.stderr


def test_bubble_pictures_label_each_case_and_share_its_colour(tmp_path, monkeypatch):
    """The render had no title and a bare field name on its colour
    bar; the simulation and the reference of one case had different colours."""
    import warpballoon.scenes.bubble_inflation as bubble
    from warpballoon.scene import execute

    seen = {}
    real_plot, real_render = bubble.plot_curves, bubble.render_surface

    def plot(path, xlabel, ylabel, curves, title=""):
        seen.setdefault("curves", []).extend(curves)
        return real_plot(path, xlabel, ylabel, curves, title)

    def render(*args, **kw):
        seen["render"] = kw
        return real_render(*args, **kw)

    monkeypatch.setattr(bubble, "plot_curves", plot)
    monkeypatch.setattr(bubble, "render_surface", render)
    execute(bubble, ["n_rings=6", "steps=6", "vtu=false"], tmp_path, progress=False)
    colours = {}
    for c in seen["curves"]:
        case = c["label"].split(", ", 1)[1]
        colours.setdefault(case, set()).add(c["color"])
    assert len(colours) == 2 and all(len(v) == 1 for v in colours.values())
    assert len({next(iter(v)) for v in colours.values()}) == 2
    assert "C10" in seen["render"]["title"] and "[" in seen["render"]["bar_label"]


def test_the_numpy_floor_admits_what_the_code_calls():
    """``np.trapezoid`` (numpy >= 2.0) under a floor of 1.24."""
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    deps = tomllib.loads((root / "pyproject.toml").read_text())["project"]["dependencies"]
    floor = next(re.search(r">=\s*([\d.]+)", d).group(1) for d in deps if d.startswith("numpy"))
    uses_trapezoid = any("np.trapezoid" in p.read_text() for p in (root / "warpballoon").rglob("*.py"))
    assert not uses_trapezoid or tuple(int(v) for v in floor.split(".")[:2]) >= (2, 0)
