"""Membrane strain energy of constant-strain triangles and its exact gradient (Warp, float64).

Per triangle with reference area A0 and thickness H the energy is A0·H·W(C), where
C = Fᵀ F is the 2×2 right Cauchy–Green tensor of the in-plane deformation gradient
F = [x1 − x0, x2 − x0] D⁻¹ (3×2) and D is the reference edge matrix in a local 2D frame.
With S = ∂W/∂C (half the second Piola–Kirchhoff stress)

    ∂E/∂[x1 − x0, x2 − x0] = 2 A0 H F S D⁻ᵀ,

so forces are the exact negative gradient of the energy.  Units: m, Pa, N, J.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from .kernels import FORWARD_ONLY
from .materials import MAX_OGDEN_TERMS, Material
from .mesh import Mesh, check_mesh
from .model import Term

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64
mat93d = wp.types.matrix(shape=(9, 3), dtype=wp.float64)


@wp.struct
class MaterialParams:
    kind: int
    c10: wp.float64
    c01: wp.float64
    n_terms: int
    mu: wp.array(dtype=wp.float64)
    alpha: wp.array(dtype=wp.float64)
    tension_field: int


def material_params(material: Material, device=None, tension_field: bool = False) -> MaterialParams:
    p = MaterialParams()
    p.tension_field = int(bool(tension_field))
    p.kind = int(material.kind)
    mu, alpha = material.ogden_terms()
    p.c10 = f64(getattr(material, "c10", 0.0))
    p.c01 = f64(getattr(material, "c01", 0.0))
    p.n_terms = len(mu)
    pad = np.zeros(MAX_OGDEN_TERMS)
    p.mu = wp.array(np.concatenate([mu, pad])[:MAX_OGDEN_TERMS], dtype=f64, device=device)
    p.alpha = wp.array(np.concatenate([alpha, pad + 1.0])[:MAX_OGDEN_TERMS], dtype=f64, device=device)
    return p


@wp.func
def principal_energy(c1: wp.float64, c2: wp.float64, m: MaterialParams):
    """W and ∂W/∂c1 as functions of the squared principal stretches c1, c2."""
    one = f64(1.0)
    w = f64(0.0)
    d1 = f64(0.0)
    if m.kind == 0 or m.kind == 1:
        w = m.c10 * (c1 + c2 + one / (c1 * c2) - f64(3.0))
        d1 = m.c10 * (one - one / (c1 * c1 * c2))
        if m.kind == 1:
            w += m.c01 * (one / c1 + one / c2 + c1 * c2 - f64(3.0))
            d1 += m.c01 * (c2 - one / (c1 * c1))
    else:
        for r in range(m.n_terms):
            e = f64(0.5) * m.alpha[r]
            p1 = wp.pow(c1, e)
            p2 = wp.pow(c2, e)
            w += m.mu[r] / m.alpha[r] * (p1 + p2 + one / (p1 * p2) - f64(3.0))
            d1 += f64(0.5) * m.mu[r] * (p1 - one / (p1 * p2)) / c1
    return w, d1


@wp.func
def tension_field(c: wp.mat22d, w: wp.float64, s: wp.mat22d, m: MaterialParams):
    """Relaxed (wrinkling) energy: taut, wrinkled (uniaxial tension along the larger stretch)
    or slack.

    For an isotropic incompressible membrane the natural width in uniaxial tension is
    λ2 = λ1^(−1/2), where the transverse tension vanishes, so the relaxed energy
    W(c1, c1^(−1/2)) joins the taut one with a continuous gradient; below λ1 = 1 the
    membrane is slack and carries nothing.
    """
    half = f64(0.5)
    mean = half * (c[0, 0] + c[1, 1])
    dq = wp.sqrt(wp.max(half * half * (c[0, 0] - c[1, 1]) * (c[0, 0] - c[1, 1]) + c[0, 1] * c[1, 0], f64(0.0)))
    c1 = mean + dq
    c2 = mean - dq
    if c1 <= f64(1.0):
        return f64(0.0), wp.mat22d()
    if c2 * c2 * c1 >= f64(1.0):
        return w, s
    wu, d1 = principal_energy(c1, f64(1.0) / wp.sqrt(c1), m)
    va = wp.vec2d(c[0, 1], c1 - c[0, 0])
    vb = wp.vec2d(c1 - c[1, 1], c[0, 1])
    v = va
    if wp.length_sq(vb) > wp.length_sq(va):
        v = vb
    if wp.length_sq(v) == f64(0.0):
        v = wp.vec2d(f64(1.0), f64(0.0))
    n = wp.normalize(v)
    return wu, d1 * wp.outer(n, n)


@wp.func
def energy_and_stress(c: wp.mat22d, m: MaterialParams):
    """W(C) and S = ∂W/∂C for the symmetric 2×2 C of an incompressible membrane.

    λ3² = 1/det C.  Neo-Hookean/Mooney–Rivlin use I1 = tr C + 1/det C and
    I2 = tr C/det C + det C.  Ogden uses the eigenvalues c1, c2 of C through the
    spectral derivative S = a C + b I, with its limit for c1 → c2 (equibiaxial).
    """
    one = f64(1.0)
    det = c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0]
    tr = c[0, 0] + c[1, 1]
    eye = wp.identity(n=2, dtype=f64)
    cinv = wp.mat22d(c[1, 1], -c[0, 1], -c[1, 0], c[0, 0]) / det
    w = f64(0.0)
    s = wp.mat22d()
    if m.kind == 0 or m.kind == 1:
        w = m.c10 * (tr + one / det - f64(3.0))
        s = m.c10 * (eye - cinv / det)
        if m.kind == 1:
            w += m.c01 * (tr / det + det - f64(3.0))
            s += m.c01 * (eye / det - cinv * (tr / det) + cinv * det)
    else:
        half = f64(0.5)
        mean = half * tr
        dq = wp.sqrt(wp.max(half * half * (c[0, 0] - c[1, 1]) * (c[0, 0] - c[1, 1]) + c[0, 1] * c[1, 0], f64(0.0)))
        c1 = mean + dq
        c2 = det / c1
        # powers through logarithms, and λ3^α = 1/(λ1^α λ2^α): two exp per term
        log1 = wp.log(c1)
        log2 = wp.log(c2)
        for r in range(m.n_terms):
            mu = m.mu[r]
            al = m.alpha[r]
            e = half * al
            p1 = wp.exp(e * log1)
            p2 = wp.exp(e * log2)
            p3 = one / (p1 * p2)
            w += mu / al * (p1 + p2 + p3 - f64(3.0))
            # φ(c) = μ/α c^(α/2): φ' = μ/2 c^(α/2 - 1)
            d1 = half * mu * p1 / c1
            d2 = half * mu * p2 / c2
            a = f64(0.0)
            if dq > f64(1e-6) * mean:
                a = (d1 - d2) / (c1 - c2)
            else:
                a = half * mu * (e - one) * wp.pow(mean, e - f64(2.0))
            b = half * (d1 + d2) - mean * a
            s += a * c + b * eye - half * mu * p3 * cinv
    if m.tension_field == 1:
        return tension_field(c, w, s, m)
    return w, s


@wp.func
def triangle_gradient(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, dinv: wp.mat22d, ah: wp.float64,
                      m: MaterialParams):
    """Energy of one triangle and ∂E/∂x for its three nodes."""
    e1 = x1 - x0
    e2 = x2 - x0
    f1 = e1 * dinv[0, 0] + e2 * dinv[1, 0]
    f2 = e1 * dinv[0, 1] + e2 * dinv[1, 1]
    c01 = wp.dot(f1, f2)
    c = wp.mat22d(wp.dot(f1, f1), c01, c01, wp.dot(f2, f2))
    w, s = energy_and_stress(c, m)
    g1 = f1 * s[0, 0] + f2 * s[1, 0]
    g2 = f1 * s[0, 1] + f2 * s[1, 1]
    k = f64(2.0) * ah
    h1 = (g1 * dinv[0, 0] + g2 * dinv[0, 1]) * k
    h2 = (g1 * dinv[1, 0] + g2 * dinv[1, 1]) * k
    return ah * w, -(h1 + h2), h1, h2


@wp.kernel
def membrane_forces_kernel(x: wp.array(dtype=wp.vec3d), tri: wp.array(dtype=wp.vec3i),
                           dinv: wp.array(dtype=wp.mat22d), ah: wp.array(dtype=wp.float64),
                           m: MaterialParams, energy: wp.array(dtype=wp.float64),
                           f: wp.array(dtype=wp.vec3d)):
    t = wp.tid()
    i = tri[t]
    e, g0, g1, g2 = triangle_gradient(x[i[0]], x[i[1]], x[i[2]], dinv[t], ah[t], m)
    wp.atomic_add(energy, 0, e)
    wp.atomic_sub(f, i[0], g0)
    wp.atomic_sub(f, i[1], g1)
    wp.atomic_sub(f, i[2], g2)


@wp.func
def divided_power(c1: wp.float64, c2: wp.float64, q: wp.float64):
    """(c1^q − c2^q)/(c1 − c2), and its limit q c^(q−1) as c1 → c2 (a series there, so the
    difference never cancels)."""
    one = f64(1.0)
    d = (c1 - c2) / c2
    if wp.abs(d) < f64(1e-4):
        s = q * (one + (q - one) * f64(0.5) * d * (one + (q - f64(2.0)) / f64(3.0) * d
                                                    * (one + (q - f64(3.0)) * f64(0.25) * d)))
        return wp.exp((q - one) * wp.log(c2)) * s
    return (wp.exp(q * wp.log(c1)) - wp.exp(q * wp.log(c2))) / (c1 - c2)


@wp.func
def principal_derivatives(c1: wp.float64, c2: wp.float64, m: MaterialParams):
    """First and second derivatives of W(c1, c2) in the squared principal stretches, from
    the Ogden form of every material (neo-Hookean and Mooney–Rivlin included), and
    β = (W₁ − W₂)/(c1 − c2) in closed form (finite as c1 → c2)."""
    half = f64(0.5)
    one = f64(1.0)
    w1 = f64(0.0)
    w2 = f64(0.0)
    w11 = f64(0.0)
    w12 = f64(0.0)
    w22 = f64(0.0)
    beta = f64(0.0)
    l1 = wp.log(c1)
    l2 = wp.log(c2)
    for r in range(m.n_terms):
        hm = half * m.mu[r]
        e = half * m.alpha[r]
        p1 = wp.exp(e * l1)
        p2 = wp.exp(e * l2)
        p3 = one / (p1 * p2)  # (c1 c2)^(−e)
        w1 += hm * (p1 - p3) / c1
        w2 += hm * (p2 - p3) / c2
        w11 += hm * ((e - one) * p1 + (e + one) * p3) / (c1 * c1)
        w22 += hm * ((e - one) * p2 + (e + one) * p3) / (c2 * c2)
        w12 += hm * e * p3 / (c1 * c2)
        beta += hm * (divided_power(c1, c2, e - one) + p3 / (c1 * c2))
    return w1, w2, w11, w12, w22, beta


@wp.func
def triangle_tangent(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, dinv: wp.mat22d, ah: wp.float64,
                     m: MaterialParams, t: int, hess: wp.array3d(dtype=wp.float64)):
    """Closed-form 9×9 Hessian of one triangle's energy into hess[t].

    With C = c1 n1n1ᵀ + c2 n2n2ᵀ and S = W₁ n1n1ᵀ + W₂ n2n2ᵀ the tangent of S is
    ∂S/∂C = Σ W_ij M_i⊗M_j + ½β N⊗N (M_i = n_i n_iᵀ, N = n1n2ᵀ + n2n1ᵀ), so

        H = A·H0·[Σ W_ij a_i a_jᵀ + ½β a3 a3ᵀ] + 2·A·H0·(G S Gᵀ) ⊗ I₃,

    where for the coordinate (node k, axis i) a_j = M_j : ∂C and a3 = N : ∂C, and G holds
    ∂F/∂x_k.  The tension-field law has three branches with the same form: taut (the
    plain law), wrinkled (W̃(c1) = W(c1, c1^(−1/2)): only c1 enters) and slack (zero).
    At the stress-free state c1 = c2 = 1 the relaxed law has a kink; it takes the taut
    branch there (the one-sided derivative under expansion) so that Newton can start
    from an unstressed membrane.
    """
    one = f64(1.0)
    half = f64(0.5)
    e1 = x1 - x0
    e2 = x2 - x0
    f1 = e1 * dinv[0, 0] + e2 * dinv[1, 0]
    f2 = e1 * dinv[0, 1] + e2 * dinv[1, 1]
    c00 = wp.dot(f1, f1)
    c01 = wp.dot(f1, f2)
    c11 = wp.dot(f2, f2)
    mean = half * (c00 + c11)
    dq = wp.sqrt(wp.max(half * half * (c00 - c11) * (c00 - c11) + c01 * c01, f64(0.0)))
    c1 = mean + dq
    c2 = (c00 * c11 - c01 * c01) / c1
    va = wp.vec2d(c01, c1 - c00)
    vb = wp.vec2d(c1 - c11, c01)
    v = va
    if wp.length_sq(vb) > wp.length_sq(va):
        v = vb
    if wp.length_sq(v) <= f64(1e-28) * c1 * c1:
        v = wp.vec2d(one, f64(0.0))
    n1 = wp.normalize(v)
    n2 = wp.vec2d(-n1[1], n1[0])
    w1, w2, w11, w12, w22, beta = principal_derivatives(c1, c2, m)
    if m.tension_field == 1:
        slack_tol = f64(1e-12)
        if c1 < one - slack_tol:  # slack: no stiffness at all
            for r in range(9):
                for c in range(9):
                    hess[t, r, c] = f64(0.0)
            return
        if c2 * c2 * c1 < one - slack_tol:
            cw = one / wp.sqrt(c1)  # natural width in uniaxial tension, where W₂ = 0
            u1, u2, u11, u12, u22, ub = principal_derivatives(c1, cw, m)
            dc2 = -half * cw / c1
            w1 = u1
            w2 = f64(0.0)
            w11 = u11 + f64(2.0) * u12 * dc2 + u22 * dc2 * dc2
            w12 = f64(0.0)
            w22 = f64(0.0)
            beta = u1 / (c1 - c2)
    s = w1 * wp.outer(n1, n1) + w2 * wp.outer(n2, n2)
    # rows of G: ∂(f1, f2)/∂x_k for the three nodes
    g = wp.mat33d()
    for a in range(2):
        g[0, a] = -(dinv[0, a] + dinv[1, a])
        g[1, a] = dinv[0, a]
        g[2, a] = dinv[1, a]
    am = mat93d()
    for k in range(3):
        u = wp.vec2d(g[k, 0], g[k, 1])
        un1 = wp.dot(u, n1)
        un2 = wp.dot(u, n2)
        for i in range(3):
            fv = wp.vec2d(f1[i], f2[i])
            vn1 = wp.dot(fv, n1)
            vn2 = wp.dot(fv, n2)
            am[3 * k + i, 0] = f64(2.0) * un1 * vn1
            am[3 * k + i, 1] = f64(2.0) * un2 * vn2
            am[3 * k + i, 2] = f64(2.0) * (un1 * vn2 + un2 * vn1)
    for r in range(9):
        for c in range(9):
            a0 = am[r, 0]
            a1 = am[r, 1]
            a3 = am[r, 2]
            b0 = am[c, 0]
            b1 = am[c, 1]
            b3 = am[c, 2]
            val = w11 * a0 * b0 + w12 * (a0 * b1 + a1 * b0) + w22 * a1 * b1 + half * beta * a3 * b3
            if r % 3 == c % 3:
                k = r // 3
                l = c // 3
                gk = wp.vec2d(g[k, 0], g[k, 1])
                gl = wp.vec2d(g[l, 0], g[l, 1])
                val += f64(2.0) * wp.dot(gk, s * gl)
            hess[t, r, c] = ah * val


@wp.kernel(module="unique", module_options=FORWARD_ONLY)  # Newton's only: explicit and FIRE runs skip its compile
def membrane_hessian_kernel(x: wp.array(dtype=wp.vec3d), tri: wp.array(dtype=wp.vec3i),
                            dinv: wp.array(dtype=wp.mat22d), ah: wp.array(dtype=wp.float64),
                            m: MaterialParams, hess: wp.array3d(dtype=wp.float64)):
    t = wp.tid()
    i = tri[t]
    triangle_tangent(x[i[0]], x[i[1]], x[i[2]], dinv[t], ah[t], m, t, hess)


@wp.kernel
def accumulate_kernel(f: wp.array(dtype=wp.vec3d), f_part: wp.array(dtype=wp.vec3d),
                      energy: wp.array(dtype=wp.float64), energy_part: wp.array(dtype=wp.float64)):
    i = wp.tid()
    f[i] = f[i] + f_part[i]
    if i == 0:
        energy[0] = energy[0] + energy_part[0]


def reference_basis(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal in-plane basis (a1 along the first edge, a2) of each reference triangle."""
    x, t = mesh.vertices, mesh.triangles
    e1 = x[t[:, 1]] - x[t[:, 0]]
    n = np.cross(e1, x[t[:, 2]] - x[t[:, 0]])
    a1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    return a1, np.cross(n / np.linalg.norm(n, axis=1, keepdims=True), a1)


