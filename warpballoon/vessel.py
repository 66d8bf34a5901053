"""A balloon in a deformable vessel (seed 001): the tissue sector, its axial pre-stretch, and
the two-body model of balloon and tissue.  SI units: m, Pa, N.

Data flow: the tissue mesh and wall → :func:`tissue_model` (the tissue alone, with a
pressure on its lumen) → :func:`prestretch` (ex vivo to λz with both surfaces free) →
:func:`balloon_in_vessel` (balloon membrane + tissue + node-to-segment contact, one Newton
system over both bodies' unknowns, the balloon's pressure as the Control's pressure).
:data:`PRESTRETCHED` keeps the pre-stretched sectors a process has solved.  The lumped
alternative to the tissue solid, a compliant lumen wall, is :func:`wall_law`.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import numpy as np

from .contact import WallLaw
from .loads import PressureTerm
from .materials import Material, UrethraWall
from .membrane import MembraneTerm
from .model import Body, BoundaryConditions, Control, Model, State
from .node_segment import SegmentContactTerm
from .reference.hgo import bilayer_tube_pressure, ring_pressure
from .setups import tube_conditions, tube_mesh
from .solid import LumenPressureTerm, TissueMesh, TissueTerm, tissue_sector
from .solvers.newton import bulk_continued_solve

TISSUE_TOL = 1e-6
# the penalty κ times the round-off of absolute positions leaves a residual near 1e-15 N on
# tissue nodes: measured against at least 100 Pa, TISSUE_TOL stays above it at any pressure
PRESSURE_FLOOR = 100.0


def tissue_conditions(tm: TissueMesh, bc: BoundaryConditions, first: int = 0) -> BoundaryConditions:
    """In-plane motion only, and the sector's edges on their symmetry planes."""
    m = tm.mesh
    bc.plane(np.arange(m.n_nodes) + first, (0.0, 0.0, 1.0))
    bc.plane(m.node_sets["symmetry_0"] + first, (0.0, 1.0, 0.0))
    bc.plane(m.node_sets["symmetry_1"] + first, (-np.sin(tm.angle), np.cos(tm.angle), 0.0))
    return bc


def tissue_model(tm: TissueMesh, wall: UrethraWall, length: float, bulk_modulus: float = 50e6) -> Model:
    """The tissue sector alone at the wall's axial stretch, loaded by a pressure on its
    lumen (the Control's pressure): the pre-stretch and the direct pressurisation."""
    term = TissueTerm(tm, wall, wall.axial_stretch, length, bulk_modulus)
    bc = tissue_conditions(tm, BoundaryConditions(tm.mesh.n_nodes))
    return Model(Body("tissue", tm.mesh, wall, term.reference_length), [term], bc, LumenPressureTerm(tm, length),
                 pressure_floor=PRESSURE_FLOOR)


def prestretch(tm: TissueMesh, wall: UrethraWall, length: float = 1.0, bulk_modulus: float = 50e6,
               steps: int = 4, tol: float = TISSUE_TOL, max_cutbacks: int = 4, start: np.ndarray | None = None
               ) -> State:
    """The tissue brought from the ex-vivo mesh to the wall's axial stretch λz with the
    lumen and outer surfaces free (no pressure; residuals against the model's pressure
    floor), in ``steps`` equal increments of λz (the paper's ramp), each by Newton from
    the last scaled by the isotropic matrix's answer r ∝ 1/√λz; an increment that fails is
    halved, at most ``max_cutbacks`` times (a soft matrix with stiff fibres).  ``start``
    (node positions, m, near the answer: a nearby tissue's pre-stretch) is solved at λz in
    one step first; the increments run only if that fails.  Returns the State of
    :func:`tissue_model` at λz; raises RuntimeError if an increment does not converge."""
    if start is not None:
        model = tissue_model(tm, wall, length, bulk_modulus)
        trial = model.initial_state()
        trial.x = np.array(start, float)
        trial, ok = bulk_continued_solve(model, trial, Control(pressure=0.0), tol=tol, max_iter=200)
        if ok:
            return trial
    x = tm.mesh.vertices.copy()
    lz_prev, st = 1.0, None
    pending = [1.0 + (wall.axial_stretch - 1.0) * k / steps for k in range(steps, 0, -1)]
    cutbacks = 0
    while pending:
        lz = pending[-1]
        model = tissue_model(tm, dataclasses.replace(wall, axial_stretch=lz), length, bulk_modulus)
        trial = model.initial_state()
        trial.x = x.copy()
        trial.x[:, :2] *= np.sqrt(lz_prev / lz)
        # soft tissue (c ≪ κ): through the bulk penalty's continuation
        trial, ok = bulk_continued_solve(model, trial, Control(pressure=0.0), tol=tol, max_iter=200)
        if ok:
            x, lz_prev, st = trial.x, lz, trial
            pending.pop()
            continue
        cutbacks += 1
        if cutbacks > max_cutbacks:
            raise RuntimeError(f"the tissue pre-stretch did not converge at λz = {lz:.4f} "
                               f"(residual {trial.residual:.2e}) after {max_cutbacks} cutbacks")
        pending.append(0.5 * (lz_prev + lz))
    return st


