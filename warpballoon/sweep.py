"""Parameter sweeps of a scene on Dask distributed: ``warpballoon sweep SCENE --grid k=v1,v2 ...``.

Each run of the grid's product writes its own folder ``DIR/<key=value,...>/`` (the scene's
usual outputs and ``summary.json``).  The sweep keeps one table, ``DIR/sweep.csv``
(parameters, the run's scalar results, status, error), rewritten after every run that
finishes, so an interrupted sweep loses nothing that finished.  Running the same sweep
again skips every run whose ``summary.json`` says ``ok`` for identical parameters.  A
run that raises, or whose worker dies, is retried once, then recorded as failed with
its error; the other runs go on.

Workers: a local cluster of ``workers`` single-threaded worker processes (default 2: Warp
runs each CPU kernel on one thread), or an existing cluster at ``scheduler``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import math
import os
import re
import signal
import uuid
from pathlib import Path

from tqdm import tqdm

from .io import jsonable, write_json


def parse_grid(specs: list[str]) -> dict[str, list[str]]:
    """``["thickness=5e-7,1e-6", "wrinkles=8,12"]`` → ordered {key: [values as text]}."""
    grid = {}
    for spec in specs:
        if "=" not in spec:
            raise ValueError(f"--grid expects key=v1,v2,..., got {spec!r}")
        key, values = (s.strip() for s in spec.split("=", 1))
        items = [v.strip() for v in values.split(",") if v.strip()]
        if not key or not items:
            raise ValueError(f"--grid {spec!r}: give a key and at least one value")
        if key in grid:
            raise ValueError(f"--grid names {key!r} twice")
        grid[key] = items
    if not grid:
        raise ValueError("a sweep needs at least one --grid key=v1,v2,...")
    return grid


def expand(grid: dict[str, list[str]]) -> list[dict[str, str]]:
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def canonical(value) -> str:
    """One spelling per value (``0.0002`` and ``2e-4`` are the same run): the shortest
    repr of the converted value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, tuple):
        return ",".join(canonical(v) for v in value)
    return str(value)


def run_name(point: dict[str, str]) -> str:
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "_", ",".join(f"{k}={v}" for k, v in point.items()))


def is_complete(folder: Path, params: dict) -> bool:
    """True when ``folder`` holds a finished run (status ok) with exactly these parameters."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return summary.get("status") == "ok" and summary.get("parameters") == json.loads(json.dumps(jsonable(params)))


def dask_setup(worker) -> None:
    """Worker preload: a Ctrl-C at the terminal reaches every process of the group; the
    workers leave it to the sweep (which stops them) instead of printing tracebacks."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the worker process's main thread
        pass


def run_point(scene_name: str, sets: list[str], folder: str) -> dict:
    """One run, on a worker: the scene's summary, or ``{"rejected": message}`` for a
    ValueError (deterministic: not worth a retry); anything else raises."""
    from .cli import load_scene
    from .scene import execute

    try:
        # the sweep has decided this run is to be done (again): replace what a failed or
        # interrupted earlier attempt left in its folder
        return execute(load_scene(scene_name), sets, Path(folder), progress=False, overwrite=True)
    except ValueError as exc:
        return {"rejected": f"ValueError: {exc}"}


def _scalars(summary: dict) -> dict:
    return {k: v for k, v in summary.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and (not isinstance(v, float) or math.isfinite(v))}


