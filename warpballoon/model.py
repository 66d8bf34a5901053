"""The Model (built once: mesh, energy terms, boundary conditions) and the State it acts on.

Boundary conditions are per-node projections P (3×3): a free node has P = I, a node on a
symmetry plane with normal n has P = I − n nᵀ, a fixed or prescribed node has P = 0.
Solvers only ever move nodes along P, and forces are projected with it.
Units: m, N, J, Pa.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import warp as wp

from .loads import PressureTerm
from .mesh import Mesh

f64 = wp.float64


@wp.kernel
def project_kernel(f: wp.array(dtype=wp.vec3d), proj: wp.array(dtype=wp.mat33d)):
    i = wp.tid()
    f[i] = proj[i] * f[i]


class BoundaryConditions:
    """Fixed nodes, nodes held on planes, and nodes with prescribed displacement."""

    def __init__(self, n_nodes: int):
        self.n = n_nodes
        self.proj = np.repeat(np.eye(3)[None], n_nodes, axis=0)
        self.prescribed: dict[str, tuple[np.ndarray, callable]] = {}

    def _nodes(self, nodes) -> np.ndarray:
        nodes = np.asarray(nodes, dtype=int).ravel()
        if len(nodes) and (nodes.min() < 0 or nodes.max() >= self.n):
            raise ValueError("boundary condition names nodes outside the mesh")
        return nodes

    def fix(self, nodes) -> "BoundaryConditions":
        self.proj[self._nodes(nodes)] = 0.0
        return self

    def plane(self, nodes, normal) -> "BoundaryConditions":
        """Keep ``nodes`` on their plane with the given normal (a symmetry plane)."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        nodes = self._nodes(nodes)
        self.proj[nodes] = self.proj[nodes] @ (np.eye(3) - np.outer(n, n))
        return self

    def prescribe(self, name: str, nodes, displacement) -> "BoundaryConditions":
        """``displacement(load) -> (k, 3)`` array of node displacements from the reference."""
        nodes = self._nodes(nodes)
        self.proj[nodes] = 0.0
        self.prescribed[name] = (nodes, displacement)
        return self

    def apply_prescribed(self, x: np.ndarray, x_ref: np.ndarray, load: float) -> None:
        for nodes, disp in self.prescribed.values():
            x[nodes] = x_ref[nodes] + disp(load)

    def reduced_basis(self) -> sp.csr_matrix:
        """Sparse T (3n × k) whose columns span the admissible node motions."""
        rows, cols, vals, k = [], [], [], 0
        diag = np.all(np.abs(self.proj - np.eye(3) * np.einsum("nii->ni", self.proj)[:, :, None]) < 1e-14,
                      axis=(1, 2))
        for i in range(self.n):
            p = self.proj[i]
            if diag[i]:
                for c in range(3):
                    if p[c, c] > 0.5:
                        rows.append(3 * i + c); cols.append(k); vals.append(1.0); k += 1
                continue
            w, v = np.linalg.eigh(0.5 * (p + p.T))
            for c in np.flatnonzero(w > 0.5):
                for r in range(3):
                    rows.append(3 * i + r); cols.append(k); vals.append(v[r, c])
                k += 1
        return sp.csr_matrix((vals, (rows, cols)), shape=(3 * self.n, k))


@dataclass
class State:
    """What changes during a run: positions, velocities, the load and the contact history.

    x, v : (n, 3) float64, m and m/s; pressure in Pa; volume in m³; load is the value of
    the load parameter the State was solved for (pressure, volume, plate displacement …);
    history maps a term's index to its history (friction anchors, stick/slip flags).
    """

    x: np.ndarray
    v: np.ndarray
    pressure: float = 0.0
    volume: float = 0.0
    load: float = 0.0
    iterations: int = 0
    residual: float = 0.0
    history: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def copy(self) -> "State":
        return dataclasses.replace(self, x=self.x.copy(), v=self.v.copy(), extra=dict(self.extra),
                                   history={k: {a: b.copy() for a, b in v.items()} for k, v in self.history.items()})