def lumen_radii(tm: TissueMesh, x_tissue: np.ndarray) -> np.ndarray:
    """Distance of every lumen node from the axis, m (tissue node positions)."""
    return np.linalg.norm(x_tissue[tm.lumen][:, :2], axis=1)


def balloon_in_vessel(radius: float, thickness: float, material: Material, length: float, n_theta: int,
                      tm: TissueMesh, wall: UrethraWall, stiffness: float,
                      bulk_modulus: float = 50e6, threads: int = 1, enforcement: str = "penalty",
                      tolerance: float | None = None, curve: str = "polyline",
                      offset: bool = False) -> tuple[Model, SegmentContactTerm]:
    """The balloon sector (mid-surface radius ``radius``, one element of ``length`` long,
    plane strain) inside the tissue, frictionless node-to-segment contact of stiffness
    ``stiffness`` (Pa/m) between the balloon's nodes and the lumen, enforced by a penalty or
    exactly to ``tolerance`` m, against the lumen as a polyline or a C¹ spline ``curve``
    mirrored across the sector's planes, on the balloon's mid-surface or (``offset``) its
    outer face (:class:`~warpballoon.node_segment.SegmentContactTerm`).  Returns the Model
    (balloon nodes first) and the contact term; :func:`start` poses its first State."""
    bm = tube_mesh(radius, length, n_theta, 1, tm.angle)
    nb = bm.n_nodes
    membrane = MembraneTerm(bm, material, thickness, threads=threads)
    tissue = TissueTerm(tm, wall, wall.axial_stretch, length, bulk_modulus, first_node=nb)
    cutoff = wall.dense_thickness
    contact = SegmentContactTerm(np.arange(nb), bm.nodal_areas(), tm.lumen + nb, stiffness, cutoff,
                                 enforcement=enforcement, tolerance=tolerance, curve=curve,
                                 symmetry_angles=(0.0, tm.angle), offset_mesh=bm if offset else None,
                                 thickness=thickness)
    bc = BoundaryConditions(nb + tm.mesh.n_nodes)
    tube_conditions(bm, bc)
    tissue_conditions(tm, bc, first=nb)
    model = Model([Body("membrane", bm, material, thickness), Body("tissue", tm.mesh, wall, tissue.reference_length)],
                  [membrane, tissue, contact], bc, PressureTerm(bm, "tube_z"), pressure_floor=PRESSURE_FLOOR)
    return model, contact


def start(model: Model, x_tissue: np.ndarray) -> State:
    """The two-body model's first State: the balloon at its reference, the tissue at
    ``x_tissue`` (pre-stretched)."""
    st = model.initial_state()
    st.x[model.body("tissue").nodes] = x_tissue
    st.volume = model.volume(st.x)
    return st


@dataclasses.dataclass(frozen=True)
class PrestretchedTissue:
    """A tissue sector after the axial pre-stretch (:func:`prestretch`): its mesh, the wall
    at the sector's radii and axial stretch, the lumen nodes' distances from the axis (m)
    and every node's position (m)."""

    mesh: TissueMesh
    wall: UrethraWall
    lumen_radii: np.ndarray
    x: np.ndarray


