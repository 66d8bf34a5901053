"""Seed 000 (a balloon pressed between two plates): the paper's Table 2 and the loads of its
meridian profiles (Figs. 4, 5), the ODE references of a squeeze
(:class:`warpballoon.reference.PlatesReferences`) and a run's curves and profiles against
them, the summary of runs at several friction coefficients, and the paper's reproduction
(:func:`plan`, :func:`claims`).  ``p`` is the plates
scene's parameters; lengths in m, forces in N, pressures in Pa.  Findings: docs/seed000.md."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..io import write_table
from ..papers import cite
from ..plots import plot_curves, plot_side_by_side
from ..reference.stick_slip import PlatesReferences, reference_kind
from ..scene import caution, check_accuracy
from .plan import Claim, Sweep

PAPER_TABLE2 = {0.0063: (2.05, 2.08), 0.0213: (2.18, 2.25), 0.0425: (2.34, 2.50)}  # d (m): l/r0 theory, experiment
QUANTITIES = (("plate_force", "N"), ("contact_radius", "m"), ("equator_radius", "m"), ("pressure", "Pa"))
# the largest deviation from the reference a run may have before it is flagged: global measures
# only (the contact radius is off by up to an element where the patch starts)
ACCURACY = (("equator_radius", 0.01), ("pressure", 0.01), ("plate_force", 0.05))


def profile_displacements(p: dict) -> tuple:
    """The plate displacements (m) of the meridian profiles: ``profile_at``, or where the
    user gave none the Table 2 loads within reach (the final displacement if none is)."""
    if p["profile_at"]:
        return p["profile_at"]
    return tuple(d for d in PAPER_TABLE2 if d <= p["max_displacement"] + 1e-12) or (p["max_displacement"],)


def schedule(p: dict) -> np.ndarray:
    """The plate displacements (m) of a run: ``steps`` uniform ones with the Table 2 and
    profile loads added."""
    d = np.linspace(0.0, p["max_displacement"], p["steps"] + 1)[1:]
    extra = [v for v in (*PAPER_TABLE2, *profile_displacements(p)) if v <= p["max_displacement"] + 1e-12]
    return np.unique(np.round(np.concatenate([d, extra]), 12))


def references(material, p: dict, frictions, progress: bool = False, desc: str = "ODE references") -> PlatesReferences:
    """The ODE references of the runs at ``frictions``, with a progress bar; a stick–slip
    march that fails is a run warning."""
    with tqdm(desc=desc, disable=not progress, leave=False) as bar:
        def tick(total):
            bar.total = total
            bar.update(1)
        refs = PlatesReferences(material, p["radius"], p["thickness"], p["stretch"], frictions, p["max_displacement"],
                                gas=p["gas"], gamma=p["gamma"], ambient=p["ambient_pressure"],
                                start_gap=p["plate_start_gap"], exact_at=profile_displacements(p), on_step=tick)
    for mu, why in refs.failed.items():
        caution(f"mu = {mu:g}: no stick-slip reference ({why}); compared with its bounds only")
    return refs


def reference_columns(refs: PlatesReferences | None, mu: float, displacement: float) -> dict:
    """The references' plate force (N), contact and equator radii (m), pressure (Pa) and, for
    the stick–slip one, slip front radius (m) at a step of the run at friction ``mu``, as
    ``<reference>_<quantity>_<unit>`` columns; None before the plate moves, none without
    references."""
    row = {}
    for label, kind in (refs.for_run(mu).items() if refs is not None else ()):
        ref = refs.at(kind, displacement) if displacement > 0 else None
        for key, unit in QUANTITIES + ((("front_radius", "m"),) if label == "stick_slip" else ()):
            row[f"{label}_{key}_{unit}"] = ref[key] if ref else None
    return row


def write_profile(out: Path, profile: dict, refs: PlatesReferences | None, mu: float, displacement: float) -> dict:
    """``profile_<d>cm.csv``: the meridian ``profile`` (:func:`warpballoon.observables.meridian_profile`)
    of the run at friction ``mu`` at plate ``displacement`` d, with the references' meridional
    stretch and radius (m) at its polar angles (``<reference>_stretch_meridional``,
    ``<reference>_rho_m``); returns it with them."""
    for label, kind in (refs.for_run(mu).items() if refs is not None else ()):
        rp = refs.profile(kind, displacement)
        for key, ref_key in (("stretch_meridional", "stretch_meridional"), ("rho_m", "rho")):
            profile[f"{label}_{key}"] = np.interp(profile["alpha_rad"], rp["alpha"], rp[ref_key])
    write_table(out / f"profile_{100 * displacement:.2f}cm.csv", profile)
    return profile


def reference_errors(rows: list[dict], kind: str) -> dict:
    """The largest relative deviation of each quantity of :data:`QUANTITIES` from reference
    ``kind`` over the rows where it has a value (None where it has none)."""
    errs = {}
    for key, unit in QUANTITIES:
        ref = f"{kind}_{key}_{unit}"
        e = [r[f"{key}_{unit}"] / r[ref] - 1 for r in rows if r[ref] is not None and np.isfinite(r[ref])]
        errs[key] = float(np.max(np.abs(e))) if e else None
    return errs


def plot_run(out: Path, p: dict, mu: float, rows: list[dict], refs) -> None:
    """``<quantity>.png`` of each of :data:`QUANTITIES` against the plate displacement: the
    run at friction ``mu`` and its references."""
    d = [100 * r["plate_displacement_m"] for r in rows]
    for key, unit in QUANTITIES:
        curves = [{"x": d, "y": [r[f"{key}_{unit}"] for r in rows], "label": f"warpballoon, mu = {mu:g}",
                   "style": "points"}]
        for label, kind in (refs.for_run(mu).items() if refs is not None else ()):
            curves.append({"x": 100 * refs.displacements(kind), "y": [getattr(s, key) for s in refs.curves[kind]],
                           "label": f"ODE reference, {label.replace('_', '-')}" +
                                    (f", mu = {mu:g}" if label == "stick_slip" else "")})
        plot_curves(out / f"{key}.png", "plate displacement [cm]", f"{key.replace('_', ' ')} [{unit}]", curves,
                    f"Balloon between plates, {p['gas']} gas")


def summary(p: dict, results: list[dict], refs) -> dict:
    """The summary of runs at several frictions (``results``: each run's friction, rows and
    numbers): per run its solver numbers, its largest errors against its reference
    (``max_error_vs_<kind>``; a run warning past :data:`ACCURACY`), force balance and gas-law
    drift, and report lines."""
    report, runs = [], []
    for res in results:
        rows = [r for r in res["rows"] if r["plate_displacement_m"] > 0]
        entry = {k: res[k] for k in ("friction", "wall_time_s", "max_penetration_m", "allowed_penetration_m",
                                     "steps", "newton_iterations", "solver")}
        kind = reference_kind(res["friction"])
        if refs is not None and kind in refs.for_run(res["friction"]):
            errs = entry[f"max_error_vs_{kind}"] = reference_errors(rows, kind)
            for key, limit in ACCURACY:
                if errs[key] is not None:
                    check_accuracy(errs[key], f"mu = {res['friction']:g}: the {key.replace('_', ' ')}", limit,
                                   f"use a larger n than {p['n']}")
            report.append(f"mu = {res['friction']:g}: largest deviation from the {kind.replace('_', '-')} reference: "
                          + ", ".join(f"{k} {100 * v:.2f} %" for k, v in errs.items() if v is not None))
        fb = [abs(r["force_balance_error"]) for r in rows if r["force_balance_error"] is not None]
        entry["max_force_balance_error"] = max(fb) if fb else None
        entry["max_gas_invariant_change"] = max(abs(r["gas_invariant_change"]) for r in res["rows"])
        runs.append(entry)
        report.append(f"mu = {res['friction']:g}: {entry['steps']} steps in {res['wall_time_s']:.1f} s, "
                      f"max penetration {1e3 * entry['max_penetration_m']:.3f} mm "
                      f"(allowed {1e3 * entry['allowed_penetration_m']:.3f} mm), "
                      f"force balance {100 * (entry['max_force_balance_error'] or 0):.2f} %, "
                      f"p V^gamma drift {100 * entry['max_gas_invariant_change']:.4f} %")
    return {"runs": runs, "report": report, "profile_displacements_m": list(profile_displacements(p))}


def table2(out: Path, p: dict, results: list[dict]) -> None:
    """``table2.csv``: l/r0 = ρ_eq/r0 − 1 (l the equator displacement) of each run at the
    Table 2 loads, its ODE reference's and the paper's rows, and the relative difference
    from the paper's theory row; nothing when no run reached a Table 2 load."""
    cols = {"plate_displacement_m": [], "friction": [], "equator_radius_over_r0": [], "l_over_r0": [],
            "reference_l_over_r0": [], "paper_theory_l_over_r0": [], "paper_experiment_l_over_r0": [],
            "vs_paper_theory": [], "ambient_pressure_Pa": []}
    for res in results:
        for r in res["rows"]:
            for d, (th, ex) in PAPER_TABLE2.items():
                if abs(r["plate_displacement_m"] - d) < 1e-9:
                    ref = r.get(f"{reference_kind(res['friction'])}_equator_radius_m")
                    cols["plate_displacement_m"].append(d)
                    cols["friction"].append(res["friction"])
                    cols["equator_radius_over_r0"].append(r["equator_radius_m"] / p["radius"])
                    cols["l_over_r0"].append(r["equator_radius_m"] / p["radius"] - 1.0)
                    cols["reference_l_over_r0"].append(ref / p["radius"] - 1.0 if ref else np.nan)
                    cols["paper_theory_l_over_r0"].append(th)
                    cols["paper_experiment_l_over_r0"].append(ex)
                    cols["vs_paper_theory"].append(cols["l_over_r0"][-1] / th - 1.0)
                    cols["ambient_pressure_Pa"].append(p["ambient_pressure"])
    if cols["friction"]:
        write_table(out / "table2.csv", cols)


