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


def contact_area(mesh_triangles: np.ndarray, x: np.ndarray, gap: np.ndarray, edges: np.ndarray) -> float:
    """Area (m²) of the membrane in contact, with the contact edge located inside triangles.

    Nodes with gap < 0 touch.  A membrane without bending leaves a rigid surface
    tangentially, so near the edge the gap grows quadratically and ψ = √gap grows linearly
    with distance: ψ is extrapolated from the free nodes next to the contact zone (least-
    squares gradient over their free neighbours) onto the touching nodes, and each triangle
    is cut along the zero line of the linear interpolant of ψ.
    """
    n = len(x)
    touching = gap < 0.0
    psi = np.where(touching, -np.inf, np.sqrt(np.maximum(gap, 0.0)))
    nbr = [[] for _ in range(n)]
    for a, b in edges:
        nbr[a].append(b)
        nbr[b].append(a)
    estimates = {}
    for i in np.flatnonzero(~touching):
        contact_nbrs = [j for j in nbr[i] if touching[j]]
        free_nbrs = [j for j in nbr[i] if not touching[j]]
        if not contact_nbrs or len(free_nbrs) < 2:
            continue
        dx = x[free_nbrs] - x[i]
        g, *_ = np.linalg.lstsq(dx, psi[free_nbrs] - psi[i], rcond=None)
        for j in contact_nbrs:
            estimates.setdefault(j, []).append(psi[i] + g @ (x[j] - x[i]))
    for j, vals in estimates.items():
        psi[j] = min(float(np.mean(vals)), -1e-300)
    t = mesh_triangles
    a, b, c = x[t[:, 0]], x[t[:, 1]], x[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    v = np.maximum(psi[t], -1e300)
    neg = v < 0
    k = neg.sum(1)
    frac = np.where(k == 3, 1.0, 0.0)
    for count in (1, 2):
        sel = np.flatnonzero(k == count)
        if not len(sel):
            continue
        vv, nn = v[sel], neg[sel]
        # the odd one out: the single touching node (count 1) or the single free node (count 2)
        odd = np.argmax(nn if count == 1 else ~nn, axis=1)
        r = np.arange(len(sel))
        vo = vv[r, odd]
        others = np.stack([vv[r, (odd + 1) % 3], vv[r, (odd + 2) % 3]], 1)
        corner = (vo / (vo - others[:, 0])) * (vo / (vo - others[:, 1]))
        frac[sel] = corner if count == 1 else 1.0 - corner
    return float(np.sum(area * frac))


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
