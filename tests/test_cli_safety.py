"""A run never damages what is already in its folder: bad values are refused before anything
is touched, a folder holding a run is refused without ``--overwrite``, and ``--overwrite``
leaves nothing stale.  Exit codes, the size guard, quiet start-up, ``--help``/``--version``."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import warpballoon
from warpballoon import scene as scene_mod
from warpballoon.cli import main
from warpballoon.scene import BadInput, execute
from warpballoon.scenes import catheter_free_inflation, spherical_balloon

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("cli_safety")

QUICK = ["--no-progress", "--set", "n=4", "--set", "material=neo_hookean", "--set", "c10=1e6"]


def snapshot(folder: Path) -> dict:
    """Every file's hash and every folder under ``folder``."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder) + "/"] = "dir"
        for f in files:
            path = os.path.join(root, f)
            out[os.path.relpath(path, folder)] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("safety") / "good"
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=4"]) == 0
    return out


def _frames(folder: Path) -> tuple[list[str], int]:
    pvd = (folder / "series.pvd").read_text()
    return sorted(p.name for p in (folder / "vtu").glob("*.vtu")), pvd.count("<DataSet")


BAD = ["steps=0", "steps=-3", "solver=foo", "thickness=nan", "max_stretch=nan", "max_stretch=inf",
       "c10=inf", "mu=1e5,2", "alpha=2", "n=100000", "n=0", "vtu=maybe", "radius=-1", "control=sideways",
       "tol=-1", "bogus=1", "material=rubber"]


@pytest.mark.parametrize("overwrite", [False, True])
def test_bad_values_leave_a_good_run_byte_for_byte(good_run, capsys, overwrite):
    before = snapshot(good_run)
    assert len(before) > 6
    for bad in BAD:
        rc = main(["run", "spherical_balloon", "--out", str(good_run), *QUICK, "--set", bad]
                  + (["--overwrite"] if overwrite else []))
        err = capsys.readouterr().err
        assert rc == 2, (bad, err)
        assert err.startswith("error: ") and "Traceback" not in err and "results so far" not in err, (bad, err)
        assert snapshot(good_run) == before, bad


def test_messages_name_the_problem(good_run, capsys):
    for bad, words in (("steps=0", "steps must be >= 1"), ("steps=-3", "steps must be >= 1"),
                       ("max_stretch=nan", "finite"), ("thickness=nan", "finite"),
                       ("solver=foo", "solver must be one of fire, newton"),
                       ("mu=1e5,2", "material=neo_hookean would ignore it"),
                       ("n=100000", "--allow-large")):
        assert main(["run", "spherical_balloon", "--out", str(good_run / "new"), *QUICK, "--set", bad]) == 2
        assert words in capsys.readouterr().err, bad
        assert not (good_run / "new").exists()


def test_a_good_rerun_is_refused_without_overwrite(good_run, capsys):
    before = snapshot(good_run)
    assert main(["run", "spherical_balloon", "--out", str(good_run), *QUICK, "--set", "steps=2"]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--overwrite" in err
    assert snapshot(good_run) == before


def test_overwrite_with_fewer_steps_leaves_nothing_stale(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=4"]) == 0
    assert _frames(out) == ([f"step_{k:04d}.vtu" for k in range(5)], 5)
    (out / "notes.txt").write_text("mine")  # a user's file, added after the run
    outside = tmp_path / "outside.txt"
    outside.write_text("not in the folder")
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=2", "--set", "vtu=false",
                 "--overwrite"]) == 0
    assert not (out / "vtu").exists() and not (out / "series.pvd").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["parameters"]["steps"] == 2
    assert (out / "notes.txt").read_text() == "mine" and outside.read_text() == "not in the folder"
    written = set(summary["run"]["files"])
    assert set(snapshot(out)) == written | {"notes.txt"}
    assert len((out / "observables.csv").read_text().splitlines()) == 4
    # and back to a VTU series with fewer frames than the first run
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=1", "--overwrite"]) == 0
    assert _frames(out) == (["step_0000.vtu", "step_0001.vtu"], 2)


def test_overwrite_of_a_killed_run_never_leaves_the_folder(tmp_path, capsys):
    out, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.txt").write_text("keep")
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=2"]) == 0
    # as a SIGKILLed run leaves it: status running, no file list, a pid that is gone
    summary = json.loads((out / "summary.json").read_text())
    summary["status"] = "running"
    summary["run"] = {"pid": 2 ** 22 + 12345, "host": summary["run"]["host"], "preexisting": []}
    (out / "summary.json").write_text(json.dumps(summary))
    (out / "link").symlink_to(elsewhere)
    (out / "vtu" / "link.txt").symlink_to(elsewhere / "precious.txt")
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=1"]) == 2
    assert "status running" in capsys.readouterr().err
    assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=1", "--set", "vtu=false",
                 "--overwrite"]) == 0
    assert not (out / "link").exists() and not (out / "vtu").exists()
    assert (elsewhere / "precious.txt").read_text() == "keep"


def test_a_folder_that_holds_no_run_is_never_used(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("chapter 1")
    before = snapshot(out)
    for extra in ([], ["--overwrite"]):
        assert main(["run", "spherical_balloon", "--out", str(out), *QUICK, "--set", "steps=1", *extra]) == 2
        assert "holds no warpballoon run" in capsys.readouterr().err
    assert snapshot(out) == before
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run", "spherical_balloon", "--out", str(empty), *QUICK, "--set", "steps=1", "--set",
                 "vtu=false"]) == 0


