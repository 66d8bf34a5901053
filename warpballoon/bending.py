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

from .kernels import FORWARD_ONLY
from .materials import Material
from .mesh import Mesh, check_mesh
from .model import Term, put_block

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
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


@wp.func
def theta_hessian_column(g3: wp.vec3d, g4: wp.vec3d, ta: wp.float64, tb: wp.float64, d3: wp.mat33d,
                         d4: wp.mat33d, dta: wp.vec3d, dtb: wp.vec3d):
    """Blocks ∂g_i/∂x_j (i = 1..4) of ∇²θ for one node j, from ∂g3/∂x_j, ∂g4/∂x_j,
    ∂ta/∂x_j and ∂tb/∂x_j by the product rule on g1 and g2 of :func:`dihedral`."""
    one = f64(1.0)
    c = wp.outer(g3, dta) + wp.outer(g4, dtb)
    return d3 * (ta - one) + d4 * (tb - one) + c, -(d3 * ta + d4 * tb + c), d3, d4


@wp.kernel
def bending_hessian_kernel(x: wp.array(dtype=wp.vec3d), hinge: wp.array(dtype=wp.vec4i),
                           k: wp.array(dtype=wp.float64), theta0: wp.array(dtype=wp.float64),
                           mirror: wp.array(dtype=int), pp: wp.array(dtype=wp.vec3d),
                           pn: wp.array(dtype=wp.vec3d), hess: wp.array3d(dtype=wp.float64)):
    """Closed-form 12×12 hinge Hessian 2k (∇θ ∇θᵀ + (θ − θ̄) ∇²θ).

    ∇²θ is the exact derivative of the gradient of :func:`dihedral`: with e = x2 − x1,
    a = x3 − x1, b = x4 − x1, n_a = e × a, n_b = b × e, g3 = −|e| n_a/|n_a|² and
    ∂(n/|n|²)/∂n = (I − 2 n nᵀ/|n|²)/|n|², so ∂g3/∂x_j = −(n_a/|n_a|²) ∂|e|/∂x_j
    − |e| (I − 2 u_a u_aᵀ)/|n_a|² ∂n_a/∂x_j with the cross-product matrices ∂n_a/∂x_j
    (likewise g4), and g1, g2 follow by the product rule through ta, tb.  A mirror hinge
    (y4 = R x3 + c, R = I − 2 pn pnᵀ) folds its x4 rows and columns into x3's.
    """
    h = wp.tid()
    i = hinge[h]
    x1 = x[i[0]]
    x2 = x[i[1]]
    x3 = x[i[2]]
    x4 = x[i[3]]
    two = f64(2.0)
    if mirror[h] == 1:
        x4 = x3 - pn[h] * (two * wp.dot(x3 - pp[h], pn[h]))
    theta, g1, g2, g3, g4 = dihedral(x1, x2, x3, x4)
    e = x2 - x1
    a = x3 - x1
    b = x4 - x1
    ee = wp.dot(e, e)
    le = wp.sqrt(ee)
    na = wp.cross(e, a)
    nb = wp.cross(b, e)
    la2 = wp.dot(na, na)
    lb2 = wp.dot(nb, nb)
    eye = wp.identity(n=3, dtype=wp.float64)
    ma = (eye - wp.outer(na, na) * (two / la2)) * (le / la2)
    mb = (eye - wp.outer(nb, nb) * (two / lb2)) * (le / lb2)
    sa = wp.skew(a)
    sb = wp.skew(b)
    se = wp.skew(e)
    pa = wp.outer(na, e) * (f64(1.0) / (la2 * le))
    pb = wp.outer(nb, e) * (f64(1.0) / (lb2 * le))
    zm = wp.mat33d()
    zv = wp.vec3d()
    ta = wp.dot(a, e) / ee
    tb = wp.dot(b, e) / ee
    # ∂g3/∂x_j, ∂g4/∂x_j, ∂ta/∂x_j, ∂tb/∂x_j for j = 1..4
    t11, t21, t31, t41 = theta_hessian_column(g3, g4, ta, tb, pa - ma * (sa - se), pb - mb * (se - sb),
                                              (e * (two * ta - f64(1.0)) - a) / ee,
                                              (e * (two * tb - f64(1.0)) - b) / ee)
    t12, t22, t32, t42 = theta_hessian_column(g3, g4, ta, tb, ma * sa - pa, -(pb + mb * sb),
                                              (a - e * (two * ta)) / ee, (b - e * (two * tb)) / ee)
    t13, t23, t33, t43 = theta_hessian_column(g3, g4, ta, tb, -(ma * se), zm, e / ee, zv)
    t14, t24, t34, t44 = theta_hessian_column(g3, g4, ta, tb, zm, mb * se, zv, e / ee)
    s1 = two * k[h]
    s2 = s1 * (theta - theta0[h])
    h11 = wp.outer(g1, g1) * s1 + t11 * s2
    h12 = wp.outer(g1, g2) * s1 + t12 * s2
    h13 = wp.outer(g1, g3) * s1 + t13 * s2
    h14 = wp.outer(g1, g4) * s1 + t14 * s2
    h21 = wp.outer(g2, g1) * s1 + t21 * s2
    h22 = wp.outer(g2, g2) * s1 + t22 * s2
    h23 = wp.outer(g2, g3) * s1 + t23 * s2
    h24 = wp.outer(g2, g4) * s1 + t24 * s2
    h31 = wp.outer(g3, g1) * s1 + t31 * s2
    h32 = wp.outer(g3, g2) * s1 + t32 * s2
    h33 = wp.outer(g3, g3) * s1 + t33 * s2
    h34 = wp.outer(g3, g4) * s1 + t34 * s2
    h41 = wp.outer(g4, g1) * s1 + t41 * s2
    h42 = wp.outer(g4, g2) * s1 + t42 * s2
    h43 = wp.outer(g4, g3) * s1 + t43 * s2
    h44 = wp.outer(g4, g4) * s1 + t44 * s2
    if mirror[h] == 1:
        rm = eye - wp.outer(pn[h], pn[h]) * two
        h13 = h13 + h14 * rm
        h23 = h23 + h24 * rm
        h31 = h31 + rm * h41
        h32 = h32 + rm * h42
        h33 = h33 + h34 * rm + rm * h43 + rm * h44 * rm
        h14 = zm
        h24 = zm
        h34 = zm
        h41 = zm
        h42 = zm
        h43 = zm
        h44 = zm
    put_block(hess, h, 0, 0, h11)
    put_block(hess, h, 0, 1, h12)
    put_block(hess, h, 0, 2, h13)
    put_block(hess, h, 0, 3, h14)
    put_block(hess, h, 1, 0, h21)
    put_block(hess, h, 1, 1, h22)
    put_block(hess, h, 1, 2, h23)
    put_block(hess, h, 1, 3, h24)
    put_block(hess, h, 2, 0, h31)
    put_block(hess, h, 2, 1, h32)
    put_block(hess, h, 2, 2, h33)
    put_block(hess, h, 2, 3, h34)
    put_block(hess, h, 3, 0, h41)
    put_block(hess, h, 3, 1, h42)
    put_block(hess, h, 3, 2, h43)
    put_block(hess, h, 3, 3, h44)


