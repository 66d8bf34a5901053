"""Rigid colliders as signed distance fields (Warp, float64).

Every collider answers, for a point p, the signed distance d (m) to its surface — positive
on the side where the membrane lives, negative inside the solid — and the unit normal n
pointing into the membrane's side (∇d where d is smooth).  A collider may move rigidly:
``motion(load) -> (3,)`` is a translation (m) applied to the whole body, so the same
collider serves a plate pressed by a displacement schedule.

* :class:`Plane`: the half-space {(p − o)·n < 0} is solid; ``motion`` defaults to moving
  the plane along its own normal by the load (the plate displacement).
* :class:`Cylinder`: infinite circular cylinder; ``side="inside"`` keeps the membrane
  inside a tube, ``"outside"`` outside a rod.
* :class:`WrinkledLumen`: the lumen of seed 001 (Appendix 1), the polar curve
  r(s) = meanR + aspectR·cos(wrinkles·s) extruded along z; membrane inside.  The
  distance is the Euclidean distance to the curve (not the radial difference), found by
  sampling the window of polar angle that can hold the nearest point and refining with
  Newton's method on the squared distance.
* :class:`TriangleMesh`: any closed, consistently wound triangle mesh; the membrane lives
  outside it.  Warp's BVH (float32) proposes the candidate faces, the closest point is
  then computed in float64 and the sign from angle-weighted pseudo-normals.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp

from .kernels import FORWARD_ONLY

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64

PLANE, CYLINDER, LUMEN, MESH, LUMEN_RADIAL = 0, 1, 2, 3, 4


@wp.struct
class ColliderParams:
    kind: int
    origin: wp.vec3d
    axis: wp.vec3d          # plane normal, or cylinder / lumen axis
    e1: wp.vec3d            # lumen: direction of polar angle 0
    e2: wp.vec3d
    offset: wp.vec3d        # current rigid translation
    radius: wp.float64      # cylinder radius, or lumen meanR
    side: wp.float64        # +1: membrane inside the cylinder / lumen, −1: outside
    amplitude: wp.float64   # lumen aspectR
    wrinkles: int
    samples: int            # lumen samples per wrinkle period
    mesh: wp.uint64
    points: wp.array(dtype=wp.vec3d)
    faces: wp.array(dtype=wp.vec3i)
    face_normals: wp.array(dtype=wp.vec3d)
    edge_normals: wp.array(dtype=wp.vec3d)    # 3 per face: edges (0,1), (1,2), (2,0)
    vertex_normals: wp.array(dtype=wp.vec3d)


# ---- lumen -----------------------------------------------------------------------
@wp.func
def lumen_d2(s: wp.float64, px: wp.float64, py: wp.float64, r0: wp.float64, a: wp.float64,
             k: wp.float64):
    """Squared distance from (px, py) to the curve point at angle s, and its s-derivatives."""
    r = r0 + a * wp.cos(k * s)
    dr = -a * k * wp.sin(k * s)
    ddr = -a * k * k * wp.cos(k * s)
    cs = wp.cos(s)
    sn = wp.sin(s)
    cx = r * cs
    cy = r * sn
    dcx = dr * cs - r * sn
    dcy = dr * sn + r * cs
    ddcx = ddr * cs - f64(2.0) * dr * sn - r * cs
    ddcy = ddr * sn + f64(2.0) * dr * cs - r * sn
    ex = cx - px
    ey = cy - py
    d2 = ex * ex + ey * ey
    g = f64(2.0) * (ex * dcx + ey * dcy)
    h = f64(2.0) * (dcx * dcx + dcy * dcy + ex * ddcx + ey * ddcy)
    return d2, g, h


@wp.func
def lumen_sdf_hessian(p: wp.vec3d, c: ColliderParams):
    """(d, n, ∇²d) of the Euclidean lumen distance.  With κ the curvature of the curve at
    the nearest point, signed with respect to n (κ > 0: the curve bends towards n), and t
    its unit tangent, the level sets of d are the parallel curves, so
    ∇n = −κ / (1 − κ d) t tᵀ (zero along the axis and along n).  1 − κ d > 0 for a true
    nearest point; it vanishes at a centre of curvature (the tip of the medial axis),
    where ∇²d is unbounded, so it is floored at 1e-9 there."""
    q = p - c.origin
    px = wp.dot(q, c.e1)
    py = wp.dot(q, c.e2)
    rho = wp.sqrt(px * px + py * py)
    theta = wp.atan2(py, px)
    r0 = c.radius
    a = c.amplitude
    k = f64(c.wrinkles)
    r_min = r0 - wp.abs(a)
    # the radial gap bounds the distance; points at polar offset Δ are at least
    # 2 sqrt(ρ r_min) sin(Δ/2) away, which bounds the window that can hold the nearest point
    bound = wp.abs(rho - (r0 + a * wp.cos(k * theta)))
    ratio = bound / (f64(2.0) * wp.sqrt(wp.max(rho * r_min, f64(1e-300))))
    window = f64(wp.pi)
    if ratio < f64(1.0):
        window = f64(2.0) * wp.asin(ratio) * f64(1.0000001) + f64(1e-12)
    period = f64(2.0 * wp.pi) / k
    n = int(f64(2.0) * window / period * f64(c.samples)) + 2
    best_s = theta
    best = f64(1e300)
    for j in range(n + 1):
        s = theta - window + f64(2.0) * window * f64(j) / f64(n)
        d2, g, h = lumen_d2(s, px, py, r0, a, k)
        if d2 < best:
            best = d2
            best_s = s
    ds = f64(2.0) * window / f64(n)
    lo = best_s - ds
    hi = best_s + ds
    s = best_s
    for it in range(40):
        d2, g, h = lumen_d2(s, px, py, r0, a, k)
        step = f64(0.0)
        if h > f64(0.0):
            step = -g / h
        else:
            step = -wp.sign(g) * ds * f64(0.25)
        s_new = wp.clamp(s + step, lo, hi)
        if wp.abs(s_new - s) < f64(1e-15) * (f64(1.0) + wp.abs(s)):
            s = s_new
            break
        s = s_new
    d2, g, h = lumen_d2(s, px, py, r0, a, k)
    r = r0 + a * wp.cos(k * s)
    dr = -a * k * wp.sin(k * s)
    ddr = -a * k * k * wp.cos(k * s)
    cs = wp.cos(s)
    sn = wp.sin(s)
    # tangent (dr cos − r sin, dr sin + r cos); its left normal points into the lumen
    tx = dr * cs - r * sn
    ty = dr * sn + r * cs
    tl = wp.sqrt(tx * tx + ty * ty)
    nx = -ty / tl
    ny = tx / tl
    inside = rho < r0 + a * wp.cos(k * theta)
    dist = wp.sqrt(d2)
    d = dist
    if not inside:
        d = -dist
    d = d * c.side
    nrm = (c.e1 * nx + c.e2 * ny) * c.side
    # curvature of the polar curve w.r.t. its left normal, then w.r.t. nrm
    kappa = (r * r + f64(2.0) * dr * dr - r * ddr) / (tl * tl * tl) * c.side
    t3 = (c.e1 * tx + c.e2 * ty) / tl
    denom = wp.max(f64(1.0) - kappa * d, f64(1e-9))
    hess = wp.outer(t3, t3) * (-kappa / denom)
    return d, nrm, hess


@wp.func
def lumen_radial_hessian(p: wp.vec3d, c: ColliderParams):
    """(d, ∇d, ∇²d) of the radial gap f = r_lumen(θ) − ρ (the ring model's measure of
    give).  In polar coordinates (f_ρ = −1, f_ρρ = f_ρθ = 0, f_θ = r', f_θθ = r''):
    ∇f = (r'/ρ) e_θ − e_ρ and ∇²f = (r''/ρ² − 1/ρ) e_θ e_θᵀ − r'/ρ² (e_ρ e_θᵀ + e_θ e_ρᵀ),
    zero along the axis; singular on the axis ρ = 0 (where d = r > 0, never a contact)."""
    q = p - c.origin
    px = wp.dot(q, c.e1)
    py = wp.dot(q, c.e2)
    rho = wp.max(wp.sqrt(px * px + py * py), f64(1e-300))
    theta = wp.atan2(py, px)
    k = f64(c.wrinkles)
    r = c.radius + c.amplitude * wp.cos(k * theta)
    dr = -c.amplitude * k * wp.sin(k * theta)
    ddr = -c.amplitude * k * k * wp.cos(k * theta)
    er = (c.e1 * px + c.e2 * py) / rho
    et = (c.e2 * px - c.e1 * py) / rho
    hess = wp.outer(et, et) * ((ddr / rho - f64(1.0)) / rho) - (wp.outer(er, et) + wp.outer(et, er)) * (
        dr / (rho * rho))
    return c.side * (r - rho), (et * (dr / rho) - er) * c.side, hess * c.side


# ---- triangle mesh -----------------------------------------------------------------
@wp.func
def closest_on_triangle(p: wp.vec3d, a: wp.vec3d, b: wp.vec3d, c: wp.vec3d):
    """Closest point on triangle abc (Ericson, Real-Time Collision Detection 5.1.5) and
    its feature: 0..2 vertex a/b/c, 3..5 edge ab/bc/ca, 6 face."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= f64(0.0) and d2 <= f64(0.0):
        return a, 0
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= f64(0.0) and d4 <= d3:
        return b, 1
    vc = d1 * d4 - d3 * d2
    if vc <= f64(0.0) and d1 >= f64(0.0) and d3 <= f64(0.0):
        return a + ab * (d1 / (d1 - d3)), 3
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= f64(0.0) and d5 <= d6:
        return c, 2
    vb = d5 * d2 - d1 * d6
    if vb <= f64(0.0) and d2 >= f64(0.0) and d6 <= f64(0.0):
        return a + ac * (d2 / (d2 - d6)), 5
    va = d3 * d6 - d5 * d4
    if va <= f64(0.0) and (d4 - d3) >= f64(0.0) and (d5 - d6) >= f64(0.0):
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), 4
    denom = f64(1.0) / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom), 6