class Model:
    """Mesh + energy terms + boundary conditions; evaluates energy, forces and Hessians.

    ``terms`` are the elastic terms (membrane, springs, bending …); ``pressure`` is the
    optional :class:`~warpballoon.loads.PressureTerm` whose pressure or volume the load
    stepping controls.
    """

    def __init__(self, mesh: Mesh, terms: list, bc: BoundaryConditions | None = None,
                 pressure: PressureTerm | None = None, density: float = 1.0, device=None):
        self.mesh, self.terms, self.pressure, self.device = mesh, list(terms), pressure, device
        self.bc = bc or BoundaryConditions(mesh.n_nodes)
        self.proj = wp.array(self.bc.proj, dtype=wp.mat33d, device=device)
        self._f = wp.zeros(mesh.n_nodes, dtype=wp.vec3d, device=device)
        self._e = wp.zeros(1, dtype=f64, device=device)
        thick = [t.thickness.mean() for t in terms if hasattr(t, "thickness")]
        thickness = float(np.mean(thick)) if thick else 1.0
        self.nodal_mass = density * thickness * mesh.nodal_areas()
        self._patterns = {}

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes

    def initial_state(self) -> State:
        x = self.mesh.vertices.copy()
        st = State(x=x, v=np.zeros_like(x))
        if self.pressure is not None:
            st.volume = self.volume(x)
        return st

    def to_device(self, x: np.ndarray) -> wp.array:
        return wp.array(x, dtype=wp.vec3d, device=self.device)

    def forces_into(self, xw: wp.array, f: wp.array, e: wp.array, project: bool = True) -> None:
        """f ← −∂E/∂x (projected onto the admissible motions), e[0] ← E; Warp arrays."""
        f.zero_()
        e.zero_()
        for t in self.terms:
            t.add_forces(xw, f, e)
        if self.pressure is not None:
            self.pressure.add_forces(xw, f, e)
        if project:
            wp.launch(project_kernel, dim=len(f), inputs=[f, self.proj], device=self.device)

    def energy_forces(self, x: np.ndarray, project: bool = True) -> tuple[float, np.ndarray]:
        """Total energy (J) and forces (N, (n, 3)) at positions x."""
        self.forces_into(self.to_device(x), self._f, self._e, project)
        return float(self._e.numpy()[0]), self._f.numpy().copy()

    def volume(self, x: np.ndarray) -> float:
        return self.pressure.volume(self.to_device(x))

    # ---- loads and history-dependent terms -------------------------------------------
    def set_load(self, load: float) -> None:
        """Move every load-driven part of the model (colliders) to the load parameter's value."""
        for t in self.terms:
            if hasattr(t, "set_load"):
                t.set_load(load)

    def contacts(self) -> list:
        return [t for t in self.terms if hasattr(t, "commit")]

    def restore_history(self, state: State) -> None:
        """Give the history-dependent terms the history stored in ``state``."""
        for k, t in enumerate(self.terms):
            if hasattr(t, "set_history"):
                t.set_history(state.history.get(k))

    def commit(self, state: State) -> float:
        """Update history-dependent terms from converged ``state``, store it there, and say
        how much changed (0: the state is a fixed point of the history update)."""
        change = 0.0
        for k, t in enumerate(self.terms):
            if hasattr(t, "commit"):
                change = max(change, t.commit(state.x))
                state.history[k] = t.get_history()
        return change

    # ---- sparse Hessian (Newton) -------------------------------------------------
    def assemble(self, blocks: np.ndarray, nodes: np.ndarray) -> sp.csr_matrix:
        """Sum per-element blocks (m, 3k, 3k) over element nodes (m, k) into a CSR matrix."""
        key = (nodes.shape, hash(nodes.tobytes()))
        if key not in self._patterns:
            k = nodes.shape[1]
            dof = (3 * nodes[:, :, None] + np.arange(3)).reshape(len(nodes), 3 * k)
            rows = np.repeat(dof[:, :, None], 3 * k, axis=2).ravel()
            cols = np.repeat(dof[:, None, :], 3 * k, axis=1).ravel()
            n = 3 * self.n_nodes
            keys, inverse = np.unique(rows.astype(np.int64) * n + cols, return_inverse=True)
            indptr = np.searchsorted(keys // n, np.arange(n + 1))
            self._patterns[key] = (inverse.ravel(), (keys % n).astype(np.int32), indptr.astype(np.int32))
        inverse, indices, indptr = self._patterns[key]
        data = np.bincount(inverse, weights=blocks.ravel(), minlength=len(indices))
        n = 3 * self.n_nodes
        return sp.csr_matrix((data, indices, indptr), shape=(n, n))

    def hessians(self, x: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix | None]:
        """Elastic Hessian K (all terms) and volume Hessian ∂²V/∂x², unprojected."""
        xw = self.to_device(x)
        k = None
        for t in self.terms:
            kt = self.assemble(*t.hessian_blocks(xw))
            k = kt if k is None else k + kt
        hv = None if self.pressure is None else self.assemble(*self.pressure.volume_hessian_blocks(xw))
        return k, hv

    def volume_gradient(self, x: np.ndarray) -> np.ndarray:
        return self.pressure.volume_gradient(self.to_device(x))
