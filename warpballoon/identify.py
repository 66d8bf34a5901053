"""Reverse identification: scene parameters from a balloon's sensor readings (seed 001's
"reverse identification of the tissue shape and stiffness based on predefined sensor
layouts").  SI units; strains are dimensionless.

The measured ``sensors.csv`` (as a scene writes it: ``pressure_Pa``, the perimeter strain,
the arc sensors' strains and contact flags per load step) fixes the pressure schedule.
A scene that supports identification provides ``FIT_PARAMETERS`` (name → physical range),
``parameter_value(p, name)``, ``sensor_columns(p)``, ``check_identification(p)`` and ``simulate_sensors(p, pressures,
fit)`` (strains and their exact path derivatives, :mod:`warpballoon.sensitivity`).  The
fit minimises ½‖s(θ) − s_meas‖² over the strain readings of every loaded step (the contact
flags are reported, not fitted: they are not differentiable) by the trust-region
reflective Gauss–Newton / Levenberg–Marquardt method of ``scipy.optimize.least_squares``
with bounds, in the logarithms of the parameters over their starting values.  Standard errors come from
the Gauss–Newton covariance s²(JᵀJ)⁻¹ at the optimum, with the noise level s² = SSR/(N − k)
estimated from the residuals.  Discrete parameters (``wrinkles``) are enumerated: every
candidate is fitted, on Dask like a sweep, and the smallest misfit wins.

The misfit need not have one minimum: the lumen's wrinkle amplitude and the tissue's
stiffnesses trade off (a deeper fold in a stiffer matrix with softer fibres), and from
twice the true amplitude a local method stalls in a second valley.  ``--scan
name=low:high:n`` profiles one parameter first: at n geometrically spaced values the
others are fitted with it held (on Dask), and the full fit starts from the best.
"""

from __future__ import annotations

import contextlib
import csv
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .protocol import identifies
from .scene import BadInput


@dataclass(frozen=True)
class Measurement:
    """Sensor readings per load step: pressures (S,) Pa, strains (S, m), contacts (S, c)."""

    pressures: np.ndarray
    strains: np.ndarray
    contacts: np.ndarray
    strain_columns: tuple
    contact_columns: tuple

    @property
    def loaded(self) -> np.ndarray:
        """The rows with a pressure above 0 (the 0 Pa reference reads 0 by definition)."""
        return self.pressures > 0


CONTACT_PRESSURE = "_contact_pressure_Pa"  # the ending of a sensor's contact-pressure column


def read_sensors(path, strain_columns, contact_columns) -> Measurement:
    """Read and check a ``sensors.csv``: exactly the columns ``step`` (optional),
    ``pressure_Pa``, ``strain_columns`` and ``contact_columns`` (the sensors' contact
    pressures, ``*_contact_pressure_Pa``, which a scene writes beside them, are allowed and
    not read: the fit does not use them); numbers only, no NaN or inf, pressures ≥ 0 and
    strictly increasing, contact flags 0 or 1.  Raises BadInput."""
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"--sensors {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    if not rows or not rows[0]:
        raise BadInput(f"--sensors {path} is empty")
    header = [h.strip() for h in rows[0]]
    expected = ["pressure_Pa", *strain_columns, *contact_columns]
    missing = [c for c in expected if c not in header]
    extra = [c for c in header if c not in expected and c != "step" and not c.endswith(CONTACT_PRESSURE)]
    if missing or extra or len(set(header)) != len(header):
        parts = [f"missing {', '.join(missing)}" if missing else "", f"unexpected {', '.join(extra)}" if extra else "",
                 "repeated column names" if len(set(header)) != len(header) else ""]
        raise BadInput(f"--sensors {path}: {'; '.join(p for p in parts if p)}. The scene's sensors (sensor_angles) "
                       f"read the columns [step,] {', '.join(expected)}")
    body = rows[1:]
    if len(body) < 2:
        raise BadInput(f"--sensors {path} has {len(body)} data rows; at least 2 are needed")
    table = np.empty((len(body), len(header)))
    for i, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise BadInput(f"--sensors {path}, line {i}: {len(r)} values for {len(header)} columns")
        for j, v in enumerate(r):
            try:
                table[i - 2, j] = float(v)
            except ValueError:
                raise BadInput(f"--sensors {path}, line {i}, column {header[j]}: {v!r} is not a number") from None
    bad = ~np.isfinite(table)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise BadInput(f"--sensors {path}: {int(bad.sum())} NaN or infinite values, the first at line {i + 2}, "
                       f"column {header[j]}")
    col = {h: table[:, k] for k, h in enumerate(header)}
    p = col["pressure_Pa"]
    if np.any(p < 0) or np.any(np.diff(p) <= 0):
        k = int(np.flatnonzero((np.diff(p) <= 0))[0]) + 1 if np.any(np.diff(p) <= 0) else int(np.argmin(p))
        raise BadInput(f"--sensors {path}: pressure_Pa must be >= 0 and strictly increasing (one row per load step); "
                       f"line {k + 2} reads {p[k]:g} Pa after {p[k - 1] if k else float('nan'):g} Pa")
    if not np.any(p > 0):
        raise BadInput(f"--sensors {path}: no row with a pressure above 0 Pa")
    contacts = np.column_stack([col[c] for c in contact_columns]) if contact_columns else np.zeros((len(p), 0))
    if np.any((contacts != 0) & (contacts != 1)):
        raise BadInput(f"--sensors {path}: contact columns must be 0 or 1")
    return Measurement(p, np.column_stack([col[c] for c in strain_columns]), contacts, tuple(strain_columns),
                       tuple(contact_columns))