def sweep(scene_name: str, grid_specs: list[str], out, sets: list[str] | None = None, workers: int = 2,
          scheduler: str | None = None, progress: bool = True, retries: int = 1) -> list[dict]:
    """Run the product of the grids; returns the rows of ``sweep.csv``."""
    from .cli import load_scene
    from .scene import check_parameters, resolve

    scene = load_scene(scene_name)
    grid = parse_grid(grid_specs)
    points = expand(grid)
    base = list(sets or [])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, pending = {}, []
    for point in points:
        typed = resolve(scene.PARAMETERS, [f"{k}={v}" for k, v in point.items()])  # bad keys fail here
        point = {k: canonical(typed[k]) for k in point}
        point_sets = base + [f"{k}={v}" for k, v in point.items()]
        params = resolve(scene.PARAMETERS, point_sets)  # bad keys or values fail before any run
        name = run_name(point)
        if name in rows:
            if {k: rows[name][k] for k in point} != point:
                raise ValueError(f"grid values {point} and {({k: rows[name][k] for k in point})} give the "
                                 f"same folder name {name!r}; spell them apart")
            continue  # the grid names one run twice (two spellings of a value)
        row = {**point, "folder": name, "status": "pending", "error": ""}
        try:
            check_parameters(scene, point_sets)  # every check a run would make before it starts
        except ValueError as exc:
            row.update(status="failed", error=f"ValueError: {exc}")
            rows[name] = row
            continue
        if is_complete(out / name, params):
            row.update(status="ok", skipped=True, **_scalars(json.loads((out / name / "summary.json").read_text())))
        else:
            pending.append((name, point_sets))
        rows[name] = row
    write_json(out / "sweep.json", {"scene": scene_name, "grid": grid, "sets": base})
    earlier = _earlier_rows(out, rows)  # runs of earlier grids stay in the table
    rows.update(earlier)
    _write_table(out, rows)
    if pending:
        _run_pending(scene_name, pending, out, rows, workers, scheduler, progress, retries)
    table = [r for name, r in rows.items() if name not in earlier]
    report = getattr(scene, "sweep_report", None)
    if report is not None:
        report(out, table)
    return table


@contextlib.contextmanager
def dask_client(workers: int = 2, scheduler: str | None = None, retries: int = 1):
    """A Dask client: on a local cluster of ``workers`` single-threaded processes (closed
    on exit), or on the existing scheduler at ``scheduler``."""
    from dask.distributed import Client, LocalCluster

    import dask

    cluster = None
    if scheduler is None:
        # workers stopped by a Ctrl-C leave a semaphore to multiprocessing's resource
        # tracker (a child process, told through the environment), which would say so
        os.environ.setdefault("PYTHONWARNINGS", "ignore::UserWarning:multiprocessing.resource_tracker")
        # a worker that dies takes its run with it: reschedule that run once, as for a raise
        with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
            # ":0": a free port for the scheduler's HTTP server; the default takes 8787 and
            # warns when another cluster (a second sweep or identification) holds it
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.CRITICAL, preload=["warpballoon.sweep"])
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client
    finally:
        # a Ctrl-C closes the cluster under running tasks: its complaints are not news
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        client.close()
        if cluster is not None:
            cluster.close()


def _run_pending(scene_name, pending, out, rows, workers, scheduler, progress, retries):
    with dask_client(workers, scheduler, retries) as client:
        _collect(client, scene_name, pending, out, rows, progress, retries)


def _collect(client, scene_name, pending, out, rows, progress, retries):
    from dask.distributed import as_completed

    bar = tqdm(total=len(pending), desc=f"sweep {scene_name}", disable=not progress)
    try:
        futures = {client.submit(run_point, scene_name, sets, str(out / name), key=f"{name}-{uuid.uuid4().hex}",
                                 retries=retries, pure=False): name for name, sets in pending}
        for fut in as_completed(futures):
            name = futures[fut]
            try:
                summary = fut.result()
                if "rejected" in summary:
                    rows[name].update(status="failed", error=summary["rejected"])
                else:
                    rows[name].update(status="ok", error="", **_scalars(summary))
            except Exception as exc:  # a run's failure (or its worker's death) is recorded, the sweep goes on
                rows[name].update(status="failed", error=f"{type(exc).__name__}: {exc}")
            _write_table(out, rows)
            bar.update(1)
    finally:
        bar.close()
        _write_table(out, rows)


def _earlier_rows(out: Path, rows: dict) -> dict:
    """Rows of ``out/sweep.csv`` whose runs are not in the present grid."""
    import csv

    try:
        with open(out / "sweep.csv", newline="") as fh:
            old = list(csv.DictReader(fh))
    except OSError:
        return {}
    return {r["folder"]: dict(r) for r in old if r.get("folder") and r["folder"] not in rows}


def _write_table(out: Path, rows: dict) -> None:
    import csv

    table = list(rows.values())
    columns = []
    for r in table:
        columns += [c for c in r if c not in columns]
    tmp = out / "sweep.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, columns)
        w.writeheader()
        for r in table:
            w.writerow({c: ("" if r.get(c) is None else r.get(c)) for c in columns})
    tmp.replace(out / "sweep.csv")
