"""Discrete-shell bending energy on mesh hinges (Warp, float64); optional, off by default.

Each hinge is an edge e with its two adjacent triangles; θ is the angle between their
normals (positive where the surface is convex towards its normals' side).  As in the
discrete shells of Grinspun et al. (2003)

    E = Σ_hinges D |ē|² / (2 Ā) · (θ − θ̄)²,

with |ē| the reference edge length, Ā the reference area of the two triangles and θ̄
the reference angle.  The factor 1/2 is set so that a sheet of near-equilateral
triangles rolled onto a cylinder has the plate energy ∫ D/2 κ² dA in the limit, for any
orientation of the mesh (tests/test_bending.py measures it).  Doubly curved bending
then has the limit ∫ D/2 (κ1² + κ2² + 2 ν_eff κ1 κ2) dA with ν_eff = −1/3, measured
the same way: the hinge model's Gaussian-curvature term is not the ν = 1/2 plate's.
D is the plate stiffness E H³ / 12(1 − ν²) with the small-strain modulus E = 3 μ0 and
ν = 1/2 of an incompressible sheet, at the reference thickness.  The angles are
compared, not curvatures, so a uniform scaling of a curved reference costs nothing.
This is a lumped bending model whose job is to regularise slack or compressed regions
and to compare plate and membrane behaviour, not a finite-strain shell.

Edges on a symmetry plane get the hinge they have with their mirror image (the wing
reflected in the plane) at half weight, so a partial model has the bending energy of
its share of the whole.  Units: m, N·m (D), J.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .materials import Material
from .mesh import Mesh, check_mesh

f64 = wp.float64


@wp.func
def dihedral(x1: wp.vec3d, x2: wp.vec3d, x3: wp.vec3d, x4: wp.vec3d):
    """Hinge angle θ of triangles (x1, x2, x3) and (x2, x1, x4) and its gradient.

    ∂θ/∂x3 = −n_a/h_a and ∂θ/∂x4 = −n_b/h_b (h: height of the wing over the edge line);
    the edge nodes take what keeps θ invariant to rigid motions, split by where the
    wings' feet lie along the edge.
    """
    e = x2 - x1
    ee = wp.dot(e, e)
    na = wp.cross(e, x3 - x1)
    nb = wp.cross(x4 - x2, e)
    la = wp.length(na)
    lb = wp.length(nb)
    ua = na / la
    ub = nb / lb
    theta = wp.atan2(wp.dot(wp.cross(ua, ub), e) / wp.sqrt(ee), wp.dot(ua, ub))
    le = wp.sqrt(ee)
    g3 = ua * (-le / la)
    g4 = ub * (-le / lb)
    ta = wp.dot(x3 - x1, e) / ee
    tb = wp.dot(x4 - x1, e) / ee
    one = f64(1.0)
    g1 = g3 * (ta - one) + g4 * (tb - one)
    g2 = g3 * (-ta) + g4 * (-tb)
    return theta, g1, g2, g3, g4


@wp.func
def hinge_gradient(x1: wp.vec3d, x2: wp.vec3d, x3: wp.vec3d, x4: wp.vec3d, k: wp.float64,
                   theta0: wp.float64, mirror: int, pp: wp.vec3d, pn: wp.vec3d):
    """Energy k (θ − θ̄)² and its gradient; with ``mirror`` the wing x4 is x3 reflected
    in the plane (point pp, unit normal pn) and its gradient goes to x3."""
    y4 = x4
    if mirror == 1:
        y4 = x3 - pn * (f64(2.0) * wp.dot(x3 - pp, pn))
    theta, g1, g2, g3, g4 = dihedral(x1, x2, x3, y4)
    d = theta - theta0
    s = f64(2.0) * k * d
    if mirror == 1:
        g3 = g3 + g4 - pn * (f64(2.0) * wp.dot(g4, pn))
        g4 = wp.vec3d()
    return k * d * d, g1 * s, g2 * s, g3 * s, g4 * s


@wp.kernel
def hinge_angle_kernel(x: wp.array(dtype=wp.vec3d), hinge: wp.array(dtype=wp.vec4i),
                       mirror: wp.array(dtype=int), pp: wp.array(dtype=wp.vec3d),
                       pn: wp.array(dtype=wp.vec3d), theta: wp.array(dtype=wp.float64)):
    h = wp.tid()
    i = hinge[h]
    m = mirror[h]
    x4 = x[i[3]]
    if m == 1:
        x4 = x[i[2]] - pn[h] * (f64(2.0) * wp.dot(x[i[2]] - pp[h], pn[h]))
    t, g1, g2, g3, g4 = dihedral(x[i[0]], x[i[1]], x[i[2]], x4)
    theta[h] = t


@wp.kernel
def bending_forces_kernel(x: wp.array(dtype=wp.vec3d), hinge: wp.array(dtype=wp.vec4i),
                          k: wp.array(dtype=wp.float64), theta0: wp.array(dtype=wp.float64),
                          mirror: wp.array(dtype=int), pp: wp.array(dtype=wp.vec3d),
                          pn: wp.array(dtype=wp.vec3d), energy: wp.array(dtype=wp.float64),
                          f: wp.array(dtype=wp.vec3d)):
    h = wp.tid()
    i = hinge[h]
    e, g1, g2, g3, g4 = hinge_gradient(x[i[0]], x[i[1]], x[i[2]], x[i[3]], k[h], theta0[h], mirror[h],
                                       pp[h], pn[h])
    wp.atomic_add(energy, 0, e)
    wp.atomic_sub(f, i[0], g1)
    wp.atomic_sub(f, i[1], g2)
    wp.atomic_sub(f, i[2], g3)
    wp.atomic_sub(f, i[3], g4)


@wp.kernel
def bending_hessian_kernel(x: wp.array(dtype=wp.vec3d), hinge: wp.array(dtype=wp.vec4i),
                           k: wp.array(dtype=wp.float64), theta0: wp.array(dtype=wp.float64),
                           mirror: wp.array(dtype=int), pp: wp.array(dtype=wp.vec3d),
                           pn: wp.array(dtype=wp.vec3d), rel_step: wp.float64,
                           hess: wp.array3d(dtype=wp.float64)):
    """12×12 hinge Hessian by central differences of the exact gradient (as the membrane's)."""
    h = wp.tid()
    i = hinge[h]
    step = rel_step * wp.length(x[i[1]] - x[i[0]])
    inv = f64(0.5) / step
    for col in range(12):
        node = col // 3
        d = wp.vec3d()
        d[col % 3] = step
        p = wp.vec3d()
        a = wp.vec3d()
        b = wp.vec3d()
        c = wp.vec3d()
        ea, a1, a2, a3, a4 = hinge_gradient(x[i[0]] + wp.where(node == 0, d, p), x[i[1]] + wp.where(node == 1, d, p),
                                            x[i[2]] + wp.where(node == 2, d, p), x[i[3]] + wp.where(node == 3, d, p),
                                            k[h], theta0[h], mirror[h], pp[h], pn[h])
        eb, b1, b2, b3, b4 = hinge_gradient(x[i[0]] - wp.where(node == 0, d, p), x[i[1]] - wp.where(node == 1, d, p),
                                            x[i[2]] - wp.where(node == 2, d, p), x[i[3]] - wp.where(node == 3, d, p),
                                            k[h], theta0[h], mirror[h], pp[h], pn[h])
        for r in range(3):
            hess[h, r, col] = (a1[r] - b1[r]) * inv
            hess[h, 3 + r, col] = (a2[r] - b2[r]) * inv
            hess[h, 6 + r, col] = (a3[r] - b3[r]) * inv
            hess[h, 9 + r, col] = (a4[r] - b4[r]) * inv


def plate_stiffness(material: Material, thickness: float) -> float:
    """D = E H³ / 12(1 − ν²) with E = 3 μ0, ν = 1/2 (incompressible): μ0 H³ / 3, N·m."""
    return material.shear_modulus * thickness ** 3 / 3.0


class BendingTerm:
    """Hinge bending energy of a mesh; ``mirror_planes`` are (point, normal) symmetry planes."""

    name = "bending"

    def __init__(self, mesh: Mesh, material: Material, thickness: float, mirror_planes=(),
                 stiffness: float | None = None, device=None):
        check_mesh(mesh)
        if not np.isfinite(thickness) or thickness <= 0:
            raise ValueError(f"thickness must be positive, got {thickness} m")
        self.device = device
        self.stiffness = plate_stiffness(material, thickness) if stiffness is None else float(stiffness)
        if not np.isfinite(self.stiffness) or self.stiffness < 0:
            raise ValueError(f"bending stiffness must be >= 0, got {self.stiffness} N·m")
        interior, boundary = mesh.hinges()
        x = mesh.vertices
        scale = np.ptp(x, axis=0).max()
        hinges, mirror, points, normals, weight = [interior], [np.zeros(len(interior), int)], \
            [np.zeros((len(interior), 3))], [np.zeros((len(interior), 3))], [np.ones(len(interior))]
        for point, normal in mirror_planes:
            n = np.asarray(normal, float) / np.linalg.norm(normal)
            q = np.asarray(point, float)
            on = np.all(np.abs((x[boundary[:, :2]] - q) @ n) < 1e-9 * scale, axis=1)
            b = boundary[on]
            hinges.append(np.column_stack([b, b[:, 2]]))
            mirror.append(np.ones(len(b), int))
            points.append(np.tile(q, (len(b), 1)))
            normals.append(np.tile(n, (len(b), 1)))
            weight.append(np.full(len(b), 0.5))
        self.hinges_np = np.concatenate(hinges).astype(np.int32)
        w = np.concatenate(weight)
        h = self.hinges_np
        edge2 = np.sum((x[h[:, 1]] - x[h[:, 0]]) ** 2, axis=1)
        # Reference area of the two triangles (a mirrored hinge has its wing twice).
        tri_area = 0.5 * np.linalg.norm(np.cross(x[h[:, 1]] - x[h[:, 0]], x[h[:, 2]] - x[h[:, 0]]), axis=1) \
            + 0.5 * np.linalg.norm(np.cross(x[h[:, 1]] - x[h[:, 0]], x[h[:, 3]] - x[h[:, 0]]), axis=1)
        k = w * self.stiffness * edge2 / (2.0 * tri_area)
        wa = lambda a, dt: wp.array(a, dtype=dt, device=device)
        self.hinge = wa(h, wp.vec4i)
        self.k = wa(k, f64)
        self.mirror = wa(np.concatenate(mirror).astype(np.int32), int)
        self.pp = wa(np.concatenate(points), wp.vec3d)
        self.pn = wa(np.concatenate(normals), wp.vec3d)
        self.theta0 = self.angles(wa(x, wp.vec3d))

    def angles(self, x: wp.array) -> wp.array:
        """Hinge angles θ (rad) at positions x."""
        theta = wp.zeros(len(self.hinge), dtype=f64, device=self.device)
        wp.launch(hinge_angle_kernel, dim=len(self.hinge), inputs=[x, self.hinge, self.mirror, self.pp, self.pn, theta],
                  device=self.device)
        return theta

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array) -> None:
        wp.launch(bending_forces_kernel, dim=len(self.hinge),
                  inputs=[x, self.hinge, self.k, self.theta0, self.mirror, self.pp, self.pn, energy, f],
                  device=self.device)

    def hessian_blocks(self, x: wp.array, rel_step: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
        hb = wp.zeros((len(self.hinge), 12, 12), dtype=f64, device=self.device)
        wp.launch(bending_hessian_kernel, dim=len(self.hinge),
                  inputs=[x, self.hinge, self.k, self.theta0, self.mirror, self.pp, self.pn, f64(rel_step), hb],
                  device=self.device)
        return hb.numpy(), self.hinges_np
