"""What a paper's study declares for ``warpballoon reproduce``: the sweeps it runs and the
claims it judges (see :mod:`warpballoon.reproduce`)."""

from __future__ import annotations

from dataclasses import dataclass, field

VERDICTS = ("reproduced", "differs", "not reproducible")


@dataclass
class Sweep:
    """One sweep of a study: ``name`` (its folder), the scene, ``grid`` (``key=v1,v2``) and ``sets``."""

    name: str
    scene: str
    grid: list[str]
    sets: list[str] = field(default_factory=list)


@dataclass
class Claim:
    """One item of the paper: where it stands (``Fig. 8``), what it says, its number and
    ours, and the verdict (one of :data:`VERDICTS`) with the reason."""

    where: str
    statement: str
    paper: str
    ours: str
    verdict: str
    why: str = ""

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")
