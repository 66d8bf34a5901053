"""Scene plumbing: parameters with units, ``--set key=value`` parsing, and a guarded run.

A scene follows :class:`warpballoon.protocol.Scene` (``NAME``, ``DESCRIPTION``,
``PARAMETERS``, a list of :class:`Param`, ``check`` and ``run``, and optional hooks such as
``size_estimate``).  :func:`execute`, in this order:

1. checks every parameter (type, finite, the scene's ranges and combinations, a known
   ``solver``) and the size of the mesh against the free memory — nothing is created or
   written before all of that passes;
2. checks the folder: a new or empty folder is used as is; a folder that holds another
   run (a ``summary.json`` of ours) is refused unless ``overwrite``, and then that run's
   files are removed first (see :func:`warpballoon.rundir.remove_run_files`); a folder that
   is not empty and holds no run of ours (a summary.json written by this function, with
   its record of the files that were there before) is always refused;
3. writes ``summary.json`` with status ``running`` (a run killed outright stays
   ``running``, with its ``pid``), runs the scene and rewrites ``summary.json`` with status
   ``ok``, ``failed`` or ``interrupted`` and the list of files the run wrote.

Exit codes of :func:`run_reporting` (and the CLI): 0 ok, 2 bad input (nothing written),
1 a run that started and failed (its files so far are kept), 130 interrupted.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import kernels, linalg
from .io import versions
from .materials import PDMS_SYLGARD184
from .rundir import SUMMARY_FORMAT, BadInput, list_files, open_folder, run_record, write_summary
from .solvers.loadstep import SnapThrough

# Measured with spherical_balloon (Newton, PARDISO, 2 load steps, n = 80 … 240, i.e. 3.3k …
# 29k nodes): peak resident memory grows by 21.5 kB per node over a ~350 MB start (imports,
# MKL); one Newton load step costs about 1 ms per node on one core.  Rounded up.
BYTES_PER_NODE = 24_000
BASE_BYTES = 400e6
SECONDS_PER_NODE_STEP = 1.0e-3
MAX_ESTIMATED_SECONDS = 6 * 3600.0  # a longer run needs --allow-large: it is more likely a typo than a plan

VERBOSE = False  # set by the CLI's -v / --verbose


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    unit: str
    help: str
    allow_inf: bool | None = None  # None: when the default is inf, or the help gives inf a meaning


class RunWarning(UserWarning):
    """A run that finished but whose result needs a caveat (a mesh too coarse for its
    measured error, a load schedule past a limit point): :func:`execute` records each
    in ``summary.json`` (``warnings``) and shows it on screen."""


def caution(message: str) -> None:
    """Record ``message`` as a :class:`RunWarning` of the run in progress."""
    warnings.warn(RunWarning(message), stacklevel=2)


def check_accuracy(error: float, what: str, limit: float, hint: str) -> None:
    """A :class:`RunWarning` when the relative ``error`` against a reference exceeds
    ``limit``: the mesh (or step) is too coarse to trust the run's numbers."""
    if not abs(error) <= limit:
        caution(f"{what} differs from the reference by {100 * abs(error):.3g} % (more than {100 * limit:g} %): "
                f"the mesh is too coarse to be trusted; {hint}")


def _allows_inf(p: Param) -> bool:
    if p.allow_inf is not None:
        return p.allow_inf
    d = p.default if isinstance(p.default, tuple) else (p.default,)
    if any(isinstance(v, float) and math.isinf(v) for v in d):
        return True
    return "inf" in p.help.replace(";", " ").replace(",", " ").replace("(", " ").split()


def _example(p: Param) -> str:
    d = p.default
    return f"{p.name}={','.join(map(str, d)) if isinstance(d, tuple) else str(d).lower() if isinstance(d, bool) else d}"


