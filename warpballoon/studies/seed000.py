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

FIG4_FRICTIONS = (0.0, 0.1, 0.2, 0.3, 0.5, 1.0, math.inf)  # seed 000 Fig. 4's μ, and no slip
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


def reference_columns(refs: PlatesReferences | None, mu: float, displacement: float, previous: float) -> dict:
    """The references' plate force (N), contact and equator radii (m), pressure (Pa) and, for
    the stick–slip one, slip front radius (m) at a step of the run at friction ``mu`` from
    plate displacement ``previous`` to ``displacement``, as ``<reference>_<quantity>_<unit>``
    columns; None before the plate moves, none without references.  The front is the one
    swept during the step (:meth:`PlatesReferences.swept_front`), as the run's own
    ``slip_front_radius_m`` is the innermost node that slid in the step."""
    row = {}
    for label, kind in (refs.for_run(mu).items() if refs is not None else ()):
        ref = refs.at(kind, displacement) if displacement > 0 else None
        if ref and label == "stick_slip":
            ref["front_radius"] = refs.swept_front(kind, previous, displacement)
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


def profile_errors(profiles: dict, kind: str) -> dict:
    """The largest relative deviation of each profile's meridional stretch λα and radius ρ
    from reference ``kind`` over the profile's polar angles, {"<d>cm": {...}} (profiles:
    {plate displacement (m): profile with the reference columns of :func:`write_profile`})."""
    out = {}
    for d, prof in sorted(profiles.items()):
        if f"{kind}_stretch_meridional" in prof:
            out[f"{100 * d:.2f}cm"] = {key: float(np.nanmax(np.abs(np.asarray(prof[col]) / np.asarray(prof[f"{kind}_{col}"]) - 1)))
                                       for key, col in (("stretch_meridional", "stretch_meridional"), ("rho", "rho_m"))}
    return out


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
    (``max_error_vs_<kind>``; a run warning past :data:`ACCURACY`) and those of its profiles
    (``max_profile_error_vs_<kind>``, :func:`profile_errors`), force balance and gas-law
    drift, and report lines."""
    report, runs = [], []
    for res in results:
        rows = [r for r in res["rows"] if r["plate_displacement_m"] > 0]
        entry = {k: res[k] for k in ("friction", "wall_time_s", "max_penetration_m", "allowed_penetration_m",
                                     "steps", "newton_iterations", "solver")}
        kind = reference_kind(res["friction"])
        if refs is not None and kind in refs.for_run(res["friction"]):
            errs = entry[f"max_error_vs_{kind}"] = reference_errors(rows, kind)
            entry[f"max_profile_error_vs_{kind}"] = profile_errors(res["profiles"], kind)
            for key, limit in ACCURACY:
                if errs[key] is not None:
                    check_accuracy(errs[key], f"mu = {res['friction']:g}: the {key.replace('_', ' ')}", limit,
                                   f"use a larger n than {p['n']}")
            report.append(f"mu = {res['friction']:g}: largest deviation from the {kind.replace('_', '-')} reference: "
                          + ", ".join(f"{k} {100 * v:.2f} %" for k, v in errs.items() if v is not None))
        fb = [abs(r["force_balance_error"]) for r in rows if r["force_balance_error"] is not None]
        entry["max_force_balance_error"] = max(fb) if fb else None
        entry["max_gas_invariant_change"] = max(abs(r["gas_invariant_change"]) for r in res["rows"])
        entry["contact_passes"] = int(sum(r["contact_passes"] for r in rows))  # solves: > steps with exact contact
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


def with_profile_at(p: dict, displacements) -> dict:
    """The parameters with meridian profiles at ``displacements`` (m) besides those of
    :func:`profile_displacements`."""
    extra = tuple(displacements)
    return dict(p, profile_at=tuple(sorted({*profile_displacements(p), *extra}))) if extra else p


def constant_pressure_limit(mat, p: dict) -> tuple[float, str] | None:
    """How far (m) the plate can push under gas=constant, and why; None where it is not bounded."""
    from ..reference import constant_pressure_reach, describe_constant_pressure

    info = constant_pressure_reach(mat, p["radius"], p["thickness"], p["stretch"], p["plate_start_gap"])
    if info is None:
        return None
    return info["reach_m"], (
        f"gas=constant: {describe_constant_pressure(info, p['stretch'], p['material'] + ' balloon')} "
        f"This is the physics, not the solver: max_displacement = {1e3 * p['max_displacement']:.2f} mm needs a "
        f"sealed gas — use gas=isothermal or gas=adiabatic — or max_displacement <= "
        f"{1e3 * info['reach_m']:.2f} mm.")


# --- Figs. 4-5: the meridian at a given contact angle ------------------------------------------

def check_contact_angle(material, p: dict) -> None:
    """``profile_at_contact_angle`` (degrees): 0 (none) or inside (0, 90), and reached within
    ``max_displacement``.  The frictionless balloon needs the least travel to a contact angle
    (friction holds material back from the plate), so its ODE refuses what no friction
    reaches; a friction coefficient that needs more travel than allowed is refused when its
    reference is traced."""
    theta = p["profile_at_contact_angle"]
    if theta == 0:
        return
    if not 0 < theta < 90:
        raise ValueError(f"profile_at_contact_angle must lie in (0, 90) degrees (0: none), got {theta}")
    from ..reference import PlatesProblem

    try:
        sol = PlatesProblem(material, p["radius"], p["thickness"], p["stretch"], gas=p["gas"], gamma=p["gamma"],
                            ambient=p["ambient_pressure"]).frictionless(np.linspace(0, math.radians(theta), 12))[-1]
    except RuntimeError as exc:
        raise ValueError(f"profile_at_contact_angle = {theta:g}°: the frictionless reference finds no state "
                         f"there ({exc})") from None
    need = sol.plate_displacement + p["plate_start_gap"]
    if need > p["max_displacement"]:
        raise ValueError(f"profile_at_contact_angle = {theta:g}°: the contact angle is reached at {need:.4g} m of plate "
                         f"travel even without friction, beyond max_displacement = {p['max_displacement']:g} m; "
                         f"raise max_displacement (friction needs a few mm more)")


def contact_angle_references(material, p: dict, frictions) -> dict:
    """{μ: :class:`warpballoon.reference.MeridianSolution`} where the contact angle reaches
    ``profile_at_contact_angle`` (degrees) at friction μ (the plate travel differs per μ;
    counted from first touch)."""
    from ..reference import MeridianPlates

    angle = math.radians(p["profile_at_contact_angle"])
    reach = p["max_displacement"] - p["plate_start_gap"]
    out = {}
    for mu in frictions:
        mer = MeridianPlates(material, p["radius"], p["thickness"], p["stretch"], mu, gas=p["gas"], gamma=p["gamma"],
                             ambient=p["ambient_pressure"], n_elements=PlatesReferences.MERIDIAN_ELEMENTS)
        try:
            out[mu] = mer.at_contact_angle(angle, reach, n_steps=math.ceil(reach / PlatesReferences.MERIDIAN_STEP))
        except ValueError as exc:
            raise ValueError(f"profile_at_contact_angle = {p['profile_at_contact_angle']:g}° at mu = {mu:g}: {exc}; "
                             f"raise max_displacement") from None
    return out


def crossings(curves: dict, lo: float = 0.05, coincide: float = 1e-3, pairs=None) -> list[dict]:
    """Where each pair of meridian-stretch curves {μ: (α, λα)} crosses (α > ``lo`` rad, away
    from the pole where all start alike): one row per crossing, {mu_a, mu_b, alpha_rad}.
    Two curves closer than ``coincide`` (relative) everywhere coincide and do not cross (the
    no-slip limit is reached at a finite μ); a crossing is a change of sign between parts
    where the curves stand at least 2 % of their largest distance apart (not noise).
    ``pairs``: only these (μa, μb), e.g. those whose references do not coincide."""
    rows = []
    mus = sorted(curves)
    grid = np.linspace(lo, 0.5 * np.pi - 0.02, 2000)
    for i, a in enumerate(mus):
        for b in mus[i + 1:]:
            if pairs is not None and (a, b) not in pairs:
                continue
            ya, yb = np.interp(grid, *curves[a]), np.interp(grid, *curves[b])
            diff = ya - yb
            if np.max(np.abs(diff)) < coincide * np.mean(np.abs(ya)):
                continue
            sure = np.flatnonzero(np.abs(diff) > 0.02 * np.max(np.abs(diff)))
            for j0, j1 in zip(sure, sure[1:]):
                if np.sign(diff[j0]) == np.sign(diff[j1]):
                    continue
                j = j0 + int(np.flatnonzero(np.sign(diff[j0:j1 + 1]) != np.sign(diff[j0]))[0]) - 1
                t = diff[j] / (diff[j] - diff[j + 1])
                rows.append({"mu_a": a, "mu_b": b, "alpha_rad": float(grid[j] + t * (grid[j + 1] - grid[j]))})
    return rows


def dividing_point(alpha, stretch) -> float:
    """The material angle (rad) of the smallest meridian stretch away from the pole: where
    friction makes λα turn from falling (contact zone) to rising (free meridian)."""
    alpha, stretch = np.asarray(alpha), np.asarray(stretch)
    inner = alpha > 0.05
    return float(alpha[inner][np.argmin(stretch[inner])])


def contact_angle_figures(out: Path, p: dict, results: list[dict], refs: dict, travel: dict) -> dict:
    """Seed 000 Figs. 4-5 at ``profile_at_contact_angle``: ``profiles_<θ>deg.png`` (λα, ρ/r0
    and, with μ = 0 among the runs, Δρ/r0 against it; each run beside its meridian reference),
    ``crossings_reference_<θ>deg.csv`` and ``crossings_warpballoon_<θ>deg.csv`` (every
    crossing of two λα curves) and
    ``dividing_points_<θ>deg.csv``; returns the summary's numbers.  ``refs``: {μ: reference
    state at the angle}, ``travel``: {μ: its plate displacement, m, where the runs' profiles are}."""
    import matplotlib

    theta = p["profile_at_contact_angle"]
    tag = f"{theta:g}deg"
    fe = {r["friction"]: r["profiles"][travel[r["friction"]]] for r in results if travel.get(r["friction"]) in r["profiles"]}
    base_ref = refs.get(0.0)
    base_fe = fe.get(0.0)
    panels = [{"ylabel": "meridian stretch λα", "curves": []}, {"ylabel": "ρ / r0", "curves": []},
              {"ylabel": "Δρ / r0 against μ = 0", "curves": []}]
    colors = matplotlib.colormaps["viridis"](np.linspace(0, 0.9, len(refs)))
    for color, (mu, ref) in zip(colors, sorted(refs.items())):
        rp = ref.profile
        lines = [rp["stretch_meridional"], rp["rho"] / p["radius"],
                 (rp["rho"] - np.interp(rp["alpha"], base_ref.profile["alpha"], base_ref.profile["rho"])) / p["radius"]
                 if base_ref is not None else None]
        for panel, y in zip(panels, lines):
            if y is not None:
                panel["curves"].append({"x": rp["alpha"], "y": y, "label": f"reference, mu = {mu:g}", "color": color})
        if mu in fe:
            prof = fe[mu]
            dots = [prof["stretch_meridional"], prof["rho_m"] / p["radius"],
                    (prof["rho_m"] - np.interp(prof["alpha_rad"], base_fe["alpha_rad"], base_fe["rho_m"])) / p["radius"]
                    if base_fe is not None else None]
            for panel, y in zip(panels, dots):
                if y is not None:
                    panel["curves"].append({"x": prof["alpha_rad"], "y": y, "label": f"warpballoon, mu = {mu:g}",
                                            "style": "points", "color": color})
    plot_side_by_side(out / f"profiles_{tag}.png", [pn for pn in panels if pn["curves"]], "reference polar angle α [rad]",
                      f"Meridian at a contact angle of {theta:g}°\n{cite('000', 'Figs. 4, 5')}", figsize=(15, 4.8))
    found = {"reference": crossings({mu: (r.profile["alpha"], r.profile["stretch_meridional"]) for mu, r in refs.items()})}
    # the run's curves of frictions whose references coincide (no slip reached) differ by
    # the FE's own error only: their "crossings" are noise
    crossing = {(r["mu_a"], r["mu_b"]) for r in found["reference"]}
    found["warpballoon"] = crossings({mu: (f["alpha_rad"], f["stretch_meridional"]) for mu, f in fe.items()},
                                     pairs=crossing)
    for source, rows in found.items():
        write_table(out / f"crossings_{source}_{tag}.csv", {k: [r[k] for r in rows] for k in ("mu_a", "mu_b", "alpha_rad")})
    friction = sorted(mu for mu in refs if mu > 0)
    div = {"friction": friction, "contact_angle_rad": [refs[mu].contact_angle for mu in friction],
           "reference_dividing_point_rad": [dividing_point(refs[mu].profile["alpha"],
                                                           refs[mu].profile["stretch_meridional"]) for mu in friction],
           "warpballoon_dividing_point_rad": [dividing_point(fe[mu]["alpha_rad"], fe[mu]["stretch_meridional"])
                                              if mu in fe else None for mu in friction]}
    write_table(out / f"dividing_points_{tag}.csv", div)
    span = lambda rows: [min(r["alpha_rad"] for r in rows), max(r["alpha_rad"] for r in rows)] if rows else None
    return {"contact_angle_deg": theta, "crossing_interval_rad": {k: span(v) for k, v in found.items()},
            "crossings": {k: len(v) for k, v in found.items()}, "dividing_points_rad": div,
            "plate_displacement_m": {f"{mu:g}": r.plate_displacement for mu, r in refs.items()}}


# --- the reproduction (warpballoon reproduce seed000) ----------------------------------------

def plan(quick: bool) -> list[Sweep]:
    """Table 2 with the gases a sealed balloon may hold (isothermal, adiabatic: the paper
    does not say) at the two ends of friction (0, no slip: it does not say either), and
    the stiffest gas of all, a fixed volume (γ = inf), which bounds what any gas reaches."""
    sets = ["friction=0,inf", "vtu=false"] + (["n=16"] if quick else [])
    fig4 = ["vtu=false", "max_displacement=0.11", "steps=40", "profile_at_contact_angle=60"] + \
        (["n=16", "friction=0,0.1,inf"] if quick else ["friction=" + ",".join(f"{m:g}" for m in FIG4_FRICTIONS)])
    return [Sweep("table2", "balloon_between_plates", ["gas=isothermal,adiabatic"], sets),
            Sweep("fig4", "balloon_between_plates", ["gas=isothermal"], fig4)]


def fixed_volume_bound(p: dict) -> dict:
    """l/r0 at the Table 2 loads of the frictionless ODE with a fixed gas volume (γ = inf),
    for the balloon of the plates scene's parameters ``p``."""
    from scipy.interpolate import CubicSpline

    from ..reference import PlatesProblem
    from .squeeze import material_of

    mat = material_of(p)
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
    return found + fig4_claims(runs)


def fig4_claims(runs: dict[str, dict]) -> list[Claim]:
    """The two statements of seed 000 Figs. 4-5 from the ``fig4`` sweep's summary."""
    where = "Figs. 4-5"
    fig = next((s["contact_angle_profiles"] for name, s in runs.items()
                if name.startswith("fig4/") and "contact_angle_profiles" in s), None)
    if fig is None:
        return [Claim(where, "the meridian stretch at a 60° contact angle", "crossings, dividing point α = 1.05",
                      "no run finished", "not reproducible", "the runs failed")]
    iv, div = fig["crossing_interval_rad"], fig["dividing_points_rad"]
    edge = div["contact_angle_rad"][0]
    ref_div, fe_div = div["reference_dividing_point_rad"], div["warpballoon_dividing_point_rad"]
    inside = iv["reference"] is not None and iv["reference"][1] < edge
    fmt = lambda v: f"{v[0]:.3f} … {v[1]:.3f} rad" if v else "none"
    return [
        Claim(where, "the λα curves of different friction coefficients cross in a small interval, inside the "
              "contact zone", "a small interval (not given in numbers)",
              f"reference {fmt(iv['reference'])}, FE {fmt(iv['warpballoon'])} ({fig['crossings']['reference']} / "
              f"{fig['crossings']['warpballoon']} crossings); contact edge {edge:.3f} rad",
              "reproduced" if inside else "differs",
              "μ ≥ 0.3 coincide with no slip (the no-slip contact needs at most 0.267 p of shear), so their curves "
              "do not cross; the rest cross inside the contact zone" if inside else "a crossing lies off the plate"),
        Claim(where, "friction makes a dividing point at the contact edge: λα falls inside the contact zone and "
              "rises outside", "α = 1.05 rad",
              f"reference {min(ref_div):.3f} … {max(ref_div):.3f} rad, FE {min(v for v in fe_div if v):.3f} … "
              f"{max(v for v in fe_div if v):.3f} rad (λα's minimum); contact edge {edge:.3f} rad",
              "reproduced" if abs(min(ref_div) - edge) < 0.01 and abs(max(ref_div) - 1.05) < 0.01 else "differs",
              "the FE's profile is binned, its minimum lies in the bin at the edge")]
