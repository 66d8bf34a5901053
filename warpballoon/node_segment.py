"""Frictionless two-body contact: the nodes of one body (the balloon) against a deforming
boundary polyline of another (the tissue's lumen), node to segment, in the cross-section
plane.  SI units: m, N, J, Pa/m.

For slave node s and master segment (a, b) with d = b − a, the signed gap is

    g = (d × (s − a)) / |d|          (positive on the free side, left of a → b),

and the penalty energy is ½ k A_s ⟨−g⟩² with A_s the slave's tributary area (m²) and k
(Pa/m) the normal stiffness: a contact pressure q penetrates by q / k, so k is set from
the largest pressure and the allowed penetration.  g is translation and rotation
invariant, so the forces on slave and master are equal and opposite and carry no moment.
The closest feature (a segment's interior, or a vertex, where g is the signed distance
to the vertex) is found again at every evaluation (contact detection against the
deformed boundary at every Newton iteration); a slave farther than ``cutoff`` from the
polyline is not in contact.  The first and last segments are extended past the symmetry
planes that bound the polyline.

With ``curve="spline"`` the master is not the polyline but the C¹ quadratic B-spline with
the lumen nodes as control points, mirrored across the symmetry planes at its ends
(``symmetry_angles``): span i runs between the midpoints of the segments beside node i,

    c(ξ) = ½(1−ξ)² X₍ᵢ₋₁₎ + (½ + ξ − ξ²) Xᵢ + ½ξ² X₍ᵢ₊₁₎,   0 ≤ ξ ≤ 1,

and the gap is the signed distance to its closest point, g = (s − c)·n, with (s − c)·c' = 0.
Its normal turns continuously, so a slave has no vertex to chatter on and the exact
enforcement can drive g to zero (at a polyline vertex the gap's Hessian grows as
force/|g|).  The derivatives follow from g(y) = G(y, ξ*(y)) with G_ξ = 0 there:
∇g = G_y, ∇²g = G_yy + G_yξ ξ_yᵀ + ξ_y G_ξyᵀ + G_ξξ ξ_y ξ_yᵀ, ξ_y = −F_ξy/F_ξξ for the
projection condition F_ξ = −(s − c)·c' = 0.

With ``enforcement="augmented"`` each slave carries a multiplier λ ≥ 0 (N) in the history
and the energy is ⟨λ − k A_s g⟩₊² / (2 k A_s), whose force r = ⟨λ − k A_s g⟩₊ acts along
∇g; each commit sets λ ← r (Uzawa) until no multiplier moves by more than k A_s times
``tolerance`` (m), as for the rigid colliders (:mod:`warpballoon.contact`).

With ``offset_mesh`` (the slaves' own body, with its reference thickness H) contact is on
the balloon's outer face: every gap is measured from the mid-surface plus h/2 along the
normal, h = H A₀/A the current thickness of an incompressible membrane at a node of
reference and current lumped areas A₀, A.  The offsets in the energy are those of the
last commit (lagged, as the wall law's areas are), and the load stepper solves a step
again until they move by less than the tolerance (augmented) or, under a penalty, by less
than its ``lag_tol`` times the largest offset.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import warp as wp

from .contact import check_enforcement
from .membrane import accumulate_kernel
from .model import Control, ContactTermBase

f64 = wp.float64
_E = np.array([[0.0, 1.0], [-1.0, 0.0]])   # ∂²(u × v)/∂u∂v
WINDOW = 4  # masters per slave in the Hessian's fixed pattern
CURVES = ("polyline", "spline")


def _spline_shapes(xi: np.ndarray):
    """The quadratic B-spline span's shape functions and their first and second
    derivatives at ξ, (m, 3) each."""
    n = np.stack([0.5 * (1.0 - xi) ** 2, 0.5 + xi - xi ** 2, 0.5 * xi ** 2], -1)
    d1 = np.stack([xi - 1.0, 1.0 - 2.0 * xi, xi], -1)
    d2 = np.broadcast_to(np.array([1.0, -2.0, 1.0]), n.shape)
    return n, d1, d2


def _reflection(angle: float) -> np.ndarray:
    """The mirror across the line through the origin at polar ``angle`` (rad), 2×2."""
    c, s = np.cos(2.0 * angle), np.sin(2.0 * angle)
    return np.array([[c, s], [s, -c]])


@dataclass(frozen=True)
class SegmentHistory:
    """The augmented-Lagrangian multipliers (N) of the slaves, zero under a penalty, the
    offsets (m) of their outer face from the mid-surface at the last commit (zero without
    ``offset_mesh``), and the first master of each slave's Hessian window (None: chosen
    from the positions).  The windows move at a commit only, so the sparsity pattern,
    and a solver's symbolic analysis, stays the same through a step."""

    multiplier: np.ndarray
    offset: np.ndarray
    window: np.ndarray | None = None