@wp.func
def mesh_closest(q: wp.vec3d, c: ColliderParams):
    """Nearest point of the mesh to q (collider frame): squared distance, point, face, feature."""
    qf = wp.vec3(wp.float32(q[0]), wp.float32(q[1]), wp.float32(q[2]))
    hit = wp.mesh_query_point_no_sign(c.mesh, qf, wp.float32(1.0e30))
    fa = c.faces[hit.face]
    approx, feat0 = closest_on_triangle(q, c.points[fa[0]], c.points[fa[1]], c.points[fa[2]])
    # every face nearer than the float32 answer lies in this box
    r = wp.length(q - approx) * f64(1.0001) + f64(1e-9)
    rf = wp.float32(r)
    box = wp.mesh_query_aabb(c.mesh, qf - wp.vec3(rf, rf, rf), qf + wp.vec3(rf, rf, rf))
    face = int(0)
    best = f64(1e300)
    best_q = approx
    best_face = hit.face
    best_feat = feat0
    while wp.mesh_query_aabb_next(box, face):
        fi = c.faces[face]
        cp, feat = closest_on_triangle(q, c.points[fi[0]], c.points[fi[1]], c.points[fi[2]])
        dd = wp.length_sq(q - cp)
        if dd < best:
            best = dd
            best_q = cp
            best_face = face
            best_feat = feat
    return best, best_q, best_face, best_feat


