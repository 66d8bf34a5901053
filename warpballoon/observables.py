"""Observables: pure functions of (Model, State).  SI units: m, m², m³, Pa."""

from __future__ import annotations

import numpy as np

from .membrane import principal_stretches
from .model import Model, State


def _membrane(model: Model):
    for t in model.terms:
        if hasattr(t, "dinv_np"):
            return t
    raise ValueError("model has no membrane term")


def stretches(model: Model, state: State) -> np.ndarray:
    """Principal in-plane stretches (λ1 ≥ λ2) per triangle, (m, 2)."""
    return principal_stretches(model.mesh, state.x, _membrane(model).dinv_np)


def max_principal_strain(model: Model, state: State) -> float:
    """Largest engineering principal strain λ1 − 1 over all triangles."""
    return float(stretches(model, state)[:, 0].max() - 1.0)


def thickness(model: Model, state: State) -> np.ndarray:
    """Current thickness H/(λ1 λ2) per triangle (incompressible), m."""
    lam = stretches(model, state)
    return _membrane(model).thickness / (lam[:, 0] * lam[:, 1])


def cauchy_stresses(model: Model, state: State) -> np.ndarray:
    """In-plane principal Cauchy stresses (σ1, σ2) per triangle, Pa."""
    lam = stretches(model, state)
    s1, s2 = _membrane(model).material.cauchy_stress(lam[:, 0], lam[:, 1])
    return np.stack([s1, s2], 1)


def pole_height(model: Model, state: State, base: float = 0.0) -> float:
    """Height of the pole node (node set ``pole``) above the plane z = base, m."""
    return float(state.x[model.mesh.node_sets["pole"][0], 2] - base)


def equator_radius(model: Model, state: State) -> float:
    """Mean distance from the z axis of the nodes on the plane z = 0 (set ``symmetry_z``), m."""
    nodes = model.mesh.node_sets["symmetry_z"]
    return float(np.mean(np.linalg.norm(state.x[nodes, :2], axis=1)))


def mean_radial_position(model: Model, state: State) -> float:
    """Mean distance of all nodes from the z axis (tube radius), m."""
    return float(np.mean(np.linalg.norm(state.x[:, :2], axis=1)))


def membrane_area(model: Model, state: State) -> float:
    return float(model.mesh.triangle_areas(state.x).sum())
