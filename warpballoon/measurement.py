"""Measured data for an identification: a CSV of readings against one abscissa, read and
checked against what a scene declares (:class:`warpballoon.protocol.DataColumns`).  SI units.

A file holds one row per reading: the abscissa (the catheter's pressure, the bubble's pole
height, the plates' travel: strictly increasing, >= 0), the fitted columns, optional ones,
and columns reported beside the fit (the catheter's contact flags).  A row at abscissa 0 is
the unloaded reference: it is kept for the record and not fitted.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .protocol import DataColumns
from .scene import BadInput


@dataclass(frozen=True)
class Measurement:
    """Readings per row: the abscissa (S,), the fitted columns' values (S, m) and the
    reported columns' values (S, c), each in its SI unit."""

    abscissa_name: str
    abscissa: np.ndarray
    values: np.ndarray
    columns: tuple
    reported: np.ndarray
    reported_columns: tuple

    @property
    def loaded(self) -> np.ndarray:
        """The rows with an abscissa above 0 (the reference row at 0 is not fitted)."""
        return self.abscissa > 0


def read_data(path, spec: DataColumns, flag: str = "--data") -> Measurement:
    """Read and check a data file against ``spec``: every needed column present, no column
    the scene does not know (a misspelt optional column would otherwise be dropped
    unseen), each name once; numbers in the columns it reads (the others may hold anything),
    no NaN or inf; blank lines skipped, line numbers as in the file; the abscissa >= 0 and strictly
    increasing; at least two rows and one above 0; reported ``*_contact`` flags 0 or 1; a
    ``case`` column, if any, with one value.  Raises BadInput naming the file, the line and
    the column."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:  # utf-8-sig: a spreadsheet's byte-order mark
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"{flag} {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
    if not rows or not rows[0]:
        raise BadInput(f"{flag} {path} is empty")
    header = [h.strip() for h in rows[0]]
    needed = [spec.abscissa, *spec.fitted, *spec.reported]
    known = set(needed) | set(spec.optional) | set(spec.ignored) | {"step", "case"}
    missing = [c for c in needed if c not in header]
    extra = [c or "(an empty name)" for c in header
             if c not in known and not (c and any(c.endswith(e) for e in spec.ignored_endings))]
    if missing or extra or len(set(header)) != len(header):
        parts = [f"missing {', '.join(missing)}" if missing else "", f"unexpected {', '.join(extra)}" if extra else "",
                 "repeated column names" if len(set(header)) != len(header) else ""]
        more = f" and optionally {', '.join(spec.optional)}" if spec.optional else ""
        raise BadInput(f"{flag} {path}: {'; '.join(p for p in parts if p)}. The scene reads the columns "
                       f"{', '.join(needed)}{more}")
    body = [(i, r) for i, r in enumerate(rows[1:], start=2) if any(c.strip() for c in r)]  # (file line, cells)
    if len(body) < 2:
        raise BadInput(f"{flag} {path} has {len(body)} data rows; at least 2 are needed")
    # only the columns the fit reads are numbers: the others (a scene's own outputs) may be empty
    used = [spec.abscissa, *spec.fitted, *[c for c in spec.optional if c in header], *spec.reported]
    table = np.empty((len(body), len(used)))
    first_case = None
    for k, (i, r) in enumerate(body):
        if len(r) != len(header):
            raise BadInput(f"{flag} {path}, line {i}: {len(r)} values for {len(header)} columns")
        cells = {h: c.strip() for h, c in zip(header, r)}
        for j, h in enumerate(used):
            try:
                table[k, j] = float(cells[h])
            except ValueError:
                raise BadInput(f"{flag} {path}, line {i}, column {h}: {cells[h]!r} is not a number") from None
        if "case" in cells:
            first_case = cells["case"] if first_case is None else first_case
            if cells["case"] != first_case:
                raise BadInput(f"{flag} {path}, line {i}: a second case ({cells['case']!r} after {first_case!r}); "
                               f"fit one case per file")
    lines = [i for i, _ in body]
    col = {h: table[:, k] for k, h in enumerate(used)}
    bad = ~np.isfinite(table)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise BadInput(f"{flag} {path}: {int(bad.sum())} NaN or infinite values, the first at line {lines[k]}, "
                       f"column {used[j]}")
    a = col[spec.abscissa]
    if np.any(a < 0):
        k = int(np.flatnonzero(a < 0)[0])
        raise BadInput(f"{flag} {path}: {spec.abscissa} must be >= 0; line {lines[k]} reads {a[k]:g}")
    if np.any(np.diff(a) <= 0):
        k = int(np.flatnonzero(np.diff(a) <= 0)[0]) + 1
        raise BadInput(f"{flag} {path}: {spec.abscissa} must be strictly increasing (one row per reading); "
                       f"line {lines[k]} reads {a[k]:g} after {a[k - 1]:g}")
    if not np.any(a > 0):
        raise BadInput(f"{flag} {path}: no row with {spec.abscissa} above 0")
    fitted = [*spec.fitted, *[c for c in spec.optional if c in col]]
    if not fitted:
        raise BadInput(f"{flag} {path}: no column to fit; the scene fits any of {', '.join(spec.optional)}")
    reported = np.column_stack([col[c] for c in spec.reported]) if spec.reported else np.zeros((len(a), 0))
    flags = [k for k, c in enumerate(spec.reported) if c.endswith("_contact")]
    if flags and np.any((reported[:, flags] != 0) & (reported[:, flags] != 1)):
        raise BadInput(f"{flag} {path}: contact columns must be 0 or 1")
    return Measurement(spec.abscissa, a, np.column_stack([col[c] for c in fitted]), tuple(fitted), reported,
                       tuple(spec.reported))


def add_noise(meas: Measurement, sigma: float, seed: int, kind: str = "absolute") -> Measurement:
    """The readings with seeded Gaussian noise on every fitted value of the loaded rows:
    standard deviation ``sigma`` in the column's unit (``kind`` "absolute") or ``sigma``
    times the reading ("relative"), for synthetic studies."""
    rng = np.random.default_rng(seed)
    noisy = meas.values.copy()
    e = sigma * rng.standard_normal(noisy[meas.loaded].shape)
    noisy[meas.loaded] += e * (np.abs(noisy[meas.loaded]) if kind == "relative" else 1.0)
    return replace(meas, values=noisy)


def residual_scales(meas: Measurement, spec: DataColumns, sigmas: dict) -> np.ndarray:
    """The scale each fitted column's residuals are divided by (m,): ``sigmas[name]`` where
    given, else 1 (``spec.scale`` "unit") or the column's largest magnitude on the loaded
    rows ("max")."""
    out = []
    for k, c in enumerate(meas.columns):
        if c in sigmas:
            out.append(sigmas[c])
        elif spec.scale == "max":
            m = float(np.max(np.abs(meas.values[meas.loaded, k])))
            out.append(m if m > 0 else 1.0)
        else:
            out.append(1.0)
    return np.array(out)


def parse_sigmas(specs: list[str], meas: Measurement) -> dict:
    """``--sigma NAME=VALUE``: a fitted column's noise (its unit), > 0 (BadInput otherwise)."""
    out = {}
    for s in specs:
        name, sep, v = s.partition("=")
        name = name.strip()
        if not sep or name not in meas.columns:
            raise BadInput(f"--sigma {s!r}: write NAME=VALUE for a fitted column ({', '.join(meas.columns)})")
        try:
            out[name] = float(v)
        except ValueError:
            raise BadInput(f"--sigma {s!r}: VALUE must be a number") from None
        if not (math.isfinite(out[name]) and out[name] > 0):
            raise BadInput(f"--sigma {s!r}: the noise must be positive and finite")
    return out


