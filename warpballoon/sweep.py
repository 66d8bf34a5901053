"""Parameter sweeps of a scene on Dask distributed: ``warpballoon sweep SCENE --grid k=v1,v2 ...``.

Each run of the grid's product writes its own folder ``DIR/<key=value,...>/`` (the scene's
usual outputs and ``summary.json``).  A run is made in a temporary folder on its worker,
whose disk need not be the client's (a SLURM or Kubernetes cluster), and every file it
wrote comes back in the task's result; the client writes them into ``DIR/<run>``.  The
sweep keeps one table, ``DIR/sweep.csv`` (parameters, the run's scalar results, status,
error), rewritten after every run that finishes, so an interrupted sweep loses nothing
that finished.  Running the same sweep again skips every run whose ``summary.json`` says
``ok`` for identical parameters (and identical input files); a sweep folder made with other
fixed settings (``--set``) is refused unless ``overwrite``, which removes its runs first.
A run that raises, or whose worker dies, is retried once, then recorded as failed with its
error; the other runs go on.  The warnings a run records come back with it and are shown
on the client, each with its run's name.

Input files: a scene parameter with a text default whose name ends in ``_table`` or
``_file`` (bubble_inflation's ``pressure_table``, ``flow_table``) names a file on the
client.  Its contents go with the task and are written into the worker's temporary
folder, and the run reads that copy; its ``summary.json`` keeps the path as the user gave
it, with the file's SHA-256 under ``input_files``.  The name decides, not the value: "any
text that names an existing file" would send ``material=ogden`` as a file whenever a file
called ``ogden`` lies in the working folder.

Workers: a local cluster of ``workers`` single-threaded worker processes (default 2: Warp
runs each CPU kernel on one thread), or an existing cluster at ``scheduler`` (an address)
or ``scheduler_file`` (the JSON file ``dask scheduler --scheduler-file`` writes).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import signal
import sys
import uuid
from pathlib import Path

from tqdm import tqdm

from .io import jsonable, write_json
from .rundir import list_files, write_summary
from .scene import BadInput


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


def is_complete(folder: Path, params: dict, inputs: dict | None = None) -> bool:
    """True when ``folder`` holds a finished run (status ok) with exactly these parameters
    and input files (:func:`input_record`; a table edited in place is a new run)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return (summary.get("status") == "ok" and summary.get("parameters") == json.loads(json.dumps(jsonable(params)))
            and summary.get("input_files", {}) == input_record(inputs or {}))


FILE_SUFFIXES = ("_table", "_file")


def file_parameters(scene) -> list[str]:
    """The scene's parameters that name an input file (see the module notes)."""
    return [q.name for q in scene.PARAMETERS if isinstance(q.default, str) and q.name.endswith(FILE_SUFFIXES)]


def read_inputs(scene, params: dict, contents: dict) -> dict[str, tuple[str, bytes]]:
    """{parameter: (path as given, its bytes)} of the input files ``params`` name, read on
    the client (``contents``: {path: bytes}, each file read once for the whole sweep)."""
    inputs = {}
    for key in file_parameters(scene):
        path = params[key]
        if not path:
            continue
        if path not in contents:
            try:
                contents[path] = Path(path).read_bytes()
            except OSError as exc:
                raise BadInput(f"{key} = {path!r} cannot be read on the client: {exc.strerror or exc}") from None
        inputs[key] = (path, contents[path])
    return inputs


def input_record(inputs: dict[str, tuple[str, bytes]]) -> dict:
    """What a run's ``summary.json`` keeps of its input files: {parameter: {path, sha256}}."""
    return {key: {"path": path, "sha256": hashlib.sha256(data).hexdigest()} for key, (path, data) in inputs.items()}


def dask_setup(worker) -> None:
    """Worker preload: a Ctrl-C at the terminal reaches every process of the group; the
    workers leave it to the sweep (which stops them) instead of printing tracebacks."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the worker process's main thread
        pass


def read_files(folder: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every regular file under ``folder`` (none if it does not exist)."""
    if not folder.is_dir():
        return {}
    return {rel: (folder / rel).read_bytes() for rel in list_files(folder)
            if (folder / rel).is_file() and not (folder / rel).is_symlink()}


