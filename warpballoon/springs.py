"""Harmonic spring network, one bond per mesh edge: a comparison model only (Warp, float64).

E = Σ_edges ½ k (|x_i − x_j| − L_ij)².  The bond stiffness k = 4 μ0 H/√3 gives a
regular triangular lattice the membrane's small-strain in-plane shear modulus μ0 H; the
lattice still has 2D Poisson ratio 1/3 (the incompressible membrane has 1/2) and no
strain stiffening or softening, which is what the comparison shows.  Units: N/m, m, J.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import FORWARD_ONLY
from .materials import Material
from .mesh import Mesh, check_mesh
from .model import Term

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64


@wp.kernel
def spring_forces_kernel(x: wp.array(dtype=wp.vec3d), edges: wp.array(dtype=wp.vec2i),
                         rest: wp.array(dtype=wp.float64), k: wp.array(dtype=wp.float64),
                         energy: wp.array(dtype=wp.float64), f: wp.array(dtype=wp.vec3d)):
    e = wp.tid()
    i = edges[e][0]
    j = edges[e][1]
    d = x[j] - x[i]
    length = wp.length(d)
    stretch = length - rest[e]
    wp.atomic_add(energy, 0, f64(0.5) * k[e] * stretch * stretch)
    g = d * (k[e] * stretch / length)
    wp.atomic_add(f, i, g)
    wp.atomic_sub(f, j, g)


class SpringTerm(Term):
    """Harmonic springs on the mesh edges (comparison model only); ``first_node`` places
    the mesh in a Model of several bodies (the global number of its node 0)."""

    name = "springs"

    def __init__(self, mesh: Mesh, material: Material, thickness: float, device=None, first_node: int = 0):
        check_mesh(mesh)
        if not np.isfinite(thickness) or thickness <= 0:
            raise ValueError(f"thickness must be positive, got {thickness} m")
        self.mesh, self.material, self.device = mesh, material, device
        self.thickness = np.full(mesh.n_triangles, float(thickness))
        e = mesh.edges()
        x = mesh.vertices
        self.first_node = int(first_node)
        self.rest_np = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
        e = e + self.first_node  # the Model's node numbers from here on
        self.edges_np = e
        self.k_np = np.full(len(e), 4.0 * material.shear_modulus * thickness / np.sqrt(3.0))
        self.edges = wp.array(e.astype(np.int32), dtype=wp.vec2i, device=device)
        self.rest = wp.array(self.rest_np, dtype=f64, device=device)
        self.k = wp.array(self.k_np, dtype=f64, device=device)

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control=None, history=None) -> None:
        wp.launch(spring_forces_kernel, dim=len(self.edges), inputs=[x, self.edges, self.rest, self.k, energy, f],
                  device=self.device)

    def hessian_blocks(self, x: wp.array, control=None, history=None) -> tuple[np.ndarray, np.ndarray]:
        """Exact 6×6 bond Hessians: k[(1 − L/l) I + (L/l) n nᵀ] with ± signs per node pair."""
        xx = x.numpy()
        d = xx[self.edges_np[:, 1]] - xx[self.edges_np[:, 0]]
        length = np.linalg.norm(d, axis=1)
        n = d / length[:, None]
        r = self.rest_np / length
        blk = self.k_np[:, None, None] * ((1 - r)[:, None, None] * np.eye(3) + r[:, None, None] * n[:, :, None] * n[:, None, :])
        out = np.zeros((len(d), 6, 6))
        out[:, :3, :3] = out[:, 3:, 3:] = blk
        out[:, :3, 3:] = out[:, 3:, :3] = -blk
        return out, self.edges_np.astype(np.int32)
