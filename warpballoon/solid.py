"""The vessel wall as a solid: generalized plane strain at a fixed axial stretch λz, two
HGO layers, incompressible by mean dilatation (Warp, float64).  SI units: m, Pa, N, J.

Kinematics.  The cross-section lies in the plane z = 0; every point keeps the axial
stretch λz, so F = diag(F₂D, λz) with F₂D the in-plane gradient of a linear triangle.
The modelled slice is ``length`` long once stretched, so its reference length is
L0 = length / λz and a triangle of reference area A0 holds the energy L0 A0 W.

Material (seed 001 eqs. 30, 39–40): per layer
    W = c (Ī1 − 3) + 2 · k1/(2 k2) [exp(k2 (I4 − 1)²) − 1],     Ī1 = J^(−2/3) I1,
    I4 = I6 = cos²β |F₂D e_t|² + sin²β λz²   (both families at ±β to the axis),
with e_t the reference in-plane direction that follows the lumen (:func:`fibre_directions`);
fibres carry no compression (I4 ≤ 1 adds nothing).  The fibre invariant uses the unsplit
F, as the seed recommends against the auxetic artefact of the split form.  With J = 1
the Cauchy stress is σ = −P + 2c B + …, so the shear modulus is 2c.

Elements and incompressibility: Q1/P0 mean dilatation on the mapped mesh.  Bilinear
quadrilaterals carry the deviatoric and fibre energies at 2×2 Gauss points; the volume
term L0 A0q κ/2 (J̄ − 1)² uses J̄ = λz a_q / A0q, the quadrilateral's mean dilatation (a_q
its deformed area), one constraint per element, which does not lock.  (Linear triangles
paired in quadrilaterals with the same constraint were tried first: they converged to
the exact tube within 0.1 % at small inflation, but grew mesh-scale modes in the soft
loose layer that tangential refinement made worse.)
κ is a penalty: J̄ − 1 ≈ −p/κ, so ``bulk_modulus`` 50 MPa keeps J̄ within 3·10⁻⁴ of 1
at 15 kPa.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import warp as wp

from .kernels import FORWARD_ONLY
from .materials import UrethraWall
from .membrane import accumulate_kernel
from .mesh import Mesh
from .model import Term

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64
mat42d = wp.types.matrix(shape=(4, 2), dtype=wp.float64)


# ---- geometry and mesh ----------------------------------------------------------------
def lumen_radius(theta, mean_radius: float, aspect: float, wrinkles: int):
    """Reference lumen r(θ) = meanR + aspectR cos(N θ) (seed 001 eqs. 17–18), m."""
    return mean_radius + aspect * np.cos(wrinkles * np.asarray(theta, float))


def sector_angle(wrinkles: int) -> float:
    """The modelled sector, valley (θ = 0) to wrinkle tip (θ = π/N): half a wrinkle period,
    bounded by two symmetry planes; a quarter for a round lumen given fewer than 2."""
    return np.pi / max(int(wrinkles), 2)


@dataclass(frozen=True)
class TissueMesh:
    """A mapped mesh of the wall sector (reference, ex-vivo configuration).

    ``mesh`` holds the nodes (z = 0) and triangles, with node sets ``lumen`` (ordered from
    θ = 0 to the sector angle), ``outer``, ``symmetry_0`` (θ = 0), ``symmetry_1``;
    ``quads`` (q, 4) are counter-clockwise node quadruples and ``quad_triangles`` (q, 2)
    the two triangles of each; ``layer`` is 0 (dense) or 1 (loose) per quadrilateral and
    ``fibre`` its unit in-plane fibre-frame direction e_t (:func:`fibre_directions`).
    """

    mesh: Mesh
    quads: np.ndarray
    quad_triangles: np.ndarray
    layer: np.ndarray
    angle: float
    fibre: np.ndarray | None = None

    @property
    def lumen(self) -> np.ndarray:
        return self.mesh.node_sets["lumen"]


def tissue_sector(mean_radius: float, aspect: float, wrinkles: int, dense_thickness: float, outer_radius: float,
                  n_theta: int, n_dense: int = 4, n_loose: int = 12) -> TissueMesh:
    """Mapped mesh of the sector between the wrinkled lumen and the outer circle.

    Radial lines θ = const carry ``n_dense`` elements across the dense layer (its outer
    edge is the lumen shifted radially by ``dense_thickness``, the paper's second
    interface definition, eqs. 19–20) and ``n_loose`` across the loose layer, growing
    geometrically from the dense layer's element size (graded towards the lumen).
    """
    phi = sector_angle(wrinkles)
    theta = np.linspace(0.0, phi, n_theta + 1)
    r_l = lumen_radius(theta, mean_radius, aspect, wrinkles)
    r_b = r_l + dense_thickness
    h0 = dense_thickness / n_dense
    span = float(np.mean(outer_radius - r_b))
    q = _growth(h0, span, n_loose)
    frac_loose = (q ** np.arange(n_loose + 1) - 1.0) / (q**n_loose - 1.0) if q != 1.0 else \
        np.linspace(0.0, 1.0, n_loose + 1)
    rows = [r_l + dense_thickness * j / n_dense for j in range(n_dense)]
    rows += [r_b + (outer_radius - r_b) * f for f in frac_loose]
    r = np.array(rows)                                    # (n_rad + 1, n_theta + 1)
    n_rad = r.shape[0] - 1
    x = np.zeros((r.size, 3))
    x[:, 0] = (r * np.cos(theta)[None]).ravel()
    x[:, 1] = (r * np.sin(theta)[None]).ravel()
    x[np.arange(n_rad + 1) * (n_theta + 1), 1] = 0.0      # exactly on the plane y = 0
    node = lambda j, i: j * (n_theta + 1) + i  # noqa: E731
    quads, qtri, tris, layer = [], [], [], []
    for j in range(n_rad):
        for i in range(n_theta):
            a, b, c, d = node(j, i), node(j + 1, i), node(j + 1, i + 1), node(j, i + 1)  # CCW
            quads.append((a, b, c, d))
            t = [(a, b, c), (a, c, d)] if (i + j) % 2 == 0 else [(a, b, d), (b, c, d)]
            qtri.append((len(tris), len(tris) + 1))
            tris += t
            layer.append(0 if j < n_dense else 1)
    sets = {"lumen": np.arange(n_theta + 1), "outer": node(n_rad, np.arange(n_theta + 1)),
            "symmetry_0": node(np.arange(n_rad + 1), 0), "symmetry_1": node(np.arange(n_rad + 1), n_theta),
            "tip": np.array([n_theta]), "valley": np.array([0])}
    mesh = Mesh(x, np.array(tris), sets)
    tm = TissueMesh(mesh, np.array(quads), np.array(qtri), np.array(layer), phi)
    per_triangle = fibre_directions(tm)[tm.quad_triangles].sum(axis=1)      # both triangles of a quad
    return dataclasses.replace(tm, fibre=per_triangle / np.linalg.norm(per_triangle, axis=1, keepdims=True))


def _growth(h0: float, span: float, n: int) -> float:
    """Ratio q with h0 (qⁿ − 1)/(q − 1) = span (geometric grading from h0)."""
    from scipy.optimize import brentq

    if n == 1 or abs(h0 * n - span) < 1e-12 * span:  # one element takes any ratio
        return 1.0
    if span <= h0:
        raise ValueError(f"the loose layer ({span:.3g} m thick) is thinner than one dense-layer element "
                         f"({h0:.3g} m): move the outer radius out or use fewer dense elements")
    f = lambda q: h0 * (q**n - 1.0) / (q - 1.0) - span  # noqa: E731
    return float(brentq(f, 1.0 + 1e-9, 10.0)) if h0 * n < span else float(brentq(f, 1e-3, 1.0 - 1e-9))


def fibre_directions(tm: TissueMesh) -> np.ndarray:
    """Unit in-plane fibre-frame direction e_t per triangle of ``tm.mesh`` (the reference,
    ex-vivo frame).

    Seed 001's diffusion method: in each layer, the Laplace potential −Δu = 0 with u = 0
    on the symmetry plane θ = 0 and u = 1 on the other (natural conditions on the lumen,
    interface and outer circle), and e_t = ∇u / |∇u| (linear triangles, scipy).
    """
    m = tm.mesh
    x, t = m.vertices[:, :2], m.triangles
    tri_layer = np.empty(len(t), int)
    tri_layer[tm.quad_triangles.ravel()] = np.repeat(tm.layer, 2)   # each quad's layer on its two triangles
    grads = np.zeros((len(t), 2))
    for lay in (0, 1):
        sel = np.flatnonzero(tri_layer == lay)
        g, area = _p1_gradients(x, t[sel])
        k = np.einsum("eai,ebi,e->eab", g, g, area)
        n = len(x)
        rows = np.repeat(t[sel][:, :, None], 3, axis=2).ravel()
        cols = np.repeat(t[sel][:, None, :], 3, axis=1).ravel()
        kk = sp.csr_matrix((k.ravel(), (rows, cols)), shape=(n, n))
        used = np.unique(t[sel])
        s0 = np.intersect1d(m.node_sets["symmetry_0"], used)
        s1 = np.intersect1d(m.node_sets["symmetry_1"], used)
        u = np.zeros(n)
        u[s1] = 1.0
        free = np.setdiff1d(used, np.concatenate([s0, s1]))
        rhs = -kk[free][:, np.concatenate([s0, s1])] @ u[np.concatenate([s0, s1])]
        u[free] = spla.spsolve(kk[free][:, free].tocsc(), rhs)
        grads[sel] = np.einsum("eai,ea->ei", g, u[t[sel]])
    return grads / np.linalg.norm(grads, axis=1, keepdims=True)


def _p1_gradients(x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients (e, 3, 2) of the linear shape functions and the areas of triangles t."""
    d1, d2 = x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    inv = np.stack([np.stack([d2[:, 1], -d1[:, 1]], -1), np.stack([-d2[:, 0], d1[:, 0]], -1)], -1) / det[:, None, None]
    # rows of inv (as Dinv with F = Ds Dinv): grad N1 = Dinv[0], grad N2 = Dinv[1]
    g1, g2 = inv[:, 0, :], inv[:, 1, :]
    return np.stack([-(g1 + g2), g1, g2], 1), 0.5 * np.abs(det)