def profile_figures(out: Path, p: dict, results: list[dict], refs) -> None:
    """``profiles_<d>cm.png`` (seed 000 Figs. 4, 5): the meridional stretch and ρ/r0 against
    the reference polar angle of every run with a profile at plate displacement d, and
    their references."""
    for dp in profile_displacements(p):
        have = [r for r in results if dp in r["profiles"]]
        if not have:
            continue
        stretch, radius = [], []
        for res in have:
            prof, label = res["profiles"][dp], f"mu = {res['friction']:g}"
            stretch.append({"x": prof["alpha_rad"], "y": prof["stretch_meridional"], "label": label, "style": "points"})
            radius.append({"x": prof["alpha_rad"], "y": prof["rho_m"] / p["radius"], "label": label, "style": "points"})
        kinds = {kind: label for res in have for label, kind in refs.for_run(res["friction"]).items()} \
            if refs is not None else {}
        for kind, label in kinds.items():
            rp = refs.profile(kind, dp)
            name = f"ODE {label.replace('_', '-')}" + (f", mu = {kind[1]:g}" if isinstance(kind, tuple) else "")
            stretch.append({"x": rp["alpha"], "y": rp["stretch_meridional"], "label": name})
            radius.append({"x": rp["alpha"], "y": rp["rho"] / p["radius"], "label": name})
        panels = [{"ylabel": "meridian stretch λα", "curves": stretch}, {"ylabel": "ρ / r0", "curves": radius}]
        plot_side_by_side(out / f"profiles_{100 * dp:.2f}cm.png", panels, "reference polar angle α [rad]",
                          f"Meridian profiles at plate displacement {100 * dp:.2f} cm\n{cite('000', 'Figs. 4, 5')}")


