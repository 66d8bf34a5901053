"""``warpballoon reproduce seed000|seed001|seed002 --out DIR [--quick]``: a paper's study,
run and judged.

A study (``warpballoon.studies.seedNNN``) declares ``plan(quick)``, the sweeps its claims
rest on (:class:`~warpballoon.studies.plan.Sweep`: a scene, its grids and fixed settings), and ``claims(runs, out)``,
which reads the finished runs (``{"<sweep>/<run>": summary}``) and returns one
:class:`~warpballoon.studies.plan.Claim` per table, figure or statement of the paper: the paper's number beside ours
and a verdict.  The sweeps run on Dask (:func:`warpballoon.sweep.sweep`: resumable, a
failed run recorded, not fatal), each into ``DIR/<sweep>/``; the report is
``DIR/REPORT.md``, with the wall time of every sweep.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path

from .papers import PAPERS
from .rundir import BadInput, read_summary
from .studies.plan import VERDICTS, Claim

STUDIES = {f"seed{k}": f"warpballoon.studies.seed{k}" for k in PAPERS}


def study(paper: str):
    if paper not in STUDIES:
        raise BadInput(f"unknown paper {paper!r}; choose from {', '.join(STUDIES)}")
    return importlib.import_module(STUDIES[paper])


def reproduce(paper: str, out, quick: bool = False, workers: int = 2, progress: bool = True,
              overwrite: bool = False) -> list[Claim]:
    """Run ``paper``'s study into ``out`` and write ``out/REPORT.md``; returns its claims."""
    from .sweep import sweep

    module = study(paper)
    out = Path(out)
    plan = module.plan(quick)
    check_folder(out, paper, plan)
    runs, times, failed = {}, {}, []
    for s in plan:
        t0 = time.perf_counter()
        rows = sweep(s.scene, s.grid, out / s.name, s.sets, workers, progress=progress, overwrite=overwrite)
        times[s.name] = time.perf_counter() - t0
        for r in rows:
            summary = read_summary(out / s.name / r["folder"])
            if r["status"] == "ok" and summary is not None:
                runs[f"{s.name}/{r['folder']}"] = summary
            else:
                failed.append(f"{s.name}/{r['folder']}: {r.get('error') or r['status']}")
    claims = module.claims(runs, out)
    write_report(out / "REPORT.md", paper, claims, times, failed, quick, workers)
    return claims


def check_folder(out: Path, paper: str, plan: list) -> None:
    """Refuse (BadInput) an ``out`` that is a file, or holds anything but this paper's sweeps
    and report: a reproduction writes ``REPORT.md`` there, and never over a user's files or
    another paper's report."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out} is a file, not a folder")
    if not out.is_dir():
        return
    other = sorted(p.name for p in out.iterdir() if p.name not in {s.name for s in plan} | {"REPORT.md"})
    if other:
        raise BadInput(f"--out {out} holds {', '.join(other[:3])}{' …' if len(other) > 3 else ''}, which no "
                       f"reproduction of {paper} wrote; choose a new or empty folder")
    report = out / "REPORT.md"
    if report.exists() and not report.read_text().startswith(f"# Reproduction of seed {paper.removeprefix('seed')}"):
        raise BadInput(f"--out {out} holds another paper's reproduction; choose a new or empty folder")


def tally(claims: list[Claim]) -> str:
    """"3 reproduced, 1 differs, 0 not reproducible": the claims counted by verdict."""
    return ", ".join(f"{sum(c.verdict == v for c in claims)} {v}" for v in VERDICTS)


def write_report(path: Path, paper: str, claims: list[Claim], times: dict, failed: list[str], quick: bool,
                 workers: int) -> None:
    seed = paper.removeprefix("seed")
    lines = [f"# Reproduction of seed {seed}{' (quick: small meshes, few runs)' if quick else ''}", "",
             f"*{PAPERS[seed]}*", "",
             tally(claims) + f" of {len(claims)} items.", "",
             "| where | the paper | its value | ours | verdict |", "|---|---|---|---|---|"]
    cell = lambda s: str(s).replace("|", "\\|").replace("\n", " ")  # noqa: E731
    for c in claims:
        verdict = c.verdict + (f" ({c.why})" if c.why else "")
        lines.append(f"| {cell(c.where)} | {cell(c.statement)} | {cell(c.paper)} | {cell(c.ours)} | {cell(verdict)} |")
    lines += ["", f"Wall time ({workers} worker{'s' if workers != 1 else ''}): " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items()) + "."]
    if failed:
        lines += ["", "Runs that failed (their folders say why):", *[f"- {f}" for f in failed]]
    path.write_text("\n".join(lines) + "\n")
