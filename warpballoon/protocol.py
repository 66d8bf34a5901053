"""What a scene is: the hooks a scene module defines, checked in one place.

A scene is a module (or any object) with the attributes of :class:`Scene`; the optional
hooks in :data:`OPTIONAL` add to what the CLI, :func:`warpballoon.scene.execute`,
``warpballoon sweep`` and ``warpballoon identify`` can do with it.  Scenes are found by
:mod:`warpballoon.scenes` (the built-in ones, and third-party ones registered under the
entry-point group ``warpballoon.scenes``).  Units are SI everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Scene(Protocol):
    """The required part of a scene."""

    NAME: str
    DESCRIPTION: str
    PARAMETERS: list  # of warpballoon.scene.Param: name, default, unit, help

    def check(self, p: dict) -> None:
        """Raise ValueError for parameters ``p`` the run cannot honour (before anything is written)."""

    def run(self, p: dict, out: Path, progress: bool = True) -> dict:
        """Run into folder ``out``; returns the results that go into ``summary.json``."""


REQUIRED = ("NAME", "DESCRIPTION", "PARAMETERS", "check", "run")
OPTIONAL = {
    "kernels": "kernels(p) -> the Warp kernels the run launches, compiled before its clock starts",
    "size_estimate": "size_estimate(p) -> {nodes, triangles, node_steps}: the memory and time check",
    "build": "build(p) -> the run's model and what it is loaded with, without running it",
    "sweep_report": "sweep_report(out, rows): figures and tables of a finished sweep",
}
IDENTIFICATION = {
    "FIT_PARAMETERS": "{name: p -> (low, high)}: the continuous parameters identify may fit",
    "parameter_value": "parameter_value(p, name) -> the value a run uses for name",
    "data_columns": "data_columns(p) -> DataColumns: what a data file holds and which columns are fitted",
    "simulate_data": "simulate_data(p, meas, fit) -> {values (S, m), jacobian (S, m, k)} at the data's abscissae",
}
IDENTIFICATION_OPTIONAL = {
    "check_identification": "check_identification(p): what an identification needs beyond check",
    "with_parameters": "with_parameters(p, values) -> p with the fitted values set (default: {**p, **values})",
    "data_parameters": "data_parameters(p, sets, meas) -> extra --set strings the data fixes (e.g. max_pressure)",
    "lumped_identification": "lumped_identification(p, meas, data, out, record): a closed-form "
                             "identification beside the fit",
}


@dataclass(frozen=True)
class DataColumns:
    """What a scene's identification reads from a data file (a CSV, one row per reading).

    abscissa : the column the readings are taken against (strictly increasing, >= 0; a
        row at 0 is the unloaded reference and is not fitted): the catheter's
        ``pressure_Pa``, the bubble's ``pole_height_m``, the plates' ``plate_displacement_m``.
    fitted : the columns the fit needs, each in its SI unit.
    optional : columns fitted when the file has them.
    reported : columns read and reported but not fitted (the catheter's 0/1 contact flags).
    ignored : columns a file may carry that are not read (a scene's own other outputs);
        ``ignored_endings`` the same by the name's ending.  Any other column is refused.
    noise : how ``--noise`` perturbs the fitted columns: "absolute" (its standard
        deviation in the column's unit) or "relative" (a fraction of each reading).
    scale : the default residual scale of a fitted column: "unit" (residuals as they are)
        or "max" (divided by the column's largest magnitude, so that columns of different
        units weigh alike); ``--sigma NAME=VALUE`` sets a column's noise instead.
    """

    abscissa: str
    fitted: tuple
    optional: tuple = ()
    reported: tuple = ()
    ignored: tuple = ()
    ignored_endings: tuple = ()
    noise: str = "absolute"
    scale: str = "unit"


def hooks(scene: Any) -> list[str]:
    """The optional hooks ``scene`` declares, in the order of the tables above."""
    names = list(OPTIONAL) + list(IDENTIFICATION) + list(IDENTIFICATION_OPTIONAL)
    return [n for n in names if getattr(scene, n, None) is not None]


def identifies(scene: Any) -> bool:
    """Whether ``scene`` supports ``warpballoon identify``."""
    return getattr(scene, "FIT_PARAMETERS", None) is not None


def check_scene(scene: Any) -> None:
    """Raise TypeError naming what ``scene`` lacks: a required attribute, a hook that is not
    callable, or part of the identification hooks without the rest."""
    name = getattr(scene, "NAME", getattr(scene, "__name__", repr(scene)))
    missing = [n for n in REQUIRED if getattr(scene, n, None) is None]
    if missing:
        raise TypeError(f"scene {name} lacks {', '.join(missing)} (a scene defines {', '.join(REQUIRED)})")
    for n in ("check", "run", *OPTIONAL, *IDENTIFICATION_OPTIONAL, *list(IDENTIFICATION)[1:]):
        hook = getattr(scene, n, None)
        if hook is not None and not callable(hook):
            raise TypeError(f"scene {name}: {n} must be callable, got {type(hook).__name__}")
    declared = [n for n in IDENTIFICATION if getattr(scene, n, None) is not None]
    if declared and len(declared) != len(IDENTIFICATION):
        lacking = [n for n in IDENTIFICATION if n not in declared]
        raise TypeError(f"scene {name} declares {', '.join(declared)} but not {', '.join(lacking)}: "
                        f"identification needs all of {', '.join(IDENTIFICATION)}")