# ---- the element energy (Warp) ----------------------------------------------------------
@wp.func
def hgo_energy(f: wp.mat22d, e: wp.vec2d, c: wp.float64, k1: wp.float64, k2: wp.float64, cb2: wp.float64,
               sb2: wp.float64, lz: wp.float64):
    """W, ∂W/∂F₂D and ∂²W/∂F₂D² (4×4, index 2i + j) of one HGO layer in generalized plane
    strain (deviatoric matrix, both fibre families)."""
    one = f64(1.0)
    two = f64(2.0)
    j = lz * wp.determinant(f)
    i1 = f[0, 0] * f[0, 0] + f[0, 1] * f[0, 1] + f[1, 0] * f[1, 0] + f[1, 1] * f[1, 1] + lz * lz
    g = wp.pow(j, f64(-2.0 / 3.0))
    dj = lz * wp.mat22d(f[1, 1], -f[1, 0], -f[0, 1], f[0, 0])
    dg = f64(-2.0 / 3.0) * g / j * dj
    w = c * (g * i1 - f64(3.0))
    p = c * (g * two * f + i1 * dg)
    fe = f * e
    i4 = cb2 * wp.dot(fe, fe) + sb2 * lz * lz
    ee = i4 - one
    psi1 = f64(0.0)
    psi2 = f64(0.0)
    if ee > f64(0.0):
        ex = wp.exp(k2 * ee * ee)
        w += k1 / k2 * (ex - one)
        psi1 = two * k1 * ee * ex
        psi2 = two * k1 * (one + two * k2 * ee * ee) * ex
    di4 = two * cb2 * wp.outer(fe, e)
    p += psi1 * di4
    a = wp.mat44d()
    for r in range(4):
        ri = r // 2
        rj = r % 2
        for s in range(4):
            si = s // 2
            sj = s % 2
            d2j = f64(0.0)
            if (r == 0 and s == 3) or (r == 3 and s == 0):
                d2j = lz
            if (r == 1 and s == 2) or (r == 2 and s == 1):
                d2j = -lz
            d2g = f64(10.0 / 9.0) * g / (j * j) * dj[ri, rj] * dj[si, sj] - f64(2.0 / 3.0) * g / j * d2j
            v = c * (two * f[ri, rj] * dg[si, sj] + two * dg[ri, rj] * f[si, sj] + i1 * d2g)
            if r == s:
                v += c * two * g
            v += psi2 * di4[ri, rj] * di4[si, sj]
            if ri == si:
                v += psi1 * two * cb2 * e[rj] * e[sj]
            a[r, s] = v
    return w, p, a