class PrestretchCache:
    """The pre-stretched tissue sectors of this process, so that a run's check, build and
    run, and an identification's forward runs at the same tissue, solve the pre-stretch once.

    Keys on every argument of :meth:`get`: the lumen's mean radius and wrinkle amplitude,
    the dense layer's thickness and the outer radius (m), the wrinkle count, the elements
    around the sector, across the dense and across the loose layer, the HGO layers
    (compared whole), the axial stretch λz and the bulk modulus κ (Pa).  Holds at most
    ``size`` sectors and forgets the least recently used.  The arrays it returns are
    read-only: every run of the process shares them, and a write would corrupt the next.

    ``near`` (a :class:`PrestretchedTissue` of the same element counts, e.g. the run's own
    at unperturbed parameters) starts the pre-stretch from its positions, moved by the
    difference of the two meshes, in one step, and the answer is not cached: it differs
    from a cold solve's within the tolerance, so a cached one would make results depend
    on what the process ran before."""

    def __init__(self, size: int = 16):
        self.size = size
        self._entries: OrderedDict[tuple, PrestretchedTissue] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, mean_radius: float, aspect: float, wrinkles: int, dense_thickness: float, outer_radius: float,
            n_sector: int, n_dense: int, n_loose: int, layers: UrethraWall, axial_stretch: float,
            bulk_modulus: float, near: PrestretchedTissue | None = None) -> PrestretchedTissue:
        """The sector of :func:`warpballoon.solid.tissue_sector` with ``layers`` (their radii
        and stretch replaced by these) pre-stretched to λz = ``axial_stretch``."""
        key = (mean_radius, aspect, wrinkles, dense_thickness, outer_radius, n_sector, n_dense, n_loose, layers,
               axial_stretch, bulk_modulus)
        if near is None and key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        wall = dataclasses.replace(layers, inner_radius=mean_radius, dense_thickness=dense_thickness,
                                   outer_radius=outer_radius, axial_stretch=axial_stretch)
        tm = tissue_sector(mean_radius, aspect, wrinkles, dense_thickness, outer_radius, n_sector, n_dense, n_loose)
        if near is not None and near.x.shape != tm.mesh.vertices.shape:
            raise ValueError(f"a pre-stretch near another sector needs the same element counts: its "
                             f"{len(near.x)} nodes against {tm.mesh.n_nodes}")
        start = None if near is None else near.x + (tm.mesh.vertices - near.mesh.mesh.vertices)
        x = prestretch(tm, wall, 1.0, bulk_modulus, start=start).x
        radii = lumen_radii(tm, x)
        for a in (radii, x):
            a.setflags(write=False)
        if near is not None:
            return PrestretchedTissue(tm, wall, radii, x)
        self._entries[key] = PrestretchedTissue(tm, wall, radii, x)
        if len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return self._entries[key]


PRESTRETCHED = PrestretchCache()


def wall_law(wall: UrethraWall, mean_radius: float, law: str = "tube", samples: int = 4001,
             max_stretch: float = 5.0) -> WallLaw:
    """A compliant lumen of mean radius ``mean_radius`` (m) as a lumped wall: the contact
    pressure (Pa) against the wall's radial give δ (m), the pressure–radius response of
    ``wall`` at hoop stretch 1 + δ/meanR, as the thick HGO bilayer (``law="tube"``, seed 001
    eq. 41) or its dense layer as a thin ring (``"ring"``), sampled at ``samples`` points up
    to λθ = ``max_stretch``."""
    delta = np.linspace(0.0, (max_stretch - 1.0) * mean_radius, samples)
    pressure = bilayer_tube_pressure if law == "tube" else ring_pressure
    return WallLaw(delta[1], pressure(wall, 1.0 + delta / mean_radius))


def wall_modulus(law: WallLaw | None, mean_radius: float, rest_radius: float):
    """The lumped wall's true modulus (Pa) as a function of the innermost contact radius
    r (m): its secant q/(δ/meanR) at the give δ = r − ``rest_radius`` (the innermost lumen
    point at rest); inf for a rigid lumen (``law`` None) and where the wall has not given."""

    def modulus(r_min: float) -> float:
        give = r_min - rest_radius
        if law is None or give <= 0:
            return np.inf
        return float(law.pressure_at(give) / (give / mean_radius))

    return modulus