def run_point(scene_name: str, sets: list[str], inputs: dict | None = None, allow_large: bool = False) -> dict:
    """One run, on a worker, in a temporary folder of the worker's own: {"status": "ok",
    "failed" or "rejected", "error": ..., "files": {path: bytes}}, every file the run wrote
    (its summary.json among them) for the client to write.  A ValueError is "rejected"
    (deterministic: not worth a retry).  ``inputs`` ({parameter: (path, bytes)}, see
    :func:`read_inputs`) are written beside the run's folder, and the run reads them there."""
    import tempfile

    from .scenes import load_scene
    from .scene import execute

    inputs = inputs or {}
    with tempfile.TemporaryDirectory(prefix="warpballoon-run-") as tmp:
        folder = Path(tmp) / "run"
        local = []
        for key, (path, data) in inputs.items():
            copy = Path(tmp) / "inputs" / key / Path(path).name  # its name, for the run's messages
            copy.parent.mkdir(parents=True)
            copy.write_bytes(data)
            local.append(f"{key}={copy}")
        # the run prints its warnings ("warning: ..."), which the client shows with the run's
        # name: caught here so that a worker's log does not repeat them without it.  sys.stderr
        # is the process's, as are the warning filters execute sets: one run per worker
        # process at a time (--nthreads 1)
        caught = io.StringIO()
        try:
            with contextlib.redirect_stderr(caught):
                execute(load_scene(scene_name), sets + local, folder, progress=False, allow_large=allow_large)
            status, error = "ok", ""
        except ValueError as exc:
            status, error = "rejected", f"ValueError: {exc}"
        except Exception as exc:  # its summary.json says why; the client decides on a retry
            status, error = "failed", f"{type(exc).__name__}: {exc}"
        files = read_files(folder)
        rest = caught.getvalue()
        if "summary.json" in files:
            summary = json.loads(files["summary.json"])
            for w in summary.get("warnings") or []:
                rest = rest.replace(f"warning: {w}\n", "", 1)
            if inputs:  # the path the user gave, not the copy's, which is gone with this folder
                summary["parameters"].update({key: path for key, (path, _) in inputs.items()})
                summary["input_files"] = input_record(inputs)
                files["summary.json"] = json.dumps(summary).encode()
        sys.stderr.write(rest)  # anything else the run printed is the worker's to show
        return {"status": status, "error": error, "files": files}


def write_run(folder: Path, files: dict[str, bytes]) -> None:
    """Write the files a worker sent back (a run's, with its summary.json) into ``folder``,
    replacing an earlier attempt's run there.  summary.json goes first with status
    ``copying`` (a sweep cut off while copying leaves a run that the next one replaces, not
    a folder of unknown files), last with the run's own."""
    from .rundir import prepare_folder

    for rel in files:
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise BadInput(f"a worker sent back the file {rel!r}, which is outside its run's folder")
    summary = json.loads(files["summary.json"])
    summary["run"]["preexisting"] = prepare_folder(folder, overwrite=True)
    folder.mkdir(parents=True, exist_ok=True)
    write_summary(folder, {**summary, "status": "copying"})
    for rel, data in files.items():
        if rel != "summary.json":
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_bytes(data)
    write_summary(folder, summary)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and (not isinstance(v, float) or math.isfinite(v))


def _scalars(summary: dict) -> dict:
    """The run's numbers for the table: those at the top of its summary, lists of numbers
    (spherical_balloon's limit_point: stretch, pressure) as ``key.0, key.1, ...``, and those
    of each case under ``cases`` (bubble_inflation's, one per C10) as ``<case>.<key>``."""
    flat = {}

    def add(prefix: str, items, nested: bool) -> None:
        for key, v in items:
            if _number(v):
                flat[prefix + key] = v
            elif isinstance(v, list) and v and all(_number(x) for x in v):
                flat.update((f"{prefix}{key}.{i}", x) for i, x in enumerate(v))
            elif nested and isinstance(v, dict):
                add(f"{prefix}{key}.", v.items(), True)

    add("", ((k, v) for k, v in summary.items() if k != "cases"), False)
    cases = summary.get("cases")
    if isinstance(cases, dict):
        add("", cases.items(), True)
    return flat


