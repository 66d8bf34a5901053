"""The Model (built once: bodies, energy terms, boundary conditions), the State it acts on
and the Control that loads one step.

After NVIDIA Newton's Model/State/Control split and JAX-MD's explicit state:

* :class:`Model` is static: its bodies (each a mesh with its material, thickness,
  density and range of global node numbers), the list of energy terms and the boundary
  conditions.
* :class:`State` is what a solver advances: positions, velocities, the pressure and
  volume reached, and every term's history (friction anchors, lagged areas), keyed by
  the term's name.  History objects are never changed in place — a term's ``commit``
  returns a new one — so copying a State is cheap and a failed step is undone by
  keeping the old State.
* :class:`Control` is the load of one step (pressure or volume target, an enclosed gas,
  the load parameter that poses colliders and prescribed displacements).  Solvers read
  it; nothing stores it in a term.

Every energy term implements :class:`Term`: energy and forces, closed-form Hessian blocks
(both required), and the update of its history after a converged step; a contact term
implements :class:`ContactTermBase` too (gaps, normals and contact forces).  A Model that
holds threads (a multi-threaded membrane) releases them with :meth:`Model.close` or a
``with`` block.

Boundary conditions are per-node projections P (3×3): a free node has P = I, a node on a
symmetry plane with normal n has P = I − n nᵀ, a fixed or prescribed node has P = 0.
Solvers only ever move nodes along P, and forces are projected with it.
Units: m, N, J, Pa.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import warp as wp

from .kernels import FORWARD_ONLY
from .mesh import Mesh

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64
MAX_PLANS = 8  # reduced-Hessian scatter plans a Model keeps


@wp.kernel
def project_kernel(f: wp.array(dtype=wp.vec3d), proj: wp.array(dtype=wp.mat33d)):
    i = wp.tid()
    f[i] = proj[i] * f[i]


@wp.func
def put_block(hess: wp.array3d(dtype=wp.float64), e: int, a: int, b: int, m: wp.mat33d):
    """Write the 3×3 block m of element e's Hessian at (node a, node b) (for the terms'
    ``hessian_blocks`` kernels)."""
    for r in range(3):
        for c in range(3):
            hess[e, 3 * a + r, 3 * b + c] = m[r, c]


@dataclass(frozen=True)
class Control:
    """The load of one step, SI units.

    pressure : Pa; the pressure under pressure control, the starting guess otherwise
        (under volume or gas control the pressure is an unknown of the solve).
    volume : m³; the volume target of volume control (None otherwise).
    gas : an enclosed :class:`~warpballoon.loads.GasLaw` that closes the volume,
        V = G(p) (None otherwise).
    load : the load parameter that poses the moving colliders and the prescribed
        displacements (m for a plate displacement).
    volume_penalty : Pa/m³; κ of the augmented-Lagrangian volume constraint
        E = −p (V − V*) + κ/2 (V − V*)² that FIRE uses (0: none).
    penalty_scale : factor on the normal penalty stiffness of rigid contact (1: the
        calibrated stiffness; the load stepper solves first contact softer first).
    bulk_scale : factor on the bulk (incompressibility) penalty κ of solid terms (1: the
        model's κ; the load stepper solves each step softer first, see
        :func:`warpballoon.solvers.newton.bulk_continued_solve`).
    """

    pressure: float = 0.0
    volume: float | None = None
    gas: Any = None
    load: float = 0.0
    volume_penalty: float = 0.0
    penalty_scale: float = 1.0
    bulk_scale: float = 1.0

    @property
    def mode(self) -> str:
        """"gas", "volume" or "pressure": what closes the pressure of this step."""
        return "gas" if self.gas is not None else ("volume" if self.volume is not None else "pressure")

    def at(self, **changes) -> "Control":
        return dataclasses.replace(self, **changes)


class Term(abc.ABC):
    """The contract every energy term implements (LAMMPS' one style per concern).

    ``x`` is a Warp array (dtype ``vec3d``) of all the Model's node positions (m) on its
    device, in global node numbers (a term on a body other than the first adds the body's
    first node number to its own); ``history`` is this term's entry of ``State.history``
    (None for terms without history); ``control`` the :class:`Control` of the step.

    Required (abstract):

    * :meth:`add_forces` ``(x, f, energy, control, history) -> None``
    * :meth:`hessian_blocks` ``(x, control, history) -> (blocks, nodes)``

    Optional hooks, whose defaults describe a term without history that holds nothing:

    * :meth:`initial_history` ``(x, control)``: the history a run starts from.
    * :meth:`commit` ``(x, control, history) -> (history, change)``: the history after
      the converged positions x (numpy) and how much it changed (0: a fixed point);
      :meth:`repass` the history to solve the same step again from; :meth:`keeps_history`
      whether this instance's commit can change anything, :meth:`path_dependent` whether
      its equilibrium depends on the history.
    * :meth:`penalty_contacts`, :meth:`correct_prediction`: what the load stepper asks of
      contact (0 and None otherwise).
    * :meth:`close`: release what the term holds (threads); :meth:`Model.close` calls it.
    """

    name = "term"

    @abc.abstractmethod
    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control: Control, history) -> None:
        """Accumulate this term's forces −∂E/∂x (N) into ``f`` (Warp ``vec3d`` array, one
        entry per node of the Model) and its energy E (J) into ``energy[0]`` (Warp float64
        array of length 1), at positions ``x`` (m).  Add to both, never overwrite: the
        Model sums every term into the same arrays."""

    @abc.abstractmethod
    def hessian_blocks(self, x: wp.array, control: Control, history) -> tuple[np.ndarray, np.ndarray]:
        """The closed-form element Hessians ∂²E/∂x² at positions ``x`` (m): ``blocks``
        (m, 3k, 3k) float64 in N/m, rows and columns ordered node by node (x, y, z of the
        element's first node, then its second …), and ``nodes`` (m, k) the global node
        numbers of each element.  Blocks of a node pair that does not interact are zeros
        (kept: the sparsity pattern must not depend on x where the solvers reuse it)."""

    def initial_history(self, x: np.ndarray, control: Control):
        return None

    def commit(self, x: np.ndarray, control: Control, history) -> tuple[Any, float]:
        return history, 0.0

    def keeps_history(self) -> bool:
        """Whether :meth:`commit` can change the history (what the load stepper commits
        and iterates; sensitivities ask :meth:`path_dependent`).  Default: whether the
        class overrides it."""
        return type(self).commit is not Term.commit

    def path_dependent(self) -> bool:
        """Whether a step's equilibrium depends on the history, not on the load alone (what
        sensitivities refuse).  Default: :meth:`keeps_history`."""
        return self.keeps_history()

    def repass(self, committed, used):
        """The history to solve a step again from when its commit changed too much:
        ``committed`` (what :meth:`commit` returned) or a blend of it with ``used`` (the
        history the step was solved with).  Default: ``committed``."""
        return committed

    def penalty_contacts(self, x: np.ndarray, load: float) -> int:
        """How many nodes this term holds at positions x, colliders posed at ``load``, with
        a penalty that ``Control.penalty_scale`` softens (0 for a term without one)."""
        return 0

    def bulk_penalty(self) -> bool:
        """Whether this term holds a bulk (incompressibility) penalty that
        ``Control.bulk_scale`` softens."""
        return False

    def correct_prediction(self, before: np.ndarray, load_before: float, last: np.ndarray, load_last: float,
                           guess: np.ndarray, load: float) -> tuple[np.ndarray, np.ndarray] | None:
        """A correction to the secant prediction ``guess`` of the positions at ``load``,
        extrapolated from the converged positions ``before`` and ``last`` (at their loads):
        (nodes, displacements (k, 3), m), or None for none."""
        return None

    def close(self) -> None:
        """Release what the term holds beyond memory (worker threads); the term is not
        evaluated afterwards.  Must be safe to call more than once.  Default: nothing."""


class ContactTermBase(Term):
    """The protocol of a contact term, one signature for every kind of contact (a rigid
    collider, :class:`warpballoon.contact.ContactTerm`; a deforming polyline,
    :class:`warpballoon.node_segment.SegmentContactTerm`), so that solvers, sensors and
    scenes read any of them alike.  SI units: m, N.

    Required: :attr:`contact_nodes`, :meth:`gaps`, :attr:`force_nodes`,
    :meth:`nodal_forces`, :meth:`normal_forces`.  :meth:`node_gaps` and :meth:`initial_penetration` follow from
    them (a term may override either).  All node numbers are global (the Model's)."""

    @property
    @abc.abstractmethod
    def contact_nodes(self) -> np.ndarray:
        """Global numbers (m,) of the nodes whose gaps the term measures, in the order of
        :meth:`gaps`."""

    @abc.abstractmethod
    def gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(gaps (m,) m, normals (m, 3)) of the contact nodes at positions ``x`` ((n, 3) m,
        the Model's nodes), with anything the load parameter moves posed at ``load``: the
        signed gap (positive: free, negative: penetrating; +inf where nothing is within the
        term's reach) and the unit normal along which the gap grows (∂g/∂x of the node;
        zero where nothing is within reach)."""

    @property
    @abc.abstractmethod
    def force_nodes(self) -> np.ndarray:
        """Global numbers (k,) of the nodes the contact pushes, in the order of
        :meth:`nodal_forces` (the contact nodes, and a deforming master's nodes)."""

    @abc.abstractmethod
    def nodal_forces(self, x: np.ndarray, control: Control | None = None, history=None) -> np.ndarray:
        """Contact forces (N), (k, 3), on :attr:`force_nodes` at positions ``x`` (m) under
        ``control`` (default: no load) with the term's ``history`` (default: its initial
        history, for terms that keep one)."""

    augmented = False  # exact enforcement: contact is where the history's multiplier is positive

    def node_gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(contact nodes, their signed gaps (m)) at positions x (see :meth:`gaps`)."""
        return self.contact_nodes, self.gaps(x, load)[0]

    @abc.abstractmethod
    def normal_forces(self, x: np.ndarray, gaps: np.ndarray, load: float = 0.0, history=None) -> np.ndarray:
        """The normal contact force (N, pushing the node off) on each contact node at
        positions x, whose :meth:`gaps` are ``gaps``, with ``history`` (read from the
        gaps and the multipliers, without evaluating the forces again)."""

    def in_contact(self, x: np.ndarray, load: float = 0.0, history=None) -> np.ndarray:
        """Which contact nodes touch at positions x: a negative gap under a penalty, a
        positive multiplier of ``history`` under augmented enforcement."""
        if self.augmented:
            return np.asarray(history.multiplier) > 0.0
        return self.gaps(x, load)[0] < 0.0

    def initial_penetration(self, x: np.ndarray, load: float = 0.0) -> None:
        """Raise ValueError if a contact node already penetrates at positions ``x`` (the
        start of a run, at ``load``): the penalty would push it out before any load acts,
        and friction would anchor it where it is, inside."""
        nodes, d = self.node_gaps(x, load)
        inside = np.flatnonzero(d < 0)
        if len(inside):
            i = int(nodes[inside[np.argmin(d[inside])]])
            raise ValueError(f"{len(inside)} node(s) start in contact {self.name!r} penetrating "
                             f"(deepest: node {i}, {-d.min():.3g} m inside); move the bodies apart")


@dataclass(frozen=True)
class Body:
    """One deformable body: its mesh, its global node numbers ``first … first + n − 1``,
    material, reference thickness (m, per triangle) and density (kg/m³)."""

    name: str
    mesh: Mesh
    material: Any = None
    thickness: np.ndarray | float = 1.0
    density: float = 1.0
    first: int = 0

    @property
    def nodes(self) -> np.ndarray:
        return np.arange(self.first, self.first + self.mesh.n_nodes)

    @property
    def triangle_thickness(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.thickness, float), (self.mesh.n_triangles,))

    def nodal_mass(self) -> np.ndarray:
        """Lumped masses ρ H A0 (kg) of the body's nodes."""
        m = np.zeros(self.mesh.n_nodes)
        share = self.density * self.triangle_thickness * self.mesh.triangle_areas() / 3.0
        np.add.at(m, self.mesh.triangles.ravel(), np.repeat(share, 3))
        return m


def _union(bodies: list[Body]) -> Mesh:
    """All bodies as one mesh in global node numbers (node sets prefixed by the body name
    where there is more than one body)."""
    if len(bodies) == 1:
        return bodies[0].mesh
    sets = {}
    for b in bodies:
        for k, v in b.mesh.node_sets.items():
            sets[f"{b.name}/{k}"] = np.asarray(v) + b.first
    return Mesh(np.concatenate([b.mesh.vertices for b in bodies]),
                np.concatenate([b.mesh.triangles + b.first for b in bodies]), sets)


class BoundaryConditions:
    """Fixed nodes, nodes held on planes, and nodes with prescribed displacement."""

    def __init__(self, n_nodes: int):
        self.n = n_nodes
        self.proj = np.repeat(np.eye(3)[None], n_nodes, axis=0)
        self.prescribed: dict[str, tuple[np.ndarray, callable]] = {}
        self._basis = None

    def _nodes(self, nodes) -> np.ndarray:
        nodes = np.asarray(nodes, dtype=int).ravel()
        if len(nodes) and (nodes.min() < 0 or nodes.max() >= self.n):
            raise ValueError("boundary condition names nodes outside the mesh")
        return nodes

    def fix(self, nodes) -> "BoundaryConditions":
        self.proj[self._nodes(nodes)] = 0.0
        self._basis = None
        return self

    def plane(self, nodes, normal) -> "BoundaryConditions":
        """Keep ``nodes`` on their plane with the given normal (a symmetry plane)."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        nodes = self._nodes(nodes)
        self.proj[nodes] = self.proj[nodes] @ (np.eye(3) - np.outer(n, n))
        self._basis = None
        return self

    def prescribe(self, name: str, nodes, displacement) -> "BoundaryConditions":
        """``displacement(load) -> (k, 3)`` array of node displacements from the reference."""
        nodes = self._nodes(nodes)
        self.proj[nodes] = 0.0
        self.prescribed[name] = (nodes, displacement)
        self._basis = None
        return self

    def apply_prescribed(self, x: np.ndarray, x_ref: np.ndarray, load: float) -> None:
        for nodes, disp in self.prescribed.values():
            x[nodes] = x_ref[nodes] + disp(load)

    def reduced_basis(self) -> sp.csr_matrix:
        """Sparse T (3n × k) whose columns span the admissible node motions (cached until
        the conditions change).  A column per unit eigenvalue of each node's P, in node
        order; P is diagonal for most nodes, the rest go through one batched eigh."""
        if self._basis is not None:
            return self._basis
        p = 0.5 * (self.proj + np.transpose(self.proj, (0, 2, 1)))
        w, v = np.linalg.eigh(p)
        keep = w > 0.5                                     # (n, 3) admissible directions
        node, comp = np.nonzero(keep)                      # one column each, in node order
        vec = v[node, :, comp]                             # (k, 3) unit direction per column
        rows = (3 * node[:, None] + np.arange(3)).ravel()
        cols = np.repeat(np.arange(len(node)), 3)
        vals = vec.ravel()
        nz = np.abs(vals) > 1e-15
        self._basis = sp.csr_matrix((vals[nz], (rows[nz], cols[nz])), shape=(3 * self.n, len(node)))
        return self._basis


@dataclass
class State:
    """What changes during a run: positions, velocities, the pressure, volume and load
    reached, and the terms' histories.

    x, v : (n, 3) float64, m and m/s; pressure in Pa; volume in m³; load is the value of
    the load parameter the State was solved for (pressure, volume, plate displacement …);
    history maps a term's name to its history (never changed in place); extra holds
    per-step solver records (iterations split by solver, fallbacks, cutbacks).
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
                                   history=dict(self.history))


class Model:
    """Bodies + energy terms + boundary conditions; evaluates energy, forces and Hessians.

    ``bodies`` is one :class:`Body` (or a bare :class:`Mesh`, then a body named
    "membrane" with ``material``/``thickness``/``density``) or a list of bodies, whose
    nodes are numbered one after the other.  ``terms`` are the energy terms (membrane,
    springs, bending, contact …); ``pressure`` is the optional
    :class:`~warpballoon.loads.PressureTerm` whose pressure or volume a Control sets.  A
    term belongs to one Model only.  A term on a body other than the first is built with
    that body's first node number (``first_node``: :attr:`Body.first`).

    The Model owns its terms: :meth:`close` (or leaving a ``with`` block) releases what
    they hold, such as a multi-threaded membrane's worker threads.

    ``pressure_floor`` (Pa) is the smallest pressure the solvers measure residual forces
    against: a body whose forces carry a round-off floor (a stiff volume penalty times the
    round-off of absolute positions) cannot meet a relative tolerance at pressures near 0.
    """

    def __init__(self, bodies, terms: list, bc: BoundaryConditions | None = None, pressure=None,
                 density: float = 1.0, material=None, thickness=1.0, device=None, pressure_floor: float = 0.0):
        self.pressure_floor = float(pressure_floor)
        if isinstance(bodies, Mesh):
            bodies = [Body("membrane", bodies, material, thickness, density)]
        elif isinstance(bodies, Body):
            bodies = [bodies]
        first, placed = 0, []
        for b in bodies:
            placed.append(dataclasses.replace(b, first=first))
            first += b.mesh.n_nodes
        if len({b.name for b in placed}) != len(placed):
            raise ValueError("body names must be unique")
        self.bodies = placed
        self.mesh = _union(placed)
        self.pressure, self.device = pressure, device
        self.terms = list(terms) + ([pressure] if pressure is not None else [])
        names = [t.name for t in self.terms]
        if len(set(names)) != len(names):
            raise ValueError(f"term names must be unique within a Model, got {names}")
        for t in self.terms:
            if getattr(t, "_owner", self) is not self:
                raise ValueError(f"term {t.name!r} already belongs to another Model: build a new term")
        self.bc = bc or BoundaryConditions(self.mesh.n_nodes)
        if self.bc.n != self.mesh.n_nodes:
            raise ValueError("boundary conditions are for a different number of nodes")
        for t in self.terms:
            t._owner = self
        self.proj = wp.array(self.bc.proj, dtype=wp.mat33d, device=device)
        self._f = wp.zeros(self.mesh.n_nodes, dtype=wp.vec3d, device=device)
        self._e = wp.zeros(1, dtype=f64, device=device)
        self.nodal_mass = np.concatenate([b.nodal_mass() for b in placed])
        self._patterns = {}
        self._group_pattern = {}  # the largest group's pattern (see _group_pattern)
        self._closed = False

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes

    def body(self, name: str | None = None) -> Body:
        """The body called ``name`` (default: the first)."""
        if name is None:
            return self.bodies[0]
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"no body {name!r}; bodies: {[b.name for b in self.bodies]}")

    def term(self, name: str) -> Term:
        """The term called ``name``."""
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"no term {name!r}; terms: {[t.name for t in self.terms]}")

    def contact_terms(self) -> list[ContactTermBase]:
        """The terms that implement the contact protocol (:class:`ContactTermBase`)."""
        return [t for t in self.terms if isinstance(t, ContactTermBase)]

    # ---- resources ------------------------------------------------------------------
    def close(self) -> None:
        """Release what the terms hold (a multi-threaded membrane's worker threads) and the
        Model's cached Hessian scatter plans.  Idempotent; the Model is not evaluated
        afterwards.  ``with Model(...) as model:`` closes it at the end of the block."""
        if self._closed:
            return
        self._closed = True
        for t in self.terms:
            close = getattr(t, "close", None)  # terms that only follow the protocol by duck typing may lack it
            if close is not None:
                close()
        self._patterns.clear()
        self._group_pattern.clear()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "Model":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def shear_modulus(self) -> float:
        """Largest small-strain shear modulus of the bodies' materials, Pa (1 if none)."""
        return max((b.material.shear_modulus for b in self.bodies if b.material is not None), default=1.0)

    def initial_state(self, control: Control | None = None) -> State:
        control = control or Control()
        x = self.mesh.vertices.copy()
        st = State(x=x, v=np.zeros_like(x), history=self.initial_history(x, control))
        if self.pressure is not None:
            st.volume = self.volume(x)
        return st

    def to_device(self, x: np.ndarray) -> wp.array:
        return wp.array(x, dtype=wp.vec3d, device=self.device)

    def forces_into(self, xw: wp.array, f: wp.array, e: wp.array, control: Control, history: dict,
                    project: bool = True) -> None:
        """f ← −∂E/∂x (projected onto the admissible motions), e[0] ← E; Warp arrays."""
        f.zero_()
        e.zero_()
        for t in self.terms:
            t.add_forces(xw, f, e, control, history.get(t.name))
        if project:
            wp.launch(project_kernel, dim=len(f), inputs=[f, self.proj], device=self.device)

    def energy_forces(self, x: np.ndarray, control: Control | None = None, history: dict | None = None,
                      project: bool = True) -> tuple[float, np.ndarray]:
        """Total energy (J) and forces (N, (n, 3)) at positions x under ``control`` (default:
        no load) with the terms' ``history`` (default: none)."""
        self.forces_into(self.to_device(x), self._f, self._e, control or Control(), history or {}, project)
        return float(self._e.numpy()[0]), self._f.numpy().copy()

    def volume(self, x: np.ndarray) -> float:
        return self.pressure.volume(self.to_device(x))

    def volume_gradient(self, x: np.ndarray) -> np.ndarray:
        return self.pressure.volume_gradient(self.to_device(x))

    # ---- history ------------------------------------------------------------------
    def initial_history(self, x: np.ndarray, control: Control, existing: dict | None = None) -> dict:
        """Every term's starting history; entries of ``existing`` (a state solved on a model
        with fewer terms, e.g. before contact) are kept."""
        existing = existing or {}
        return {t.name: existing[t.name] if t.name in existing else t.initial_history(x, control)
                for t in self.terms}

    def has_history(self) -> bool:
        """Whether any term keeps a history between steps (contact, friction)."""
        return any(t.keeps_history() for t in self.terms)

    def path_dependent(self) -> bool:
        """Whether any term's equilibrium depends on its history (friction, multipliers)."""
        return any(t.path_dependent() for t in self.terms)

    def repass(self, committed: dict, used: dict) -> dict:
        """Every term's :meth:`Term.repass`."""
        return {t.name: t.repass(committed[t.name], used.get(t.name)) for t in self.terms}

    def commit(self, x: np.ndarray, control: Control, history: dict) -> tuple[dict, float]:
        """Every term's history after converged positions x, and the largest change."""
        new, change = {}, 0.0
        for t in self.terms:
            new[t.name], c = t.commit(x, control, history.get(t.name))
            change = max(change, c)
        return new, change

    def bulk_penalty(self) -> bool:
        """Whether any term holds a bulk penalty (:meth:`Term.bulk_penalty`)."""
        return any(t.bulk_penalty() for t in self.terms)

    def penalty_contacts(self, x: np.ndarray, load: float) -> int:
        """:meth:`Term.penalty_contacts` summed over all terms."""
        return sum(t.penalty_contacts(x, load) for t in self.terms)

    def correct_prediction(self, before: "State", last: "State", guess: np.ndarray, load: float) -> np.ndarray:
        """``guess`` (a secant prediction of the positions at ``load`` from the converged
        states ``before`` and ``last``) with every term's correction added along the
        admissible motions."""
        x = guess.copy()
        for t in self.terms:
            fix = t.correct_prediction(before.x, before.load, last.x, last.load, guess, load)
            if fix is not None:
                nodes, dx = fix
                x[nodes] += np.einsum("nij,nj->ni", self.bc.proj[nodes], dx)
        return x

    # ---- sparse Hessian (Newton) -------------------------------------------------
    def assemble(self, blocks: np.ndarray, nodes: np.ndarray) -> sp.csr_matrix:
        """Sum per-element blocks (m, 3k, 3k) over element nodes (m, k) into a CSR matrix."""
        n = 3 * self.n_nodes
        rows, cols = _block_dofs(nodes)
        return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(n, n))

    def hessian(self, x: np.ndarray, control: Control, history: dict) -> sp.csr_matrix:
        """∂²E/∂x² of all terms (the pressure term's −p ∂²V included), unprojected."""
        xw = self.to_device(x)
        parts = [t.hessian_blocks(xw, control, history.get(t.name)) for t in self.terms]
        return sum((self.assemble(b, nd) for b, nd in parts[1:]), self.assemble(*parts[0])).tocsr()

    def reduced_hessian(self, x: np.ndarray, control: Control, history: dict) -> sp.csr_matrix:
        """The upper triangle of Tᵀ (∂²E/∂x²) T on the admissible motions (T:
        :meth:`BoundaryConditions.reduced_basis`; the matrix is symmetric), assembled
        straight from the element blocks by a sparse map computed once: its sparsity
        pattern is the same at every call (entries that happen to be zero are kept), so a
        factorization's symbolic analysis stays valid."""
        xw = self.to_device(x)
        # terms on the same elements (membrane and pressure share the triangles) are summed
        # block by block first, which halves the scatter
        merged: dict = {}
        for t in self.terms:
            blocks, nodes = t.hessian_blocks(xw, control, history.get(t.name))
            key = (nodes.shape, hash(nodes.tobytes()))
            if key in merged:
                merged[key] = (merged[key][0] + blocks, nodes)
            else:
                merged[key] = (blocks, nodes)
        basis = self.bc.reduced_basis()
        key = tuple(merged)
        plan = self._patterns.get(key)
        if plan is None or plan[0] is not basis:  # the plan holds T's values: rebuild when T changes
            if len(self._patterns) >= MAX_PLANS:      # patterns that changed (contact): keep the newest
                self._patterns.pop(next(iter(self._patterns)))
            plan = self._patterns[key] = (basis, *_reduction_plan([nd for _, nd in merged.values()], basis,
                                                                   self._group_pattern))
        _, scatter, indices, indptr, r = plan
        data = scatter @ np.concatenate([b.ravel() for b, _ in merged.values()])
        return sp.csr_matrix((data, indices, indptr), shape=(r, r))