@wp.func
def mesh_sdf_hessian(p: wp.vec3d, c: ColliderParams):
    """(d, n, ∇²d) of the mesh distance.  Face region: 0.  Vertex region (distance to a
    point): sgn (I − n nᵀ)/|q − c|.  Edge region (distance to a line of unit direction e):
    sgn (I − e eᵀ − n nᵀ)/|q − c|.  ∇²d jumps between regions (d is only C¹ there) and is
    unbounded on the surface at an edge or vertex; it is taken as 0 within 1e-14 m of it."""
    q = p - c.origin
    best, best_q, best_face, best_feat = mesh_closest(q, c)
    fi = c.faces[best_face]
    pn = c.face_normals[best_face]
    if best_feat < 3:
        pn = c.vertex_normals[fi[best_feat]]
    elif best_feat < 6:
        pn = c.edge_normals[3 * best_face + best_feat - 3]
    dist = wp.sqrt(best)
    v = q - best_q
    sgn = f64(1.0)
    if wp.dot(v, pn) < f64(0.0):
        sgn = f64(-1.0)
    nrm = c.face_normals[best_face]
    if dist > f64(1e-14):
        nrm = v * (sgn / dist)
    # ∇²d: 0 in a face region; the distance to a point / a line elsewhere
    hess = wp.mat33d()
    if best_feat < 6 and dist > f64(1e-14):
        proj = wp.identity(n=3, dtype=wp.float64) - wp.outer(nrm, nrm)
        if best_feat >= 3:
            e = best_feat - 3
            ev = c.points[fi[(e + 1) % 3]] - c.points[fi[e]]
            ev = ev / wp.length(ev)
            proj = proj - wp.outer(ev, ev)
        hess = proj * (sgn / dist)
    return sgn * dist, nrm, hess