@wp.func
def quad_area_gradient(p: mat42d, k: int):
    """∂a/∂p_k of the shoelace area a = ½ Σ p_k × p_{k+1} (counter-clockwise corners, rows of p)."""
    nx = (k + 1) % 4
    pv = (k + 3) % 4
    return f64(0.5) * wp.vec2d(p[nx, 1] - p[pv, 1], p[pv, 0] - p[nx, 0])


@wp.kernel
def tissue_kernel(x: wp.array(dtype=wp.vec3d), quads: wp.array(dtype=wp.vec4i),
                  grad_n: wp.array2d(dtype=mat42d), weight: wp.array2d(dtype=wp.float64),
                  area0: wp.array(dtype=wp.float64), fibre: wp.array(dtype=wp.vec2d), mat: wp.array(dtype=wp.vec3d),
                  cb2: wp.float64, sb2: wp.float64, lz: wp.float64, l0: wp.float64, kappa: wp.float64,
                  want_hessian: int, energy: wp.array(dtype=wp.float64), f: wp.array(dtype=wp.vec3d),
                  hess: wp.array3d(dtype=wp.float64)):
    q = wp.tid()
    nodes = quads[q]
    c = mat[q][0]
    k1 = mat[q][1]
    k2 = mat[q][2]
    grad = mat42d()  # ∂E/∂p_k of the quadrilateral, row k
    e_sum = f64(0.0)
    aq0 = area0[q]
    for gp in range(4):
        gn = grad_n[q, gp]
        fm = wp.mat22d()
        for k in range(4):
            pk = x[nodes[k]] - x[nodes[0]]  # Σ ∇N_k = 0: relative positions keep the digits
            for i in range(2):
                for j in range(2):
                    fm[i, j] = fm[i, j] + pk[i] * gn[k, j]
        w, p, a = hgo_energy(fm, fibre[q], c, k1, k2, cb2, sb2, lz)
        s = l0 * weight[q, gp]
        e_sum += s * w
        for k in range(4):
            gk = wp.vec2d(gn[k, 0], gn[k, 1])
            pg = s * (p * gk)
            grad[k, 0] = grad[k, 0] + pg[0]
            grad[k, 1] = grad[k, 1] + pg[1]
            if want_hessian == 1:
                for m in range(4):
                    for i in range(2):
                        for kk in range(2):
                            v = f64(0.0)
                            for jj in range(2):
                                for ll in range(2):
                                    v += a[2 * i + jj, 2 * kk + ll] * gn[k, jj] * gn[m, ll]
                            hess[q, 3 * k + i, 3 * m + kk] = hess[q, 3 * k + i, 3 * m + kk] + s * v
    # volume: L0 A0q κ/2 (J̄ − 1)², J̄ = λz a / A0q
    pts = mat42d()  # relative to corner 0: the area of a small element far from the origin keeps its digits
    origin = x[nodes[0]]
    for k in range(4):
        pk = x[nodes[k]] - origin
        pts[k, 0] = pk[0]
        pts[k, 1] = pk[1]
    area = f64(0.0)
    for k in range(4):
        k1n = (k + 1) % 4
        area += f64(0.5) * (pts[k, 0] * pts[k1n, 1] - pts[k1n, 0] * pts[k, 1])
    jb = lz * area / aq0
    e_sum += f64(0.5) * l0 * aq0 * kappa * (jb - f64(1.0)) * (jb - f64(1.0))
    coef = l0 * kappa * lz * (jb - f64(1.0))
    for k in range(4):
        dak = quad_area_gradient(pts, k)
        grad[k, 0] = grad[k, 0] + coef * dak[0]
        grad[k, 1] = grad[k, 1] + coef * dak[1]
        if want_hessian == 1:
            for m in range(4):
                dam = quad_area_gradient(pts, m)
                for i in range(2):
                    for kk in range(2):
                        v = l0 * kappa * lz * lz / aq0 * dak[i] * dam[kk]
                        hess[q, 3 * k + i, 3 * m + kk] = hess[q, 3 * k + i, 3 * m + kk] + v
            # ∂²a: +½ at (x_k, y_{k+1}), −½ at (y_k, x_{k+1}), and their transposes
            nx = (k + 1) % 4
            hess[q, 3 * k + 0, 3 * nx + 1] = hess[q, 3 * k + 0, 3 * nx + 1] + f64(0.5) * coef
            hess[q, 3 * nx + 1, 3 * k + 0] = hess[q, 3 * nx + 1, 3 * k + 0] + f64(0.5) * coef
            hess[q, 3 * k + 1, 3 * nx + 0] = hess[q, 3 * k + 1, 3 * nx + 0] - f64(0.5) * coef
            hess[q, 3 * nx + 0, 3 * k + 1] = hess[q, 3 * nx + 0, 3 * k + 1] - f64(0.5) * coef
    wp.atomic_add(energy, 0, e_sum)
    for k in range(4):
        wp.atomic_sub(f, nodes[k], wp.vec3d(grad[k, 0], grad[k, 1], f64(0.0)))


