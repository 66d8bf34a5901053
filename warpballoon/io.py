"""Writers: per-step CSV (flushed row by row), VTU time series for ParaView, JSON summary.

A writer never deletes what is already in its
folder: a run that fails half-way leaves every step it finished on disk.  Only
:func:`remove_run_files` deletes, and only an earlier run's files inside its folder (what
``warpballoon run --overwrite`` replaces).
"""

from __future__ import annotations

import csv
import json
import math
import platform
from pathlib import Path

import numpy as np


def _cell(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.10g}" if isinstance(v, float) else v


class ObservablesCSV:
    """``observables.csv``: one row per load step, columns fixed by the first row."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._fh = None
        self._writer = None
        self.columns: list[str] = []

    def write(self, row: dict) -> None:
        if self._fh is None:
            self.columns = list(row)
            self._fh = open(self.path, "w", newline="")
            self._writer = csv.writer(self._fh)
            self._writer.writerow(self.columns)
        self._writer.writerow([_cell(row.get(c)) for c in self.columns])
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class VTUSeries:
    """``DIR/vtu/step_NNNN.vtu`` files plus ``DIR/series.pvd`` listing them (ParaView time series)."""

    def __init__(self, folder: Path, cells: np.ndarray, cell_type: str = "triangle"):
        self.folder = Path(folder)
        self.cells, self.cell_type = cells, cell_type
        self.entries: list[tuple[float, str]] = []

    def write(self, time: float, points: np.ndarray, point_data: dict, cell_data: dict) -> None:
        import meshio

        (self.folder / "vtu").mkdir(parents=True, exist_ok=True)
        name = f"vtu/step_{len(self.entries):04d}.vtu"
        mesh = meshio.Mesh(points, [(self.cell_type, self.cells)], point_data=point_data,
                           cell_data={k: [np.asarray(v)] for k, v in cell_data.items()})
        mesh.write(self.folder / name)
        self.entries.append((time, name))
        rows = "\n".join(f'    <DataSet timestep="{t:.10g}" part="0" file="{f}"/>' for t, f in self.entries)
        (self.folder / "series.pvd").write_text(
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
            f"{rows}\n  </Collection>\n</VTKFile>\n")


def read_time_series(path, column: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, values) of a CSV with the columns ``time_s`` and ``column`` (others are
    ignored), checked: times strictly increasing from >= 0 s, every entry finite.  Errors
    (ValueError) name the parameter ``key`` that gave the file, the file and the line."""
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except OSError as e:
        raise ValueError(f"{key} = {path!r} cannot be read: {e.strerror or e}") from None
    if not rows:
        raise ValueError(f"{key} = {path!r} is empty; expected columns time_s,{column}")
    head = [c.strip() for c in rows[0]]
    if "time_s" not in head or column not in head:
        raise ValueError(f"{key} = {path!r} needs the columns time_s and {column}, got {','.join(head)}")
    it, iv = head.index("time_s"), head.index(column)
    t, v = [], []
    for n, r in enumerate(rows[1:], start=2):
        try:
            t.append(float(r[it]))
            v.append(float(r[iv]))
        except (ValueError, IndexError):
            raise ValueError(f"{key} = {path!r}, line {n}: not two numbers: {','.join(r)}") from None
    t, v = np.array(t), np.array(v)
    if len(t) < 1:
        raise ValueError(f"{key} = {path!r} has no data rows")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError(f"{key} = {path!r} holds NaN or infinite values (line "
                         f"{2 + int(np.argmin(np.isfinite(t) & np.isfinite(v)))})")
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        bad = 2 + (int(np.argmax(np.diff(t) <= 0)) + 1 if len(t) > 1 and np.any(np.diff(t) <= 0) else 0)
        raise ValueError(f"{key} = {path!r}: time_s must start at >= 0 and increase strictly (line {bad})")
    return t, v


def versions() -> dict:
    import numpy
    import scipy
    import warp

    from . import __version__

    return {"warpballoon": __version__, "warp": warp.__version__, "numpy": numpy.__version__,
            "scipy": scipy.__version__, "python": platform.python_version()}


def jsonable(v):
    """A JSON-ready copy: tuples and arrays become lists, non-finite floats None."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def write_json(path: Path, data: dict) -> None:
    tmp = Path(path).with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2))
    tmp.replace(path)


def write_table(path: Path, columns: dict) -> None:
    """A CSV from equal-length columns {name: values}; None (a value not reached) is an empty cell."""
    names = list(columns)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names)):
            w.writerow([_cell(None if v is None else float(v)) for v in row])


class Recorder:
    """A run's record, step by step: a row of ``observables.csv`` (or another table) per
    step, with ``vtu`` a VTU frame of the membrane (the model's first body: stretch,
    thickness, Cauchy stress), and a progress bar.

    ``measure(k, state)`` gives the row of step ``k`` (0 for the first recorded state), or
    ``(row, point_data)`` with extra nodal fields for the frame.  :meth:`record` records a
    state; the recorder itself is a ``continuation`` ``on_step`` (it numbers the steps
    itself); :meth:`write` records a row its caller measured.  ``table`` is a path, or an :class:`ObservablesCSV` that several recorders
    share (the cases of one run); a recorder closes only what it opened.  Used as a
    context manager, it closes its table and bar also when the run fails: every step
    recorded is on disk."""

    def __init__(self, table, model, measure=None, vtu: Path | None = None, total: int | None = None, desc: str = "",
                 progress: bool = True):
        from tqdm import tqdm

        self.own_table = not isinstance(table, ObservablesCSV)
        self.csv = ObservablesCSV(table) if self.own_table else table
        self.model, self.measure = model, measure
        self.body = model.body()
        self.vtu = VTUSeries(vtu, self.body.mesh.triangles) if vtu is not None else None
        self.bar = tqdm(total=total, desc=desc, disable=not progress, leave=False)
        self.rows: list[dict] = []

    def record(self, state) -> dict:
        out = self.measure(len(self.rows), state)
        row, point_data = out if isinstance(out, tuple) else (out, None)
        return self.write(row, state, point_data)

    def write(self, row: dict, state, point_data: dict | None = None) -> dict:
        self.csv.write(row)
        if self.vtu is not None:
            self._frame(row, state, point_data)
        self.rows.append(row)
        self.bar.update(1)
        return row

    def __call__(self, _k, state) -> None:
        self.record(state)

    def _frame(self, row, state, point_data) -> None:
        from . import observables as obs

        lam = obs.stretches(self.model, state)
        sig = obs.cauchy_stresses(self.model, state)
        x = state.x[self.body.nodes]
        self.vtu.write(float(row.get("time_s", row.get("step", len(self.vtu.entries)))), x,
                       {"displacement_m": x - self.body.mesh.vertices, **(point_data or {})},
                       {"stretch_1": lam[:, 0], "stretch_2": lam[:, 1], "thickness_m": obs.thickness(self.model, state),
                        "cauchy_stress_1_Pa": sig[:, 0], "cauchy_stress_2_Pa": sig[:, 1]})

    def close(self) -> None:
        self.bar.close()
        if self.own_table:
            self.csv.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