@wp.func
def signed_distance_hessian(p_world: wp.vec3d, c: ColliderParams):
    """(d, n, ∇²d) of collider ``c`` at world point p: the distance, its gradient and its
    Hessian ∇n (3×3, symmetric), where d is twice differentiable.

    plane: 0.  cylinder: −side (I − a aᵀ − n nᵀ)/ρ (0 on the axis, where it is singular).
    lumen, radial lumen, mesh: see :func:`lumen_sdf_hessian`, :func:`lumen_radial_hessian`,
    :func:`mesh_sdf_hessian`."""
    p = p_world - c.offset
    if c.kind == 0:
        return wp.dot(p - c.origin, c.axis), c.axis, wp.mat33d()
    if c.kind == 1:
        q = p - c.origin
        radial = q - c.axis * wp.dot(q, c.axis)
        rho = wp.length(radial)
        er = c.e1
        hess = wp.mat33d()
        if rho > f64(0.0):
            er = radial / rho
            hess = (wp.identity(n=3, dtype=wp.float64) - wp.outer(c.axis, c.axis) - wp.outer(er, er)) * (
                -c.side / rho)
        return c.side * (c.radius - rho), -c.side * er, hess
    if c.kind == 2:
        return lumen_sdf_hessian(p, c)
    if c.kind == 4:
        return lumen_radial_hessian(p, c)
    return mesh_sdf_hessian(p, c)


@wp.func
def signed_distance(p_world: wp.vec3d, c: ColliderParams):
    """(d, n) of collider ``c`` at world point p, accounting for its current translation."""
    d, n, hess = signed_distance_hessian(p_world, c)
    return d, n