def _convert(p: Param, text: str):
    d = p.default
    try:
        if isinstance(d, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return text.lower() in ("true", "1", "yes")
        if isinstance(d, int):
            return int(text)
        if isinstance(d, float):
            return float(text)
        if isinstance(d, tuple):
            return tuple(float(v) for v in text.split(",") if v.strip())
        return text
    except ValueError:
        raise BadInput(f"--set {p.name}={text}: expected {type(d).__name__} ({p.unit}), e.g. {_example(p)}") from None


def _number(p: Param, v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise BadInput(f"{p.name}: expected {what} ({p.unit}), got {v!r}; e.g. {_example(p)}")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not _allows_inf(p)):
        raise BadInput(f"{p.name} must be a finite number, got {v}")
    return v


def validate(p: Param, v):
    """``v`` as the type of ``p``'s default; nan (and inf, unless ``p`` allows it) refused."""
    d = p.default
    if isinstance(d, bool):
        if not isinstance(v, bool):
            raise BadInput(f"{p.name}: expected true or false, got {v!r}")
        return v
    if isinstance(d, int):
        if isinstance(v, bool) or not isinstance(v, int):
            if isinstance(v, float) and v.is_integer():
                return int(v)
            raise BadInput(f"{p.name}: expected a whole number ({p.unit}), got {v!r}; e.g. {_example(p)}")
        return v
    if isinstance(d, float):
        return _number(p, v, "a number")
    if isinstance(d, tuple):
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = (v,)
        if not isinstance(v, (tuple, list)):
            raise BadInput(f"{p.name}: expected comma-separated numbers ({p.unit}), got {v!r}; e.g. {_example(p)}")
        return tuple(_number(p, x, "comma-separated numbers") for x in v)
    if isinstance(d, str) and not isinstance(v, str):
        raise BadInput(f"{p.name}: expected a name, got {v!r}; e.g. {_example(p)}")
    return v


def resolve(parameters: list[Param], sets: list[str] | dict | None) -> dict:
    """Defaults overridden by ``key=value`` strings (or a dict); unknown keys, values of the
    wrong type and non-finite numbers are an error (:class:`BadInput`, a ValueError)."""
    values = {p.name: p.default for p in parameters}
    known = {p.name: p for p in parameters}
    items = sets.items() if isinstance(sets, dict) else [_split(s) for s in (sets or [])]
    for key, text in items:
        if key not in known:
            raise BadInput(f"unknown parameter {key!r}; valid keys: {', '.join(sorted(known))}")
        values[key] = validate(known[key], _convert(known[key], text) if isinstance(text, str) else text)
    return values


def _split(s: str) -> tuple[str, str]:
    if "=" not in s:
        raise BadInput(f"--set expects key=value, got {s!r}")
    k, v = s.split("=", 1)
    return k.strip(), v.strip()


# --- checks the scenes share ------------------------------------------------------------

def positive(p: dict, *keys: str) -> None:
    for key in keys:
        values = p[key] if isinstance(p[key], tuple) else (p[key],)
        if not values or not all(v > 0 for v in values):
            raise BadInput(f"{key} must be positive, got {p[key]}")


def at_least(p: dict, key: str, low) -> None:
    if not p[key] >= low:
        raise BadInput(f"{key} must be >= {low}, got {p[key]}")


def require(ok: bool, message: str) -> None:
    """A check of a scene's parameters: ValueError with ``message`` unless ``ok``."""
    if not ok:
        raise ValueError(message)


def one_of(p: dict, key: str, choices) -> None:
    if p[key] not in choices:
        raise BadInput(f"{key} must be one of {', '.join(map(str, choices))}; got {p[key]!r}")


MATERIAL_KEYS = {"neo_hookean": ("c10",), "mooney_rivlin": ("c10", "c01"), "ogden": ("mu", "alpha")}


def default_of(parameters: list[Param], key: str):
    """The default of parameter ``key``."""
    return next(q.default for q in parameters if q.name == key)


def ignored(p: dict, parameters: list[Param], keys, setting: str, used_by: str) -> None:
    """Refuse a value of any of ``keys`` other than its default: ``setting`` (e.g.
    ``control=volume``) ignores them, they are ``used_by`` (e.g. ``control=pressure``)."""
    for key in keys:
        if key in p and p[key] != default_of(parameters, key):
            raise BadInput(f"{key} is used only with {used_by}; {setting} would ignore it "
                           f"(leave {key} out, or set {used_by})")


def check_material(p: dict, parameters: list[Param]) -> None:
    """A known ``material``, and no constant set that it would ignore (e.g. Ogden ``mu``
    with ``material=neo_hookean``): such a value differs from its default."""
    one_of(p, "material", [m for m in MATERIAL_KEYS if all(k in p for k in MATERIAL_KEYS[m])])
    used = MATERIAL_KEYS[p["material"]]
    for key in ("c10", "c01", "mu", "alpha"):
        if key in p and key not in used and p[key] != default_of(parameters, key):
            users = [m for m, keys in MATERIAL_KEYS.items() if key in keys]
            raise BadInput(f"{key} is a constant of {' and '.join(users)} only; material={p['material']} "
                           f"would ignore it (set material={users[0]} or leave {key} out)")
    if p["material"] in ("neo_hookean", "mooney_rivlin") and not p["c10"] > 0:
        raise BadInput(f"c10 must be positive for {p['material']}, got {p['c10']}")
    if p["material"] == "mooney_rivlin" and p["c01"] < 0:
        # W = C10 (I1 − 3) + C01 (I2 − 3) with C01 < 0 loses strong ellipticity at finite
        # stretch: the membrane tension stops rising and the steps fail far from any limit
        raise BadInput(f"c01 must be >= 0 for mooney_rivlin, got {p['c01']} (C01 < 0 makes the material "
                       f"unstable at finite stretch)")


def ogden_parameters(note: str = "") -> list[Param]:
    """The Ogden constants μ_r (Pa) and α_r, by default PDMS Sylgard 184 (seed 001 Table
    1); ``note`` follows each description, e.g. " (ogden only)"."""
    return [Param("mu", tuple(float(v) for v in PDMS_SYLGARD184.mu), "Pa", f"Ogden mu_r{note}; default: PDMS, "
                  f"seed 001 Table 1"),
            Param("alpha", tuple(float(v) for v in PDMS_SYLGARD184.alpha), "-", f"Ogden alpha_r{note}, as many as mu")]


def seed000_balloon(materials: str) -> list[Param]:
    """Seed 000's balloon (Table 1): its radius and thickness (m), and a ``material`` of
    ``materials`` (a description: the names allowed) with the Mooney–Rivlin C10 and C01 (Pa)."""
    return [Param("radius", 0.05, "m", "uninflated radius r0 (seed 000 Table 1)"),
            Param("thickness", 3e-4, "m", "wall thickness H"),
            Param("material", "mooney_rivlin", "-", materials),
            Param("c10", 0.9e6, "Pa", "C10 (neo-Hookean, Mooney-Rivlin); E = 6 (C10 + C01) = 6 MPa"),
            Param("c01", 0.1e6, "Pa", "C01 (Mooney-Rivlin); C01/C10 < 0.21 keeps a pressure maximum")]


#: The solver of a quasi-static scene, its tolerance and the VTU switch.
SOLVER_PARAMETERS = [
    Param("solver", "newton", "-", "newton or fire"),
    Param("tol", 0.0, "-", "residual tolerance relative to the pressure-force scale (0: solver default)"),
    Param("vtu", True, "-", "write the VTU time series"),
]


CONTACT_PARAMETERS = [
    Param("contact", "penalty", "-", "normal contact enforcement: penalty, or augmented (exact: nodal multipliers "
          "updated until every node in contact lies within contact_tolerance of the surface)"),
    Param("contact_tolerance", 1e-3, "-", "augmented contact: the largest gap or penetration of a node in contact, "
          "as a fraction of the element size"),
]


def check_contact(p: dict, parameters: list[Param]) -> None:
    """A known ``contact`` enforcement and, for the augmented one, a ``contact_tolerance``
    in (0, 1) (a fraction of the element size); a tolerance the penalty would ignore is
    refused.  :func:`check_parameters` runs it for every scene with these parameters."""
    from .contact import ENFORCEMENTS

    one_of(p, "contact", ENFORCEMENTS)
    if not 0.0 < p["contact_tolerance"] < 1.0:
        raise BadInput(f"contact_tolerance is a fraction of the element size, in (0, 1); got {p['contact_tolerance']}")
    if p["contact"] == "penalty":
        ignored(p, parameters, ["contact_tolerance"], "contact=penalty", "contact=augmented")


def contact_enforcement(p: dict, element_size: float) -> dict:
    """The ``enforcement`` and ``tolerance`` (m) keywords of a contact term for the scene
    parameters ``contact`` and ``contact_tolerance`` (:data:`CONTACT_PARAMETERS`) on a mesh
    of ``element_size`` (m)."""
    augmented = p["contact"] == "augmented"
    return {"enforcement": p["contact"], "tolerance": p["contact_tolerance"] * element_size if augmented else None}


# lengths outside this range overflow a volume (R³) or drown in round-off next to the others
LENGTH_RANGE = (1e-9, 1e3)
MAX_TOL = 1e-3  # a looser residual tolerance leaves steps far from equilibrium (tol=1e6 ran 48× off)


def length(p: dict, *keys: str) -> None:
    """Each of ``keys`` a positive length (m) within :data:`LENGTH_RANGE`."""
    positive(p, *keys)
    low, high = LENGTH_RANGE
    for key in keys:
        values = p[key] if isinstance(p[key], tuple) else (p[key],)
        if not all(low <= v <= high for v in values):
            raise BadInput(f"{key} = {p[key]} m lies outside {low:g} ... {high:g} m, the range of lengths "
                           f"warpballoon is built for (SI units: metres)")


def common_checks(p: dict) -> None:
    if "solver" in p:
        from .solvers.loadstep import SOLVERS

        one_of(p, "solver", sorted(SOLVERS))
    if "tol" in p and not 0.0 <= p["tol"] <= MAX_TOL:
        raise BadInput(f"tol must lie in [0, {MAX_TOL:g}] (0: the solver's default), got {p['tol']}; "
                       f"a looser tolerance ends steps far from equilibrium")


# --- size guard ---------------------------------------------------------------------------

def available_memory() -> float | None:
    """Bytes the system can still give (psutil, else /proc/meminfo MemAvailable), or None."""
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except Exception:
        pass
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def size_estimate(scene, p: dict) -> dict | None:
    """The scene's nodes/triangles with the memory and time they take, or None."""
    fn = getattr(scene, "size_estimate", None)
    if fn is None:
        return None
    est = dict(fn(p))
    nodes = float(est["nodes"])
    est["memory_bytes"] = BASE_BYTES + BYTES_PER_NODE * nodes
    est["time_s"] = SECONDS_PER_NODE_STEP * float(est.get("node_steps", nodes))
    return est


def _fmt_bytes(b: float) -> str:
    return f"{b / 1e12:.3g} TB" if b >= 1e12 else f"{b / 1e9:.1f} GB" if b >= 1e9 else f"{b / 1e6:.0f} MB"


def _fmt_time(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.0f} min" if s >= 60 else f"{s:.0f} s"


def check_size(scene, p: dict, allow_large: bool = False) -> dict | None:
    est = size_estimate(scene, p)
    if est is None or allow_large:
        return est
    free = available_memory()
    if free is not None and est["memory_bytes"] > free:
        raise BadInput(f"this mesh ({est['nodes']:.3g} nodes, {est['triangles']:.3g} triangles) needs about "
                       f"{_fmt_bytes(est['memory_bytes'])} of memory and roughly {_fmt_time(est['time_s'])}; "
                       f"only {_fmt_bytes(free)} is free. Use a coarser mesh, or pass --allow-large "
                       f"(allow_large=True) to run it anyway")
    if est["time_s"] > MAX_ESTIMATED_SECONDS:
        raise BadInput(f"this run ({est['nodes']:.3g} nodes, {est['node_steps']:.3g} node-steps) would take up to "
                       f"{_fmt_time(est['time_s'])} (a pessimistic estimate); use fewer steps or a coarser mesh, "
                       f"or pass --allow-large (allow_large=True) to run it anyway")
    return est


def describe(scene) -> str:
    lines = [f"{scene.NAME}: {scene.DESCRIPTION}"]
    for p in scene.PARAMETERS:
        d = ",".join(map(str, p.default)) if isinstance(p.default, tuple) else p.default
        lines.append(f"    {p.name:<24} = {d!s:<22} [{p.unit}]  {p.help}")
    return "\n".join(lines)


def check_parameters(scene, sets, allow_large: bool = False) -> tuple[dict, dict | None]:
    """Every check that needs no folder: returns (parameters, size estimate)."""
    params = resolve(scene.PARAMETERS, sets)
    common_checks(params)
    if "contact" in params:
        check_contact(params, scene.PARAMETERS)
    try:
        scene.check(params)
    except BadInput:
        raise
    except ValueError as exc:
        raise BadInput(str(exc)) from exc
    return params, check_size(scene, params, allow_large)


def execute(scene, sets, out, progress: bool = True, overwrite: bool = False, allow_large: bool = False) -> dict:
    """Run ``scene`` with parameters ``sets`` into folder ``out``; returns the summary.

    Raises :class:`BadInput` (a ValueError) before anything is written; any exception
    after the run started carries ``results_folder`` (the folder with what it wrote)."""
    quiet_start(VERBOSE)
    params, estimate = check_parameters(scene, sets, allow_large)
    out = Path(out)
    kept = open_folder(out, overwrite)
    summary = {"format": SUMMARY_FORMAT, "scene": scene.NAME, "parameters": params, "versions": versions(),
               "linear_solver": linalg.default_name(), "status": "running", "run": run_record(kept)}
    if estimate is not None:
        summary["size_estimate"] = estimate
        if progress and estimate["time_s"] > 600:
            print(f"note: {estimate['nodes']:.3g} nodes, roughly {_fmt_time(estimate['time_s'])} "
                  f"and {_fmt_bytes(estimate['memory_bytes'])}", file=sys.stderr)
    summary.update(kernels.preload(scene, params))  # compiled before the run's clock starts
    try:
        write_summary(out, summary)
    except OSError as exc:
        raise BadInput(f"cannot write to the output folder {out}: {exc.strerror or exc}") from exc
    t0 = time.perf_counter()
    try:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", SnapThrough)
                warnings.simplefilter("always", RunWarning)
                summary.update(scene.run(params, out, progress) or {})
        finally:
            # outside the recording context: shown there, each would be recorded again into
            # the list being shown (a loop that filled the memory)
            ours = [w.message for w in caught if issubclass(w.category, (SnapThrough, RunWarning))]
            summary["snap_through"] = [w.record for w in ours if isinstance(w, SnapThrough) and w.record]
            summary["warnings"] = [str(w) for w in ours]
            for w in caught:  # the rest are not ours to swallow
                if not issubclass(w.category, (SnapThrough, RunWarning)):
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)
            for w in ours:
                print(f"warning: {w}", file=sys.stderr)
        summary["status"] = "ok"
    except BaseException as exc:  # the summary records why, the caller still sees the error
        summary["status"] = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
        if isinstance(exc, Exception):
            summary["error"] = f"{type(exc).__name__}: {exc}"
            summary["traceback"] = traceback.format_exc()
        try:
            exc.results_folder = out
        except AttributeError:
            pass
        raise
    finally:
        summary["wall_time_s"] = time.perf_counter() - t0
        try:
            summary["run"]["files"] = sorted(set(list_files(out)) - set(kept) | {"summary.json"})
        except OSError:
            pass
        write_summary(out, summary)
    return summary


# --- quiet start-up ---------------------------------------------------------------------------

_QUIET_DONE: dict = {}
_CUDA_LINE = "Could not find or load the NVIDIA CUDA driver"


def quiet_start(verbose: bool = False) -> None:
    """Warp's start-up on a machine without CUDA and VTK's off-screen render without an X
    server print warnings that say nothing about the run: hidden unless ``verbose``."""
    if _QUIET_DONE.get("verbose") == verbose:
        return
    _QUIET_DONE["verbose"] = verbose
    import warp as wp

    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    try:
        from vtkmodules.vtkCommonCore import vtkObject

        vtkObject.SetGlobalWarningDisplay(int(verbose))
    except ImportError:
        pass
    if verbose:
        wp.init()
        return
    # the CUDA warning comes from Warp's C library, straight to file descriptor 2
    import tempfile

    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        wp.init()
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace")
    rest = "".join(line for line in text.splitlines(True) if _CUDA_LINE not in line)
    if rest:
        sys.stderr.write(rest)