def _counts(summary: dict) -> dict:
    """The table's count of the run's warnings and snap-throughs (their text is in its summary.json)."""
    return {"warnings": len(summary.get("warnings") or []), "snap_throughs": len(summary.get("snap_through") or [])}


def cluster_address(workers: int | None, scheduler: str | None = None, scheduler_file=None) -> str | None:
    """The scheduler to use, or None for a local cluster of ``workers`` processes.  Refuses
    (BadInput) a worker count below 1 (the sweep would wait forever; ``workers`` None: no
    local cluster is needed, nothing to check), a scheduler given twice, and a scheduler
    file without an address (Dask would wait for one forever)."""
    if scheduler is not None and scheduler_file is not None:
        raise BadInput("give --scheduler or --scheduler-file, not both")
    if scheduler_file is not None:
        try:
            address = json.loads(Path(scheduler_file).read_text())["address"]
        except OSError as exc:
            raise BadInput(f"--scheduler-file {scheduler_file}: cannot read it ({exc.strerror or exc})") from None
        except (ValueError, KeyError, TypeError):
            address = None
        if not isinstance(address, str):
            raise BadInput(f"--scheduler-file {scheduler_file} names no scheduler address: expected the JSON file "
                           f"that `dask scheduler --scheduler-file` writes")
        return address
    if scheduler is None and workers is not None and workers < 1:
        raise BadInput(f"--workers must be >= 1 (local worker processes), got {workers}")
    return scheduler


def _fixed(scene, sets: list[str], varied: set) -> dict:
    """{parameter: canonical value} of every parameter that no grid varies: the settings
    that a sweep holds fixed (a default and the same value set explicitly are alike)."""
    from .scene import resolve

    return {k: canonical(v) for k, v in resolve(scene.PARAMETERS, sets).items() if k not in varied}