# --- the reproduction (warpballoon reproduce seed000) ----------------------------------------

def plan(quick: bool) -> list[Sweep]:
    """Table 2 with the gases a sealed balloon may hold (isothermal, adiabatic: the paper
    does not say) at the two ends of friction (0, no slip: it does not say either), and
    the stiffest gas of all, a fixed volume (γ = inf), which bounds what any gas reaches."""
    sets = ["friction=0,inf", "vtu=false"] + (["n=16"] if quick else [])
    return [Sweep("table2", "balloon_between_plates", ["gas=isothermal,adiabatic"], sets)]


def fixed_volume_bound(p: dict) -> dict:
    """l/r0 at the Table 2 loads of the frictionless ODE with a fixed gas volume (γ = inf),
    for the balloon of the plates scene's parameters ``p``."""
    from scipy.interpolate import CubicSpline

    from ..materials import make_material
    from ..reference import PlatesProblem

    mat = make_material(p["material"], c10=p["c10"], c01=p["c01"])
    sols = PlatesProblem(mat, p["radius"], p["thickness"], p["stretch"], gas="adiabatic",
                         gamma=math.inf).frictionless(np.linspace(0.0, 1.0, 21))
    rho = CubicSpline([s.plate_displacement for s in sols], [s.equator_radius for s in sols])
    return {d: float(rho(d)) / p["radius"] - 1.0 for d in PAPER_TABLE2}


