"""Observables: pure functions of (Model, State).  SI units: m, m², m³, Pa."""

from __future__ import annotations

import numpy as np

from .membrane import principal_stretches, reference_basis, reference_frames
from .model import Body, Model, State


def _membrane(model: Model) -> Body:
    body = model.body()
    if body.material is None:
        raise ValueError("the model's first body has no membrane material")
    return body


def stretches(model: Model, state: State) -> np.ndarray:
    """Principal in-plane stretches (λ1 ≥ λ2) per triangle of the first body, (m, 2)."""
    body = _membrane(model)
    return principal_stretches(body.mesh, state.x[body.nodes], reference_frames(body.mesh)[0])


def max_principal_strain(model: Model, state: State) -> float:
    """Largest engineering principal strain λ1 − 1 over all triangles."""
    return float(stretches(model, state)[:, 0].max() - 1.0)


def wrinkled_fraction(model: Model, state: State) -> float:
    """Fraction of the reference area that is wrinkled or slack (λ2 < λ1^(−1/2)), −."""
    lam = stretches(model, state)
    wr = lam[:, 1] < lam[:, 0] ** -0.5 - 1e-12
    a = reference_frames(_membrane(model).mesh)[1]
    return float(a[wr].sum() / a.sum())


def thickness(model: Model, state: State) -> np.ndarray:
    """Current thickness H/(λ1 λ2) per triangle (incompressible), m."""
    lam = stretches(model, state)
    return _membrane(model).triangle_thickness / (lam[:, 0] * lam[:, 1])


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
    """Current area of the first body (the membrane), m²."""
    body = model.body()
    return float(body.mesh.triangle_areas(state.x[body.nodes]).sum())


def level_set_area(x: np.ndarray, triangles: np.ndarray, phi: np.ndarray) -> float:
    """Area (m²) of the part of the surface where the nodal field ``phi``, interpolated
    linearly over each triangle, is positive (sub-triangle accuracy)."""
    a = 0.5 * np.linalg.norm(np.cross(x[triangles[:, 1]] - x[triangles[:, 0]],
                                      x[triangles[:, 2]] - x[triangles[:, 0]]), axis=1)
    f = phi[triangles]
    pos = f > 0
    count = pos.sum(1)
    out = np.where(count == 3, a, 0.0)
    for lone, share in ((1, lambda t: t), (2, lambda t: 1.0 - t)):
        sel = count == lone
        if not sel.any():
            continue
        fs = f[sel]
        # the vertex alone on its side, and the fractions of its two edges on that side
        k = np.argmax(pos[sel] if lone == 1 else ~pos[sel], axis=1)
        rows = np.arange(len(fs))
        fk, fj, fl = fs[rows, k], fs[rows, (k + 1) % 3], fs[rows, (k + 2) % 3]
        corner = (fk / (fk - fj)) * (fk / (fk - fl))
        out[np.flatnonzero(sel)] = a[sel] * share(corner)
    return float(out.sum())


def nodal_traction(mesh, x: np.ndarray, nodes: np.ndarray, normal_force: np.ndarray) -> np.ndarray:
    """Contact traction (Pa) per mesh node: a node's normal contact force over its lumped
    current area; zero for nodes that are not contact nodes."""
    t = np.zeros(mesh.n_nodes)
    t[nodes] = normal_force / mesh.nodal_areas(x)[nodes]
    return t


def contact_patch_area(mesh, x: np.ndarray, traction: np.ndarray, threshold: float) -> float:
    """Area (m²) over which the contact traction exceeds ``threshold`` (Pa).

    Used with half the gas pressure for a flat frictionless contact, where the traction is
    the gas pressure inside the patch and zero outside: the half-height of that step is
    the patch edge, like a pressure-sensitive film read at half scale.  The lumped nodal
    traction smears the step over about one element, so the edge is located to a fraction
    of an element (an offset of up to h/12 either way for a straight edge, depending on
    where it falls between nodes).  Unlike the edge of the touching nodes or the zero of
    the gap, which a membrane leaving the surface tangentially makes ill-conditioned,
    this level set crosses the smeared step at its steepest.
    """
    return level_set_area(x, mesh.triangles, traction - threshold)


def directional_stretches(model: Model, state: State, directions: np.ndarray) -> np.ndarray:
    """Stretch |F e| per triangle along reference unit tangent vectors e (m, 3)."""
    body = _membrane(model)
    t = body.mesh.triangles
    a1, a2 = reference_basis(body.mesh)
    local = np.stack([np.sum(directions * a1, 1), np.sum(directions * a2, 1)], 1)
    x = state.x[body.nodes]
    ds = np.stack([x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]], axis=2)
    f = ds @ reference_frames(body.mesh)[0]
    return np.linalg.norm(np.einsum("mij,mj->mi", f, local), axis=1)


def cross_section_perimeter(x: np.ndarray, ring: np.ndarray, axis: int = 2) -> float:
    """Length (m) of the polyline through the ``ring`` nodes of one cross-section, taken in
    the order of their polar angle about the coordinate axis ``axis`` (open arc of a
    partial model: multiply by the symmetry factor)."""
    plane = [a for a in range(3) if a != axis]
    p = x[np.asarray(ring)][:, plane]
    order = np.argsort(np.arctan2(p[:, 1], p[:, 0]), kind="stable")
    return float(np.sum(np.linalg.norm(np.diff(p[order], axis=0), axis=1)))