def reference_frames(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Inverse reference edge matrices D⁻¹ (m, 2, 2) and reference areas A0 (m,), m²
    (kept on the mesh while its vertices and triangles stay the same: observables ask for
    them at every step)."""
    key = (hash(mesh.vertices.tobytes()), hash(mesh.triangles.tobytes()))
    cached = mesh.__dict__.get("_reference_frames")
    if cached is not None and cached[0] == key:
        return cached[1]
    frames = _reference_frames(mesh)
    for a in frames:
        a.setflags(write=False)  # shared by the terms and observables of this mesh
    mesh.__dict__["_reference_frames"] = (key, frames)
    return frames


def _reference_frames(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    x, t = mesh.vertices, mesh.triangles
    e1 = x[t[:, 1]] - x[t[:, 0]]
    e2 = x[t[:, 2]] - x[t[:, 0]]
    a1, a2 = reference_basis(mesh)
    d = np.empty((len(t), 2, 2))
    d[:, 0, 0] = np.sum(e1 * a1, 1)
    d[:, 1, 0] = 0.0
    d[:, 0, 1] = np.sum(e2 * a1, 1)
    d[:, 1, 1] = np.sum(e2 * a2, 1)
    return np.linalg.inv(d), 0.5 * np.abs(d[:, 0, 0] * d[:, 1, 1])


def principal_stretches(mesh: Mesh, x: np.ndarray, dinv: np.ndarray) -> np.ndarray:
    """In-plane principal stretches (λ1 ≥ λ2) per triangle, (m, 2)."""
    t = mesh.triangles
    ds = np.stack([x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]], axis=2)
    f = ds @ dinv
    c = np.transpose(f, (0, 2, 1)) @ f
    # eigenvalues of the 2×2 right Cauchy–Green tensors in closed form
    mean = 0.5 * (c[:, 0, 0] + c[:, 1, 1])
    radius = np.hypot(0.5 * (c[:, 0, 0] - c[:, 1, 1]), c[:, 0, 1])
    return np.sqrt(np.maximum(np.stack([mean + radius, mean - radius], 1), 0.0))


class MembraneTerm(Term):
    """Hyperelastic membrane energy of a whole mesh.

    ``tension_field=True`` replaces the law by its wrinkling relaxation (no compression:
    see :func:`tension_field`).

    ``first_node`` is the global number of the mesh's node 0 in a Model of several
    bodies.  ``threads`` splits the triangles into that many chunks, each launched from its own
    Python thread into its own force buffer (Warp runs each CPU launch on one thread, and
    launches on separate data run in parallel).  Those threads live until :meth:`close`
    (which :meth:`~warpballoon.model.Model.close` calls).
    """

    name = "membrane"

    def __init__(self, mesh: Mesh, material: Material, thickness, device=None, threads: int = 1,
                 tension_field: bool = False, first_node: int = 0, name: str = "membrane"):
        check_mesh(mesh)
        h = np.broadcast_to(np.asarray(thickness, dtype=float), (mesh.n_triangles,))
        if not np.all(np.isfinite(h)) or np.any(h <= 0):
            raise ValueError(f"membrane thickness must be positive, got min {h.min()} m")
        self.mesh, self.material, self.device, self.name = mesh, material, device, name
        self.first_node = int(first_node)
        self.thickness = np.array(h)
        self.dinv_np, self.area0 = reference_frames(mesh)
        self.tension_field = bool(tension_field)
        self.params = material_params(material, device, tension_field)
        self.threads = max(1, int(threads))
        chunks = np.array_split(np.arange(mesh.n_triangles), self.threads)
        self._chunks = []
        for c in chunks:
            self._chunks.append(dict(
                tri=wp.array(mesh.triangles[c] + first_node, dtype=wp.vec3i, device=device),
                dinv=wp.array(self.dinv_np[c], dtype=wp.mat22d, device=device),
                ah=wp.array(self.area0[c] * self.thickness[c], dtype=f64, device=device),
                f=None,
                e=wp.zeros(1, dtype=f64, device=device) if len(chunks) > 1 else None,
            ))
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._tri_np = None

    def close(self) -> None:
        """Shut the worker threads down (idempotent); the term is not evaluated afterwards."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def _launch(self, c, x, energy, f):
        wp.launch(membrane_forces_kernel, dim=len(c["tri"]),
                  inputs=[x, c["tri"], c["dinv"], c["ah"], self.params, energy, f], device=self.device)

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control=None, history=None) -> None:
        """Accumulate −∂E/∂x into ``f`` and E into ``energy[0]``."""
        if self._pool is None:
            self._launch(self._chunks[0], x, energy, f)
            return

        def work(c):
            if c["f"] is None or len(c["f"]) != len(f):  # sized to the Model's nodes
                c["f"] = wp.zeros(len(f), dtype=wp.vec3d, device=self.device)
            c["f"].zero_()
            c["e"].zero_()
            self._launch(c, x, c["e"], c["f"])

        list(self._pool.map(work, self._chunks))
        for c in self._chunks:
            wp.launch(accumulate_kernel, dim=len(f), inputs=[f, c["f"], energy, c["e"]], device=self.device)

    def hessian_blocks(self, x: wp.array, control=None, history=None) -> tuple[np.ndarray, np.ndarray]:
        """Per-triangle closed-form 9×9 Hessian blocks and their node triples (the chunks
        on their own threads, like the forces)."""
        def work(c):
            hb = wp.empty((len(c["tri"]), 9, 9), dtype=f64, device=self.device)
            wp.launch(membrane_hessian_kernel, dim=len(c["tri"]),
                      inputs=[x, c["tri"], c["dinv"], c["ah"], self.params, hb], device=self.device)
            return hb.numpy()

        out = list(self._pool.map(work, self._chunks)) if self._pool is not None else [work(self._chunks[0])]
        if self._tri_np is None:
            self._tri_np = np.concatenate([c["tri"].numpy() for c in self._chunks])
        return (out[0] if len(out) == 1 else np.concatenate(out)), self._tri_np