def _table2_rows(out: Path, runs: dict, sweep: str) -> list[dict]:
    import csv

    rows = []
    for name in sorted(k for k in runs if k.startswith(sweep + "/")):
        with open(Path(out) / name / "table2.csv", newline="") as fh:
            rows += [{**r, "run": name} for r in csv.DictReader(fh)]
    return rows


def claims(runs: dict[str, dict], out) -> list[Claim]:
    rows = _table2_rows(out, runs, "table2")
    if not rows:
        return [Claim("Table 2", "maximum equator displacement l/r0", "2.05 / 2.18 / 2.34", "no run finished",
                      "not reproducible", "the runs failed")]
    found, bound = [], fixed_volume_bound(runs[rows[0]["run"]]["parameters"])
    for d, (theory, experiment) in PAPER_TABLE2.items():
        at = [r for r in rows if abs(float(r["plate_displacement_m"]) - d) < 1e-9]
        fe = [float(r["l_over_r0"]) for r in at]
        ode = [float(r["reference_l_over_r0"]) for r in at]
        top = bound[d]
        found.append(Claim(
            "Table 2", f"l/r0 at a plate displacement of {100 * d:.2f} cm", f"theory {theory:.2f}, experiment "
            f"{experiment:.2f}", f"FE {min(fe):.3f} … {max(fe):.3f}, ODE {min(ode):.3f} … {max(ode):.3f} "
            f"(isothermal / adiabatic gas, friction 0 / no slip); a fixed gas volume: {top:.3f}",
            "differs" if max(fe) < theory else "reproduced",
            f"below the theory row by {100 * (1 - max(fe) / theory):.1f} %: even a fixed gas volume, the stiffest gas "
            f"a sealed balloon can hold, stays under it (docs/seed000.md)" if max(fe) < theory else ""))
    found.append(Claim("Figs. 4-5", "meridian stretch at a 60° contact angle for several friction coefficients: the "
                       "curves cross in a small interval; friction makes a dividing point at the contact edge",
                       "α ≈ 1.05 rad", "not run", "not reproducible",
                       "not yet: the finite-friction runs at a 60° contact angle and their load-step convergence "
                       "are open work (the stick-slip reference exists: reference.StickSlipPlates)"))
    return found
