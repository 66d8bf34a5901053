"""Parameter sensitivities of quasi-static equilibria (the direct method).  SI units.

A converged load step satisfies r(x, θ) = Tᵀ f(x, θ) = 0 under its Control (the
out-of-balance forces f = −∂Π/∂x on the admissible motions x = x₀ + T q).  Differentiating
along the equilibrium branch,

    Kₜ dq/dθ = Tᵀ ∂f/∂θ|ₓ,        Kₜ = Tᵀ (∂²Π/∂x²) T,        dx/dθ = T dq/dθ,

where the held components of x (a node on a plane z = Z) follow the reference when θ
moves it (x = x₀(θ) + T q: the balloon's axial length scales with its radius), with the
same closed-form tangent Newton factorizes, one factorization per step and one
solve per parameter.  The explicit dependence ∂f/∂θ at fixed positions comes from the
Model itself, rebuilt at θ ± h: a central difference of the forces of two Models with the
same nodes and terms, which is exact for parameters the energy is linear in (the HGO c and
k1, a membrane's thickness) and second-order for the others (k2, the lumen's geometry,
which moves the reference positions and with them every term built on them).  A read-out
y(x, θ) (sensor strains) then changes by dy/dθ = ∂y/∂x·dx/dθ + ∂y/∂θ|ₓ, taken by the same
central difference along (h, h·dx/dθ).

What this assumes of the path: each step's state is an equilibrium that depends on the
load and θ only, not on earlier steps, which holds for elastic terms and frictionless
contact (penalty contact keeps no physics in its history: ``path_dependent()`` is false).  Where the contact set changes between two
steps, the equilibrium is still smooth in θ away from the states where a node sits
exactly on the contact boundary (a set of measure zero); the gradient is that of the
branch the run followed.  Friction, or any term with a history, would need the history's
sensitivity carried from step to step, which this module refuses.

Under volume control or an enclosed gas the pressure is an unknown of the step, and the
same differentiation of the bordered system gives dp/dθ beside dx/dθ
(:func:`equilibrium_derivatives`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import linalg
from .model import Control, Model, State


@dataclass
class Perturbation:
    """One parameter's Models and read-outs rebuilt at θ + h and θ − h (``step`` h, in the
    parameter's unit).  ``read_plus`` / ``read_minus`` map positions (n, 3) to the read-out
    vector of the Model rebuilt at θ ± h."""

    name: str
    step: float
    plus: Model
    minus: Model
    read_plus: Callable[[np.ndarray], np.ndarray]
    read_minus: Callable[[np.ndarray], np.ndarray]


def held_offset(model: Model, other: Model) -> np.ndarray:
    """How far ``other``'s boundary conditions move the held components of the positions
    (n, 3, m): (I − P)(X_other − X) with P the admissible-motion projection and X the
    reference positions (a node held on a plane z = Z stays at its own reference Z)."""
    held = np.eye(3) - model.bc.proj
    return np.einsum("nij,nj->ni", held, other.mesh.vertices - model.mesh.vertices)


def explicit_force_derivative(model: Model, pert: Perturbation, x: np.ndarray, control: Control) -> np.ndarray:
    """∂f/∂θ at fixed admissible motions (N per parameter unit, (n, 3), unprojected): the
    forces of the Models at θ ± h, each at x with its own held components."""
    # each Model's own starting history: a term whose equilibrium is the load's alone
    # (path_dependent() false) reads from it only what it was built with (a penalty)
    xp, xm = x + held_offset(model, pert.plus), x + held_offset(model, pert.minus)
    fp = pert.plus.energy_forces(xp, control, pert.plus.initial_history(xp, control), project=False)[1]
    fm = pert.minus.energy_forces(xm, control, pert.minus.initial_history(xm, control), project=False)[1]
    return (fp - fm) / (2.0 * pert.step)


def state_derivatives(model: Model, state: State, perts: list[Perturbation], solver=None) -> np.ndarray:
    """dx/dθ (k, n, 3) at the converged pressure-controlled ``state`` for each perturbation."""
    return equilibrium_derivatives(model, state, perts, Control(pressure=state.pressure, load=state.load), solver)[0]


def equilibrium_derivatives(model: Model, state: State, perts: list[Perturbation], control: Control,
                            solver=None, volume_derivative=None) -> tuple[np.ndarray, np.ndarray]:
    """(dx/dθ (k, n, 3), dp/dθ (k,)) at the converged ``state`` of a step under ``control``.

    Under pressure control dp/dθ = 0.  Under volume control (V(x) = V*) or an enclosed gas
    (V(x) = G(p; θ), G' = dV/dp of the gas law) the pressure is an unknown, and the step's
    bordered tangent is solved instead (module notes):

        [Kₜ  −b; −bᵀ  G'] [dq/dθ; dp/dθ] = [Tᵀ ∂f/∂θ; −∂G/∂θ],   b = Tᵀ ∂V/∂x,

    ``volume_derivative`` (k,) being ∂G/∂θ at the step's pressure, m³ per parameter unit
    (a gas charged at a pressure θ sets: the plates' pre-inflated balloon; default 0).  A
    parameter that moves the held components (a geometry) would add ∇V·dx_held/dθ to the
    border: refused under volume or gas control (ValueError), as no scene needs it.
    """
    if model.path_dependent():
        raise ValueError("sensitivities of a path with history-dependent terms (friction, the multipliers of "
                         "contact=augmented) are not supported: use contact=penalty for identification")
    at = Control(pressure=state.pressure, load=state.load)
    t = model.bc.reduced_basis()
    # how each parameter moves the held components (dx_held/dθ)
    held = [(held_offset(model, p.plus) - held_offset(model, p.minus)) / (2.0 * p.step) for p in perts]
    own = solver is None
    solver = solver or linalg.make_solver()
    try:
        solver.factorize(model.reduced_hessian(state.x, at, state.history))
        rhs = np.column_stack([t.T @ explicit_force_derivative(model, p, state.x, at).ravel() for p in perts])
        if control.mode == "pressure":
            dq, dp = solver.solve(rhs).reshape(t.shape[1], len(perts)), np.zeros(len(perts))
        else:
            moved = [p.name for p, d in zip(perts, held) if np.any(d != 0.0)]
            if moved:
                raise ValueError(f"{', '.join(moved)} moves the held boundary, which the volume constraint's "
                                 f"sensitivity does not follow: not supported under volume or gas control")
            b = t.T @ model.volume_gradient(state.x).ravel()
            g = 0.0 if control.mode == "volume" else float(control.gas.dvolume_dp(state.pressure))
            dg = np.zeros(len(perts)) if volume_derivative is None else np.asarray(volume_derivative, float)
            dq, dp = linalg.solve_bordered(solver, b, g, rhs.reshape(t.shape[1], len(perts)), -dg)
    finally:
        if own:
            solver.close()
    dx = np.stack([(t @ dq[:, k]).reshape(-1, 3) + held[k] for k in range(len(perts))])
    return dx, dp


def reading_derivative(pert: Perturbation, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """dy/dθ of the read-out along the equilibrium branch: its explicit dependence and
    its dependence through the positions, one central difference along (h, h·dx/dθ)."""
    h = pert.step
    return (pert.read_plus(x + h * dx) - pert.read_minus(x - h * dx)) / (2.0 * h)


def path_sensitivities(model: Model, state: State, perts: list[Perturbation], solver=None) -> np.ndarray:
    """dy/dθ (m readings, k parameters) at one converged step."""
    dx = state_derivatives(model, state, perts, solver)
    return np.column_stack([reading_derivative(p, state.x, d) for p, d in zip(perts, dx)])