# ---- the energy term ------------------------------------------------------------------
class TissueTerm(Term):
    """Strain energy of the two-layer HGO wall sector (see the module notes).

    ``wall`` gives the layers (dense, loose); ``axial_stretch`` λz is fixed for the term;
    ``length`` (m) is the slice's stretched axial length; ``bulk_modulus`` κ (Pa) the
    mean-dilatation penalty; ``first_node`` places the mesh in a Model of several bodies.
    """

    name = "tissue"

    def __init__(self, tm: TissueMesh, wall: UrethraWall, axial_stretch: float, length: float,
                 bulk_modulus: float = 50e6, first_node: int = 0, device=None, name: str = "tissue"):
        if not axial_stretch > 0 or not length > 0 or not bulk_modulus > 0:
            raise ValueError("axial stretch, length and bulk modulus must be positive")
        self.tm, self.wall, self.device, self.name = tm, wall, device, name
        self.axial_stretch, self.length, self.bulk_modulus = float(axial_stretch), float(length), float(bulk_modulus)
        self.first_node = int(first_node)
        x = tm.mesh.vertices[:, :2]
        quads = tm.quads
        self.grad_n, self.weight = _bilinear_gauss(x[quads])
        if np.any(self.weight <= 0):
            raise ValueError("tissue quadrilaterals must be counter-clockwise and not degenerate")
        self.area0 = self.weight.sum(axis=1)
        self.fibre_np = tm.fibre
        layers = (wall.dense, wall.loose)
        self.mat_np = np.array([[layers[k].c, layers[k].k1, layers[k].k2] for k in tm.layer])
        beta = wall.dense.beta
        if wall.loose.beta != beta:
            raise ValueError("both layers must share the fibre angle")
        self.cb2, self.sb2 = np.cos(beta) ** 2, np.sin(beta) ** 2
        arr = lambda v, dt: wp.array(v, dtype=dt, device=device)  # noqa: E731
        self._quads = arr(quads + first_node, wp.vec4i)
        self._grad_n = arr(self.grad_n, mat42d)
        self._weight = arr(self.weight, f64)
        self._area0 = arr(self.area0, f64)
        self._fibre = arr(self.fibre_np, wp.vec2d)
        self._mat = arr(self.mat_np, wp.vec3d)
        self._nodes = quads + first_node
        self._dummy = wp.zeros((1, 1, 1), dtype=f64, device=device)
        self._scratch = None

    @property
    def reference_length(self) -> float:
        return self.length / self.axial_stretch

    def bulk_penalty(self) -> bool:
        return True

    def _launch(self, x, energy, f, hess, want, control):
        kappa = self.bulk_modulus * (1.0 if control is None else control.bulk_scale)
        wp.launch(tissue_kernel, dim=len(self._nodes),
                  inputs=[x, self._quads, self._grad_n, self._weight, self._area0, self._fibre, self._mat,
                          f64(self.cb2), f64(self.sb2), f64(self.axial_stretch), f64(self.reference_length),
                          f64(kappa), want, energy, f, hess], device=self.device)

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control=None, history=None) -> None:
        self._launch(x, energy, f, self._dummy, 0, control)

    def hessian_blocks(self, x: wp.array, control=None, history=None) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form 12×12 Hessian blocks per quadrilateral (Gauss points and the volume term)."""
        hess = wp.zeros((len(self._nodes), 12, 12), dtype=f64, device=self.device)
        if self._scratch is None or len(self._scratch[1]) != len(x):  # the kernel also writes forces: discarded
            self._scratch = (wp.zeros(1, dtype=f64, device=self.device),
                             wp.zeros(len(x), dtype=wp.vec3d, device=self.device))
        self._launch(x, *self._scratch, hess, 1, control)
        return hess.numpy(), self._nodes

    # ---- post-processing (numpy) --------------------------------------------------------
    def deformation(self, x: np.ndarray) -> np.ndarray:
        """F₂D (q, 4, 2, 2) at the Gauss points of every quadrilateral, positions x (the
        tissue's own nodes)."""
        return np.einsum("qki,qgkj->qgij", x[self.tm.quads][:, :, :2], self.grad_n)

    def mean_dilatation(self, x: np.ndarray) -> np.ndarray:
        """J̄ of every quadrilateral (the constrained measure of volume change)."""
        p = x[self.tm.quads][:, :, :2]
        p = p - p[:, :1]
        q = np.roll(p, -1, axis=1)
        area = 0.5 * np.sum(p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1], axis=1)
        return self.axial_stretch * area / self.area0

    def stresses(self, x: np.ndarray) -> dict:
        """Per quadrilateral (the mean over its Gauss points): Cauchy stress (q, 3, 3) Pa,
        its first principal value, von Mises, the fibre stretch √I4, the fibres' own
        Cauchy stress σ_f = 2 ψ'(I4) I4 / J per family (Pa), the pointwise J farthest
        from 1, and the layer id (0 dense, 1 loose)."""
        fm = self.deformation(x).reshape(-1, 2, 2)
        lz = self.axial_stretch
        c, k1, k2 = (np.repeat(self.mat_np[:, k], 4) for k in range(3))
        fib = np.repeat(self.fibre_np, 4, axis=0)
        j = lz * np.linalg.det(fm)
        i1 = np.sum(fm * fm, axis=(1, 2)) + lz**2
        g = j ** (-2.0 / 3.0)
        fe = np.einsum("eij,ej->ei", fm, fib)
        i4 = self.cb2 * np.sum(fe * fe, axis=1) + self.sb2 * lz**2
        ee = np.maximum(i4 - 1.0, 0.0)
        psi1 = k1 * ee * np.exp(k2 * ee**2)          # per family
        f3 = np.zeros((len(fm), 3, 3))
        f3[:, :2, :2] = fm
        f3[:, 2, 2] = lz
        b = f3 @ np.transpose(f3, (0, 2, 1))
        sig = 2.0 * (c * g / j)[:, None, None] * (b - (i1 / 3.0)[:, None, None] * np.eye(3))
        a3 = np.zeros((len(fm), 3))
        a3[:, :2] = np.sqrt(self.cb2) * fe
        for sign in (1.0, -1.0):
            a3[:, 2] = sign * np.sqrt(self.sb2) * lz
            sig = sig + (2.0 * psi1 / j)[:, None, None] * np.einsum("ei,ej->eij", a3, a3)
        sig = sig.reshape(-1, 4, 3, 3).mean(axis=1)
        sig = sig + (self.bulk_modulus * (self.mean_dilatation(x) - 1.0))[:, None, None] * np.eye(3)
        principal = np.linalg.eigvalsh(sig)
        s1, s2, s3 = principal[:, 2], principal[:, 1], principal[:, 0]
        vm = np.sqrt(0.5 * ((s1 - s2) ** 2 + (s2 - s3) ** 2 + (s3 - s1) ** 2))
        jq = j.reshape(-1, 4)
        return {"cauchy": sig, "sigma1": s1, "von_mises": vm,
                "fibre_stretch": np.sqrt(i4).reshape(-1, 4).mean(axis=1),
                "fibre_stress": (2.0 * psi1 * i4 / j).reshape(-1, 4).mean(axis=1),
                "J": jq[np.arange(len(jq)), np.argmax(np.abs(jq - 1.0), axis=1)], "layer": self.tm.layer.copy()}