def conformal_contact_factor(contact_area: float, balloon_area: float) -> float:
    """Seed 001 eq. 12: CCF = 1 − (BA − CA)/BA, the share of the balloon surface in contact."""
    return 1.0 - (balloon_area - contact_area) / balloon_area


def ideal_perimeter(min_contact_radius: float, segments: int | None = None) -> float:
    """Perimeter (m) of the circle through the innermost contact point; with ``segments``
    that of the regular polygon of that many chords inscribed in it, the same
    discretisation as a polyline perimeter of a cross-section with that many segments."""
    if segments is None:
        return 2.0 * np.pi * min_contact_radius
    return 2.0 * segments * min_contact_radius * np.sin(np.pi / segments)


def balloon_adaption_factor(perimeter: float, ideal: float | None) -> float | None:
    """Seed 001 eq. 13: BAF = BPer_adapt / BPer_ideal, the balloon's cross-section perimeter
    over that of the circle through the innermost contact point (Appendix 4); None
    (undefined) before any contact."""
    if ideal is None or not np.isfinite(ideal) or ideal <= 0:
        return None
    return perimeter / ideal


def mean_edge_length(mesh, x: np.ndarray) -> float:
    """Mean current length (m) of the mesh's edges: the element size."""
    e = mesh.edges()
    return float(np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1).mean())


def plate_contact(mesh, x: np.ndarray, nodes: np.ndarray, normal_force: np.ndarray, pressure: float,
                  copies: int = 1) -> dict:
    """What seed 000 measures of a balloon pressed by a flat plate, from the contact nodes'
    ``normal_force`` (N, towards the balloon) at gas ``pressure`` (Pa): the plate force F (N),
    the contact traction per node (Pa), the contact area A (m²: where the traction exceeds
    p/2, :func:`contact_patch_area`), the contact radius √(A/π) (m) and the force balance
    F/(p A) − 1 (None before contact).  ``copies``: how many times the model's part of the
    patch makes the whole one (4 for an octant: its quarter of the plate)."""
    force = copies * float(np.sum(normal_force))
    traction = nodal_traction(mesh, x, nodes, normal_force)
    area = copies * contact_patch_area(mesh, x, traction, 0.5 * pressure)
    return {"force": force, "traction": traction, "area": area, "radius": float(np.sqrt(area / np.pi)),
            "force_balance_error": force / (pressure * area) - 1.0 if area > 0 else None}


def slip_front(x: np.ndarray, nodes: np.ndarray, history, before, contact_radius: float, r0: float) -> float | None:
    """The radius (m) of the slip front: the innermost contact node (of ``nodes``) that slid
    during the last step, i.e. whose friction anchor moved (by more than 1e-9 r0, r0 in m)
    between ``before`` and ``history``, the contact histories of the previous and this step.
    The contact radius (m) while every node sticks, None before contact.  The status of the
    last friction pass would not do: a node that slid during the step ends it on or inside
    the cone (the anchor trails it by exactly the cap)."""
    if not np.any(history.anchored):
        return None
    if before is None:
        return contact_radius
    both = (history.anchored == 1) & (before.anchored == 1)
    slid = both & (np.linalg.norm(history.anchor - before.anchor, axis=1) > 1e-9 * r0)
    if not slid.any():
        return contact_radius
    return float(np.linalg.norm(x[nodes[slid], :2], axis=1).min())


def meridian_profile(model: Model, state: State, r0: float, n_bins: int = 36) -> dict:
    """The meridian of a balloon about the z axis against the reference polar angle α (rad)
    from the pole, in ``n_bins`` bins over 0 ≤ α ≤ π/2 (reference sphere of radius ``r0``,
    m): the meridional and hoop stretches λα, λβ (bin means over the triangles) and the
    radius ρ (m) from the axis.  Keys alpha_rad, stretch_meridional, stretch_hoop, rho_m."""
    x0 = model.mesh.vertices
    t = model.mesh.triangles
    c0 = x0[t].mean(1)
    alpha_t = np.arccos(np.clip(c0[:, 2] / np.linalg.norm(c0, axis=1), -1, 1))
    e_beta = np.stack([-c0[:, 1], c0[:, 0], np.zeros(len(c0))], 1)
    e_beta /= np.maximum(np.linalg.norm(e_beta, axis=1, keepdims=True), 1e-300)
    e_alpha = np.cross(e_beta, c0 / np.linalg.norm(c0, axis=1, keepdims=True))
    lam_a = directional_stretches(model, state, e_alpha)
    lam_b = directional_stretches(model, state, e_beta)
    alpha_n = np.arccos(np.clip(x0[:, 2] / r0, -1, 1))
    rho_n = np.linalg.norm(state.x[:, :2], axis=1)
    edges = np.linspace(0, np.pi / 2, n_bins + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    cols = {"alpha_rad": mid, "stretch_meridional": [], "stretch_hoop": [], "rho_m": []}
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel_t = (alpha_t >= lo) & (alpha_t < hi)
        cols["stretch_meridional"].append(lam_a[sel_t].mean() if sel_t.any() else np.nan)
        cols["stretch_hoop"].append(lam_b[sel_t].mean() if sel_t.any() else np.nan)
    order = np.argsort(alpha_n, kind="stable")
    cols["rho_m"] = np.interp(mid, alpha_n[order], rho_n[order])
    return {k: np.asarray(v, float) for k, v in cols.items()}
