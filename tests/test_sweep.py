"""``warpballoon sweep``: product of grids on Dask, one folder per run, resume, retry once."""

import csv
import json

import pytest

from warpballoon.cli import main
from warpballoon.sweep import parse_grid, sweep

QUICK = ["max_pressure=1000", "fine_step=20", "growth=1.3", "render_at=100", "n_theta=32",
         "free_inflation=false"]


def _table(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_sweep_runs_the_grid_and_resumes_without_rerunning(tmp_path):
    out = tmp_path / "sweep"
    assert main(["sweep", "catheter_wrinkled_lumen", "--grid", "thickness=0.5e-6,1e-6", "--grid", "wrinkles=8",
                 *sum((["--set", s] for s in QUICK), []), "--out", str(out), "--no-progress"]) == 0
    rows = _table(out / "sweep.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(float(r["max_baf"]) > 1.0 for r in rows)
    stamps = {r["folder"]: (out / r["folder"] / "summary.json").stat().st_mtime_ns for r in rows}
    # an interrupted run left behind is run again; finished runs are not
    (out / "thickness=2e-06,wrinkles=8").mkdir()
    (out / "thickness=2e-06,wrinkles=8" / "summary.json").write_text(json.dumps(
        {"format": "warpballoon-run/1", "status": "interrupted", "run": {"preexisting": []}}))
    table = sweep("catheter_wrinkled_lumen", ["thickness=0.5e-6,1e-6,2e-6", "wrinkles=8"], out, QUICK,
                  progress=False)
    assert [r["status"] for r in table] == ["ok", "ok", "ok"]
    assert [bool(r.get("skipped")) for r in table] == [True, True, False]
    for folder, stamp in stamps.items():
        assert (out / folder / "summary.json").stat().st_mtime_ns == stamp
    assert (out / "fig7_maxima.png").exists() and (out / "fig5_8wrinkles_rigid.png").exists()
    assert "8 wrinkles, aspectR 0.1 mm, rigid" in (out / "findings.md").read_text()
    assert len(_table(out / "sweep.csv")) == 3


def test_failed_run_is_retried_once_then_recorded(tmp_path, monkeypatch):
    from dask.distributed import LocalCluster

    import warpballoon.scenes.catheter_wrinkled_lumen as cwl

    calls = []
    real = cwl.run

    def flaky(p, out, progress=True):
        calls.append(p["thickness"])
        if p["thickness"] == 1e-6:
            raise RuntimeError("solver exploded")
        return real(p, out, progress)

    monkeypatch.setattr(cwl, "run", flaky)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        table = sweep("catheter_wrinkled_lumen", ["thickness=0.5e-6,1e-6"], tmp_path, QUICK + ["wrinkles=8"],
                      scheduler=cluster.scheduler_address, progress=False)
    status = {r["thickness"]: (r["status"], r["error"]) for r in table}
    assert status["5e-07"] == ("ok", "")
    assert status["1e-06"][0] == "failed" and "solver exploded" in status["1e-06"][1]
    assert calls.count(1e-6) == 2
    assert json.loads((tmp_path / "thickness=1e-06" / "summary.json").read_text())["status"] == "failed"


def test_bad_grids_fail_before_any_run(tmp_path):
    for bad, match in ((["thickness"], "key=v1"), (["thickness=1e-6", "thickness=2e-6"], "twice"),
                       (["plate=1,2"], "unknown parameter")):
        with pytest.raises(ValueError, match=match):
            sweep("catheter_wrinkled_lumen", bad, tmp_path, progress=False) if bad != ["thickness"] \
                else parse_grid(bad)
    table = sweep("catheter_wrinkled_lumen", ["wrinkles=1"], tmp_path, QUICK, progress=False)
    assert table[0]["status"] == "failed" and "wrinkles must be >= 2" in table[0]["error"]


def test_respelled_and_narrower_grids_reuse_runs_and_keep_rows(tmp_path):
    """``0.0002`` and ``2e-4`` are one run; a narrower grid keeps the other runs' rows."""
    out = tmp_path / "sweep"
    sweep("catheter_wrinkled_lumen", ["aspect=1e-4,2e-4", "wrinkles=8"], out, QUICK, progress=False)
    first = {r["folder"] for r in _table(out / "sweep.csv")}
    assert first == {"aspect=0.0001,wrinkles=8", "aspect=0.0002,wrinkles=8"}
    table = sweep("catheter_wrinkled_lumen", ["aspect=0.0002,2e-4", "wrinkles=8"], out, QUICK, progress=False)
    assert len(table) == 1 and table[0].get("skipped")
    assert {r["folder"] for r in _table(out / "sweep.csv")} == first


def test_a_run_that_rejects_its_input_is_not_retried(tmp_path, monkeypatch):
    from dask.distributed import LocalCluster

    import warpballoon.scenes.catheter_wrinkled_lumen as cwl

    calls = []

    def rejecting(p, out, progress=True):
        calls.append(p["thickness"])
        raise ValueError("no equilibrium at 1 kPa")

    monkeypatch.setattr(cwl, "run", rejecting)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        table = sweep("catheter_wrinkled_lumen", ["thickness=1e-6"], tmp_path, QUICK + ["wrinkles=8"],
                      scheduler=cluster.scheduler_address, progress=False)
    assert table[0]["status"] == "failed" and "no equilibrium" in table[0]["error"]
    assert calls == [1e-6]


@pytest.mark.slow
def test_ctrl_c_of_a_sweep_prints_one_line(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C: the sweep says one line,
    exits 130, and no worker prints a traceback."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "warpballoon.cli", "sweep", "catheter_wrinkled_lumen",
           "--grid", "thickness=0.5e-6,1e-6,1.5e-6,2e-6,2.5e-6,3e-6", "--set", "max_pressure=15000",
           "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 120
    while not list(out.glob("*/observables.csv")) and time.time() < deadline:
        time.sleep(0.5)
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    # the runs' own warnings, if any, are shown as they finish
    assert [line for line in stderr.splitlines() if line.strip() and not line.startswith("warning: ")] == [
        f"interrupted: finished runs are kept in {out}; run the same command again to resume"]


def test_values_that_would_share_a_folder_are_refused(tmp_path):
    with pytest.raises(ValueError, match="same folder name"):
        sweep("catheter_wrinkled_lumen", ["tissue_set=sample 1,sample_1"], tmp_path, QUICK, progress=False)


def test_a_local_cluster_beside_another_one_says_nothing():
    """A second sweep or identification running at the same time: the scheduler's HTTP
    server used to take port 8787 and warn when another cluster held it."""
    import socket
    import warnings

    from warpballoon.sweep import dask_client

    held = socket.socket()
    try:
        held.bind(("", 8787))
        held.listen(1)
    except OSError:  # already held by someone else: just as good
        pass
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with dask_client(1) as client:
                assert client.submit(sum, [1, 2]).result() == 3
        assert not [w for w in caught if "already in use" in str(w.message)]
    finally:
        held.close()


def _refused(capsys, args) -> str:
    """The one line of a refusal (exit 2)."""
    capsys.readouterr()
    assert main(args) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def _sweep_args(out, *extra):
    return ["sweep", "catheter_wrinkled_lumen", "--grid", "wrinkles=8", *sum((["--set", s] for s in QUICK), []),
            "--out", str(out), "--no-progress", *extra]


@pytest.mark.parametrize("workers", ["0", "-1"])
def test_a_worker_count_below_one_is_refused_before_anything_starts(tmp_path, capsys, workers):
    """It used to start a cluster without workers and wait forever, every row pending."""
    out = tmp_path / "sweep"
    assert _refused(capsys, _sweep_args(out, "--workers", workers)) == \
        f"error: --workers must be >= 1 (local worker processes), got {workers}"
    assert not out.exists()


def test_an_unreachable_or_unnamed_scheduler_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    import warpballoon.sweep as sw

    monkeypatch.setattr(sw, "CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "sweep"
    assert _refused(capsys, _sweep_args(out, "--scheduler", "tcp://127.0.0.1:1")) == \
        "error: no Dask scheduler answered at tcp://127.0.0.1:1 within 1 s"
    assert "is not a Dask scheduler address" in _refused(capsys, _sweep_args(out, "--scheduler", "nowhere"))
    assert "cannot read it" in _refused(capsys, _sweep_args(out, "--scheduler-file", str(tmp_path / "none.json")))
    (tmp_path / "bad.json").write_text('{"id": "no address"}')
    assert "names no scheduler address" in _refused(capsys, _sweep_args(out, "--scheduler-file",
                                                                        str(tmp_path / "bad.json")))
    assert "not both" in _refused(capsys, _sweep_args(out, "--scheduler", "tcp://127.0.0.1:1", "--scheduler-file",
                                                      str(tmp_path / "bad.json")))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


def test_an_out_that_is_a_file_or_lies_under_one_is_refused(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert _refused(capsys, _sweep_args(afile)) == f"error: --out {afile} is a file, not a folder"
    assert _refused(capsys, _sweep_args(afile / "sub", "--workers", "1")) == \
        f"error: --out {afile / 'sub'}: cannot write there (Not a directory)"
    assert afile.read_text() == "mine" and sorted(tmp_path.iterdir()) == [afile]


def test_an_out_holding_a_run_other_files_or_another_scenes_sweep_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "spherical_balloon", "--set", "n=2", "--set", "steps=2", "--set", "vtu=false",
                 "--out", str(run), "--no-progress"]) == 0
    before = sorted(run.iterdir())
    assert "holds no warpballoon sweep" in _refused(capsys, _sweep_args(run))
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert "holds no warpballoon sweep" in _refused(capsys, _sweep_args(other))
    spheres = tmp_path / "spheres"
    assert main(["sweep", "spherical_balloon", "--grid", "steps=2", "--set", "n=2", "--set", "vtu=false",
                 "--out", str(spheres), "--no-progress", "--workers", "1"]) == 0
    assert _refused(capsys, _sweep_args(spheres)) == \
        f"error: --out {spheres} holds a sweep of spherical_balloon, not catheter_wrinkled_lumen; choose another folder"
    assert sorted(run.iterdir()) == before and sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    # a run's folder inside a sweep of ours that holds someone's files is not written over
    (spheres / "steps=3").mkdir()
    (spheres / "steps=3" / "notes.txt").write_text("mine")
    table = sweep("spherical_balloon", ["steps=2,3"], spheres, ["n=2", "vtu=false"], workers=1, progress=False)
    assert [(r["status"], bool(r.get("skipped"))) for r in table] == [("ok", True), ("failed", False)]
    assert "not a warpballoon run" in table[1]["error"]
    assert sorted(p.name for p in (spheres / "steps=3").iterdir()) == ["notes.txt"]


def test_bad_grids_are_named_as_grid_and_refused_before_the_folder_exists(tmp_path):
    out = tmp_path / "sweep"
    for grid, sets, message in (
            (["thickness=abc"], [], "--grid thickness=abc: expected float (m), e.g. thickness=5e-07"),
            (["plate=1,2"], [], "--grid plate=1: unknown parameter 'plate'"),
            (["wrinkles=8,12"], ["wrinkles=8"], "--grid wrinkles and --set wrinkles both set it"),
            (["wrinkles=8"], ["plate=1"], "unknown parameter 'plate'")):
        with pytest.raises(ValueError) as err:
            sweep("catheter_wrinkled_lumen", grid, out, QUICK + sets, progress=False)
        assert str(err.value).startswith(message), str(err.value)
        assert not out.exists()


@pytest.mark.slow
def test_the_table_has_each_cases_numbers_and_the_limit_point(tmp_path):
    """bubble_inflation keeps its results per C10 under ``cases``; spherical_balloon's pressure
    maximum is the pair ``limit_point``."""
    sweep("bubble_inflation", ["thickness=1.57e-3,2e-3"], tmp_path / "bubble",
          ["n_rings=4", "steps=4", "vtu=false"], workers=1, progress=False)
    sweep("spherical_balloon", ["c01=0.1e6,0.05e6"], tmp_path / "sphere", ["n=4", "steps=4", "vtu=false"],
          workers=1, progress=False)
    for name, key in (("bubble", "c10_115590.max_pressure_Pa"), ("bubble", "c10_105010.max_pressure_Pa"),
                      ("sphere", "limit_point.1")):
        rows = _table(tmp_path / name / "sweep.csv")
        for r in rows:
            summary = json.loads((tmp_path / name / r["folder"] / "summary.json").read_text())
            expected = summary["limit_point"][1] if key == "limit_point.1" else \
                summary["cases"][key.split(".")[0]]["max_pressure_Pa"]
            assert float(r[key]) == pytest.approx(expected, rel=1e-12) and expected > 1000.0
    assert float(rows[0]["limit_point.0"]) > 1.0  # the stretch at the maximum


@pytest.mark.slow
def test_a_run_cut_off_while_its_files_were_copied_back_is_run_again(tmp_path):
    out = tmp_path / "spheres"
    sweep("spherical_balloon", ["steps=2"], out, ["n=2", "vtu=false"], workers=1, progress=False)
    folder = out / "steps=2"
    summary = json.loads((folder / "summary.json").read_text())
    (folder / "summary.json").write_text(json.dumps({**summary, "status": "copying"}))
    (folder / "observables.csv").unlink()
    table = sweep("spherical_balloon", ["steps=2"], out, ["n=2", "vtu=false"], workers=1, progress=False)
    assert table[0]["status"] == "ok" and not table[0].get("skipped")
    assert json.loads((folder / "summary.json").read_text())["status"] == "ok"
    assert len(_table(folder / "observables.csv")) == 3


def test_files_sent_back_from_outside_the_runs_folder_are_refused(tmp_path):
    from warpballoon.sweep import write_run

    summary = {"format": "warpballoon-run/1", "status": "ok", "run": {"preexisting": [], "files": ["summary.json"]}}
    with pytest.raises(ValueError, match="outside its run's folder"):
        write_run(tmp_path / "run", {"summary.json": json.dumps(summary).encode(), "../evil": b"x"})
    assert sorted(tmp_path.iterdir()) == []


TRELOAR = ["material=ogden", "mu=630000,1200,-10000", "alpha=1.3,5.0,-2.0"]  # p(λ) maxima at 3296 and 1413 Pa


def test_run_warnings_are_shown_on_the_client_with_the_run_name_and_counted(tmp_path, capfd):
    """Past the pressure maximum the sphere snaps through and warns twice.  The warnings
    used to reach only the worker's stderr, bare (a local cluster's workers share the
    terminal): now the client shows each once, named by its run, and the table counts them."""
    out = tmp_path / "sweep"
    sets = TRELOAR + ["control=pressure", "n=6", "steps=10", "vtu=false"]
    assert main(["sweep", "spherical_balloon", "--grid", "max_pressure=1000,4000", *sum((["--set", s] for s in sets),
                 []), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    shown = [line for line in capfd.readouterr().err.splitlines() if "warning: " in line]
    rows = {r["folder"]: r for r in _table(out / "sweep.csv")}
    expected = []
    for folder, r in rows.items():
        summary = json.loads((out / folder / "summary.json").read_text())
        assert (int(r["warnings"]), int(r["snap_throughs"])) == (len(summary["warnings"]),
                                                                 len(summary["snap_through"]))
        expected += [f"warning: {folder}: {w}" for w in summary["warnings"]]
    assert (rows["max_pressure=4000.0"]["warnings"], rows["max_pressure=4000.0"]["snap_throughs"]) == ("2", "1")
    assert rows["max_pressure=1000.0"]["snap_throughs"] == "0"
    assert sorted(shown) == sorted(expected)


def test_allow_large_reaches_the_clients_and_the_workers_size_checks(tmp_path, capsys, monkeypatch):
    """The refusal of a run estimated past the time limit says "pass --allow-large", which
    the sweep did not take.  With every run over the limit (and a worker in this process,
    which sees that limit too), the flag lets the run pass both checks."""
    from dask.distributed import LocalCluster

    monkeypatch.setattr("warpballoon.scene.MAX_ESTIMATED_SECONDS", 0.0)
    args = ["sweep", "spherical_balloon", "--grid", "steps=2", "--set", "n=2", "--set", "vtu=false", "--no-progress"]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        args += ["--scheduler", cluster.scheduler_address]
        assert main(args + ["--out", str(tmp_path / "refused")]) == 1
        (row,) = _table(tmp_path / "refused" / "sweep.csv")
        assert row["status"] == "failed" and "would take up to" in row["error"] and "--allow-large" in row["error"]
        assert main(args + ["--out", str(tmp_path / "large"), "--allow-large"]) == 0
    (row,) = _table(tmp_path / "large" / "sweep.csv")
    assert row["status"] == "ok"
    assert json.loads((tmp_path / "large" / "steps=2" / "summary.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_a_rerun_with_other_fixed_settings_is_refused_unless_overwrite(tmp_path, capsys):
    """``--set steps=7`` into a sweep made with ``--set steps=5`` used to replace its runs
    and mix both in sweep.csv.  It is refused, naming the difference, with nothing changed;
    a default spelled out is no difference; ``--overwrite`` starts the sweep afresh."""
    out = tmp_path / "sweep"

    def args(*extra):
        return ["sweep", "spherical_balloon", "--set", "vtu=false", "--out", str(out), "--workers", "1",
                "--no-progress", *extra]

    assert main(args("--grid", "n=2,3", "--set", "steps=5")) == 0
    (out / "n=3" / "notes.txt").write_text("mine")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert _refused(capsys, args("--grid", "n=2", "--set", "steps=7")) == \
        f"error: --out {out} holds a sweep made with other fixed settings (steps 5 there, 7 here); choose another " \
        f"folder, or pass --overwrite to replace that sweep (its runs are removed first)"
    assert "(steps 5 there, 20 here)" in _refused(capsys, args("--grid", "n=2"))
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    assert main(args("--grid", "n=2", "--set", "steps=5", "--set", "radius=0.05")) == 0  # the default: resumed
    assert "1 of 1 runs ok (1 already complete)" in capsys.readouterr().out
    assert main(args("--grid", "n=2", "--set", "steps=7", "--overwrite")) == 0
    assert [(r["folder"], r["status"]) for r in _table(out / "sweep.csv")] == [("n=2", "ok")]
    assert json.loads((out / "n=2" / "summary.json").read_text())["parameters"]["steps"] == 7
    assert len(_table(out / "n=2" / "observables.csv")) == 8
    assert sorted(p.name for p in (out / "n=3").iterdir()) == ["notes.txt"]  # its run removed, the user's file kept