@wp.kernel
def query_kernel(x: wp.array(dtype=wp.vec3d), c: ColliderParams, d: wp.array(dtype=wp.float64),
                 n: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    di, ni = signed_distance(x[i], c)
    d[i] = di
    n[i] = ni


@wp.kernel
def query_hessian_kernel(x: wp.array(dtype=wp.vec3d), c: ColliderParams, d: wp.array(dtype=wp.float64),
                         n: wp.array(dtype=wp.vec3d), h: wp.array(dtype=wp.mat33d)):
    i = wp.tid()
    di, ni, hi = signed_distance_hessian(x[i], c)
    d[i] = di
    n[i] = ni
    h[i] = hi


def _unit(v, what):
    v = np.asarray(v, float).reshape(3)
    norm = np.linalg.norm(v)
    if not np.isfinite(norm) or norm == 0:
        raise ValueError(f"{what} must be a non-zero vector, got {v}")
    return v / norm


def _perpendicular(a):
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


class Collider:
    """Base: holds the Warp parameter struct and the rigid motion."""

    name = "collider"

    def __init__(self, kind: int, motion: Callable[[float], np.ndarray] | None, device=None):
        self.device = device
        self.motion = motion
        p = ColliderParams()
        p.kind = kind
        for attr in ("origin", "axis", "e1", "e2", "offset"):
            setattr(p, attr, wp.vec3d(0.0, 0.0, 0.0))
        p.radius = f64(0.0)
        p.side = f64(1.0)
        p.amplitude = f64(0.0)
        p.wrinkles = 0
        p.samples = 0
        p.mesh = wp.uint64(0)
        empty3 = wp.zeros(1, dtype=wp.vec3d, device=device)
        p.points, p.face_normals, p.edge_normals, p.vertex_normals = empty3, empty3, empty3, empty3
        p.faces = wp.zeros(1, dtype=wp.vec3i, device=device)
        self.params = p  # the collider at load 0; params_at poses it

    def offset_at(self, load: float) -> np.ndarray:
        """Translation (m) of the collider at this value of the load parameter."""
        if self.motion is None:
            return np.zeros(3)
        return np.asarray(self.motion(float(load)), float).reshape(3)

    def params_at(self, load: float) -> ColliderParams:
        """The Warp parameters of the collider posed at ``load`` (a new struct: the
        collider itself never moves)."""
        p = ColliderParams()
        for name in ColliderParams.vars:
            setattr(p, name, getattr(self.params, name))
        p.offset = wp.vec3d(*self.offset_at(load))
        return p

    def query(self, x, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (n,) and unit normals (n, 3) at points x (n, 3), m, with the
        collider posed at ``load``."""
        xw = x if isinstance(x, wp.array) else wp.array(np.asarray(x, float).reshape(-1, 3), dtype=wp.vec3d,
                                                         device=self.device)
        d = wp.zeros(len(xw), dtype=f64, device=self.device)
        n = wp.zeros(len(xw), dtype=wp.vec3d, device=self.device)
        wp.launch(query_kernel, dim=len(xw), inputs=[xw, self.params_at(load), d, n], device=self.device)
        return d.numpy(), n.numpy()


class Plane(Collider):
    """Rigid plane through ``point`` with unit ``normal`` pointing towards the membrane.

    By default the load parameter is the plane's displacement along its normal (m), so a
    plate pressed into the balloon by s has moved s towards it.
    """

    name = "plane"

    def __init__(self, point, normal, motion: Callable[[float], np.ndarray] | str | None = "normal", device=None):
        n = _unit(normal, "plane normal")
        if isinstance(motion, str):
            if motion != "normal":
                raise ValueError(f"unknown plane motion {motion!r}; give 'normal', None or a callable")
            motion = lambda s, n=n: s * n
        super().__init__(PLANE, motion, device)
        self.params.origin = wp.vec3d(*np.asarray(point, float).reshape(3))
        self.params.axis = wp.vec3d(*n)
        self.normal = n


class Cylinder(Collider):
    """Infinite circular cylinder of ``radius`` (m) about the line (``point``, ``axis``)."""

    name = "cylinder"

    def __init__(self, radius: float, point=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), side: str = "inside",
                 motion=None, device=None):
        if not np.isfinite(radius) or radius <= 0:
            raise ValueError(f"cylinder radius must be positive, got {radius}")
        if side not in ("inside", "outside"):
            raise ValueError(f"cylinder side must be 'inside' or 'outside', got {side!r}")
        super().__init__(CYLINDER, motion, device)
        a = _unit(axis, "cylinder axis")
        e1, e2 = _perpendicular(a)
        p = self.params
        p.origin, p.axis, p.e1, p.e2 = (wp.vec3d(*v) for v in (np.asarray(point, float), a, e1, e2))
        p.radius = f64(radius)
        p.side = f64(1.0 if side == "inside" else -1.0)


class WrinkledLumen(Collider):
    """Seed 001's wrinkled lumen: r(s) = mean_radius + amplitude·cos(wrinkles·s), membrane inside.

    Polar angle s is measured from ``e1`` (default the x axis) about ``axis`` (default z).
    ``distance="euclidean"`` (default) is the exact distance to the curve with its unit
    normal.  ``"radial"`` is the radial gap r(θ) − ρ with its gradient as the normal (not of
    unit length): the give of a wall that moves radially, smooth at any depth, for
    compliant walls (the Euclidean distance has kinks deep inside a wrinkle tip).
    """

    name = "wrinkled_lumen"

    def __init__(self, mean_radius: float, amplitude: float, wrinkles: int, point=(0.0, 0.0, 0.0),
                 axis=(0.0, 0.0, 1.0), e1=(1.0, 0.0, 0.0), samples: int = 32, motion=None, device=None,
                 distance: str = "euclidean"):
        if distance not in ("euclidean", "radial"):
            raise ValueError(f"lumen distance must be 'euclidean' or 'radial', got {distance!r}")
        if not np.isfinite(mean_radius) or mean_radius <= 0:
            raise ValueError(f"lumen mean radius must be positive, got {mean_radius}")
        if not np.isfinite(amplitude) or amplitude < 0 or amplitude >= mean_radius:
            raise ValueError(f"lumen wrinkle amplitude must lie in [0, mean radius), got {amplitude}")
        if int(wrinkles) != wrinkles or wrinkles < 1:
            raise ValueError(f"number of wrinkles must be a positive integer, got {wrinkles}")
        super().__init__(LUMEN if distance == "euclidean" else LUMEN_RADIAL, motion, device)
        a = _unit(axis, "lumen axis")
        u = np.asarray(e1, float) - a * np.dot(e1, a)
        u = _unit(u, "lumen e1 (perpendicular to the axis)")
        p = self.params
        p.origin, p.axis, p.e1, p.e2 = (wp.vec3d(*v) for v in (np.asarray(point, float), a, u, np.cross(a, u)))
        p.radius, p.amplitude = f64(mean_radius), f64(amplitude)
        p.wrinkles, p.samples = int(wrinkles), int(samples)
        self.mean_radius, self.amplitude, self.wrinkles = float(mean_radius), float(amplitude), int(wrinkles)

    def curve(self, s) -> np.ndarray:
        """Points of the lumen curve at polar angles s in its cross-section (x, y), m."""
        s = np.asarray(s, float)
        r = self.mean_radius + self.amplitude * np.cos(self.wrinkles * s)
        return np.stack([r * np.cos(s), r * np.sin(s)], -1)


def _pseudo_normals(v: np.ndarray, f: np.ndarray):
    """Face, edge and angle-weighted vertex pseudo-normals (Bærentzen & Aanæs 2005)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    fn = np.cross(b - a, c - a)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    vn = np.zeros_like(v)
    for k in range(3):
        p0, p1, p2 = v[f[:, k]], v[f[:, (k + 1) % 3]], v[f[:, (k + 2) % 3]]
        u1 = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1, keepdims=True)
        u2 = (p2 - p0) / np.linalg.norm(p2 - p0, axis=1, keepdims=True)
        ang = np.arccos(np.clip(np.sum(u1 * u2, 1), -1, 1))
        np.add.at(vn, f[:, k], ang[:, None] * fn)
    edges = {}
    for fi, tri in enumerate(f):
        for k in range(3):
            key = tuple(sorted((tri[k], tri[(k + 1) % 3])))
            edges.setdefault(key, []).append(fi)
    bad = [e for e, fs in edges.items() if len(fs) != 2]
    if bad:
        raise ValueError(f"collider mesh is not closed and manifold: {len(bad)} edges without exactly two faces")
    en = np.zeros((len(f), 3, 3))
    for fi, tri in enumerate(f):
        for k in range(3):
            key = tuple(sorted((tri[k], tri[(k + 1) % 3])))
            en[fi, k] = fn[edges[key][0]] + fn[edges[key][1]]
    return fn, en.reshape(-1, 3), vn


class TriangleMesh(Collider):
    """A closed triangle mesh (vertices (n, 3) m, faces (m, 3) wound outwards); membrane outside."""

    name = "triangle_mesh"

    def __init__(self, vertices, faces, motion=None, device=None):
        v = np.ascontiguousarray(vertices, dtype=float)
        f = np.ascontiguousarray(faces, dtype=np.int32)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
            raise ValueError("collider mesh needs vertices (n, 3) and at least 4 faces (m, 3)")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError("collider mesh faces name vertices that do not exist")
        fn, en, vn = _pseudo_normals(v, f)
        vol = np.sum(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6.0
        if vol <= 0:
            raise ValueError("collider mesh is wound inwards (negative enclosed volume): flip its faces")
        super().__init__(MESH, motion, device)
        self._mesh = wp.Mesh(points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=device),
                             indices=wp.array(f.ravel(), dtype=wp.int32, device=device))
        p = self.params
        p.mesh = self._mesh.id
        p.points = wp.array(v, dtype=wp.vec3d, device=device)
        p.faces = wp.array(f, dtype=wp.vec3i, device=device)
        p.face_normals = wp.array(fn, dtype=wp.vec3d, device=device)
        p.edge_normals = wp.array(en, dtype=wp.vec3d, device=device)
        p.vertex_normals = wp.array(vn, dtype=wp.vec3d, device=device)
        self.vertices, self.faces = v, f

    @classmethod
    def from_file(cls, path: str, **kw) -> "TriangleMesh":
        import trimesh

        m = trimesh.load(path, force="mesh")
        return cls(m.vertices, m.faces, **kw)


COLLIDERS = {"plane": Plane, "cylinder": Cylinder, "wrinkled_lumen": WrinkledLumen, "triangle_mesh": TriangleMesh}


def make_collider(kind: str, **params) -> Collider:
    """Build a collider by name, rejecting parameters it does not take."""
    import inspect

    if kind not in COLLIDERS:
        raise ValueError(f"unknown collider {kind!r}; choose one of {sorted(COLLIDERS)}")
    cls = COLLIDERS[kind]
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self"}
    unknown = set(params) - accepted
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)} for collider {kind!r}; "
                         f"it takes {sorted(accepted)}")
    return cls(**params)
