"""Identification: scene parameters from measured readings — the catheter's sensor
strains (seed 001's "reverse identification of the tissue shape and stiffness based on
predefined sensor layouts"), the bubble test's pressure against pole height (seed 002),
the pressed balloon's force and pressure against plate travel (seed 000).  SI units.

A scene that supports identification declares, in :mod:`warpballoon.protocol`,
``FIT_PARAMETERS`` (name → physical range), ``parameter_value(p, name)``,
``data_columns(p)`` (what a data file holds: :class:`~warpballoon.protocol.DataColumns`)
and ``simulate_data(p, meas, fit)``: the fitted columns at the data's own abscissae and
their exact path derivatives (:mod:`warpballoon.sensitivity`; a run whose steps are not
the data's abscissae is read through :func:`warpballoon.measurement.curve_at`).  The fit
minimises ½ Σ ((y_sim − y_meas)/σ_c)² over the loaded rows, σ_c each column's scale
(:func:`~warpballoon.measurement.residual_scales`), by the trust-region reflective
Gauss–Newton / Levenberg–Marquardt method of ``scipy.optimize.least_squares`` with
bounds, in the logarithms of the parameters over their starting values.  Standard errors
come from the Gauss–Newton covariance s²(JᵀJ)⁻¹ at the optimum, with s² = SSR/(N − k)
estimated from the scaled residuals; the record gives the correlations, the condition
number of JᵀJ (in those logarithms) and a warning for every pair correlated above
:data:`CORRELATED`.

The misfit need not have one minimum: the lumen's wrinkle amplitude and the tissue's
stiffnesses trade off (a deeper fold in a stiffer matrix with softer fibres), and from
twice the true amplitude a local method stalls in a second valley.  Four ways to look
further, each on Dask like a sweep: ``--starts K`` fits from K Latin-hypercube starts
and reports every distinct minimum; ``--scan name=low:high:n`` profiles one parameter
first (the others fitted at each value) and starts the full fit from the best;
``--enumerate`` fits every candidate of a discrete parameter (``wrinkles``) and keeps the
smallest misfit; ``--profile name`` draws the misfit along a parameter after the fit.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .measurement import Measurement, add_noise, parse_sigmas, read_data, residual_scales
from .protocol import identifies
from .scene import BadInput

CORRELATED = 0.99  # |correlation| above which two fitted parameters are reported as not separable
ILL_CONDITIONED = 1e10  # cond(JᵀJ) above which the fit warns (in ln θ: about 1e-5 of the parameters' scale)


def parse_fit(text: str, scene) -> list[str]:
    """The ``--fit`` names, each a continuous parameter of ``scene`` (BadInput otherwise)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not identifies(scene):
        raise BadInput(f"scene {scene.NAME} does not support identification (it declares no FIT_PARAMETERS, "
                       f"data_columns and simulate_data)")
    allowed = scene.FIT_PARAMETERS
    if not names:
        raise BadInput(f"--fit names no parameter; choose from {', '.join(allowed)}")
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise BadInput(f"--fit {', '.join(unknown)}: not a continuous parameter of {scene.NAME} that can be fitted; "
                       f"choose from {', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise BadInput("--fit names a parameter twice")
    return names


def parse_bounds(specs: list[str], names: list[str], start: dict, ranges: dict) -> dict:
    """Bounds per fitted name: the parameter's physical range narrowed by ``--bounds
    name=low:high``; the start must lie strictly inside (BadInput otherwise)."""
    bounds = {n: tuple(ranges[n]) for n in names}
    for spec in specs:
        name, sep, rng = spec.partition("=")
        name = name.strip()
        if not sep or name not in names:
            raise BadInput(f"--bounds {spec!r}: write NAME=LOW:HIGH for a parameter given to --fit ({', '.join(names)})")
        try:
            lo, hi = (float(v) for v in rng.split(":"))
        except ValueError:
            raise BadInput(f"--bounds {spec!r}: LOW:HIGH must be two numbers, e.g. {name}=1e3:1e4") from None
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise BadInput(f"--bounds {spec!r}: need LOW < HIGH")
        plo, phi = ranges[name]
        bounds[name] = (max(lo, plo), min(hi, phi))
    for n in names:
        lo, hi = bounds[n]
        if not lo < start[n] < hi:
            raise BadInput(f"the start {n} = {start[n]:g} lies outside its bounds ({lo:g}, {hi:g}): set the start with "
                           f"--set {n}=VALUE or widen --bounds")
    return bounds


def fit(simulate: Callable, meas: Measurement, names: list[str], start: dict, bounds: dict,
        progress: Callable[[str], None] | None = print, max_nfev: int = 40, scales=None) -> dict:
    """Least-squares fit of the fitted columns.  ``simulate(values) -> (values (S, m),
    jacobian (S, m, k))`` at the parameter values (dict); each column's residuals are
    divided by its ``scales`` entry (m,; default 1).  Returns the result record (see the
    module notes) with the fitted values (S, m) under ``fitted_values``; a forward run that
    fails at a trial point makes that point's misfit huge, so the trust region shrinks away
    from it."""
    # the unknowns are u = ln(θ/θ₀): the parameters span decades, and a factor of two off
    # is the same distance whichever way and whatever the unit (θ keeps θ₀'s sign)
    theta0 = np.array([start[n] for n in names], float)
    with np.errstate(divide="ignore"):
        ends = np.log(np.sort([np.array(bounds[n], float) / t for n, t in zip(names, theta0)], axis=1))
    lo, hi = ends[:, 0], ends[:, 1]
    to_theta = lambda u: theta0 * np.exp(u)  # noqa: E731
    rows = meas.loaded
    w = _weights(meas, scales)
    n_res = int(rows.sum()) * meas.values.shape[1]
    cache: dict = {}
    log = {"forward_runs": 0, "forward_s": 0.0, "iterations": 0, "failed_runs": 0, "history": [], "last_error": ""}

    def evaluate(u):
        key = tuple(np.round(u, 15))
        if key not in cache:
            values = dict(zip(names, to_theta(u)))
            t = time.perf_counter()
            try:
                s, jac = simulate(values)
                r = ((s[rows] - meas.values[rows]) * w).ravel()
                j = (jac[rows] * w[:, None] * to_theta(u)).reshape(len(r), len(names))
                if not (np.all(np.isfinite(r)) and np.all(np.isfinite(j))):
                    raise ValueError("the forward run's readings or derivatives are not finite")
            except (RuntimeError, ValueError) as exc:  # StepFailed, no equilibrium at a trial point
                log["failed_runs"] += 1
                log["last_error"] = f"{type(exc).__name__}: {exc}"
                if progress:
                    progress(f"  forward run failed at {_fmt(values)}: {exc}")
                r, j = None, None
            log["forward_runs"] += 1
            log["forward_s"] += time.perf_counter() - t
            cache.clear()
            cache[key] = (r, j)
        return cache[key]

    def residual(u):
        r, _ = evaluate(u)
        return np.full(n_res, 1e3) if r is None else r

    def jacobian(u):
        r, j = evaluate(u)
        return np.zeros((n_res, len(names))) if j is None else j

    def callback(intermediate_result):
        log["iterations"] += 1
        u = intermediate_result.x
        rms = math.sqrt(2.0 * intermediate_result.cost / n_res)
        log["history"].append({"iteration": log["iterations"], "rms_misfit": rms,
                               **dict(zip(names, to_theta(u).tolist()))})
        if progress:
            progress(f"iteration {log['iterations']}: rms misfit {rms:.4e}, {_fmt(dict(zip(names, to_theta(u))))}")

    from scipy.optimize import least_squares

    if progress:
        progress(f"start: {_fmt(start)}")
    t0 = time.perf_counter()
    if evaluate(np.zeros(len(names)))[0] is None:  # not a trial point: the fit has nowhere to go from
        raise RuntimeError(f"the forward run at the start failed: {log['last_error']}")
    res = least_squares(residual, np.zeros(len(names)), jac=jacobian, bounds=(lo, hi), method="trf",
                        x_scale=1.0, max_nfev=max_nfev, callback=callback, xtol=1e-8, ftol=1e-8, gtol=1e-8)
    r, j = evaluate(res.x)
    if r is None:
        raise RuntimeError(f"the forward run failed at the final parameters ({log['last_error']})")
    fitted = np.zeros_like(meas.values)  # the unloaded rows read the reference
    fitted[~rows] = meas.values[~rows]
    fitted[rows] = r.reshape(-1, meas.values.shape[1]) / w + meas.values[rows]
    n, k = len(r), len(names)
    ssr = float(r @ r)
    s2 = ssr / max(1, n - k)
    values = to_theta(res.x)
    jtj = j.T @ j
    try:
        cov_u = s2 * np.linalg.inv(jtj)  # of ln θ: the standard error of θ is |θ|·σ(ln θ) to first order
        se = np.sqrt(np.maximum(np.diag(cov_u), 0.0)) * np.abs(values)
        corr = cov_u / np.sqrt(np.outer(np.diag(cov_u), np.diag(cov_u)))
    except np.linalg.LinAlgError:
        se, corr = np.full(k, np.inf), np.full((k, k), np.nan)
    pairs = [(names[a], names[b], float(corr[a, b])) for a in range(k) for b in range(a + 1, k)
             if abs(corr[a, b]) > CORRELATED]
    cond = float(np.linalg.cond(jtj)) if k else 1.0
    if progress and not cond < ILL_CONDITIONED:
        progress(f"warning: the condition number of JᵀJ is {cond:.3g} (above {ILL_CONDITIONED:g}): the data do not "
                 f"determine every fitted parameter; the standard errors are not to be trusted")
    if progress:
        for a_, b_, c_ in pairs:
            progress(f"warning: {a_} and {b_} are correlated {c_:+.4f} (above {CORRELATED}): the data "
                     f"hardly separate them")
    return {"parameters": {nm: {"value": float(v), "standard_error": float(e), "start": float(start[nm]),
                                "bounds": list(bounds[nm])} for nm, v, e in zip(names, values, se)},
            "correlation": np.asarray(corr).tolist(), "correlated_pairs": [list(p_) for p_ in pairs],
            "condition_number_JtJ": cond,
            "noise_level": math.sqrt(s2), "rms_misfit": math.sqrt(ssr / n),
            "readings": n, "iterations": log["iterations"], "forward_runs": log["forward_runs"],
            "jacobian_evaluations": int(res.njev or 0), "failed_forward_runs": log["failed_runs"],
            "forward_time_s": log["forward_s"], "wall_time_s": time.perf_counter() - t0,
            "optimizer_status": int(res.status), "optimizer_message": res.message, "history": log["history"],
            "fitted_values": fitted}


def _fmt(values: dict) -> str:
    return ", ".join(f"{k} {v:.6g}" for k, v in values.items())


def _candidate(scene_name: str, p: dict, meas: Measurement, names: list[str], start: dict, bounds: dict,
               max_nfev: int = 40, scales=None) -> dict:
    """One fit, on a Dask worker: its result (a fit that fails as {"error": ...}) with its
    progress lines under ``log``, for the client to write (the worker's disk need not be
    the client's).  With no ``names`` the misfit at ``p`` itself (a profile of one
    parameter)."""
    from .scenes import load_scene
    from .scene import quiet_start

    quiet_start(False)
    scene = load_scene(scene_name)
    lines = []
    try:
        if names:
            result = fit(_simulator(scene, p, meas, names), meas, names, start, bounds, progress=lines.append,
                         max_nfev=max_nfev, scales=scales)
        else:
            result = misfit_at(scene, p, meas, scales)
    except (RuntimeError, ValueError) as exc:
        result = {"error": f"{type(exc).__name__}: {exc}"}
    return {**result, "log": "".join(line + "\n" for line in lines)}


def _weights(meas: Measurement, scales=None) -> np.ndarray:
    """What each fitted column's residuals are multiplied by: 1 / its scale (default 1)."""
    return 1.0 / (np.ones(meas.values.shape[1]) if scales is None else np.asarray(scales, float))


def misfit_at(scene, p: dict, meas: Measurement, scales=None) -> dict:
    """The rms of the scaled residuals of one forward run at ``p`` (no parameter fitted)."""
    values = scene.simulate_data(p, meas, ())["values"]
    r = ((values - meas.values)[meas.loaded] * _weights(meas, scales)).ravel()
    return {"rms_misfit": float(np.sqrt(np.mean(r ** 2))), "parameters": {}, "forward_runs": 1}


def with_parameters(scene, p: dict, values: dict) -> dict:
    """``p`` with fitted ``values`` set (the scene's ``with_parameters`` hook where it has one)."""
    hook = getattr(scene, "with_parameters", None)
    return hook(p, values) if hook is not None else {**p, **values}


def parse_scan(spec: str | None, names: list[str], bounds: dict) -> tuple[str, list[float]] | None:
    """``--scan name=low:high:n``: n values of a fitted parameter, geometrically spaced (a
    negative parameter, such as an Ogden α, between two negative values)."""
    if not spec:
        return None
    name, sep, rng = spec.partition("=")
    name = name.strip()
    if not sep or name not in names or len(names) < 2:
        raise BadInput(f"--scan {spec!r}: write NAME=LOW:HIGH:N for one of the --fit parameters "
                       f"({', '.join(names)}) while fitting at least one other")
    try:
        lo, hi, n = rng.split(":")
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise BadInput(f"--scan {spec!r}: LOW:HIGH:N must be two numbers and an integer") from None
    blo, bhi = bounds[name]
    if not (lo < hi and lo * hi > 0 and n >= 2 and blo < lo and hi < bhi):
        raise BadInput(f"--scan {spec!r}: need LOW < HIGH of one sign (not 0) inside the bounds ({blo:g}, {bhi:g}) "
                       f"and N >= 2")
    return name, list(np.geomspace(lo, hi, n))


def _simulator(scene, p: dict, meas: Measurement, names: list[str]):
    def simulate(values):
        r = scene.simulate_data(with_parameters(scene, p, values), meas, names)
        return r["values"], r["jacobian"]
    return simulate


def parse_starts(starts: int, names: list[str], start: dict, bounds: dict, seed: int) -> list[dict] | None:
    """``--starts K``: K starts drawn by a Latin hypercube in the logarithms of the
    parameters, inside the bounds; an end of a bound that is 0 or infinite is replaced by
    a factor 10 from the start (the box must be finite).  None for K = 1 (the plain fit)."""
    if starts < 1:
        raise BadInput(f"--starts must be >= 1, got {starts}")
    if starts == 1:
        return None
    from scipy.stats import qmc

    box = []
    for n in names:
        lo, hi = sorted(abs(v) for v in bounds[n])
        a0 = abs(start[n])
        lo, hi = (lo if lo > 0 else a0 / 10.0), (hi if math.isfinite(hi) else a0 * 10.0)
        box.append((math.log(lo) + 1e-6, math.log(hi) - 1e-6))  # strictly inside: an interior start
    lows, highs = np.array(box).T
    draws = np.exp(lows + qmc.LatinHypercube(d=len(names), seed=seed).random(starts) * (highs - lows))
    return [{n: math.copysign(float(d), start[n]) for n, d in zip(names, row)} for row in draws]


def parse_enumerate(spec: str | None, scene, sets: list[str]) -> tuple[str, list] | None:
    """``--enumerate name=v1,v2,...``: a discrete (integer) scene parameter and its candidates."""
    if not spec:
        return None
    name, sep, values = spec.partition("=")
    params = {q.name: q for q in scene.PARAMETERS}
    name = name.strip()
    if not sep or name not in params or type(params[name].default) is not int:
        ints = [q.name for q in scene.PARAMETERS if type(q.default) is int]
        raise BadInput(f"--enumerate {spec!r}: write NAME=V1,V2,... for an integer parameter of {scene.NAME} "
                       f"({', '.join(ints)})")
    try:
        cands = [int(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise BadInput(f"--enumerate {spec!r}: the candidates must be integers") from None
    if len(cands) < 2 or len(set(cands)) != len(cands):
        raise BadInput(f"--enumerate {spec!r}: give at least two different candidates")
    if any(s.partition("=")[0].strip() == name for s in sets):
        raise BadInput(f"--enumerate {name} and --set {name} both set it: leave out the --set")
    return name, cands


@dataclass(frozen=True)
class Task:
    """What every fit of one identification shares: the scene, the data, the residual
    scales and the forward-run budget of a fit."""

    scene: object
    meas: Measurement
    scales: np.ndarray
    max_nfev: int


def identify(scene, data: str, fit_text: str, sets: list[str], out, bounds: list[str] | None = None,
             enumerate_spec: str | None = None, noise: float = 0.0, seed: int = 0, workers: int = 2,
             scheduler: str | None = None, overwrite: bool = False, progress: bool = True,
             max_nfev: int = 40, scan_spec: str | None = None, scheduler_file=None,
             allow_large: bool = False, starts: int = 1, profiles: list[str] | None = None,
             sigmas: list[str] | None = None) -> dict:
    """``warpballoon identify``: check everything, then fit (see the module notes) and write
    ``out/identified.json``, ``out/fit.png``, ``out/fitted_data.csv``, ``out/progress.log``
    and the scene's lumped estimates of the same data, if it has them.  Raises BadInput
    before any run for bad input (``allow_large`` lets a forward run past the size check).
    A fit cut off by ``max_nfev`` forward runs still writes its best point, with
    ``converged`` false and the status ``not_converged``.  ``starts`` > 1, ``profiles``,
    ``scan_spec`` and ``enumerate_spec`` run their fits on Dask (``workers`` local
    processes, or the cluster of ``scheduler``/``scheduler_file``)."""
    from .io import versions, write_json, write_table
    from .rundir import SUMMARY_FORMAT, list_files, open_folder, run_record, write_summary
    from .scene import check_parameters, resolve
    from .sweep import cluster_address, dask_client

    names = parse_fit(fit_text, scene)
    profiles = list(profiles or [])
    wrong = [n for n in profiles if n not in names]
    if wrong or len(set(profiles)) != len(profiles):
        raise BadInput(f"--profile {', '.join(wrong) or 'twice'}: name each fitted parameter once "
                       f"({', '.join(names)})")
    distributed = bool(scan_spec or enumerate_spec or starts > 1 or profiles)
    if sum(map(bool, (scan_spec, enumerate_spec, starts > 1))) > 1:
        raise BadInput("--scan, --enumerate and --starts each choose where the fit starts: use one of them")
    # a plain fit runs here, whatever --workers says
    address = cluster_address(workers if distributed else None, scheduler, scheduler_file)
    disc = parse_enumerate(enumerate_spec, scene, sets)
    if not (math.isfinite(noise) and noise >= 0):
        raise BadInput(f"--noise must be >= 0, got {noise}")
    p0 = resolve(scene.PARAMETERS, sets)
    spec = scene.data_columns(p0)
    meas = read_data(data, spec)
    from_data = getattr(scene, "data_parameters", None)
    sets = list(sets) + (from_data(p0, sets, meas) if from_data is not None else [])
    candidates = [None] if disc is None else disc[1]
    checked, check_more = [], getattr(scene, "check_identification", None)  # an optional hook
    for v in candidates:  # every candidate's parameters are checked before any run
        extra = [] if v is None else [f"{disc[0]}={v}"]
        p, _ = check_parameters(scene, sets + extra, allow_large)
        try:
            if check_more is not None:
                check_more(p)
        except ValueError as exc:
            raise BadInput(str(exc)) from None
        checked.append(p)
    p = checked[0]
    try:
        start = {n: scene.parameter_value(p, n) for n in names}
        bnds = parse_bounds(bounds or [], names, start, {n: scene.FIT_PARAMETERS[n](p) for n in names})
        for q in checked[1:]:
            parse_bounds(bounds or [], names, start, {n: scene.FIT_PARAMETERS[n](q) for n in names})
    except BadInput:
        raise
    except ValueError as exc:  # a name the scene's parameters do not give (the bubble's c01 on neo-Hookean)
        raise BadInput(f"--fit: {exc}") from None
    scan = parse_scan(scan_spec, names, bnds)
    drawn = parse_starts(starts, names, start, bnds, seed)
    readings = int(meas.loaded.sum()) * len(meas.columns)
    if readings <= len(names):
        raise BadInput(f"{readings} readings (loaded rows times fitted columns) for {len(names)} fitted parameters: "
                       f"a fit needs more readings than parameters")
    scales = residual_scales(meas, spec, parse_sigmas(sigmas or [], meas))
    if noise > 0:
        meas = add_noise(meas, noise, seed, spec.noise)
    task = Task(scene, meas, scales, max_nfev)
    out = Path(out)
    with contextlib.ExitStack() as stack:
        # connected before the folder is touched: an unreachable scheduler leaves nothing behind
        client = stack.enter_context(dask_client(workers, address)) if distributed else None
        kept = open_folder(out, overwrite)
        summary = {"format": SUMMARY_FORMAT, "scene": scene.NAME, "command": "identify", "parameters": p,
                   "data": str(data), "fit": names, "noise_added": noise, "seed": seed, "versions": versions(),
                   "status": "running", "run": run_record(kept)}
        try:
            write_summary(out, summary)
            log = open(out / "progress.log", "w")
        except OSError as exc:
            raise BadInput(f"--out {out}: cannot write there ({exc.strerror or exc})") from None

        def say(line: str, always: bool = False) -> None:
            log.write(line + "\n")
            log.flush()
            if progress or always:
                print(line, flush=True)

        t0 = time.perf_counter()
        try:
            profile = table = minima = None
            if scan:
                start, profile = _scan(task, p, scan, names, start, bnds, client, say, out / "scan")
            if disc is not None:
                result, table = _enumerate(task, checked, disc, names, start, bnds, client, say, out / "candidates")
            elif drawn is not None:
                result, minima = _multistart(task, p, drawn, names, bnds, client, say, out / "starts")
            else:
                if not profiles:
                    stack.close()  # the workers' part (a scan's) is done: the full fit runs here
                result = fit(_simulator(scene, p, meas, names), meas, names, start, bnds, progress=say,
                             max_nfev=max_nfev, scales=scales)
            record = {k: v for k, v in result.items() if k != "fitted_values"}
            # least_squares' status 0: stopped by max_nfev, not by a tolerance
            record.update(converged=result["optimizer_status"] > 0, scene=scene.NAME, data=str(data),
                          abscissa=meas.abscissa_name, fitted_columns=list(meas.columns),
                          residual_scales=dict(zip(meas.columns, scales.tolist())), noise_added=noise, seed=seed)
            total = record["forward_runs"]
            if profile is not None:
                record["scan"] = {"parameter": scan[0], "profile": profile}
                total += sum(row["forward_runs"] or 0 for row in profile)
            if table is not None:
                record["enumerated"] = {"parameter": disc[0], "candidates": table, "chosen": result["chosen"]}
                total = sum(row["forward_runs"] or 0 for row in table)
            if minima is not None:
                record["starts"] = minima
                total = sum(row["forward_runs"] or 0 for row in minima["runs"])
            if profiles:
                best = {n: v["value"] for n, v in record["parameters"].items()}
                chosen = checked[disc[1].index(result["chosen"])] if disc else p  # the enumeration's pick
                record["profiles"] = {n: _profile(task, chosen, n, names, best, record, bnds, client, say,
                                                  out / f"profile_{n}") for n in profiles}
                total += sum(row["forward_runs"] or 0 for pr in record["profiles"].values() for row in pr)
            record["total_forward_runs"] = total
            record["total_wall_time_s"] = time.perf_counter() - t0
            stack.close()  # the workers' part is done (a no-op where it was closed already)
            reference = _reference_parameters(Path(data), names + ([disc[0]] if disc else []), scene)
            if reference:
                record["reference_parameters"] = reference
            lumped = getattr(scene, "lumped_identification", None)
            if lumped is not None:
                fitted = {n: v["value"] for n, v in record["parameters"].items()}
                record["lumped_estimates"] = lumped(with_parameters(scene, {**p, **({disc[0]: result["chosen"]}
                                                                                 if disc else {})}, fitted),
                                                    meas, Path(data), out, record)
            write_json(out / "identified.json", record)
            write_table(out / "fitted_data.csv", {meas.abscissa_name: meas.abscissa,
                                                  **{c: result["fitted_values"][:, k]
                                                     for k, c in enumerate(meas.columns)}})
            plot_fit(out / "fit.png", meas, result["fitted_values"], record)
            for n, pr in (record.get("profiles") or {}).items():
                plot_profile(out / f"profile_{n}.png", n, pr, record)
            found = (f"{_fmt({n: record['parameters'][n]['value'] for n in names})} (rms misfit "
                     f"{record['rms_misfit']:.3e}, {record['total_forward_runs']} forward runs in all, "
                     f"{record['total_wall_time_s']:.0f} s)")
            if record["converged"]:
                say(f"identified: {found}", always=True)
            else:
                say(f"not converged: the fit stopped at --max-runs {max_nfev} ({record['forward_runs']} forward runs); "
                    f"the best point found: {found}", always=True)
            summary["status"] = "ok" if record["converged"] else "not_converged"
            return record
        except BaseException as exc:
            summary["status"] = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
            if isinstance(exc, Exception):
                summary["error"] = f"{type(exc).__name__}: {exc}"
            raise
        finally:
            log.close()
            summary["wall_time_s"] = time.perf_counter() - t0
            summary["run"]["files"] = sorted(set(list_files(out)) - set(kept) | {"summary.json"})
            write_summary(out, summary)


def _fit_all(task: Task, jobs: dict, client, say, logs: Path | None = None, max_nfev: int | None = None) -> dict:
    """Fit every job {label: (parameters, names, start, bounds)} on Dask, each with its
    progress in ``logs/<label>.log``; {label: result or None}."""
    from dask.distributed import as_completed

    results = {}
    if logs is not None:
        logs.mkdir(exist_ok=True)
    futures = {client.submit(_candidate, task.scene.NAME, q, task.meas, nm, st, bd, max_nfev or task.max_nfev,
                             task.scales, pure=False): label for label, (q, nm, st, bd) in jobs.items()}
    for fut in as_completed(futures):
        label = futures[fut]
        try:
            r = fut.result()
        except Exception as exc:  # a worker that died: that fit is out of the running
            r = {"error": f"{type(exc).__name__}: {exc}"}
        log = r.pop("log", None)
        if logs is not None and log is not None:
            (logs / (label.replace(" = ", "_") + ".log")).write_text(log)
        if "error" in r:
            say(f"  {label}: failed ({r['error']})")
            results[label] = None
        else:
            results[label] = r
            say(f"  {label}: rms misfit {r['rms_misfit']:.4e}, "
                f"{_fmt({n: v['value'] for n, v in r['parameters'].items()})}")
    return results


def _row(label: dict, r: dict | None, names) -> dict:
    """A table row of one fit: its label columns, misfit, forward runs and values."""
    return {**label, "rms_misfit": None if r is None else r["rms_misfit"],
            "forward_runs": None if r is None else r["forward_runs"],
            **({} if r is None else {n: r["parameters"][n]["value"] for n in names})}


def _enumerate(task: Task, checked, disc, names, start, bounds, client, say, logs):
    """Fit every candidate of the discrete parameter; the one with the smallest misfit wins."""
    name, cands = disc
    say(f"fitting {len(cands)} candidates of {name} ({', '.join(map(str, cands))}) on "
        f"{len(client.nthreads())} workers")
    res = _fit_all(task, {f"{name} = {v}": (q, names, start, bounds) for v, q in zip(cands, checked)}, client, say,
                   logs)
    results = {v: res[f"{name} = {v}"] for v in cands}
    ok = {v: r for v, r in results.items() if r is not None}
    if not ok:
        raise RuntimeError(f"every candidate of {name} failed")
    best = min(ok, key=lambda v: ok[v]["rms_misfit"])
    return {**ok[best], "chosen": best}, [_row({name: v}, results[v], names) for v in cands]


def _scan(task: Task, p, scan, names, start, bounds, client, say, logs):
    """The profile over the scanned parameter: the others fitted with it held at each value
    (at most 10 forward runs each); returns the start of the full fit and the profile."""
    name, values = scan
    rest = [n for n in names if n != name]
    say(f"scanning {name} over {', '.join(f'{v:.4g}' for v in values)} (fitting {', '.join(rest)} at each)")
    jobs = {f"{name} = {v:.6g}": (with_parameters(task.scene, p, {name: v}), rest, {n: start[n] for n in rest},
                                  {n: bounds[n] for n in rest}) for v in values}
    res = _fit_all(task, jobs, client, say, logs, min(task.max_nfev, 10))
    profile = [_row({name: v}, res[label], rest) for v, label in zip(values, jobs)]
    ok = [row for row in profile if row["rms_misfit"] is not None]
    if not ok:
        raise RuntimeError(f"every fit of the {name} scan failed")
    best = min(ok, key=lambda row: row["rms_misfit"])
    return {**start, **{n: best[n] for n in rest}, name: best[name]}, profile


SAME_MINIMUM = 1e-3  # two fits end in one minimum when every ln θ agrees to this (or to 2 standard errors)


def distinct_minima(fits: list[dict], names: list[str]) -> list[dict]:
    """The distinct local minima of ``fits`` (fit records, best first): a converged fit
    (optimizer status > 0; one cut off by ``--max-runs`` is no minimum) joins the first
    minimum whose end point agrees in every ln θ to :data:`SAME_MINIMUM` or to two of that
    minimum's relative standard errors (an infinite one counts as 0), else makes a new one.
    Each: its misfit, values, relative standard errors and how many starts reached it."""
    minima, ends = [], []
    for r in fits:
        if not r["optimizer_status"] > 0:
            continue
        u = np.log(np.abs([r["parameters"][n]["value"] for n in names]))
        for m, end in zip(minima, ends):
            rel = np.asarray(m["relative_standard_errors"], float)
            if np.all(np.abs(u - end) <= np.maximum(SAME_MINIMUM, 2.0 * np.where(np.isfinite(rel), rel, 0.0))):
                m["starts"] += 1
                break
        else:
            ends.append(u)
            minima.append({"rms_misfit": r["rms_misfit"], "starts": 1, **{n: r["parameters"][n]["value"] for n in names},
                           "relative_standard_errors": [r["parameters"][n]["standard_error"] /
                                                        abs(r["parameters"][n]["value"]) for n in names]})
    return minima


def _multistart(task: Task, p, drawn: list[dict], names, bounds, client, say, logs):
    """Fit from every drawn start on Dask; the best fit, and every distinct local minimum
    (the converged fits grouped by their end points, best first) with its misfit and how
    many starts reached it.  A start whose fit fails, or is cut off by ``--max-runs``, is
    recorded, not fatal, and makes no minimum."""
    say(f"fitting from {len(drawn)} starts (Latin hypercube in the bounds) on {len(client.nthreads())} workers")
    jobs = {f"start {k + 1}": (p, names, st, bounds) for k, st in enumerate(drawn)}
    res = _fit_all(task, jobs, client, say, logs)
    runs = [{"start": k + 1, **{f"start_{n}": st[n] for n in names}, "failed": res[label] is None,
             "converged": res[label] is not None and res[label]["optimizer_status"] > 0,
             **_row({}, res[label], names)} for k, (label, st) in enumerate(zip(jobs, drawn))]
    ok = sorted((r for r in res.values() if r is not None), key=lambda r: r["rms_misfit"])
    if not ok:
        raise RuntimeError(f"the fit failed from every one of the {len(drawn)} starts")
    minima = distinct_minima(ok, names)
    converged = sum(m["starts"] for m in minima)
    say(f"{len(minima)} distinct minima from {converged} converged fits ({len(ok) - converged} cut off by --max-runs, "
        f"{len(drawn) - len(ok)} failed); the best fit: rms misfit {ok[0]['rms_misfit']:.4e}")
    return ok[0], {"count": len(drawn), "failed": len(drawn) - len(ok), "minima": minima, "runs": runs}


def _profile(task: Task, p, name, names, best: dict, record: dict, bounds, client, say, logs, n: int = 9):
    """The profile of one fitted parameter: the misfit at n values around its optimum (over
    ±max(3 standard errors, 5 %) in ln θ, at most ±1, log-spaced, inside the bounds), the
    others fitted at each."""
    v = best[name]
    rel = record["parameters"][name]["standard_error"] / abs(v)
    half = min(max(3.0 * rel, 0.05), 1.0) if math.isfinite(rel) else 0.05  # at most a factor e either way
    lo, hi = sorted(abs(b) for b in bounds[name])
    values = [math.copysign(x, v) for x in np.geomspace(max(abs(v) * math.exp(-half), lo * (1 + 1e-6)),
                                                        min(abs(v) * math.exp(half), hi * (1 - 1e-6)), n)]
    rest = [m for m in names if m != name]
    say(f"profile of {name} over {values[0]:.4g} … {values[-1]:.4g} ({n} values, fitting "
        f"{', '.join(rest) or 'nothing else'} at each)")
    jobs = {f"{name} = {x:.6g}": (with_parameters(task.scene, p, {**best, name: x}), rest,
                                  {m: best[m] for m in rest}, {m: bounds[m] for m in rest}) for x in values}
    res = _fit_all(task, jobs, client, say, logs, min(task.max_nfev, 10))
    return [_row({name: x}, res[label], rest) for x, label in zip(values, jobs)]


def _reference_parameters(data: Path, names: list[str], scene) -> dict | None:
    """The true parameters of synthetic data: those of the run whose ``summary.json`` sits
    beside the data file (None when there is none)."""
    import json

    try:
        s = json.loads((data.parent / "summary.json").read_text())
        prm = s["parameters"]
        return {n: scene.parameter_value(prm, n) if n in scene.FIT_PARAMETERS else prm[n] for n in names}
    except (OSError, ValueError, KeyError, TypeError):
        return None


UNITS = {"m": "m", "Pa": "Pa", "N": "N", "m3": "m³", "m2": "m²", "s": "s"}


def _label(column: str) -> str:
    """A column's name for an axis: ``pole_height_m`` → "pole height [m]"."""
    stem, _, unit = column.rpartition("_")
    return f"{stem.replace('_', ' ')} [{UNITS[unit]}]" if stem and unit in UNITS else column.replace("_", " ")


def plot_fit(path: Path, meas: Measurement, fitted: np.ndarray, record: dict) -> None:
    """Measured (points) against fitted (lines) readings over the abscissa, one panel per
    distinct column (mirror images of one sensor read alike and share a panel)."""
    from .plots import plot_panels

    panels, seen = [], []
    x = meas.abscissa / 1e3 if meas.abscissa_name == "pressure_Pa" else meas.abscissa
    for k, col in enumerate(meas.columns):
        if any(np.allclose(fitted[:, k], fitted[:, j], rtol=1e-9, atol=1e-12) for j in seen):
            continue
        seen.append(k)
        panels.append({"title": col.replace("_strain", "").replace("sensor_", "sensor ") if col.endswith("_strain")
                       else _label(col),
                       "curves": [{"x": x, "y": meas.values[:, k], "label": "measured", "color": "k",
                                   "linestyle": "none", "marker": "."},
                                  {"x": x, "y": fitted[:, k], "label": "fitted", "color": "C3"}]})
    values = ", ".join(f"{n} {v['value']:.4g} ± {v['standard_error']:.2g}" for n, v in record["parameters"].items())
    xlabel = "pressure [kPa]" if meas.abscissa_name == "pressure_Pa" else _label(meas.abscissa_name)
    ylabel = "strain [-]" if all(c.endswith("_strain") for c in meas.columns) else "reading (the panel's unit)"
    plot_panels(path, panels, xlabel, ylabel, f"Identified: {values}")


def plot_profile(path: Path, name: str, profile: list[dict], record: dict) -> None:
    """The misfit along one parameter's profile, the optimum marked."""
    from .plots import plot_curves

    ok = [row for row in profile if row["rms_misfit"] is not None]
    best = record["parameters"][name]["value"]
    plot_curves(path, f"{name} (SI unit)", "rms of the scaled residuals [-]",
                [{"x": [r[name] for r in ok], "y": [r["rms_misfit"] for r in ok], "label": "profile (others refitted)",
                  "color": "C0"},
                 {"x": [best], "y": [record["rms_misfit"]], "label": "the fit", "style": "points", "color": "C3"}],
                f"Profile of {name}")
