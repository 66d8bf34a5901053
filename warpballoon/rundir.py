"""The run folder: its ``summary.json`` (what ran, with what, how it ended, which files it
wrote) and the rules for writing into a folder that holds something already.

A new or empty folder is used as is.  A folder that holds a run of ours (a ``summary.json``
of :data:`SUMMARY_FORMAT`) is refused unless the caller overwrites, and then only that run's
files are removed (:func:`remove_run_files`); a folder that is not empty and holds no run of
ours is always refused.  Nothing outside the folder is ever touched.  Used by
:func:`warpballoon.scene.execute`, ``warpballoon identify``, ``sweep`` and ``reproduce``.
"""

from __future__ import annotations

import json
import os
import platform
from datetime import datetime, timezone
from pathlib import Path

from .io import write_json


class BadInput(ValueError):
    """Refused before anything was written (exit code 2)."""


SUMMARY_FORMAT = "warpballoon-run/1"


def read_summary(folder: Path) -> dict | None:
    """The folder's ``summary.json`` when it is one of ours: written by :func:`execute`
    (``format`` and a ``run`` record with the files that were there before it started)."""
    try:
        s = json.loads((Path(folder) / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not (isinstance(s, dict) and s.get("format") == SUMMARY_FORMAT and "status" in s):
        return None
    run = s.get("run")
    if not (isinstance(run, dict) and isinstance(run.get("preexisting"), list)
            and all(isinstance(f, str) for f in run["preexisting"])):
        return None
    return s


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def prepare_folder(out: Path, overwrite: bool = False) -> list[str]:
    """Refuse (:class:`BadInput`) or clear ``out`` as the module notes say; returns the
    files that stay in it (a user's files kept beside a replaced run)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out} is a file, not a folder")
    if not out.exists():
        return []
    files = list_files(out)
    if not files and not any(out.iterdir()):
        return []
    old = read_summary(out)
    if old is None:
        raise BadInput(f"--out {out} is not empty and holds no warpballoon run (no summary.json); "
                       f"choose a new or empty folder (--overwrite only replaces an earlier run)")
    run = old.get("run") if isinstance(old.get("run"), dict) else {}
    if old.get("status") == "running" and run.get("host") == platform.node() and _alive(run.get("pid")):
        raise BadInput(f"--out {out}: a run is still writing there (pid {run['pid']})")
    if not overwrite:
        what = f"{old.get('scene', 'a')} run, status {old.get('status')}"
        raise BadInput(f"--out {out} already holds a run ({what}); pass --overwrite to replace it "
                       f"(its files are removed first) or choose another folder")
    return remove_run_files(out, run.get("files"), run.get("preexisting") or [])


def open_folder(out: Path, overwrite: bool = False) -> list[str]:
    """:func:`prepare_folder`, then create ``out``; returns the files that stay in it."""
    kept = prepare_folder(out, overwrite)
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot create the output folder {out}: {exc.strerror or exc}") from exc
    return kept


def run_record(kept: list[str]) -> dict:
    """The ``run`` entry of a summary.json: who writes the folder, since when, and what was
    there before (``--overwrite`` keeps those)."""
    return {"pid": os.getpid(), "host": platform.node(),
            "started": datetime.now(timezone.utc).isoformat(timespec="seconds"), "preexisting": kept}


def write_summary(folder: Path, summary: dict) -> None:
    """``folder/summary.json``, replaced whole (never half written)."""
    write_json(Path(folder) / "summary.json", summary)


def list_files(folder: Path) -> list[str]:
    """Every file under ``folder`` as a sorted relative POSIX path; symbolic links are
    listed as files and never followed."""
    folder = Path(folder)
    found = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        found += [(rel / f).as_posix() for f in files]
        found += [(rel / d).as_posix() for d in dirs if os.path.islink(os.path.join(root, d))]
    return sorted(found)


def _inside(root: str, path: Path) -> bool:
    parent = os.path.realpath(path.parent)
    return parent == root or parent.startswith(root + os.sep)


def remove_run_files(folder: Path, files: list[str] | None, keep: list[str] = ()) -> list[str]:
    """Remove an earlier run's files from ``folder``: those in ``files`` (the list its
    ``summary.json`` recorded when it ended) or, for a run that never ended (killed), every
    file but ``keep`` (the files that were there before it started); then the folders
    that became empty.  Nothing outside ``folder`` is touched: paths that are absolute,
    climb out with ``..`` or lead through a link out of the folder are skipped, links are
    removed, not followed.  Returns the files left in ``folder``."""
    folder = Path(folder)
    root = os.path.realpath(folder)
    if isinstance(files, list) and all(isinstance(f, str) for f in files):
        doomed = set(files) | {"summary.json", "summary.json.tmp"}
    else:
        doomed = set(list_files(folder)) - set(keep)
    emptied: set[Path] = set()
    for rel in sorted(doomed):
        parts = Path(rel).parts
        if not parts or Path(rel).is_absolute() or ".." in parts:
            continue
        path = folder / rel
        if not _inside(root, path):
            continue
        if path.is_symlink() or path.is_file():
            path.unlink()
            emptied.update(Path(rel).parents)
    for rel in sorted(emptied - {Path(".")}, key=lambda d: -len(d.parts)):  # deepest first
        sub = folder / rel
        if sub.is_dir() and not sub.is_symlink() and not any(sub.iterdir()):
            sub.rmdir()
    return list_files(folder)