def test_summary_says_running_while_the_scene_runs(tmp_path, monkeypatch):
    seen = {}

    def fake_run(p, out, progress=True):
        seen.update(json.loads((out / "summary.json").read_text()))
        (out / "observables.csv").write_text("step\n0\n")
        return {"report": []}

    monkeypatch.setattr(spherical_balloon, "run", fake_run)
    summary = execute(spherical_balloon, ["n=4"], tmp_path / "r", progress=False)
    assert seen["status"] == "running" and seen["run"]["pid"] == os.getpid()
    assert summary["status"] == "ok" and summary["run"]["files"] == ["observables.csv", "summary.json"]


def test_exit_codes_and_where_the_results_are(tmp_path, monkeypatch, capsys):
    def failing(p, out, progress=True):
        (out / "observables.csv").write_text("step\n0\n")
        raise ValueError("no equilibrium at step 3")  # a ValueError of the run itself: a failed run

    monkeypatch.setattr(spherical_balloon, "run", failing)
    out = tmp_path / "fail"
    assert main(["run", "spherical_balloon", "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "no equilibrium at step 3" in err and f"results so far are in {out}" in err
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"

    def interrupted(p, out, progress=True):
        raise KeyboardInterrupt

    monkeypatch.setattr(spherical_balloon, "run", interrupted)
    out = tmp_path / "int"
    assert main(["run", "spherical_balloon", "--out", str(out), "--no-progress"]) == 130
    assert f"results so far are in {out}" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"

    # a folder that cannot be made: refused, and no word of results
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert main(["run", "spherical_balloon", "--out", str(blocker / "sub"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "cannot create the output folder" in err and "results so far" not in err
    assert main(["run", "spherical_balloon", "--out", str(blocker), "--no-progress"]) == 2
    assert "is a file" in capsys.readouterr().err


def test_size_guard(tmp_path, monkeypatch):
    est = scene_mod.size_estimate(spherical_balloon, scene_mod.resolve(spherical_balloon.PARAMETERS, ["n=100000"]))
    assert est["nodes"] > 1e9 and est["memory_bytes"] > 1e13
    assert scene_mod.available_memory() > 0
    with pytest.raises(BadInput, match="needs about .* of memory.*--allow-large"):
        execute(spherical_balloon, ["n=100000"], tmp_path / "huge", progress=False)
    assert not (tmp_path / "huge").exists()
    # a small run against a small machine: refused, then allowed explicitly
    monkeypatch.setattr(scene_mod, "available_memory", lambda: 50e6)
    with pytest.raises(BadInput, match="only 50 MB is free"):
        execute(catheter_free_inflation, ["thicknesses=1e-6", "steps=2", "n_theta=6", "vtu=false"], tmp_path / "c",
                progress=False)
    assert not (tmp_path / "c").exists()
    summary = execute(catheter_free_inflation, ["thicknesses=1e-6", "steps=2", "n_theta=6", "vtu=false"],
                      tmp_path / "c", progress=False, allow_large=True)
    assert summary["status"] == "ok" and summary["size_estimate"]["nodes"] == 7 * 5


def test_reference_refuses_bad_values(tmp_path, capsys):
    f = tmp_path / "ref.csv"
    for bad in ("points=0", "points=1", "max_stretch=nan", "max_stretch=0.5", "mu=1,2", "radius=inf"):
        assert main(["reference", "sphere", "--set", bad, "--out", str(f)]) == 2, bad
        assert capsys.readouterr().err.startswith("error: ")
        assert not f.exists()


def test_help_version_and_quiet_start(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and warpballoon.__version__ in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for words in ("SCENE", "spherical_balloon", "catheter_wrinkled_lumen", "--set KEY=VALUE", "--out DIR",
                  "--overwrite", "--allow-large", "--verbose", "exit codes"):
        assert words in text, words
    out = tmp_path / "q"
    proc = subprocess.run([sys.executable, "-m", "warpballoon.cli", "run", "spherical_balloon", "--out", str(out),
                           *QUICK, "--set", "steps=1"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "CUDA driver" not in proc.stderr and "X server" not in proc.stderr and "WARN" not in proc.stderr, \
        proc.stderr


def test_overwrite_never_takes_a_foreign_summary_for_a_run(tmp_path):
    """A folder with someone else's summary.json (a status, but not written by us) is not
    a run of ours: refused, even with --overwrite, and every file stays."""
    import json

    from warpballoon.rundir import BadInput, prepare_folder

    folder = tmp_path / "thesis"
    (folder / "sub").mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({"status": "done", "tool": "other"}))
    (folder / "thesis.tex").write_text("\\documentclass{article}")
    (folder / "sub" / "figure.png").write_bytes(b"png")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    for overwrite in (False, True):
        with pytest.raises(BadInput, match="no warpballoon run"):
            prepare_folder(folder, overwrite=overwrite)
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before


def test_a_warning_from_the_run_is_shown_once_and_the_run_finishes(tmp_path, capsys):
    """execute() showed the run's warnings inside its recording context, so each one was
    recorded again into the list being shown: a numpy RuntimeWarning in a scene grew the
    memory without end."""
    import types
    import warnings

    from warpballoon.scene import Param, execute
    from warpballoon.solvers.loadstep import SnapThrough

    def run(p, out, progress=True):
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        warnings.warn(SnapThrough("jumped", {"pressure_Pa": 1.0}))
        return {"value": p["x"]}

    scene = types.SimpleNamespace(NAME="warns", PARAMETERS=[Param("x", 1.0, "-", "a number")], run=run,
                                  check=lambda p: None)
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        summary = execute(scene, [], tmp_path / "run", progress=False)
    assert summary["status"] == "ok" and summary["value"] == 1.0
    assert summary["snap_through"] == [{"pressure_Pa": 1.0}]
    assert [str(w.message) for w in shown if w.category is RuntimeWarning] == ["overflow encountered in multiply"]
