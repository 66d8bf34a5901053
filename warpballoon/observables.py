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


def wrinkled_fraction(model: Model, state: State) -> float:
    """Fraction of the reference area that is wrinkled or slack (λ2 < λ1^(−1/2)), −."""
    lam = stretches(model, state)
    wr = lam[:, 1] < lam[:, 0] ** -0.5 - 1e-12
    a = _membrane(model).area0
    return float(a[wr].sum() / a.sum())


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


def axisymmetric_contact_radius(x: np.ndarray, gap: np.ndarray, edges: np.ndarray, band: float = 4.0) -> float:
    """Radius (m) of an axisymmetric contact zone about the z axis, located between nodes.

    A membrane without bending leaves a rigid surface tangentially, so just outside the
    contact edge the gap grows quadratically and √gap linearly with the radius ρ.  A
    straight-line fit of √gap against ρ over the free nodes within ``band`` mean edge
    lengths of the outermost touching node, extrapolated to √gap = 0, gives the edge.
    Nodes with gap < 0 touch; returns 0 when none does.
    """
    touching = gap < 0.0
    if not touching.any():
        return 0.0
    rho = np.linalg.norm(x[:, :2], axis=1)
    h = float(np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1).mean())
    r_max = float(rho[touching].max())
    near = ~touching & (rho < r_max + band * h) & (np.abs(x[:, 2] - x[touching, 2].mean()) < band * h)
    if near.sum() < 3:
        return r_max
    slope, intercept = np.polyfit(rho[near], np.sqrt(gap[near]), 1)
    return float(-intercept / slope) if slope > 0 else r_max


def directional_stretches(model: Model, state: State, directions: np.ndarray) -> np.ndarray:
    """Stretch |F e| per triangle along reference unit tangent vectors e (m, 3)."""
    mesh = model.mesh
    x0, t = mesh.vertices, mesh.triangles
    e1 = x0[t[:, 1]] - x0[t[:, 0]]
    e2 = x0[t[:, 2]] - x0[t[:, 0]]
    a1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    nrm = np.cross(e1, e2)
    a2 = np.cross(nrm / np.linalg.norm(nrm, axis=1, keepdims=True), a1)
    local = np.stack([np.sum(directions * a1, 1), np.sum(directions * a2, 1)], 1)
    x = state.x
    ds = np.stack([x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]], axis=2)
    f = ds @ _membrane(model).dinv_np
    return np.linalg.norm(np.einsum("mij,mj->mi", f, local), axis=1)