def add_noise(meas: Measurement, sigma: float, seed: int) -> Measurement:
    """The readings with seeded Gaussian noise of standard deviation ``sigma`` (strain) on
    every strain of the loaded steps (synthetic studies)."""
    rng = np.random.default_rng(seed)
    noisy = meas.strains.copy()
    noisy[meas.loaded] += sigma * rng.standard_normal(noisy[meas.loaded].shape)
    return replace(meas, strains=noisy)


def parse_fit(text: str, scene) -> list[str]:
    """The ``--fit`` names, each a continuous parameter of ``scene`` (BadInput otherwise)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not identifies(scene):
        raise BadInput(f"scene {scene.NAME} does not support identification (it has no sensor sensitivities)")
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
        progress: Callable[[str], None] | None = print, max_nfev: int = 40) -> dict:
    """Least-squares fit of the strain readings.  ``simulate(values) -> (strains (S, m),
    jacobian (S, m, k))`` at the parameter values (dict).  Returns the result record (see
    the module notes) with the fitted strains (S, m) under ``fitted_strains``; a forward
    run that fails at a trial point makes that point's misfit huge, so the trust region
    shrinks away from it."""
    # the unknowns are u = ln(θ/θ₀): the positive parameters span decades, and a factor of
    # two off is the same distance whichever way and whatever the unit
    theta0 = np.array([start[n] for n in names], float)
    with np.errstate(divide="ignore"):
        lo = np.log(np.array([bounds[n][0] for n in names]) / theta0)
        hi = np.log(np.array([bounds[n][1] for n in names]) / theta0)
    to_theta = lambda u: theta0 * np.exp(u)  # noqa: E731
    rows = meas.loaded
    n_res = int(rows.sum()) * meas.strains.shape[1]
    cache: dict = {}
    log = {"forward_runs": 0, "forward_s": 0.0, "iterations": 0, "failed_runs": 0, "history": []}

    def evaluate(u):
        key = tuple(np.round(u, 15))
        if key not in cache:
            values = dict(zip(names, to_theta(u)))
            t = time.perf_counter()
            try:
                s, jac = simulate(values)
                r = (s[rows] - meas.strains[rows]).ravel()
                j = (jac[rows] * to_theta(u)).reshape(len(r), len(names))
            except (RuntimeError, ValueError) as exc:  # StepFailed, no equilibrium at a trial point
                log["failed_runs"] += 1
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
    res = least_squares(residual, np.zeros(len(names)), jac=jacobian, bounds=(lo, hi), method="trf",
                        x_scale=1.0, max_nfev=max_nfev, callback=callback, xtol=1e-8, ftol=1e-8, gtol=1e-8)
    r, j = evaluate(res.x)
    if r is None:
        raise RuntimeError("the forward run failed at the final parameters")
    fitted = np.zeros_like(meas.strains)  # the unloaded rows read the reference, 0
    fitted[rows] = r.reshape(-1, meas.strains.shape[1]) + meas.strains[rows]
    n, k = len(r), len(names)
    ssr = float(r @ r)
    s2 = ssr / max(1, n - k)
    values = to_theta(res.x)
    try:
        cov_u = s2 * np.linalg.inv(j.T @ j)  # of ln θ: the standard error of θ is θ·σ(ln θ) to first order
        se = np.sqrt(np.maximum(np.diag(cov_u), 0.0)) * values
        corr = cov_u / np.sqrt(np.outer(np.diag(cov_u), np.diag(cov_u)))
    except np.linalg.LinAlgError:
        se, corr = np.full(k, np.inf), np.full((k, k), np.nan)
    return {"parameters": {nm: {"value": float(v), "standard_error": float(e), "start": float(start[nm]),
                                "bounds": list(bounds[nm])} for nm, v, e in zip(names, values, se)},
            "correlation": np.asarray(corr).tolist(), "noise_level": math.sqrt(s2), "rms_misfit": math.sqrt(ssr / n),
            "readings": n, "iterations": log["iterations"], "forward_runs": log["forward_runs"],
            "jacobian_evaluations": int(res.njev or 0), "failed_forward_runs": log["failed_runs"],
            "forward_time_s": log["forward_s"], "wall_time_s": time.perf_counter() - t0,
            "optimizer_status": int(res.status), "optimizer_message": res.message, "history": log["history"],
            "fitted_strains": fitted}


def _fmt(values: dict) -> str:
    return ", ".join(f"{k} {v:.6g}" for k, v in values.items())


def _candidate(scene_name: str, p: dict, meas: Measurement, names: list[str], start: dict, bounds: dict,
               max_nfev: int = 40) -> dict:
    """One candidate's fit, on a Dask worker: its result (a candidate whose fit fails as
    {"error": ...}) with its progress lines under ``log``, for the client to write (the
    worker's disk need not be the client's)."""
    from .scenes import load_scene
    from .scene import quiet_start

    quiet_start(False)
    scene = load_scene(scene_name)
    lines = []
    try:
        result = fit(_simulator(scene, p, meas, names), meas, names, start, bounds, progress=lines.append,
                     max_nfev=max_nfev)
    except (RuntimeError, ValueError) as exc:
        result = {"error": f"{type(exc).__name__}: {exc}"}
    return {**result, "log": "".join(line + "\n" for line in lines)}


def parse_scan(spec: str | None, names: list[str], bounds: dict) -> tuple[str, list[float]] | None:
    """``--scan name=low:high:n``: n values of a fitted parameter, geometrically spaced."""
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
    if not (0 < lo < hi and n >= 2 and blo < lo and hi < bhi):
        raise BadInput(f"--scan {spec!r}: need 0 < LOW < HIGH inside the bounds ({blo:g}, {bhi:g}) and N >= 2")
    return name, list(np.geomspace(lo, hi, n))


def _simulator(scene, p: dict, meas: Measurement, names: list[str]):
    def simulate(values):
        r = scene.simulate_sensors({**p, **values}, meas.pressures, names)
        return r["strains"], r["jacobian"]
    return simulate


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


def identify(scene, sensors: str, fit_text: str, sets: list[str], out, bounds: list[str] | None = None,
             enumerate_spec: str | None = None, noise: float = 0.0, seed: int = 0, workers: int = 2,
             scheduler: str | None = None, overwrite: bool = False, progress: bool = True,
             max_nfev: int = 40, scan_spec: str | None = None, scheduler_file=None,
             allow_large: bool = False) -> dict:
    """``warpballoon identify``: check everything, then fit (see the module notes) and write
    ``out/identified.json``, ``out/fit.png``, ``out/fitted_sensors.csv``, ``out/progress.log``
    and the scene's lumped estimates of the same data.  The scene's ``max_pressure`` is the
    last pressure of the sensors file (the contact penalty is set by it).  Raises BadInput
    before any run for bad input (``allow_large`` lets a forward run past the size check).
    A fit cut off by ``max_nfev`` forward runs still writes its best point, with
    ``converged`` false and the status ``not_converged``."""
    from .io import versions, write_json, write_table
    from .rundir import SUMMARY_FORMAT, list_files, open_folder, run_record, write_summary
    from .scene import check_parameters, resolve
    from .sweep import cluster_address, dask_client

    names = parse_fit(fit_text, scene)
    # only --scan and --enumerate use workers: a plain fit runs here, whatever --workers says
    address = cluster_address(workers if scan_spec or enumerate_spec else None, scheduler, scheduler_file)
    disc = parse_enumerate(enumerate_spec, scene, sets)
    if not (math.isfinite(noise) and noise >= 0):
        raise BadInput(f"--noise must be a strain >= 0, got {noise}")
    p0 = resolve(scene.PARAMETERS, sets)
    strain_cols, contact_cols = scene.sensor_columns(p0)
    meas = read_sensors(sensors, strain_cols, contact_cols)
    if "max_pressure" in p0 and any(s.partition("=")[0].strip() == "max_pressure" for s in sets) \
            and p0["max_pressure"] != meas.pressures[-1]:
        raise BadInput(f"--set max_pressure={p0['max_pressure']:g} differs from the sensors file's last pressure "
                       f"{meas.pressures[-1]:g} Pa, which is the model's max_pressure (it sets the contact penalty): "
                       f"leave it out")
    sets = list(sets) + [f"max_pressure={float(meas.pressures[-1])!r}"]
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
    start = {n: scene.parameter_value(p, n) for n in names}
    bnds = parse_bounds(bounds or [], names, start, {n: scene.FIT_PARAMETERS[n](p) for n in names})
    for q in checked[1:]:
        parse_bounds(bounds or [], names, start, {n: scene.FIT_PARAMETERS[n](q) for n in names})
    scan = parse_scan(scan_spec, names, bnds)
    if scan and disc:
        raise BadInput("--scan and --enumerate together would fit every scan value of every candidate: use one")
    if noise > 0:
        meas = add_noise(meas, noise, seed)
    out = Path(out)
    with contextlib.ExitStack() as stack:
        # connected before the folder is touched: an unreachable scheduler leaves nothing behind
        client = stack.enter_context(dask_client(workers, address)) if scan or disc else None
        kept = open_folder(out, overwrite)
        summary = {"format": SUMMARY_FORMAT, "scene": scene.NAME, "command": "identify", "parameters": p,
                   "sensors": str(sensors), "fit": names, "noise_added": noise, "seed": seed, "versions": versions(),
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
            profile = None
            if scan:
                start, profile = _scan(scene, p, scan, meas, names, start, bnds, client, say, max_nfev, out / "scan")
                stack.close()  # the full fit runs here, the workers' part is done
            if disc is None:
                result = fit(_simulator(scene, p, meas, names), meas, names, start, bnds, progress=say,
                             max_nfev=max_nfev)
                table = None
            else:
                result, table = _enumerate(scene, checked, disc, meas, names, start, bnds, client, say, max_nfev,
                                           out / "candidates")
            record = {k: v for k, v in result.items() if k != "fitted_strains"}
            # least_squares' status 0: stopped by max_nfev, not by a tolerance
            record.update(converged=result["optimizer_status"] > 0, scene=scene.NAME, sensors=str(sensors),
                          noise_added=noise, seed=seed, total_wall_time_s=time.perf_counter() - t0)
            total = record["forward_runs"]
            if profile is not None:
                record["scan"] = {"parameter": scan[0], "profile": profile}
                total += sum(row["forward_runs"] or 0 for row in profile)
            if table is not None:
                record["enumerated"] = {"parameter": disc[0], "candidates": table,
                                        "chosen": result["chosen"]}
                total = sum(row["forward_runs"] or 0 for row in table)
            record["total_forward_runs"] = total
            reference = _reference_parameters(Path(sensors), names + ([disc[0]] if disc else []), scene)
            if reference:
                record["reference_parameters"] = reference
            lumped = getattr(scene, "lumped_identification", None)
            if lumped is not None:
                # at the identified parameters: the balloon's radius follows the lumen, which they set
                fitted = {n: v["value"] for n, v in record["parameters"].items()}
                record["lumped_estimates"] = lumped({**p, **fitted, **({disc[0]: result["chosen"]} if disc else {})},
                                                    meas, Path(sensors), out, record)
            write_json(out / "identified.json", record)
            write_table(out / "fitted_sensors.csv", {"pressure_Pa": meas.pressures,
                                                     **{c: result["fitted_strains"][:, k]
                                                        for k, c in enumerate(meas.strain_columns)}})
            plot_fit(out / "fit.png", meas, result["fitted_strains"], record)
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


def _fit_all(scene, jobs: dict, meas, client, say, max_nfev: int = 40, logs: Path | None = None) -> dict:
    """Fit every job {label: (parameters, names, start, bounds)} on Dask, each with its
    progress in ``logs/<label>.log``; {label: result or None}."""
    from dask.distributed import as_completed

    results = {}
    if logs is not None:
        logs.mkdir(exist_ok=True)
    futures = {client.submit(_candidate, scene.NAME, q, meas, nm, st, bd, max_nfev, pure=False): label
               for label, (q, nm, st, bd) in jobs.items()}
    for fut in as_completed(futures):
        label = futures[fut]
        try:
            r = fut.result()
        except Exception as exc:  # a worker that died: that candidate is out of the running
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


def _enumerate(scene, checked, disc, meas, names, start, bounds, client, say, max_nfev, logs):
    """Fit every candidate of the discrete parameter; the one with the smallest misfit wins."""
    name, cands = disc
    say(f"fitting {len(cands)} candidates of {name} ({', '.join(map(str, cands))}) on "
        f"{len(client.nthreads())} workers")
    res = _fit_all(scene, {f"{name} = {v}": (q, names, start, bounds) for v, q in zip(cands, checked)}, meas,
                   client, say, max_nfev, logs)
    results = {v: res[f"{name} = {v}"] for v in cands}
    ok = {v: r for v, r in results.items() if r is not None}
    if not ok:
        raise RuntimeError(f"every candidate of {name} failed")
    best = min(ok, key=lambda v: ok[v]["rms_misfit"])
    table = [{name: v, "rms_misfit": None if results[v] is None else results[v]["rms_misfit"],
              "forward_runs": None if results[v] is None else results[v]["forward_runs"],
              **({} if results[v] is None else {n: results[v]["parameters"][n]["value"] for n in names})}
             for v in cands]
    return {**ok[best], "chosen": best}, table


def _scan(scene, p, scan, meas, names, start, bounds, client, say, max_nfev, logs):
    """The profile over the scanned parameter: the others fitted with it held at each value
    (at most 10 forward runs each); returns the start of the full fit and the profile."""
    name, values = scan
    rest = [n for n in names if n != name]
    say(f"scanning {name} over {', '.join(f'{v:.4g}' for v in values)} (fitting {', '.join(rest)} at each)")
    jobs = {f"{name} = {v:.6g}": ({**p, name: v}, rest, {n: start[n] for n in rest}, {n: bounds[n] for n in rest})
            for v in values}
    res = _fit_all(scene, jobs, meas, client, say, min(max_nfev, 10), logs)
    found = [res[label] for label in jobs]
    profile = [{name: v, "rms_misfit": None if r is None else r["rms_misfit"],
                "forward_runs": None if r is None else r["forward_runs"],
                **({} if r is None else {n: r["parameters"][n]["value"] for n in rest})}
               for v, r in zip(values, found)]
    ok = [row for row in profile if row["rms_misfit"] is not None]
    if not ok:
        raise RuntimeError(f"every fit of the {name} scan failed")
    best = min(ok, key=lambda row: row["rms_misfit"])
    return {n: best[n] for n in names}, profile


def _reference_parameters(sensors: Path, names: list[str], scene) -> dict | None:
    """The true parameters of synthetic data: those of the run whose ``summary.json`` sits
    beside the sensors file (None when there is none)."""
    import json

    try:
        s = json.loads((sensors.parent / "summary.json").read_text())
        prm = s["parameters"]
        return {n: scene.parameter_value(prm, n) if n in scene.FIT_PARAMETERS else prm[n] for n in names}
    except (OSError, ValueError, KeyError, TypeError):
        return None


def plot_fit(path: Path, meas: Measurement, fitted: np.ndarray, record: dict) -> None:
    """Measured (points) against fitted (lines) strain readings over the pressure, one
    panel per distinct sensor (mirror images of one sensor read alike and share a panel)."""
    from .plots import plot_panels

    panels, seen = [], []
    for k, col in enumerate(meas.strain_columns):
        if any(np.allclose(fitted[:, k], fitted[:, j], rtol=1e-9, atol=1e-12) for j in seen):
            continue
        seen.append(k)
        pk = meas.pressures / 1e3
        panels.append({"title": col.replace("_strain", "").replace("sensor_", "sensor "),
                       "curves": [{"x": pk, "y": meas.strains[:, k], "label": "measured", "color": "k",
                                   "linestyle": "none", "marker": "."},
                                  {"x": pk, "y": fitted[:, k], "label": "fitted", "color": "C3"}]})
    values = ", ".join(f"{n} {v['value']:.4g} ± {v['standard_error']:.2g}" for n, v in record["parameters"].items())
    plot_panels(path, panels, "pressure [kPa]", "strain [-]", f"Identified: {values}")