class SegmentContactTerm(ContactTermBase):
    """Penalty contact of ``slaves`` (global node numbers, tributary areas ``areas`` m²)
    against the ordered polyline ``masters`` (global node numbers), stiffness ``stiffness``
    (Pa/m).  The free side is on the left of the polyline's direction.

    ``curve`` is ``"polyline"`` or ``"spline"`` (module docstring), the spline mirrored
    across the radial planes at ``symmetry_angles`` (rad: the first master's, the last's).
    ``offset_mesh`` and ``thickness`` (m): contact on the outer face (module docstring);
    the slaves are then that mesh's nodes in its order.

    The contact protocol's load parameter does not move anything here (both bodies are
    solved for); ``load`` is accepted and ignored, as is ``control``.  ``enforcement``
    and ``tolerance`` (m) as for :class:`warpballoon.contact.ContactTerm`; the history is
    a :class:`SegmentHistory` (None is read as no multipliers)."""

    name = "two_body_contact"

    def __init__(self, slaves, areas, masters, stiffness: float, cutoff: float, name: str = "two_body_contact",
                 enforcement: str = "penalty", tolerance: float | None = None, curve: str = "polyline",
                 symmetry_angles: tuple[float, float] | None = None, offset_mesh=None, thickness: float = 0.0):
        self.augmented, self.tolerance = check_enforcement(enforcement, tolerance)
        if curve not in CURVES:
            raise ValueError(f"the master curve must be one of {CURVES}, got {curve!r}")
        if curve == "spline" and (symmetry_angles is None or len(symmetry_angles) != 2):
            raise ValueError("a spline master needs the polar angles (rad) of the symmetry planes at its two ends")
        self.curve = curve
        self.mirrors = None if curve == "polyline" else (_reflection(symmetry_angles[0]),
                                                           _reflection(symmetry_angles[1]))
        if not stiffness > 0 or not cutoff > 0:
            raise ValueError("contact stiffness and cutoff must be positive")
        self.slaves, self.masters = np.asarray(slaves, int), np.asarray(masters, int)
        if len(self.masters) < WINDOW:
            raise ValueError(f"the master polyline needs at least {WINDOW} nodes")
        self.areas = np.asarray(areas, float)
        if offset_mesh is not None:
            if not (np.isfinite(thickness) and thickness > 0):
                raise ValueError(f"an outer-face offset needs the membrane's positive thickness (m), got {thickness}")
            if len(self.slaves) != offset_mesh.n_nodes:
                raise ValueError("an outer-face offset needs every node of the slaves' mesh as a slave, in its order")
        self.offset_mesh, self.thickness = offset_mesh, float(thickness)
        self._reference_areas = None if offset_mesh is None else offset_mesh.nodal_areas()
        self.stiffness, self.cutoff, self.name = float(stiffness), float(cutoff), name
        self.time_s = 0.0    # wall time spent in this term's forces and Hessians (for benchmarks)

    # ---- detection ----------------------------------------------------------------
    def pairs(self, x: np.ndarray):
        """Closest feature of the master for every slave: (feature index, gap g (m), kind),
        (−1, +inf, 0 where nothing lies within the cutoff of the polyline).  Polyline: the
        segment, kind 0 for its interior, 1 for its start vertex a, 2 for its end b; the
        gap is the signed distance, its sign at a vertex that of the vertex's
        pseudo-normal (the mean of its segments' normals).  Spline: the span (its middle
        control point), kind 0."""
        return self._detect(x)[:3]

    def _detect(self, x: np.ndarray):
        """:meth:`pairs` and, for the spline, each slave's ξ on its span (None otherwise)."""
        s = x[self.slaves][:, :2]
        pts = x[self.masters][:, :2]
        a, b = pts[:-1], pts[1:]
        d = b - a
        length2 = np.sum(d * d, axis=1)
        w = s[:, None, :] - a[None]
        xi = np.einsum("sek,ek->se", w, d) / length2
        lo = np.zeros(len(d))
        hi = np.ones(len(d))
        lo[0], hi[-1] = -np.inf, np.inf                       # extended past the symmetry planes
        xc = np.clip(xi, lo, hi)
        diff = w - xc[..., None] * d[None]
        dist = np.linalg.norm(diff, axis=2)
        dist = np.where(dist <= self.cutoff, dist, np.inf)
        rows = np.arange(len(s))
        seg = np.argmin(dist, axis=1)
        dmin = dist[rows, seg]
        xs = xc[rows, seg]
        kind = np.where(xs <= 0.0, 1, np.where(xs >= 1.0, 2, 0))
        kind[(seg == 0) & (xs <= 0.0)] = 0
        kind[(seg == len(d) - 1) & (xs >= 1.0)] = 0
        normal = np.stack([-d[:, 1], d[:, 0]], -1) / np.sqrt(length2)[:, None]
        vn = np.zeros_like(pts)                                # pseudo-normals of the vertices
        vn[:-1] += normal
        vn[1:] += normal
        side = np.einsum("sk,sk->s", diff[rows, seg], normal[seg])
        vertex = np.where(kind == 1, seg, seg + 1)
        side_v = np.einsum("sk,sk->s", diff[rows, seg], vn[vertex])
        gap = np.where(kind == 0, np.sign(side), np.sign(side_v)) * dmin
        none = ~np.isfinite(dmin)
        seg[none], gap[none], kind[none] = -1, np.inf, 0
        if self.curve == "polyline":
            return seg, gap, kind, None
        near = np.flatnonzero(~none)
        span, xi = np.full(len(s), -1), np.full(len(s), np.nan)
        if len(near):
            lin = xs[near]
            span[near] = np.where(lin < 0.5, seg[near], seg[near] + 1)
            xi[near] = np.where(lin < 0.5, lin + 0.5, lin - 0.5)
            span[near], xi[near] = self._project(s[near], pts, span[near], xi[near])
            gap[near] = self._spline_kinematics(x, near, span[near], xi[near], order=0)[0]
        return span, gap, np.zeros_like(kind), xi

    # ---- the spline master ----------------------------------------------------------
    def _controls(self, pts: np.ndarray) -> np.ndarray:
        """The control points (M, 3, 2) of every span of the master through the (in-plane)
        positions ``pts``, the mirrored neighbour standing in beyond each end."""
        ext = np.concatenate([(pts[1] @ self.mirrors[0].T)[None], pts, (pts[-2] @ self.mirrors[1].T)[None]])
        return np.stack([ext[:-2], ext[1:-1], ext[2:]], 1)

    def _project(self, s: np.ndarray, pts: np.ndarray, span: np.ndarray, xi: np.ndarray, iterations: int = 30):
        """The closest points of the slaves at ``s`` on the spline: Newton on
        F_ξ = −(s − c)·c' = 0 from (``span``, ``xi``), moving to the neighbouring span
        when ξ leaves [0, 1].  F_ξξ has a floor of a tenth of |c'|² (far from the curve, on
        its concave side, Newton would climb to the farthest point)."""
        span, xi = span.copy(), xi.copy()
        last = len(pts) - 1
        controls = self._controls(pts)
        for _ in range(iterations):
            c = controls[span]
            n, d1, d2 = _spline_shapes(xi)
            u = s - np.einsum("mj,mjk->mk", n, c)
            cx, cxx = np.einsum("mj,mjk->mk", d1, c), np.einsum("mj,mjk->mk", d2, c)
            length2 = np.sum(cx * cx, 1)
            step = np.sum(u * cx, 1) / np.maximum(length2 - np.sum(u * cxx, 1), 0.1 * length2)
            xi = xi + step
            up, down = (xi > 1.0) & (span < last), (xi < 0.0) & (span > 0)
            span[up], xi[up] = span[up] + 1, xi[up] - 1.0
            span[down], xi[down] = span[down] - 1, xi[down] + 1.0
            if np.abs(step).max(initial=0.0) < 1e-13 and not (up.any() or down.any()):
                break
        return span, xi

    def _spline_kinematics(self, x: np.ndarray, active: np.ndarray, span: np.ndarray, xi: np.ndarray,
                           order: int = 2):
        """g, ∇g (m, 8) and ∇²g (m, 8, 8) over (s, X₍ᵢ₋₁₎, Xᵢ, X₍ᵢ₊₁₎) in the plane and the
        stencil's global nodes (m, 4), for the slaves ``active`` on ``span`` at ``xi``
        (closest points); ``order`` 0 or 1 stops after g or ∇g.  A mirrored end control
        point is its mirror image's node, its derivatives mapped by the mirror."""
        m = len(active)
        c = self._controls(x[self.masters][:, :2])[span]
        n, d1, d2 = _spline_shapes(xi)
        a_u = np.concatenate([np.ones((m, 1)), -n], 1)          # u = s − c = Σ a_u P
        a_t = np.concatenate([np.zeros((m, 1)), d1], 1)         # c' = Σ a_t P
        a_tt = np.concatenate([np.zeros((m, 1)), d2], 1)        # c'' = Σ a_tt P
        pts4 = np.concatenate([x[self.slaves[active]][:, None, :2], c], 1)
        u, cx, cxx = (np.einsum("mj,mjk->mk", a, pts4) for a in (a_u, a_t, a_tt))
        length = np.linalg.norm(cx, axis=1)
        t = cx / length[:, None]
        normal = np.stack([-t[:, 1], t[:, 0]], 1)
        g = np.sum(u * normal, 1)
        last = len(self.masters) - 1
        nodes = np.stack([self.slaves[active], self.masters[np.where(span == 0, 1, span - 1)], self.masters[span],
                          self.masters[np.where(span == last, last - 1, span + 1)]], 1)
        if order == 0:
            return g, None, None, nodes
        blk = lambda a, v: (a[:, :, None] * v[:, None, :]).reshape(m, 8)  # noqa: E731
        outer = lambda a, b: np.einsum("mi,mj->mij", a, b)  # noqa: E731
        cross = cx[:, 0] * u[:, 1] - cx[:, 1] * u[:, 0]                  # N = c' × u, g = N/|c'|
        d_cross = blk(a_t, np.stack([u[:, 1], -u[:, 0]], 1)) + blk(a_u, np.stack([-cx[:, 1], cx[:, 0]], 1))
        d_length = blk(a_t, t)
        dg = d_cross / length[:, None] - (cross / length**2)[:, None] * d_length
        jac = np.tile(np.eye(8), (m, 1, 1))                               # mirrored control points
        for sel, col, mirror in ((span == 0, 2, self.mirrors[0]), (span == last, 6, self.mirrors[1])):
            jac[sel, col:col + 2, col:col + 2] = mirror
        if order == 1:
            return g, np.einsum("mij,mi->mj", jac, dg), None, nodes
        kron = lambda a, b, mat: np.einsum("mi,mj,kl->mikjl", a, b, mat).reshape(m, 8, 8)  # noqa: E731
        proj = np.eye(2)[None] - outer(t, t)
        hh_cross = kron(a_t, a_u, _E) + kron(a_u, a_t, _E.T)   # a × b = aᵀ E b
        hh_length = np.einsum("mi,mj,mkl->mikjl", a_t, a_t, proj / length[:, None, None]).reshape(m, 8, 8)
        g_yy = (hh_cross / length[:, None, None] - (outer(d_cross, d_length) + outer(d_length, d_cross))
                / (length**2)[:, None, None] - (cross / length**2)[:, None, None] * hh_length
                + (2.0 * cross / length**3)[:, None, None] * outer(d_length, d_length))
        pc = np.einsum("mij,mj->mi", proj, cxx)
        n_xi = np.stack([-pc[:, 1], pc[:, 0]], 1) / length[:, None]       # ∂n/∂ξ
        g_yxi = blk(a_u, n_xi) - (g / length**2)[:, None] * blk(a_t, pc)
        g_xixi = np.sum(normal * cxx, 1) - g * np.sum(n_xi * n_xi, 1)
        f_xixi = length**2 - np.sum(u * cxx, 1)
        xi_y = (blk(a_t, u) + blk(a_u, cx)) / f_xixi[:, None]
        hg = g_yy + outer(g_yxi, xi_y) + outer(xi_y, g_yxi) + g_xixi[:, None, None] * outer(xi_y, xi_y)
        return (g, np.einsum("mij,mi->mj", jac, dg), np.einsum("mki,mkl,mlj->mij", jac, hg, jac), nodes)

    # ---- the contact protocol (warpballoon.model.ContactTermBase) -----------------------
    @property
    def contact_nodes(self) -> np.ndarray:
        """The slaves."""
        return self.slaves

    @property
    def force_nodes(self) -> np.ndarray:
        """The slaves, then the masters (both bodies are pushed)."""
        return np.concatenate([self.slaves, self.masters])

    def gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(signed gaps (m), unit normals (m, 3)) of the slaves at positions x: the normal
        is ∂g/∂s in the plane (z = 0), the segment's left normal for a segment's interior
        and the direction from the vertex for a vertex (its pseudo-normal's side); +inf and
        zero where nothing lies within the cutoff.  ``load`` is ignored."""
        seg, gap, kind, xi = self._detect(x)
        normal = np.zeros((len(seg), 3))
        near = np.flatnonzero(seg >= 0)
        if len(near) and self.curve == "spline":
            normal[near, :2] = self._spline_kinematics(x, near, seg[near], xi[near], order=1)[1][:, :2]
        elif len(near):
            sg, kd = seg[near], kind[near]
            s = x[self.slaves[near]][:, :2]
            pts = x[self.masters][:, :2]
            d = pts[sg + 1] - pts[sg]
            n_seg = np.stack([-d[:, 1], d[:, 0]], -1) / np.linalg.norm(d, axis=1)[:, None]
            v = s - pts[np.where(kd == 1, sg, sg + 1)]
            r = np.linalg.norm(v, axis=1)
            vertex = (kd > 0) & (r > 0.0)
            n_vert = np.sign(gap[near])[:, None] * v / np.where(vertex, r, 1.0)[:, None]
            normal[near, :2] = np.where(vertex[:, None], n_vert, n_seg)
        return gap - self.offsets(x), normal

    def node_gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(slave nodes, their signed gaps (m), from the outer face with an offset) at
        positions x; ``load`` is ignored."""
        return self.slaves, self.pairs(x)[1] - self.offsets(x)

    def normal_forces(self, x: np.ndarray, gaps: np.ndarray, load: float = 0.0, history=None) -> np.ndarray:
        """The normal force (N) on each slave from its gaps (:meth:`node_gaps`): the
        multiplier (augmented), else the penalty k A ⟨−g⟩."""
        if self.augmented and history is not None:
            return np.asarray(history.multiplier, float)
        return self.stiffness * self.areas * np.maximum(-gaps, 0.0)

    def offsets(self, x: np.ndarray) -> np.ndarray:
        """Half the current thickness h = H A₀/A at each slave (m; zeros without an offset)."""
        if self.offset_mesh is None:
            return np.zeros(len(self.slaves))
        return 0.5 * self.thickness * self._reference_areas / self.offset_mesh.nodal_areas(x[self.slaves])

    def _kinematics(self, x: np.ndarray, active: np.ndarray, detected, order: int = 2):
        """g, ∇g (m, 2k), ∇²g (m, 2k, 2k) in the plane and the stencil's global nodes (m, k)
        for the slaves ``active``, from :meth:`_detect`'s ``detected``: (s, a, b) of the
        polyline, (s, X₍ᵢ₋₁₎, Xᵢ, X₍ᵢ₊₁₎) of the spline; ``order`` 1 leaves out ∇²g."""
        seg, gap, kind, xi = (v[active] if v is not None else None for v in detected)
        if self.curve == "spline":
            return self._spline_kinematics(x, active, seg, xi, order)
        nodes = np.stack([self.slaves[active], self.masters[seg], self.masters[seg + 1]], 1)
        g, dg, hg = self._segment_kinematics(x, active, seg)
        vert = np.flatnonzero(kind > 0)
        if len(vert):
            s = x[self.slaves[active[vert]]][:, :2]
            node = self.masters[seg[vert] + (kind[vert] - 1)]
            v = s - x[node][:, :2]
            r = np.linalg.norm(v, axis=1)
            sign = np.sign(gap[vert])
            u = v / r[:, None]
            col = 2 * kind[vert]                                   # 2 for a, 4 for b
            dg[vert] = 0.0
            hg[vert] = 0.0
            g[vert] = sign * r
            m = sign[:, None, None] * (np.eye(2)[None] - np.einsum("ei,ej->eij", u, u)) / r[:, None, None]
            dg[vert, 0:2] = sign[:, None] * u
            hg[vert, 0:2, 0:2] = m
            for c in (2, 4):
                sel = col == c
                k, ms = vert[sel], m[sel]
                dg[k, c:c + 2] = -sign[sel, None] * u[sel]
                hg[k, c:c + 2, c:c + 2] = ms
                hg[k, 0:2, c:c + 2] = -ms
                hg[k, c:c + 2, 0:2] = -ms
        return g, dg, hg, nodes

    def _segment_kinematics(self, x: np.ndarray, active: np.ndarray, seg: np.ndarray):
        s = x[self.slaves[active]][:, :2]
        a = x[self.masters[seg]][:, :2]
        b = x[self.masters[seg + 1]][:, :2]
        d, w = b - a, s - a
        perp = lambda v: np.stack([-v[:, 1], v[:, 0]], -1)  # noqa: E731
        n_num = d[:, 0] * w[:, 1] - d[:, 1] * w[:, 0]
        length = np.linalg.norm(d, axis=1)
        dn = np.concatenate([perp(d), -perp(b - s), -perp(w)], 1)       # ∂N/∂(s, a, b)
        t = d / length[:, None]
        dl = np.concatenate([np.zeros_like(t), -t, t], 1)                # ∂|d|/∂(s, a, b)
        g = n_num / length
        dg = dn / length[:, None] - (n_num / length**2)[:, None] * dl
        hn = np.zeros((6, 6))  # N = b × s − b × a − a × s
        blocks = {(2, 0): _E, (2, 1): -_E, (1, 0): -_E}
        for (i, j), m in blocks.items():
            hn[2 * i:2 * i + 2, 2 * j:2 * j + 2] += m
            hn[2 * j:2 * j + 2, 2 * i:2 * i + 2] += m.T
        m_l = (np.eye(2)[None] - np.einsum("ei,ej->eij", t, t)) / length[:, None, None]
        hl = np.zeros((len(g), 6, 6))
        for i, si in ((1, 1.0), (2, -1.0)):
            for j, sj in ((1, 1.0), (2, -1.0)):
                hl[:, 2 * i:2 * i + 2, 2 * j:2 * j + 2] = si * sj * m_l
        outer = lambda u, v: np.einsum("ei,ej->eij", u, v)  # noqa: E731
        hg = (hn[None] / length[:, None, None] - (outer(dn, dl) + outer(dl, dn)) / (length**2)[:, None, None]
              - (n_num / length**2)[:, None, None] * hl + (2.0 * n_num / length**3)[:, None, None] * outer(dl, dl))
        return g, dg, hg

    def _multipliers(self, history) -> np.ndarray | None:
        return history.multiplier if self.augmented and history is not None else None

    def _offsets_of(self, x: np.ndarray, history) -> np.ndarray:
        """The offsets the energy uses: the history's (lagged), else those at x."""
        return history.offset if history is not None else self.offsets(x)

    def _active(self, x: np.ndarray, lam: np.ndarray | None = None, offset: np.ndarray | None = None,
                reported: bool = False):
        """The slaves that carry a force at x (a negative gap, or under augmented
        enforcement λ − k A g > 0; gaps less ``offset``; ``reported``: λ > 0, the
        committed contact), with :meth:`_detect`'s result (the mid-surface's gaps)."""
        detected = self._detect(x)
        seg, gap = detected[:2]
        if offset is not None and self.offset_mesh is not None:
            gap = gap - offset
        if lam is None:
            active = np.flatnonzero((seg >= 0) & (gap < 0.0))
        elif reported:
            active = np.flatnonzero((seg >= 0) & (lam > 0.0))
        else:
            active = np.flatnonzero((seg >= 0) & (lam - self.stiffness * self.areas * gap > 0.0))
        return active, detected

    def initial_history(self, x: np.ndarray, control) -> SegmentHistory:
        history = SegmentHistory(np.zeros(len(self.slaves)), self.offsets(x))
        return dataclasses.replace(history, window=self._windows(x, history))

    def path_dependent(self) -> bool:
        """The multipliers of exact enforcement and the lagged offsets; penalty contact on
        the mid-surface keeps only its Hessian windows, which are not physics."""
        return self.augmented or self.offset_mesh is not None

    def commit(self, x: np.ndarray, control, history) -> tuple[SegmentHistory, float]:
        """The history after converged positions x: the Hessian windows moved to the
        touching features; under augmented enforcement λ ← r, the offsets at x, and how
        far from a fixed point that is — the largest move of a multiplier over k A (or of
        an offset) over the tolerance when that exceeds 1, else 0; under a penalty the
        largest move of an offset relative to the largest (0 on the mid-surface)."""
        if history is None:
            history = self.initial_history(x, control)
        if not self.path_dependent():
            return dataclasses.replace(history, window=self._windows(x, history)), 0.0
        offset = self.offsets(x)
        moved = float(np.max(np.abs(offset - history.offset), initial=0.0))
        if not self.augmented:
            new = SegmentHistory(history.multiplier, offset, history.window)
            return (dataclasses.replace(new, window=self._windows(x, new)),
                    moved / max(float(offset.max(initial=0.0)), 1e-300))
        lam = self._multipliers(history)
        seg, gap = self._detect(x)[:2]
        ka = self.stiffness * self.areas
        force = np.where(seg >= 0, np.maximum(lam - ka * (gap - history.offset), 0.0), 0.0)
        violation = max(float(np.max(np.abs(force - lam) / ka, initial=0.0)), moved)
        new = SegmentHistory(force, offset, history.window)
        # not (≤): a NaN violation (a zero stiffness or area) must not read as settled
        return (dataclasses.replace(new, window=self._windows(x, new)),
                0.0 if violation <= self.tolerance else violation / self.tolerance)

    def _windows(self, x: np.ndarray, history: SegmentHistory | None, active=None, seg=None) -> np.ndarray:
        """The first master of each slave's Hessian window at positions x: the history's,
        or (without one) around each slave's partner by polar angle, moved for every
        active slave whose stencil — (a, b), or the span's (i − 1 … i + 1) — has left it.
        ``active`` and ``seg`` (the touching slaves and their features) default to those
        at x under ``history``."""
        window = None if history is None else history.window
        if window is None:
            window = np.clip(self._nearest_by_angle(x) - 1, 0, len(self.masters) - WINDOW)
        if active is None:
            active, detected = self._active(x, self._multipliers(history), self._offsets_of(x, history))
            seg = detected[0]
        lo, hi = (seg, seg + 1) if self.curve == "polyline" else \
            (np.maximum(seg - 1, 0), np.minimum(seg + 1, len(self.masters) - 1))
        moved = active[(lo[active] < window[active]) | (hi[active] > window[active] + WINDOW - 1)]
        if len(moved):
            window = window.copy()
            window[moved] = np.clip(lo[moved] - (self.curve == "polyline"), 0, len(self.masters) - WINDOW)
        return window

    # ---- the Term protocol ----------------------------------------------------------
    def energy_gradient(self, x: np.ndarray, history=None, reported: bool = False) -> tuple[float, np.ndarray]:
        """Energy (J) and its gradient (n, 3) at positions x; ``reported``: the gradient of
        the multipliers' forces alone (λ ∇g, the committed contact forces; energy 0)."""
        lam = self._multipliers(history)
        offset = self._offsets_of(x, history)
        active, detected = self._active(x, lam, offset, reported)
        grad = np.zeros((len(x), 3))
        if len(active) == 0:
            return 0.0, grad
        g, dg, _, nodes = self._kinematics(x, active, detected, order=1)
        g = g - offset[active]
        ka = self.stiffness * self.areas[active]
        if lam is None:
            e, r = float(0.5 * np.sum(ka * g * g)), -ka * g
        elif reported:
            e, r = 0.0, lam[active]
        else:
            r = lam[active] - ka * g
            e = float(np.sum(r * r / (2.0 * ka)))
        np.add.at(grad, (nodes.ravel(), slice(0, 2)), ((-r)[:, None] * dg).reshape(-1, 2))
        return e, grad

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control=None, history=None) -> None:
        t0 = time.perf_counter()
        e, grad = self.energy_gradient(x.numpy(), history)
        wp.launch(accumulate_kernel, dim=len(f),
                  inputs=[f, wp.array(-grad, dtype=wp.vec3d, device=x.device), energy,
                          wp.array([e], dtype=f64, device=x.device)], device=x.device)
        self.time_s += time.perf_counter() - t0

    def hessian_blocks(self, x: wp.array, control=None, history=None) -> tuple[np.ndarray, np.ndarray]:
        """One block per slave on (slave, a window of ``WINDOW`` consecutive masters): zero
        when it does not touch, k A (∇g ∇gᵀ + g ∇²g) on its feature's nodes where it does
        (augmented: k A ∇g ∇gᵀ − r ∇²g, r = λ − k A g).
        The windows are the history's (:meth:`_windows`): they move at a commit, or for
        this call alone where a touching feature has left one, so the sparsity pattern
        (and the solver's symbolic analysis) stays the same through a step."""
        t0 = time.perf_counter()
        xn = x.numpy()
        lam = self._multipliers(history)
        offset = self._offsets_of(xn, history)
        active, detected = self._active(xn, lam, offset)
        start = self._windows(xn, history, active, detected[0])
        nodes = np.concatenate([self.slaves[:, None], self.masters[start[:, None] + np.arange(WINDOW)]], 1)
        size = 3 * (WINDOW + 1)
        blocks = np.zeros((len(self.slaves), size, size))
        if len(active):
            g, dg, hg, stencil = self._kinematics(xn, active, detected)
            g = g - offset[active]
            ka = self.stiffness * self.areas[active]
            if lam is None:
                h2 = ka[:, None, None] * (np.einsum("ei,ej->eij", dg, dg) + g[:, None, None] * hg)
            else:
                r = lam[active] - ka * g
                h2 = ka[:, None, None] * np.einsum("ei,ej->eij", dg, dg) - r[:, None, None] * hg
            master_of = np.full(int(self.masters.max()) + 1, -1)
            master_of[self.masters] = np.arange(len(self.masters))
            slots = np.zeros(stencil.shape, int)                              # window slots: the slave 0,
            slots[:, 1:] = 1 + master_of[stencil[:, 1:]] - start[active][:, None]  # its masters after
            k = stencil.shape[1]
            idx = (3 * slots[:, :, None] + np.arange(2)).reshape(len(active), 2 * k)
            # a mirrored control point repeats a node: its blocks add
            np.add.at(blocks, (active[:, None, None], idx[:, :, None], idx[:, None, :]), h2)
        self.time_s += time.perf_counter() - t0
        return blocks, nodes

    def _nearest_by_angle(self, x: np.ndarray) -> np.ndarray:
        """The segment whose polar-angle range holds each slave."""
        th_m = np.arctan2(x[self.masters][:, 1], x[self.masters][:, 0])
        th_s = np.arctan2(x[self.slaves][:, 1], x[self.slaves][:, 0])
        return np.clip(np.searchsorted(th_m, th_s) - 1, 0, len(self.masters) - 2)

    def nodal_forces(self, x: np.ndarray, control: Control | None = None, history=None) -> np.ndarray:
        """Contact forces (k, 3) N on :attr:`force_nodes` (the slaves, then the masters);
        under augmented enforcement those of ``history``'s multipliers (the committed
        contact forces); ``control`` is ignored."""
        return -self.energy_gradient(x, history, reported=True)[1][self.force_nodes]