def _bilinear_gauss(xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shape-function gradients (q, 4 points, 4 nodes, 2) in reference coordinates and the
    weights det J0 (q, 4) of 2×2 Gauss integration on bilinear quadrilaterals xq (q, 4, 2)."""
    g = 1.0 / np.sqrt(3.0)
    xi = np.array([[-g, -g], [g, -g], [g, g], [-g, g]])
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    grads, weights = [], []
    for a, b in xi:
        dn = 0.25 * np.stack([corners[:, 0] * (1 + corners[:, 1] * b), corners[:, 1] * (1 + corners[:, 0] * a)], -1)
        jac = np.einsum("qki,kj->qij", xq, dn)            # ∂X/∂ξ
        det = np.linalg.det(jac)
        grads.append(np.einsum("kj,qji->qki", dn, np.linalg.inv(jac)))
        weights.append(det)
    return np.stack(grads, 1), np.stack(weights, 1)


# ---- a pressure on the lumen (the tube test without a balloon) --------------------------
class LumenPressureTerm(Term):
    """Uniform pressure on the lumen boundary of the sector: energy −p V with V = length ×
    (area between the origin and the lumen polyline), m³.  The pressure comes from
    ``control.pressure`` (Pa); a Model can hold it as its pressure term."""

    name = "lumen_pressure"

    def __init__(self, tm: TissueMesh, length: float, first_node: int = 0):
        self.nodes = tm.lumen + int(first_node)
        self.length = float(length)

    def _area(self, x: np.ndarray):
        p = x[self.nodes][:, :2]
        a, b = p[:-1], p[1:]
        area = 0.5 * np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
        g = np.zeros_like(p)
        # ∂/∂a of ½ (a × b) is ½ (b_y, −b_x); ∂/∂b is ½ (−a_y, a_x)
        g[:-1] += 0.5 * np.stack([b[:, 1], -b[:, 0]], -1)
        g[1:] += 0.5 * np.stack([-a[:, 1], a[:, 0]], -1)
        return area, g

    def volume(self, x) -> float:
        x = x.numpy() if isinstance(x, wp.array) else x
        return self.length * self._area(x)[0]

    def volume_gradient(self, x) -> np.ndarray:
        x = x.numpy() if isinstance(x, wp.array) else x
        out = np.zeros((len(x), 3))
        out[self.nodes, :2] = self.length * self._area(x)[1]
        return out

    def mean_nodal_area(self, x: np.ndarray) -> float:
        p = x[self.nodes][:, :2]
        return self.length * float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) / len(self.nodes)

    def effective_pressure(self, volume: float, control) -> float:
        return float(control.pressure)

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control, history=None) -> None:
        xn = x.numpy()
        p = float(control.pressure)
        part = np.zeros((len(xn), 3))
        part[self.nodes, :2] = p * self.length * self._area(xn)[1]
        e = wp.array([-p * self.volume(xn)], dtype=f64, device=x.device)
        wp.launch(accumulate_kernel, dim=len(f), inputs=[f, wp.array(part, dtype=wp.vec3d, device=x.device),
                                                         energy, e], device=x.device)

    def hessian_blocks(self, x: wp.array, control, history=None) -> tuple[np.ndarray, np.ndarray]:
        """−p ∂²V per lumen segment (a × b is bilinear: constant blocks)."""
        m = len(self.nodes) - 1
        blk = np.zeros((m, 6, 6))
        h = -float(control.pressure) * self.length * 0.5
        blk[:, 0, 4] = blk[:, 4, 0] = h       # a_x b_y
        blk[:, 1, 3] = blk[:, 3, 1] = -h      # −b_x a_y
        return blk, np.stack([self.nodes[:-1], self.nodes[1:]], -1)
