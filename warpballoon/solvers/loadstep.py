"""Quasi-static load stepping: walk a schedule, solve each step, cut the step back on failure.

The load parameter is the pressure (Pa) under pressure control, the enclosed volume (m³)
under volume control, or the displacement of the moving colliders (m) under displacement
control, where the pressure follows from an enclosed gas (or stays at the starting
pressure).  With friction, each converged step updates the contact history (anchors,
stick/slip) and is solved again until that update changes nothing (at most ``max_lag``
passes).  A secant predictor from the last two converged steps gives each
solve its starting point.  A step that fails is split in halves, at most ``max_cutbacks``
times; the sub-steps are not recorded, only the scheduled loads are.
"""

from __future__ import annotations

from functools import partial

from typing import Callable

import numpy as np

from ..contact import initial_penetration
from ..model import Model, State
from .fire import fire_solve
from .newton import newton_solve

SOLVERS = {"newton": newton_solve, "fire": fire_solve}


class StepFailed(RuntimeError):
    """A load step that did not converge even after all cutbacks."""


CONTROLS = ("pressure", "volume", "displacement")


def _relaxed_newton(model, state, *, tol, relax_iter, **kw):
    """Newton; where it fails, relax with FIRE (robust where the tangent is near singular,
    as for a stress-free membrane meeting a wall) and polish the result with Newton."""
    new, ok = SOLVERS["newton"](model, state, tol=tol, **kw)
    if ok:
        return new, ok
    relaxed, _ = SOLVERS["fire"](model, state, tol=1e-4, max_iter=relax_iter, **kw)
    polished, ok = SOLVERS["newton"](model, relaxed, tol=tol, **kw)
    polished.iterations += new.iterations + relaxed.iterations
    return polished, ok


def _solve(solver, model, state, control, load, tol, gas, max_lag, lag_tol):
    state = state.copy()
    if model.bc.prescribed:
        model.bc.apply_prescribed(state.x, model.mesh.vertices, load)
    if control == "pressure":
        kw = {"pressure": load}
    elif control == "volume":
        kw = {"volume": load}
    else:
        model.set_load(load)
        kw = {"gas": gas} if gas is not None else {"pressure": state.pressure}
    new, iterations = state, 0
    for passes in range(1, max(1, max_lag) + 1):
        model.restore_history(new)
        new, ok = solver(model, new, tol=tol, **kw)
        iterations += new.iterations
        new.iterations = iterations
        new.extra["friction_passes"] = passes
        if not ok:
            return new, False
        if not model.contacts() or model.commit(new) <= lag_tol:
            return new, True
    new.residual = np.inf
    return new, False


def _predict(prev: list[State], load: float) -> State | None:
    if len(prev) < 2 or prev[-1].load == prev[-2].load:
        return None
    a, b = prev[-2], prev[-1]
    s = (load - b.load) / (b.load - a.load)
    guess = b.copy()
    guess.x = b.x + s * (b.x - a.x)
    guess.pressure = b.pressure + s * (b.pressure - a.pressure)
    return guess


def continuation(model: Model, state: State, control: str, loads, *, solver: str = "newton",
                 tol: float | None = None, max_cutbacks: int = 6, gas=None, max_lag: int = 8,
                 lag_tol: float = 1e-3, relax_iter: int = 0,
                 on_step: Callable[[int, State], None] | None = None) -> list[State]:
    """Solve the schedule ``loads`` from ``state``; ``on_step(k, state)`` after each step.

    ``relax_iter`` > 0 (Newton, pressure or volume control): a Newton solve that fails is
    retried from a FIRE relaxation of at most that many iterations (its iterations are
    counted).

    ``gas`` (a charged :class:`~warpballoon.loads.GasLaw`) closes displacement control;
    without it the pressure stays at ``state.pressure``.

    Raises ``ValueError`` when a pressure schedule runs past the pressure maximum (no
    equilibrium under pressure control) and :class:`StepFailed` for other failures; the
    steps already handed to ``on_step`` are kept by the caller.
    """
    if control not in CONTROLS:
        raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
    if control == "displacement" and solver != "newton":
        raise ValueError("displacement control (moving colliders, enclosed gas) needs solver='newton'")
    if gas is not None and control != "displacement":
        raise ValueError("an enclosed gas sets the pressure itself: use it with displacement control")
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)}")
    solve = SOLVERS[solver]
    if relax_iter > 0 and solver == "newton" and control != "displacement":
        solve = partial(_relaxed_newton, relax_iter=relax_iter)
    tol = tol if tol is not None else (1e-8 if solver == "newton" else 1e-4)
    if model.contacts():
        initial_penetration(model, state)
        state = state.copy()
        model.commit(state)  # positions the friction history starts from
    history = [state]
    out = []
    for k, target in enumerate(np.asarray(loads, float)):
        current = history[-1]
        pending = [target]
        cutbacks = 0
        while pending:
            load = pending[-1]
            guess = _predict(history, load) or current
            new, ok = _solve(solve, model, guess, control, load, tol, gas, max_lag, lag_tol)
            if not ok and guess is not current:
                new, ok = _solve(solve, model, current, control, load, tol, gas, max_lag, lag_tol)
            if ok:
                new.load = load
                history = (history + [new])[-2:]
                current = new
                pending.pop()
                continue
            cutbacks += 1
            if cutbacks > max_cutbacks:
                if control == "pressure" and load > current.load:
                    raise ValueError(
                        f"step {k}: no equilibrium found at pressure {load:.6g} Pa (last converged "
                        f"{current.load:.6g} Pa, volume {current.volume:.6g} m^3). The pressure schedule "
                        "probably runs past the pressure maximum of this membrane, where pressure control "
                        "has no solution: trace the curve with volume control (--set control=volume).")
                raise StepFailed(f"step {k}: load {load:.6g} did not converge after {max_cutbacks} cutbacks "
                                 f"(residual {new.residual:.3g}, {new.iterations} iterations)")
            pending.append(0.5 * (current.load + load))
        current.extra["cutbacks"] = cutbacks
        out.append(current)
        if on_step is not None:
            on_step(k, current)
    return out
