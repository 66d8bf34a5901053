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
           "--grid", "thickness=0.5e-6,1e-6,1.5e-6,2e-6", "--set", "max_pressure=15000", "--set", "n_theta=96",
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
    assert [line for line in stderr.splitlines() if line.strip()] == [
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
