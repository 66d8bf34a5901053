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
    (out / "thickness=2e-6,wrinkles=8").mkdir()
    (out / "thickness=2e-6,wrinkles=8" / "summary.json").write_text(json.dumps({"status": "interrupted"}))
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
    assert status["0.5e-6"] == ("ok", "")
    assert status["1e-6"][0] == "failed" and "solver exploded" in status["1e-6"][1]
    assert calls.count(1e-6) == 2
    assert json.loads((tmp_path / "thickness=1e-6" / "summary.json").read_text())["status"] == "failed"


def test_bad_grids_fail_before_any_run(tmp_path):
    for bad, match in ((["thickness"], "key=v1"), (["thickness=1e-6", "thickness=2e-6"], "twice"),
                       (["plate=1,2"], "unknown parameter")):
        with pytest.raises(ValueError, match=match):
            sweep("catheter_wrinkled_lumen", bad, tmp_path, progress=False) if bad != ["thickness"] \
                else parse_grid(bad)
    table = sweep("catheter_wrinkled_lumen", ["wrinkles=10"], tmp_path, QUICK, progress=False)
    assert table[0]["status"] == "failed" and "multiple of 4" in table[0]["error"]