def check_sweep_folder(out: Path, scene, grid: dict, base: list[str], overwrite: bool = False) -> None:
    """A sweep's folder is new, empty, or an earlier sweep of the same scene: to resume, when
    it held fixed the same settings (its runs would otherwise be replaced by runs of other
    settings, and its table mix the two), or to replace with ``overwrite``."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out} is a file, not a folder")
    if not out.exists() or not any(out.iterdir()):
        return
    try:
        earlier = json.loads((out / "sweep.json").read_text())
    except (OSError, ValueError):
        earlier = None
    if not (isinstance(earlier, dict) and "scene" in earlier and isinstance(earlier.get("grid"), dict)
            and isinstance(earlier.get("sets"), list) and all(isinstance(t, str) for t in earlier["sets"])):
        raise BadInput(f"--out {out} is not empty and holds no warpballoon sweep (no sweep.json); choose a new or "
                       f"empty folder, or an earlier sweep's folder to resume it")
    if earlier["scene"] != scene.NAME:
        raise BadInput(f"--out {out} holds a sweep of {earlier['scene']}, not {scene.NAME}; choose another folder")
    if overwrite:
        return
    varied = set(earlier["grid"]) | set(grid)
    now = _fixed(scene, base, varied)
    try:
        then = _fixed(scene, earlier["sets"], varied)
    except BadInput:  # settings that the scene no longer takes
        differ = f"--set {' '.join(earlier['sets'])}"
    else:
        differ = ", ".join(f"{k} {then[k]} there, {now[k]} here" for k in now if then[k] != now[k])
    if differ:
        raise BadInput(f"--out {out} holds a sweep made with other fixed settings ({differ}); choose another folder, "
                       f"or pass --overwrite to replace that sweep (its runs are removed first)")


def _remove_earlier_sweep(out: Path, pending: list) -> None:
    """``--overwrite``: the runs of the sweep in ``out`` (the folders its table names) are
    removed as ``run --overwrite`` removes one (a user's files in them stay), and its table;
    but not the folders of ``pending`` runs: each is replaced when its new run comes back
    (a folder left with a user's files and no run could not take it)."""
    from .rundir import prepare_folder, read_summary

    again = {job[0] for job in pending}
    for name in _earlier_rows(out, {}):
        folder = out / name
        if name in again:
            continue
        # the table is a file that anyone may edit: only a run's folder right inside ``out``
        if Path(name).name == name != ".." and not folder.is_symlink() and read_summary(folder) is not None:
            prepare_folder(folder, overwrite=True)
            if not any(folder.iterdir()):
                folder.rmdir()
    (out / "sweep.csv").unlink(missing_ok=True)


def _canonical_grid(scene, grid: dict[str, list[str]], base: list[str]) -> dict[str, dict[str, str]]:
    """{key: {value as given: canonical spelling}}; a bad key or value is refused naming
    --grid, and so is a key that --set fixes too (one of the two would be ignored)."""
    from .scene import resolve

    fixed = {s.partition("=")[0].strip() for s in base}
    for key in grid:
        if key in fixed:
            raise BadInput(f"--grid {key} and --set {key} both set it: leave out the --set")
    spelled = {}
    for key, values in grid.items():
        for text in values:
            try:
                value = resolve(scene.PARAMETERS, [f"{key}={text}"])[key]
            except BadInput as exc:
                reason = str(exc).removeprefix(f"--set {key}={text}: ")
                raise BadInput(f"--grid {key}={text}: {reason}") from None
            spelled.setdefault(key, {})[text] = canonical(value)
    return spelled


def _runnable(folder: Path) -> str | None:
    """Why a run cannot be written into ``folder``, or None (new, empty, or a run of ours)."""
    from .rundir import read_summary

    if not folder.exists() or (folder.is_dir() and (read_summary(folder) is not None or not any(folder.iterdir()))):
        return None
    return f"{folder} is a file or holds files that are not a warpballoon run: move them away to run it"


def _plan(scene, grid: dict, base: list[str], out: Path, allow_large: bool = False,
          overwrite: bool = False) -> tuple[dict, list]:
    """Every point checked: {folder name: row} (rows of runs refused or already complete
    are final; with ``overwrite`` none is complete) and the runs to do, [(folder name,
    sets, input files)]."""
    from .scene import check_parameters, resolve

    spelled = _canonical_grid(scene, grid, base)
    resolve(scene.PARAMETERS, base)  # a bad --set fails here, before any run
    rows, pending, contents = {}, [], {}
    for raw in expand(grid):
        point = {k: spelled[k][v] for k, v in raw.items()}
        point_sets = base + [f"{k}={v}" for k, v in point.items()]
        name = run_name(point)
        if name in rows:
            if {k: rows[name][k] for k in point} != point:
                raise BadInput(f"grid values {point} and {({k: rows[name][k] for k in point})} give the "
                               f"same folder name {name!r}; spell them apart")
            continue  # the grid names one run twice (two spellings of a value)
        row = {**point, "folder": name, "status": "pending", "error": ""}
        rows[name] = row
        try:
            # every check a run would make before it starts
            params, _ = check_parameters(scene, point_sets, allow_large)
            inputs = read_inputs(scene, params, contents)
        except ValueError as exc:
            row.update(status="failed", error=f"ValueError: {exc}")
            continue
        if not overwrite and is_complete(out / name, params, inputs):
            summary = json.loads((out / name / "summary.json").read_text())
            row.update(status="ok", skipped=True, **_counts(summary), **_scalars(summary))
        elif (why := _runnable(out / name)) is not None:
            row.update(status="failed", error=why)
        else:
            pending.append((name, point_sets, inputs))
    return rows, pending


def sweep(scene_name: str, grid_specs: list[str], out, sets: list[str] | None = None, workers: int = 2,
          scheduler: str | None = None, progress: bool = True, retries: int = 1, scheduler_file=None,
          allow_large: bool = False, overwrite: bool = False) -> list[dict]:
    """Run the product of the grids; returns the rows of ``sweep.csv``.  Bad input is
    refused (BadInput) before anything is written or a cluster is started.  ``allow_large``
    goes to every run's size check (the client's and the worker's); ``overwrite`` replaces
    an earlier sweep in ``out`` instead of resuming it."""
    from .scenes import load_scene

    scene = load_scene(scene_name)
    address = cluster_address(workers, scheduler, scheduler_file)
    grid = parse_grid(grid_specs)
    base = list(sets or [])
    out = Path(out)
    check_sweep_folder(out, scene, grid, base, overwrite)
    rows, pending = _plan(scene, grid, base, out, allow_large, overwrite)
    with contextlib.ExitStack() as stack:
        # connected before the folder is made: an unreachable scheduler leaves nothing behind
        client = stack.enter_context(dask_client(workers, address, retries)) if pending else None
        try:
            if overwrite and out.is_dir():
                _remove_earlier_sweep(out, pending)
            out.mkdir(parents=True, exist_ok=True)
            write_json(out / "sweep.json", {"scene": scene_name, "grid": grid, "sets": base})
        except OSError as exc:
            raise BadInput(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
        earlier = _earlier_rows(out, rows)  # runs of earlier grids stay in the table
        rows.update(earlier)
        _write_table(out, rows)
        if pending:
            _collect(client, scene_name, pending, out, rows, progress, retries, allow_large)
    table = [r for name, r in rows.items() if name not in earlier]
    report = getattr(scene, "sweep_report", None)
    if report is not None:
        report(out, table)
    return table


CONNECT_TIMEOUT_S = 10.0  # Dask's default, 30 s, is a long wait for a mistyped address


@contextlib.contextmanager
def dask_client(workers: int = 2, address: str | None = None, retries: int = 1):
    """A Dask client: on a local cluster of ``workers`` single-threaded processes (closed
    on exit), or on the existing scheduler at ``address`` (BadInput when none answers)."""
    from dask.distributed import Client, LocalCluster

    import dask

    cluster = None
    if address is None:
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
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except OSError:
            raise BadInput(f"no Dask scheduler answered at {address} within {CONNECT_TIMEOUT_S:g} s") from None
        except ValueError as exc:
            raise BadInput(f"{address!r} is not a Dask scheduler address ({exc})") from None
    try:
        yield client
    finally:
        # a Ctrl-C closes the cluster under running tasks: its complaints are not news
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        client.close()
        if cluster is not None:
            cluster.close()


def _collect(client, scene_name, pending, out, rows, progress, retries, allow_large=False):
    """Submit the pending runs; as each comes back, write its files into ``out/<run>``, its
    row into the table, and show its warnings.  A run that failed is submitted again,
    ``retries`` times."""
    from dask.distributed import as_completed

    bar = tqdm(total=len(pending), desc=f"sweep {scene_name}", disable=not progress)
    tries, futures = {}, {}

    def submit(name, sets, inputs):
        tries[name] = tries.get(name, 0) + 1
        fut = client.submit(run_point, scene_name, sets, inputs, allow_large, key=f"{name}-{uuid.uuid4().hex}",
                            pure=False)
        futures[fut] = (name, sets, inputs)
        return fut

    try:
        done = as_completed([submit(*job) for job in pending])
        for fut in done:
            name, sets, inputs = futures.pop(fut)
            try:
                result = fut.result()
            except Exception as exc:  # its worker died (the scheduler retries that) or the cluster failed
                rows[name].update(status="failed", error=f"{type(exc).__name__}: {exc}")
            else:
                if result["status"] == "failed" and tries[name] <= retries:
                    done.add(submit(name, sets, inputs))
                    continue
                for w in _record(out / name, result, rows[name]):
                    bar.write(f"warning: {name}: {w}", file=sys.stderr)  # above the bar, not through it
            _write_table(out, rows)
            bar.update(1)
    finally:
        bar.close()
        _write_table(out, rows)


def _record(folder: Path, result: dict, row: dict) -> list[str]:
    """A finished run's files into ``folder`` (a run refused before it started has none)
    and its outcome into ``row``; returns the warnings it recorded."""
    summary = {}
    try:
        if "summary.json" in result["files"]:
            summary = json.loads(result["files"]["summary.json"])
            write_run(folder, result["files"])
    except (OSError, ValueError) as exc:
        row.update(status="failed", error=f"its files could not be written into {folder}: {exc}")
    else:
        if summary:
            row.update(_counts(summary))
        if result["status"] == "ok":
            row.update(status="ok", error="", **_scalars(summary))
        else:
            row.update(status="failed", error=result["error"])
    return summary.get("warnings") or []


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
