"""Bubble-inflation test of seed 002: a clamped circular neo-Hookean sheet inflated past its
pressure maximum under volume control, against the axisymmetric ODE reference.

Defaults from seed 002: radius 0.075 m (D = 15 cm), sheet 1.57 mm, C10 = 115590 Pa and
105010 Pa (the two ABS fits; one curve each).  The quarter disk uses two symmetry planes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from tqdm import tqdm

from warpballoon import observables as obs
from warpballoon.io import ObservablesCSV, RunRecorder
from warpballoon.materials import NeoHookean
from warpballoon.plots import plot_curves, render_surface
from warpballoon.reference import ClampedDisk
from warpballoon.scene import Param, script_main
from warpballoon.setups import clamped_disk_model, dome_guess
from warpballoon.solvers.loadstep import continuation

NAME = "bubble_inflation"
DESCRIPTION = "clamped circular neo-Hookean sheet inflated past the pressure maximum (seed 002)"
PARAMETERS = [
    Param("radius", 0.075, "m", "sheet radius (clamped rim)"),
    Param("thickness", 1.57e-3, "m", "sheet thickness H"),
    Param("c10", (115590.0, 105010.0), "Pa", "neo-Hookean C10, one curve per value"),
    Param("n_rings", 16, "-", "mesh resolution: rings of elements from centre to rim"),
    Param("control", "volume", "-", "volume (passes the maximum) or pressure"),
    Param("max_volume", 2.5, "hemisphere volumes", "final volume (volume control), in units of 2/3 pi a^3"),
    Param("max_pressure", 8000.0, "Pa", "final pressure (pressure control only)"),
    Param("steps", 20, "-", "number of load steps"),
    Param("solver", "newton", "-", "newton or fire"),
    Param("tol", 0.0, "-", "residual tolerance relative to the pressure-force scale (0: solver default)"),
    Param("vtu", True, "-", "write the VTU time series"),
]


def check(p: dict) -> None:
    for key in ("radius", "thickness", "max_volume", "max_pressure"):
        if p[key] <= 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    if not p["c10"] or min(p["c10"]) <= 0:
        raise ValueError(f"c10 must be positive, got {p['c10']}")
    if p["steps"] < 1 or p["n_rings"] < 2:
        raise ValueError("steps must be >= 1 and n_rings >= 2")
    if p["control"] not in ("volume", "pressure"):
        raise ValueError(f"control must be 'volume' or 'pressure', got {p['control']!r}")


class ReferenceCurve:
    """The ODE reference on a grid of pole stretches, splined for look-ups."""

    def __init__(self, material, radius, thickness, n: int = 36):
        disk = ClampedDisk(material, radius, thickness)
        self.top = disk.pressure_maximum()
        lam = np.concatenate([1.0 + np.geomspace(1e-3, self.top.pole_stretch - 1.0, n // 2)[:-1],
                              np.linspace(self.top.pole_stretch, 4.5, n // 2)])
        sols = disk.curve(lam)
        self.lam = lam
        self.p = np.array([s.pressure for s in sols])
        self.h = np.array([s.pole_height for s in sols])
        self.v = np.array([s.volume for s in sols])
        self._p, self._h = CubicSpline(lam, self.p), CubicSpline(lam, self.h)

    def dense(self, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """(pole height, pressure) on a fine grid for plotting."""
        lam = np.linspace(self.lam[0], self.lam[-1], n)
        return self._h(lam), self._p(lam)

    def height_at_pressure(self, p: float) -> float:
        """Pole height on the rising branch at pressure p (p below the maximum)."""
        lam = brentq(lambda s: self._p(s) - p, 1.0, self.top.pole_stretch)
        return float(self._h(lam))

    def pressure_at_height(self, h: float) -> float | None:
        """Pressure at pole height h, None beyond the tabulated curve."""
        if not self.h[0] <= h <= self.h[-1]:
            return None
        lam = brentq(lambda s: self._h(s) - h, 1.0, self.lam[-1])
        return float(self._p(lam))


def inflate(p: dict, c10: float, csv_writer, out: Path, progress: bool, case: str):
    material = NeoHookean(c10)
    model = clamped_disk_model(p["radius"], p["thickness"], material, p["n_rings"])
    recorder = RunRecorder(csv_writer, model, out / case if p["vtu"] else None)
    v_hemi = 2.0 / 3.0 * np.pi * p["radius"] ** 3 / 4.0  # quarter model
    if p["control"] == "volume":
        loads = np.linspace(0, p["max_volume"] * v_hemi, p["steps"] + 1)[1:]
        guess_volume = loads[0]
    else:
        loads = np.linspace(0, p["max_pressure"], p["steps"] + 1)[1:]
        guess_volume = 0.02 * v_hemi
    state = model.initial_state()
    rows = []

    def row_of(k, st):
        return {"case": case, "step": k, "pressure_Pa": st.pressure, "volume_m3": 4.0 * st.volume,
                "pole_height_m": obs.pole_height(model, st),
                "stretch": float(np.max(obs.stretches(model, st)[:, 0])),
                "max_principal_strain": obs.max_principal_strain(model, st),
                "iterations": st.iterations, "residual": st.residual}

    first = row_of(0, state)
    recorder.step(first, state)
    rows.append(first)
    state.x = dome_guess(model, guess_volume)
    bar = tqdm(total=len(loads), desc=f"{NAME} {case}", disable=not progress, leave=False)

    def on_step(k, st):
        row = row_of(k + 1, st)
        recorder.step(row, st)
        rows.append(row)
        bar.update(1)

    try:
        final = continuation(model, state, p["control"], loads, solver=p["solver"],
                             tol=p["tol"] or None, on_step=on_step)[-1]
    finally:
        bar.close()
    return model, final, rows


def compare(rows: list[dict], ref: ReferenceCurve) -> dict:
    p = np.array([r["pressure_Pa"] for r in rows])
    h = np.array([r["pole_height_m"] for r in rows])
    k = int(np.argmax(p))
    rising = [i for i in range(1, k + 1) if p[i] <= 0.95 * ref.top.pressure]
    h_err = [abs(h[i] / ref.height_at_pressure(p[i]) - 1.0) for i in rising]
    p_ref = [ref.pressure_at_height(v) for v in h[1:]]
    p_err = [abs(a / b - 1.0) for a, b in zip(p[1:], p_ref) if b is not None]
    return {"reference_max_pressure_Pa": ref.top.pressure, "reference_pole_height_at_max_m": ref.top.pole_height,
            "max_pressure_Pa": float(p[k]), "max_pressure_error": float(p[k] / ref.top.pressure - 1.0),
            "pole_height_max_error_below_095pmax": float(max(h_err)) if h_err else None,
            "points_below_095pmax": len(rising),
            "pressure_max_error_at_same_pole_height": float(max(p_err)) if p_err else None,
            "passed_maximum": bool(k < len(p) - 1)}


def run(p: dict, out: Path, progress: bool = True) -> dict:
    t0 = time.perf_counter()
    cases, report, curves = {}, [], []
    csv_writer = ObservablesCSV(out / "observables.csv")
    for c10 in p["c10"]:
        case = f"c10_{c10:g}"
        ref = ReferenceCurve(NeoHookean(c10), p["radius"], p["thickness"])
        t_sim = time.perf_counter()
        try:
            model, final, rows = inflate(p, c10, csv_writer, out, progress, case)
        finally:
            if c10 == p["c10"][-1]:
                csv_writer.close()
        t_sim = time.perf_counter() - t_sim
        cmp_ = compare(rows, ref)
        cmp_.update(simulation_wall_time_s=t_sim, iterations=int(sum(r["iterations"] for r in rows)),
                    triangles=model.mesh.n_triangles * 4)
        cases[case] = cmp_
        report.append(f"{case}: p_max {cmp_['max_pressure_Pa']:.1f} Pa (reference {ref.top.pressure:.1f} Pa, "
                      f"error {100 * cmp_['max_pressure_error']:+.2f} %), pole height error below 0.95 p_max "
                      f"{100 * (cmp_['pole_height_max_error_below_095pmax'] or 0):.2f} %, {t_sim:.1f} s")
        h_ref, p_ref = ref.dense()
        curves.append({"x": h_ref, "y": p_ref, "label": f"ODE reference, C10 = {c10:g} Pa"})
        curves.append({"x": [r["pole_height_m"] for r in rows], "y": [r["pressure_Pa"] for r in rows],
                       "label": f"warpballoon, C10 = {c10:g} Pa", "style": "points"})
        if len(cases) == 1:
            lam = obs.stretches(model, final)
            render_surface(out / "final_shape.png", final.x, model.mesh.triangles, lam[:, 0],
                           "stretch_1", mirror=(True, True, False))
    plot_curves(out / "pressure_vs_pole_height.png", "pole height [m]", "pressure [Pa]", curves,
                "Clamped disk inflation: simulation vs ODE reference")
    return {"cases": cases, "report": report, "total_wall_time_s": time.perf_counter() - t0}


if __name__ == "__main__":
    raise SystemExit(script_main(__import__(__name__)))