def plate_stiffness(material: Material, thickness: float) -> float:
    """D = E H³ / 12(1 − ν²) with E = 3 μ0, ν = 1/2 (incompressible): μ0 H³ / 3, N·m."""
    return material.shear_modulus * thickness ** 3 / 3.0


class BendingTerm(Term):
    """Hinge bending energy of a mesh; ``mirror_planes`` are (point, normal) symmetry planes;
    ``first_node`` places the mesh in a Model of several bodies (the global number of its
    node 0)."""

    name = "bending"

    def __init__(self, mesh: Mesh, material: Material, thickness: float, mirror_planes=(),
                 stiffness: float | None = None, device=None, first_node: int = 0):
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
        self.theta0 = self.angles(wa(x, wp.vec3d))  # on the mesh's own numbers and positions
        self.first_node = int(first_node)
        if self.first_node:
            self.hinges_np = h + self.first_node
            self.hinge = wa(self.hinges_np, wp.vec4i)

    def angles(self, x: wp.array) -> wp.array:
        """Hinge angles θ (rad) at positions x (the Model's nodes)."""
        theta = wp.zeros(len(self.hinge), dtype=f64, device=self.device)
        wp.launch(hinge_angle_kernel, dim=len(self.hinge), inputs=[x, self.hinge, self.mirror, self.pp, self.pn, theta],
                  device=self.device)
        return theta

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control=None, history=None) -> None:
        wp.launch(bending_forces_kernel, dim=len(self.hinge),
                  inputs=[x, self.hinge, self.k, self.theta0, self.mirror, self.pp, self.pn, energy, f],
                  device=self.device)

    def hessian_blocks(self, x: wp.array, control=None, history=None) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form 12×12 Hessian of each hinge's energy, and the hinges' nodes."""
        hb = wp.empty((len(self.hinge), 12, 12), dtype=f64, device=self.device)
        wp.launch(bending_hessian_kernel, dim=len(self.hinge),
                  inputs=[x, self.hinge, self.k, self.theta0, self.mirror, self.pp, self.pn, hb],
                  device=self.device)
        return hb.numpy(), self.hinges_np
