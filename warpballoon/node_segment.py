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

With ``enforcement="augmented"`` each slave carries a multiplier λ ≥ 0 (N) in the history
and the energy is ⟨λ − k A_s g⟩₊² / (2 k A_s), whose force r = ⟨λ − k A_s g⟩₊ acts along
∇g; each commit sets λ ← r (Uzawa) until no multiplier moves by more than k A_s times
``tolerance`` (m), as for the rigid colliders (:mod:`warpballoon.contact`).
"""

from __future__ import annotations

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


@dataclass(frozen=True)
class SegmentHistory:
    """The augmented-Lagrangian multipliers (N) of the slaves, zero under a penalty."""

    multiplier: np.ndarray


class SegmentContactTerm(ContactTermBase):
    """Penalty contact of ``slaves`` (global node numbers, tributary areas ``areas`` m²)
    against the ordered polyline ``masters`` (global node numbers), stiffness ``stiffness``
    (Pa/m).  The free side is on the left of the polyline's direction.

    The contact protocol's load parameter does not move anything here (both bodies are
    solved for); ``load`` is accepted and ignored, as is ``control``.  ``enforcement``
    and ``tolerance`` (m) as for :class:`warpballoon.contact.ContactTerm`; the history is
    a :class:`SegmentHistory` (None is read as no multipliers)."""

    name = "two_body_contact"

    def __init__(self, slaves, areas, masters, stiffness: float, cutoff: float, name: str = "two_body_contact",
                 enforcement: str = "penalty", tolerance: float | None = None):
        self.augmented, self.tolerance = check_enforcement(enforcement, tolerance)
        if not stiffness > 0 or not cutoff > 0:
            raise ValueError("contact stiffness and cutoff must be positive")
        self.slaves, self.masters = np.asarray(slaves, int), np.asarray(masters, int)
        if len(self.masters) < WINDOW:
            raise ValueError(f"the master polyline needs at least {WINDOW} nodes")
        self.areas = np.asarray(areas, float)
        self.stiffness, self.cutoff, self.name = float(stiffness), float(cutoff), name
        self._start = None   # first master of each slave's Hessian window: a pattern cache, not physics
        self.time_s = 0.0    # wall time spent in this term's forces and Hessians (for benchmarks)

    # ---- detection ----------------------------------------------------------------
    def pairs(self, x: np.ndarray):
        """Closest feature of the polyline for every slave: (segment index, gap g (m), kind)
        with kind 0 for the segment's interior, 1 for its start vertex a, 2 for its end b
        (−1, +inf, 0 where nothing lies within the cutoff).  The gap is the signed
        distance: its sign at a vertex is that of the vertex's pseudo-normal (the mean of
        its segments' normals)."""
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
        return seg, gap, kind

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
        seg, gap, kind = self.pairs(x)
        normal = np.zeros((len(seg), 3))
        near = np.flatnonzero(seg >= 0)
        if len(near):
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
        return gap, normal

    def node_gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(slave nodes, their signed gaps (m)) at positions x; ``load`` is ignored."""
        return self.slaves, self.pairs(x)[1]

    def _kinematics(self, x: np.ndarray, active: np.ndarray, seg: np.ndarray, kind: np.ndarray, gap: np.ndarray):
        """g, ∇g (m, 6) and ∇²g (m, 6, 6) over (s, a, b) in the plane for the active slaves."""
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
        return g, dg, hg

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

    def _active(self, x: np.ndarray, lam: np.ndarray | None = None):
        """The slaves that carry a force at x (a negative gap, or under augmented
        enforcement λ − k A g > 0), with :meth:`pairs`."""
        seg, gap, kind = self.pairs(x)
        if lam is None:
            active = np.flatnonzero((seg >= 0) & (gap < 0.0))
        else:
            active = np.flatnonzero((seg >= 0) & (lam - self.stiffness * self.areas * gap > 0.0))
        return active, seg, kind, gap

    def initial_history(self, x: np.ndarray, control) -> SegmentHistory:
        return SegmentHistory(np.zeros(len(self.slaves)))

    def commit(self, x: np.ndarray, control, history) -> tuple[SegmentHistory, float]:
        """Under augmented enforcement the multipliers after converged positions x, λ ← r,
        and the largest move of one over k A·tolerance when that exceeds 1 (else 0);
        under a penalty ``history`` unchanged."""
        if not self.augmented:
            return history, 0.0
        lam = self._multipliers(history)
        seg, gap, _ = self.pairs(x)
        ka = self.stiffness * self.areas
        force = np.where(seg >= 0, np.maximum(lam - ka * gap, 0.0), 0.0)
        violation = float(np.max(np.abs(force - lam) / ka, initial=0.0))
        return SegmentHistory(force), (violation / self.tolerance if violation > self.tolerance else 0.0)

    # ---- the Term protocol ----------------------------------------------------------
    def energy_gradient(self, x: np.ndarray, history=None, reported: bool = False) -> tuple[float, np.ndarray]:
        """Energy (J) and its gradient (n, 3) at positions x; ``reported``: the gradient of
        the multipliers' forces alone (λ ∇g, the committed contact forces; energy 0)."""
        lam = self._multipliers(history)
        active, seg, kind, gap = self._active(x, lam)
        grad = np.zeros((len(x), 3))
        if len(active) == 0:
            return 0.0, grad
        g, dg, _ = self._kinematics(x, active, seg[active], kind[active], gap[active])
        ka = self.stiffness * self.areas[active]
        nodes = np.stack([self.slaves[active], self.masters[seg[active]], self.masters[seg[active] + 1]], 1)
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
        The windows start around each slave's partner by polar angle and move only when
        the touching segment leaves them, so the sparsity pattern (and the solver's
        symbolic analysis) stays the same from one iteration to the next."""
        t0 = time.perf_counter()
        xn = x.numpy()
        lam = self._multipliers(history)
        active, seg, kind, gap = self._active(xn, lam)
        if self._start is None:
            self._start = np.clip(self._nearest_by_angle(xn) - 1, 0, len(self.masters) - WINDOW)
        moved = active[(seg[active] < self._start[active]) | (seg[active] + 1 > self._start[active] + WINDOW - 1)]
        if len(moved):
            self._start = self._start.copy()
            self._start[moved] = np.clip(seg[moved] - 1, 0, len(self.masters) - WINDOW)
        nodes = np.concatenate([self.slaves[:, None], self.masters[self._start[:, None] + np.arange(WINDOW)]], 1)
        size = 3 * (WINDOW + 1)
        blocks = np.zeros((len(self.slaves), size, size))
        if len(active):
            g, dg, hg = self._kinematics(xn, active, seg[active], kind[active], gap[active])
            ka = self.stiffness * self.areas[active]
            if lam is None:
                h2 = ka[:, None, None] * (np.einsum("ei,ej->eij", dg, dg) + g[:, None, None] * hg)
            else:
                r = lam[active] - ka * g
                h2 = ka[:, None, None] * np.einsum("ei,ej->eij", dg, dg) - r[:, None, None] * hg
            local = 1 + seg[active] - self._start[active]                 # window slot of segment start a
            slots = np.stack([np.zeros_like(local), local, local + 1], 1)  # (slave, a, b)
            idx = (3 * slots[:, :, None] + np.arange(2)).reshape(len(active), 6)
            blocks[active[:, None, None], idx[:, :, None], idx[:, None, :]] = h2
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
