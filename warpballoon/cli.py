"""Command line: ``warpballoon list | run NAME | sweep NAME --grid ... | reference CASE``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from . import __version__
from .papers import PAPERS
from . import scene as _scene
from .io import write_table
from .scene import BadInput, Param, at_least, check_material, describe, execute, length, one_of, positive, resolve


_MATERIAL = [Param("material", "neo_hookean", "-", "neo_hookean, mooney_rivlin or ogden"),
             Param("c10", 115590.0, "Pa", "C10 (neo_hookean, mooney_rivlin)"),
             Param("c01", 0.0, "Pa", "C01 (mooney_rivlin)"),
             *_scene.ogden_parameters(" (ogden)")]
REFERENCE_DESCRIPTIONS = {
    "sphere": "closed-form p(λ) of a spherical membrane (stretch, pressure_Pa, volume_m3)",
    "cylinder": "closed-form p(λθ) of a cylindrical membrane at a fixed axial stretch (hoop_stretch, pressure_Pa)",
    "clamped_disk": "inflation of a clamped disk by the axisymmetric membrane ODEs (pole_stretch, pressure_Pa, "
                    "pole_height_m, volume_m3)",
    "plates": "a sealed balloon pressed between two plates (seed 000) by the axisymmetric membrane ODEs, "
              "frictionless (friction=0) or no slip (inf), or at 0 < friction < inf Coulomb stick-slip on 400 "
              "meridian elements; plate_displacement_m, "
              "contact_angle_rad, plate_force_N, contact_radius_m, equator_radius_m, pressure_Pa, volume_m3 "
              "(and front_radius_m, the innermost slipping radius, for stick-slip)",
}
MAX_ROWS = 100_000
_ROWS = Param("points", 200, "-", "number of rows, evenly spaced in the stretch")
REFERENCES = {
    "sphere": _MATERIAL + [Param("radius", 0.05, "m", "reference radius R"),
                           Param("thickness", 3e-4, "m", "wall thickness H"),
                           Param("max_stretch", 3.0, "-", "largest stretch λ (the last row)"), _ROWS],
    "cylinder": _MATERIAL + [Param("radius", 1.01e-3, "m", "reference radius R"),
                             Param("thickness", 0.5e-6, "m", "wall thickness H"),
                             Param("axial_stretch", 1.0, "-", "axial stretch λz, held"),
                             Param("max_stretch", 2.4, "-", "largest hoop stretch λθ (the last row)"), _ROWS],
    "clamped_disk": _MATERIAL + [Param("radius", 0.075, "m", "disk radius a (the clamped rim)"),
                                 Param("thickness", 1.57e-3, "m", "sheet thickness H"),
                                 Param("max_pole_stretch", 3.5, "-", "largest pole stretch (the last row)"),
                                 Param("points", 40, "-", "number of rows, evenly spaced in the pole stretch")],
    "plates": [*_scene.seed000_balloon("neo_hookean or mooney_rivlin"),
               Param("stretch", 3.0, "-", "stretch of the free balloon before contact"),
               Param("friction", 0.0, "-", "Coulomb coefficient mu; inf = no slip"),
               Param("gas", "isothermal", "-", "isothermal, adiabatic or constant (pressure)"),
               Param("gamma", 1.4, "-", "heat-capacity ratio of the adiabatic gas; inf = a fixed gas volume"),
               Param("ambient_pressure", 0.0, "Pa", "outside pressure the gas law adds: (p + p_amb) V^gamma = const"),
               Param("max_contact_angle", 0.9, "-", "largest contact angle, rad (the last row)"),
               Param("points", 46, "-", "number of rows (0 < friction < inf: equal steps of the plate travel)")],
}


def add_run_arguments(ap: argparse.ArgumentParser, default_out: str | None) -> None:
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a parameter (repeatable), e.g. --set n=8 --set material=ogden; "
                         "`warpballoon list` shows every key with its default and unit")
    ap.add_argument("--out", default=default_out, metavar="DIR",
                    help="folder for observables.csv, summary.json, VTU and pictures"
                         + (f" (default: {default_out})" if default_out else " (default: results/SCENE)")
                         + "; a folder holding an earlier run is refused unless --overwrite")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace the run already in --out: its files are removed first")
    ap.add_argument("--allow-large", action="store_true",
                    help="run even when the mesh's estimated memory exceeds the free memory")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                    help="show Warp's and VTK's start-up messages and warnings")


def script_main(scene, argv=None) -> int:
    """``python scenes/NAME.py --set key=value ... --out DIR``."""
    ap = argparse.ArgumentParser(prog=f"{scene.NAME}.py", description=scene.DESCRIPTION,
                                 epilog=describe(scene) + "\n\n" + EXIT_CODES,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap, f"results/{scene.NAME}")
    a = ap.parse_args(argv)
    return run_reporting(scene, a.set, a.out, not a.no_progress, overwrite=a.overwrite,
                         allow_large=a.allow_large, verbose=getattr(a, "verbose", False))


EXIT_CODES = "exit codes: 0 ok, 1 the run failed (its results so far are kept), 2 bad input " \
             "(nothing written), 130 interrupted"


def run_reporting(scene, sets, out, progress=True, overwrite=False, allow_large=False, verbose=None) -> int:
    """Run ``scene`` as the CLI does: its report lines, or one error line; the exit code."""
    if verbose is not None:
        _scene.VERBOSE = verbose
    try:
        _scene.quiet_start(_scene.VERBOSE)
        summary = execute(scene, sets, out, progress, overwrite=overwrite, allow_large=allow_large)
    except KeyboardInterrupt as exc:
        folder = getattr(exc, "results_folder", None)
        print("interrupted" + (f": results so far are in {folder}" if folder else ""), file=sys.stderr)
        return 130
    except Exception as exc:
        folder = getattr(exc, "results_folder", None)
        if folder is None:  # refused before anything was written
            print(f"error: {exc}" if isinstance(exc, ValueError) else f"error: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            return 2 if isinstance(exc, ValueError) else 1
        print(f"error: {type(exc).__name__}: {exc}\nresults so far are in {folder}", file=sys.stderr)
        return 1
    for line in summary.get("report", []):
        print(line)
    print(f"results written to {out}")
    return 0


def describe_references() -> str:
    """Each reference case with its keys, defaults and units, as ``warpballoon list`` shows a scene."""
    return "\n\n".join(describe(SimpleNamespace(NAME=case, DESCRIPTION=REFERENCE_DESCRIPTIONS[case], PARAMETERS=params))
                       for case, params in REFERENCES.items())


def check_reference(case: str, p: dict) -> None:
    if case == "plates":
        one_of(p, "material", ("neo_hookean", "mooney_rivlin"))
    check_material(p, REFERENCES[case])
    length(p, "radius", "thickness")
    if not p["thickness"] < p["radius"]:
        raise BadInput(f"thickness {p['thickness']} m must be far below the radius {p['radius']} m (a membrane)")
    at_least(p, "points", 2)
    if p["points"] > MAX_ROWS:
        raise BadInput(f"points must be at most {MAX_ROWS}, got {p['points']}")
    if case == "plates":
        one_of(p, "gas", ("isothermal", "adiabatic", "constant"))
        if not p["friction"] >= 0:
            raise BadInput(f"friction must be >= 0 (inf for no slip), got {p['friction']}")
        if not 0.0 < p["max_contact_angle"] < 1.5:
            raise BadInput(f"max_contact_angle must lie in (0, 1.5) rad, got {p['max_contact_angle']}")
        if not p["stretch"] > 1 or not p["gamma"] >= 1:
            raise BadInput(f"stretch must exceed 1 and gamma be >= 1, got {p['stretch']} and {p['gamma']}")
        return
    if case == "cylinder":
        positive(p, "axial_stretch")
    key = "max_pole_stretch" if case == "clamped_disk" else "max_stretch"
    if not p[key] > (1.001 if case == "clamped_disk" else 1.0):
        raise BadInput(f"{key} must exceed {1.001 if case == 'clamped_disk' else 1}, got {p[key]}")


def reference_table(case: str, sets) -> dict:
    from . import reference as ref
    from .materials import make_material

    if case not in REFERENCES:
        raise ValueError(f"unknown reference {case!r}; available: {', '.join(REFERENCES)}")
    p = resolve(REFERENCES[case], sets)
    check_reference(case, p)
    if case == "plates":
        return plates_table(p)
    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"], mu=p["mu"], alpha=p["alpha"])
    if case == "sphere":
        lam = np.linspace(1.0, p["max_stretch"], p["points"])
        return {"stretch": lam, "pressure_Pa": ref.sphere_pressure(mat, p["radius"], p["thickness"], lam),
                "volume_m3": ref.sphere_volume(p["radius"], lam)}
    if case == "cylinder":
        lam = np.linspace(1.0, p["max_stretch"], p["points"])
        return {"hoop_stretch": lam,
                "pressure_Pa": ref.cylinder_pressure(mat, p["radius"], p["thickness"], lam, p["axial_stretch"])}
    disk = ref.ClampedDisk(mat, p["radius"], p["thickness"])
    sols = disk.curve(np.linspace(1.0 + 1e-3, p["max_pole_stretch"], p["points"]))
    return {"pole_stretch": [s.pole_stretch for s in sols], "pressure_Pa": [s.pressure for s in sols],
            "pole_height_m": [s.pole_height for s in sols], "volume_m3": [s.volume for s in sols]}


def plates_table(p: dict) -> dict:
    from . import reference as ref
    from .materials import make_material

    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"])
    args = (mat, p["radius"], p["thickness"], p["stretch"])
    gas = dict(gas=p["gas"], gamma=p["gamma"], ambient=p["ambient_pressure"])
    mu, top, n = p["friction"], p["max_contact_angle"], p["points"]
    try:
        if mu == 0:
            sols = ref.PlatesProblem(*args, **gas).frictionless(np.linspace(0.0, top, n))
        elif np.isinf(mu):
            sols = ref.PlatesProblem(*args, **gas).no_slip(angle_max=top, n_steps=n)
        else:  # meridian elements: any history (re-sticking, reversed slip), rows equal in travel
            mer = lambda: ref.MeridianPlates(*args, mu, n_elements=ref.PlatesReferences.MERIDIAN_ELEMENTS, **gas)
            d_top = mer().at_contact_angle(top).plate_displacement
            sols = mer().at(np.linspace(0.0, d_top, n + 1)[1:],
                            n_steps=math.ceil(d_top / ref.PlatesReferences.MERIDIAN_STEP))
    except RuntimeError as exc:  # the physics leaves the reference's reach
        raise BadInput(f"plates reference: {exc}; try a smaller max_contact_angle") from exc
    except ValueError as exc:
        raise BadInput(f"plates reference: {exc}") from exc
    cols = {"plate_displacement_m": "plate_displacement", "contact_angle_rad": "contact_angle",
            "plate_force_N": "plate_force", "contact_radius_m": "contact_radius",
            "equator_radius_m": "equator_radius", "pressure_Pa": "pressure", "volume_m3": "volume"}
    if 0 < mu < np.inf:
        cols["front_radius_m"] = "front_radius"
    return {col: [getattr(s, name) for s in sols] for col, name in cols.items()}


def add_cluster_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="address of an existing Dask scheduler (e.g. tcp://10.0.0.5:8786) instead of local workers")
    ap.add_argument("--scheduler-file", default=None, metavar="FILE",
                    help="the scheduler file of an existing Dask cluster (dask scheduler --scheduler-file FILE)")


def _command(sub, name: str, help: str, description: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=description, epilog=EXIT_CODES,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _progress_and_verbose(parser: argparse.ArgumentParser, quiet: dict) -> None:
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("-v", "--verbose", **quiet)


def main(argv=None) -> int:
    from . import scenes
    from .scenes import load_scene

    quiet = dict(action="store_true", default=argparse.SUPPRESS,
                 help="show Warp's and VTK's start-up messages and warnings")
    ap = argparse.ArgumentParser(prog="warpballoon", description="inflated hyperelastic membranes (SI units)",
                                 epilog=EXIT_CODES)
    ap.add_argument("--version", action="version", version=f"warpballoon {__version__}")
    ap.add_argument("-v", "--verbose", **{**quiet, "default": False})
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("list", help="list scenes and their parameters")
    s.add_argument("-v", "--verbose", **quiet)
    r = sub.add_parser("run", help="run a scene", description="Run a scene into a folder.",
                       epilog="scenes: " + ", ".join(scenes.names()) + "\n" + EXIT_CODES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scene", metavar="SCENE", help="one of: " + ", ".join(scenes.names())
                   + " (`warpballoon list` shows their parameters)")
    add_run_arguments(r, None)
    w = sub.add_parser("sweep", help="run a scene over the product of parameter grids on Dask")
    w.add_argument("scene", metavar="SCENE", help="one of: " + ", ".join(scenes.names()))
    w.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...", required=True)
    w.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed for every run")
    w.add_argument("--out", required=True)
    w.add_argument("--workers", type=int, default=2, help="local single-threaded worker processes")
    add_cluster_arguments(w)
    w.add_argument("--overwrite", action="store_true",
                   help="replace an earlier sweep in --out (its runs are removed first) instead of resuming it")
    w.add_argument("--allow-large", action="store_true",
                   help="run even when a run's estimated memory or time exceeds the limits")
    _progress_and_verbose(w, quiet)
    i = _command(sub, "identify", "fit scene parameters to measured data",
                 "Fit continuous scene parameters to a data file: the catheter's sensors.csv, the bubble's pressure "
                 "against pole height, the plates' force and pressure against travel (Gauss-Newton / "
                 "Levenberg-Marquardt with exact "
                 "path gradients), optionally enumerating a discrete one.")
    i.add_argument("scene", metavar="SCENE", help="one of: " + ", ".join(scenes.names()))
    i.add_argument("--data", "--sensors", dest="data", required=True, metavar="FILE",
                   help="the measured readings, a CSV with the columns the scene reads (the catheter: sensors.csv as "
                        "it writes it; the others: their observables.csv columns)")
    i.add_argument("--fit", required=True, metavar="NAME1,NAME2,...", help="continuous parameters to fit; "
                   "their starting values are the scene's (or --set NAME=VALUE)")
    i.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scene parameters of the model (those the data was taken with) and the fit's start")
    i.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="bounds of a fitted parameter (default: its physical range)")
    i.add_argument("--enumerate", default=None, metavar="NAME=V1,V2,...",
                   help="a discrete parameter (e.g. wrinkles) to pick by fitting every candidate, on Dask")
    i.add_argument("--scan", default=None, metavar="NAME=LOW:HIGH:N",
                   help="profile a fitted parameter first (the others fitted at N geometric values), then fit all "
                        "from the best: for a misfit with several minima")
    i.add_argument("--starts", type=int, default=1, metavar="K",
                   help="fit from K starts drawn in the bounds (Latin hypercube), on Dask; every distinct minimum "
                        "is reported")
    i.add_argument("--profile", action="append", default=[], metavar="NAME",
                   help="after the fit, the misfit along this fitted parameter with the others refitted, on Dask")
    i.add_argument("--sigma", action="append", default=[], metavar="COLUMN=VALUE",
                   help="the noise of a fitted column in its unit: its residuals are divided by it (default: 1 for "
                        "strains, the column's largest value otherwise)")
    i.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                   help="add seeded Gaussian noise to the measured values: a strain for the catheter, a fraction "
                        "of each reading for the other scenes (synthetic "
                        "studies)")
    i.add_argument("--seed", type=int, default=0, help="seed of --noise")
    i.add_argument("--max-runs", type=int, default=40, help="most forward runs of one fit")
    i.add_argument("--workers", type=int, default=2,
                   help="local single-threaded worker processes (--enumerate, --scan, --starts, --profile)")
    add_cluster_arguments(i)
    i.add_argument("--allow-large", action="store_true",
                   help="fit even when a forward run's estimated memory or time exceeds the limits")
    i.add_argument("--out", required=True)
    i.add_argument("--overwrite", action="store_true", help="replace an earlier run in --out")
    _progress_and_verbose(i, quiet)
    g = _command(sub, "reproduce", "run a paper's study and write REPORT.md (ours beside the paper's)",
                 "Run the study of one of the papers (sweeps on Dask) and write DIR/REPORT.md: for every table, "
                 "figure and claim, the paper's value, ours and a verdict.")
    g.add_argument("paper", choices=[f"seed{k}" for k in PAPERS])
    g.add_argument("--out", required=True)
    g.add_argument("--quick", action="store_true", help="small meshes and few runs (minutes; for a first look)")
    g.add_argument("--workers", type=int, default=2, help="local single-threaded worker processes")
    g.add_argument("--overwrite", action="store_true", help="rerun every sweep instead of resuming")
    _progress_and_verbose(g, quiet)
    f = sub.add_parser("reference", help="write a reference curve as CSV",
                       description="Write a reference curve as CSV.",
                       epilog=f"cases, their keys, defaults and units:\n\n{describe_references()}\n\n{EXIT_CODES}",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    f.add_argument("case", help=", ".join(REFERENCES))
    f.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter (repeatable); the keys are listed below and by `warpballoon list`")
    f.add_argument("--out", required=True, metavar="FILE.csv")
    f.add_argument("-v", "--verbose", **quiet)
    a = ap.parse_args(argv)
    _scene.VERBOSE = a.verbose
    try:
        if a.command == "list":
            for name in scenes.names():
                print(describe(load_scene(name)) + "\n")
            print("references (warpballoon reference CASE --set ... --out FILE.csv):\n\n" + describe_references())
            return 0
        if a.command == "run":
            scene = load_scene(a.scene)
            return run_reporting(scene, a.set, a.out or f"results/{a.scene}", not a.no_progress,
                                 overwrite=a.overwrite, allow_large=a.allow_large, verbose=a.verbose)
        if a.command == "sweep":
            _scene.quiet_start(a.verbose)
            return _sweep(a)
        if a.command == "identify":
            return _identify(a)
        if a.command == "reproduce":
            return _reproduce(a)
        table = reference_table(a.case, a.set)
        out = Path(a.out)
        if out.is_dir():
            raise BadInput(f"--out {out} is a folder; give a file name such as {out / (a.case + '.csv')}")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            write_table(out, table)
        except OSError as exc:
            raise BadInput(f"--out {out}: cannot write it ({exc.strerror or exc})") from None
        print(f"reference {a.case} written to {a.out}")
        return 0
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `warpballoon list | head`: the reader has gone, nothing to report
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def _identify(a) -> int:
    from .identify import identify
    from .scenes import load_scene

    _scene.quiet_start(a.verbose)
    if a.max_runs < 2 or a.seed < 0:
        raise BadInput("--max-runs must be >= 2 and --seed >= 0")
    try:
        record = identify(load_scene(a.scene), a.data, a.fit, a.set, a.out, a.bounds, a.enumerate, a.noise,
                          a.seed, a.workers, a.scheduler, a.overwrite, not a.no_progress, a.max_runs, a.scan,
                          a.scheduler_file, allow_large=a.allow_large, starts=a.starts, profiles=a.profile,
                          sigmas=a.sigma)
    except BadInput:
        raise
    except Exception as exc:  # the run started: its folder says what happened
        print(f"error: identification failed: {type(exc).__name__}: {exc} (see {a.out}/summary.json)",
              file=sys.stderr)
        return 1
    print(f"identified.json, fit.png and fitted_data.csv written to {a.out}")
    return 0 if record["converged"] else 1


def _reproduce(a) -> int:
    from .reproduce import reproduce, tally

    _scene.quiet_start(a.verbose)
    if a.workers < 1:
        raise BadInput("--workers must be >= 1")
    try:
        claims = reproduce(a.paper, a.out, a.quick, a.workers, not a.no_progress, a.overwrite)
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are kept in {a.out}; run the same command again to resume",
              file=sys.stderr)
        return 130
    print(f"{tally(claims)}; report in {Path(a.out) / 'REPORT.md'}")
    return 0


def _sweep(a) -> int:
    from .sweep import sweep

    try:
        rows = sweep(a.scene, a.grid, a.out, a.set, a.workers, a.scheduler, not a.no_progress,
                     scheduler_file=a.scheduler_file, allow_large=a.allow_large, overwrite=a.overwrite)
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are kept in {a.out}; run the same command again to resume",
              file=sys.stderr)
        return 130
    failed = [r for r in rows if r["status"] != "ok"]
    skipped = sum(1 for r in rows if r.get("skipped"))
    print(f"{len(rows) - len(failed)} of {len(rows)} runs ok ({skipped} already complete), "
          f"{len(failed)} failed; table in {Path(a.out) / 'sweep.csv'}")
    for r in failed:
        print(f"  failed: {r['folder']}: {r['error']}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