def _block_dofs(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global row and column dof of every entry of blocks (m, 3k, 3k) on nodes (m, k)."""
    k = nodes.shape[1]
    dof = (3 * nodes[:, :, None] + np.arange(3)).reshape(len(nodes), 3 * k)
    rows = np.repeat(dof[:, :, None], 3 * k, axis=2).ravel()
    cols = np.repeat(dof[:, None, :], 3 * k, axis=1).ravel()
    return rows, cols


def _group_pairs(nodes: np.ndarray, t: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the blocks on ``nodes`` (m, k): the reduced upper-triangle entry a·r + b that
    each product T_ia T_jb lands on, the block entry it comes from, and T_ia T_jb.  Entry
    e at dofs (i, j) adds T_ia T_jb to reduced (a, b); K is symmetric, so only a ≤ b."""
    rows, cols = _block_dofs(nodes)
    cnt = np.diff(t.indptr)
    lc, rc = cnt[rows], cnt[cols]
    pairs = lc * rc
    if pairs.max(initial=0) <= 1:  # T diagonal (free nodes, axis-aligned planes): one pair or none
        entry = np.flatnonzero(pairs)
        li, ri = t.indptr[rows[entry]], t.indptr[cols[entry]]
    else:
        entry = np.repeat(np.arange(len(rows)), pairs)
        # position of each pair within its entry: left index = q // rc, right index = q % rc
        start = np.repeat(np.cumsum(pairs) - pairs, pairs)
        q = np.arange(len(entry)) - start
        rce = rc[entry]
        li = t.indptr[rows[entry]] + q // rce
        ri = t.indptr[cols[entry]] + q % rce
    a, b = t.indices[li].astype(np.int64), t.indices[ri].astype(np.int64)
    upper = a <= b
    return a[upper] * t.shape[1] + b[upper], entry[upper], (t.data[li] * t.data[ri])[upper]


def _group_pattern(nodes: np.ndarray, t: sp.csr_matrix, cache: dict):
    """The sorted distinct keys of one group's pairs and where each pair falls among them,
    kept in ``cache`` (the Model's own: a plan is rebuilt whenever contact changes its
    pattern, the membrane's or the tissue's part stays)."""
    key = (nodes.tobytes(), nodes.shape, t.indptr.tobytes(), t.indices.tobytes(), t.data.tobytes())
    found = cache.get(key)
    if found is None:
        keys, entry, coeff = _group_pairs(nodes, t)
        uniq, inverse = np.unique(keys, return_inverse=True)
        found = (uniq, inverse.ravel(), entry, coeff)
        cache.clear()  # one node set and basis per Model: a new one replaces the old
        cache[key] = found
    return found


def _reduction_plan(node_sets: list[np.ndarray], t: sp.csr_matrix, cache: dict):
    """The sparse map from all block entries (concatenated, group by group) to the data
    of the upper triangle of Tᵀ K T, and its CSR pattern (see :func:`_group_pairs`).  The
    largest group's pattern is computed once per node set and basis (``cache``); the others (contact
    nodes, a subset of the membrane's pattern) are looked up in it, or widen it (a second
    body's contact couples nodes no triangle shares)."""
    t = sp.csr_matrix(t)
    t.sort_indices()
    r = t.shape[1]
    big = int(np.argmax([nd.size for nd in node_sets]))
    nd = np.ascontiguousarray(node_sets[big], dtype=np.int64)
    uniq, inverse, entry, coeff = _group_pattern(nd, t, cache)
    groups = [(None, entry, coeff) if g == big else _group_pairs(np.asarray(nodes, dtype=np.int64), t)
              for g, nodes in enumerate(node_sets)]
    extra = [k for k, _, _ in groups if k is not None]
    if extra and not np.all(np.isin(np.concatenate(extra), uniq)):
        keys = uniq[inverse]
        uniq = np.unique(np.concatenate([keys, *extra]))
        inverse = np.searchsorted(uniq, keys)
    rows = [inverse if k is None else np.searchsorted(uniq, k) for k, _, _ in groups]
    offsets = np.cumsum([0] + [9 * nodes.shape[1] * nodes.size for nodes in node_sets])  # m (3k)² entries each
    scatter = sp.csr_matrix((np.concatenate([c for _, _, c in groups]),
                             (np.concatenate(rows), np.concatenate([e + o for (_, e, _), o in zip(groups, offsets)]))),
                            shape=(len(uniq), offsets[-1]))
    indptr = np.searchsorted(uniq // r, np.arange(r + 1)).astype(np.int32)
    return scatter, (uniq % r).astype(np.int32), indptr, r