def curve_at(x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray, at: np.ndarray,
             rel_eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """A simulated curve read at the data's own abscissae, with its parameter derivatives.

    The simulation gives knots x (K,) (strictly increasing: the pole height or the travel
    along the run), readings y (K, m), and their derivatives along the equilibrium path,
    dx (K, k) and dy (K, m, k).  The curve between knots is the not-a-knot cubic spline
    through them (``scipy.interpolate.CubicSpline``: fourth order in the knot spacing,
    where a straight line between steps would bias a fit by the curvature times the step
    squared).  Returns y(at) (S, m) and dy(at)/dθ (S, m, k), the latter a central
    difference of the spline along the knots' motion (x + ε dx, y + ε dy): exact for the
    motion of y, in which the spline is linear, and second order in ε for that of x.
    Raises ValueError when the knots do not increase or do not cover ``at``."""
    from scipy.interpolate import CubicSpline

    if np.any(np.diff(x) <= 0):
        raise ValueError("the simulated abscissa does not increase along the run; its readings cannot be "
                         "interpolated at the data's abscissae")
    if at.min() < x[0] or at.max() > x[-1] * (1 + 1e-12):
        raise ValueError(f"the run covers {x[0]:.6g} … {x[-1]:.6g}, the data {at.min():.6g} … {at.max():.6g}")
    values = CubicSpline(x, y, axis=0)(at)
    jac = np.zeros(values.shape + (dx.shape[1],))
    span = x[-1] - x[0]
    for j in range(dx.shape[1]):
        size = max(np.max(np.abs(dx[:, j])) / span, np.max(np.abs(dy[:, :, j]) / (np.abs(y).max(0) + 1e-300)))
        if size == 0.0:
            continue
        eps = rel_eps / size
        plus = CubicSpline(x + eps * dx[:, j], y + eps * dy[:, :, j], axis=0)(at)
        minus = CubicSpline(x - eps * dx[:, j], y - eps * dy[:, :, j], axis=0)(at)
        jac[:, :, j] = (plus - minus) / (2.0 * eps)
    return values, jac
