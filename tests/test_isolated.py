"""Runs in private mount namespaces (``unshare -m``): a Dask worker that cannot see the
client's disk, as on a SLURM or Kubernetes cluster, and output folders on a read-only
file system, which refuse even root (chmod does not)."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from warpballoon.cli import main

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("isolated")

QUICK = ["max_pressure=1000", "fine_step=20", "growth=1.3", "render_at=100", "n_theta=32", "free_inflation=false"]
# a coarse continuum case (tests/test_identify.py): 8 balloon elements, 2 + 6 tissue elements
COARSE = {"tissue": "continuum", "n_theta": "48", "tissue_dense_elements": "2", "tissue_loose_elements": "6",
          "max_pressure": "400", "fine_step": "100", "free_inflation": "false"}


def _private(mount_options: str, folder, command: list[str]) -> list[str]:
    """``command`` in a mount namespace of its own where an empty tmpfs covers ``folder``."""
    return ["unshare", "-m", "--propagation", "private", "sh", "-c",
            f'mount -t tmpfs -o {mount_options} tmpfs "$1" && shift && exec "$@"', "sh", str(folder), *command]


@pytest.fixture(scope="module")
def namespaces(tmp_path_factory):
    if shutil.which("unshare") is None:
        pytest.skip("no unshare command: the tests need private mount namespaces")
    probe = tmp_path_factory.mktemp("probe")
    r = subprocess.run(_private("ro", probe, ["true"]), capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"unshare -m with a tmpfs mount is not permitted here: {r.stderr.strip()}")


@pytest.fixture(scope="module")
def private_worker(namespaces, tmp_path_factory):
    """A scheduler on 127.0.0.1 and one worker under which a private tmpfs covers the
    client's folder ``work`` (its temporary files too): (scheduler file, work)."""
    base = tmp_path_factory.mktemp("cluster")
    work = base / "work"
    work.mkdir()
    sfile = base / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        deadline = time.time() + 60
        while not sfile.exists() and time.time() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)  # the file is written in one go, but give it its flush
        address = json.loads(sfile.read_text())["address"]
        env = {**os.environ, "TMPDIR": str(work)}
        procs.append(subprocess.Popen(
            _private("rw", work, [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                                  "--nthreads", "1", "--no-dashboard", "--local-directory", str(work),
                                  "--preload", "warpballoon.sweep"]),
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        from dask.distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=120)
            (work / "marker").write_text("the client's")
            seen = client.submit(os.path.exists, str(work / "marker"), pure=False).result()
            assert not seen, "the worker sees the client's folder: the private mount did not take"
        (work / "marker").unlink()
        yield sfile, work
    finally:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            proc.wait(timeout=60)


def test_a_sweep_on_a_worker_without_the_clients_disk_has_every_run_on_the_client(private_worker, capsys):
    """Every run's folder is complete on the client (the worker wrote to its own disk), the
    sweep's figures are drawn from them, and a second sweep skips them all."""
    sfile, work = private_worker
    out = work / "sweep"
    args = ["sweep", "catheter_wrinkled_lumen", "--grid", "thickness=0.5e-6,1e-6", "--grid", "wrinkles=8,12",
            *sum((["--set", s] for s in QUICK), []), "--scheduler-file", str(sfile), "--out", str(out),
            "--no-progress"]
    assert main(args) == 0
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        folder = out / r["folder"]
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["status"] == "ok"
        assert {"observables.csv", "sensors.csv", "maxima.csv", "baf_ccf.png"} <= set(summary["run"]["files"])
        for f in summary["run"]["files"]:
            assert (folder / f).stat().st_size > 0, f
        steps = (folder / "observables.csv").read_text().splitlines()
        assert len(steps) == summary["steps"] + 2  # header, the 0 Pa step, the load steps
        assert float(r["max_baf"]) == summary["max_baf"]
    assert (out / "fig7_maxima.png").exists() and (out / "fig5_12wrinkles_rigid.png").exists()
    capsys.readouterr()
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/summary.json")}
    assert main(args) == 0
    assert "4 of 4 runs ok (4 already complete)" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/summary.json")} == stamps


def test_a_sweeps_input_files_go_to_a_worker_without_the_clients_disk(private_worker, capsys, monkeypatch):
    """bubble_inflation's pressure_table and flow_table name files on the client; the worker,
    which cannot read them there, used to fail every run ("cannot be read").  Their contents
    go with the task; each run keeps the paths as given (relative ones too) and the files'
    SHA-256, and a table edited in place makes its runs again."""
    import hashlib

    sfile, work = private_worker
    monkeypatch.chdir(work)
    tables = work / "tables"
    tables.mkdir()
    for name, top in (("high.csv", 4000), ("low.csv", 2000)):
        (tables / name).write_text(f"time_s,pressure_Pa\n0,0\n0.02,{top}\n")
    (tables / "flow.csv").write_text("time_s,mass_flow_kg_s\n0,1e-3\n1,1e-3\n")
    args = ["sweep", "bubble_inflation", "--grid", "pressure_table=tables/high.csv,tables/low.csv",
            "--set", "control=both", "--set", "flow_table=tables/flow.csv", "--set", "duration=0.02",
            "--set", "n_rings=4", "--set", "c10=115590", "--set", "vtu=false", "--scheduler-file", str(sfile),
            "--out", "bubbles", "--no-progress"]
    assert main(args) == 0, capsys.readouterr()
    with open(work / "bubbles" / "sweep.csv") as fh:
        rows = {r["pressure_table"]: r for r in csv.DictReader(fh)}
    for path, top in (("tables/high.csv", 4000.0), ("tables/low.csv", 2000.0)):
        assert rows[path]["status"] == "ok"
        assert float(rows[path]["c10_115590_pressure_history.max_pressure_Pa"]) == pytest.approx(top)
        summary = json.loads((work / "bubbles" / rows[path]["folder"] / "summary.json").read_text())
        assert (summary["parameters"]["pressure_table"], summary["parameters"]["flow_table"]) == \
            (path, "tables/flow.csv")
        assert summary["input_files"] == {
            key: {"path": f, "sha256": hashlib.sha256((work / f).read_bytes()).hexdigest()}
            for key, f in (("pressure_table", path), ("flow_table", "tables/flow.csv"))}
    capsys.readouterr()
    (tables / "low.csv").write_text("time_s,pressure_Pa\n0,0\n0.02,3000\n")
    assert main(args) == 0
    assert "2 of 2 runs ok (1 already complete)" in capsys.readouterr().out
    with open(work / "bubbles" / "sweep.csv") as fh:
        rows = {r["pressure_table"]: r for r in csv.DictReader(fh)}
    assert float(rows["tables/low.csv"]["c10_115590_pressure_history.max_pressure_Pa"]) == pytest.approx(3000.0)


@pytest.mark.slow
def test_an_enumeration_on_that_worker_writes_its_logs_on_the_client(private_worker, tmp_path):
    sfile, work = private_worker
    sets = [f"--set={k}={v}" for k, v in COARSE.items()]
    data = tmp_path / "data"
    assert main(["run", "catheter_wrinkled_lumen", "--out", str(data), "--no-progress"] + sets) == 0
    out = work / "fit"
    assert main(["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--fit", "tissue_c",
                 "--enumerate", "wrinkles=10,12", "--max-runs", "4", "--scheduler-file", str(sfile),
                 "--out", str(out), "--no-progress"] + [s for s in sets if "wrinkles" not in s]) == 0
    rec = json.loads((out / "identified.json").read_text())
    assert rec["enumerated"]["chosen"] == 12
    for v in (10, 12):
        log = (out / "candidates" / f"wrinkles_{v}.log").read_text()
        assert log.startswith("start: tissue_c") and "iteration 1: rms misfit" in log
    assert "candidates/wrinkles_10.log" in json.loads((out / "summary.json").read_text())["run"]["files"]


def _refused(proc) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_a_sweep_into_a_read_only_file_system_is_refused_in_one_line(namespaces, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    cmd = [sys.executable, "-m", "warpballoon.cli", "sweep", "catheter_wrinkled_lumen", "--grid", "wrinkles=8",
           *sum((["--set", s] for s in QUICK), []), "--out", str(ro / "sweep"), "--workers", "1", "--no-progress"]
    line = _refused(subprocess.run(_private("ro", ro, cmd), capture_output=True, text=True))
    assert line.startswith(f"error: --out {ro / 'sweep'}: cannot write there") and "Read-only" in line


def test_a_reference_into_a_read_only_file_system_is_refused_in_one_line(namespaces, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    for target in (ro / "sphere.csv", ro / "sub" / "sphere.csv"):
        cmd = [sys.executable, "-m", "warpballoon.cli", "reference", "sphere", "--set", "points=5",
               "--out", str(target)]
        line = _refused(subprocess.run(_private("ro", ro, cmd), capture_output=True, text=True))
        assert line.startswith(f"error: --out {target}: cannot write it") and "Read-only" in line
