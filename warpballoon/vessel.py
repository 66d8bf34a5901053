"""A balloon in a deformable vessel (seed 001): the tissue sector, its axial pre-stretch, and
the two-body model of balloon and tissue.  SI units: m, Pa, N.

Data flow: the tissue mesh and wall → :func:`tissue_model` (the tissue alone, with a
pressure on its lumen) → :func:`prestretch` (ex vivo to λz with both surfaces free) →
:func:`balloon_in_vessel` (balloon membrane + tissue + node-to-segment contact, one Newton
system over both bodies' unknowns, the balloon's pressure as the Control's pressure).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .loads import PressureTerm
from .materials import Material, UrethraWall
from .membrane import MembraneTerm
from .model import Body, BoundaryConditions, Control, Model, State
from .node_segment import SegmentContactTerm
from .setups import tube_conditions, tube_mesh
from .solid import LumenPressureTerm, TissueMesh, TissueTerm
from .solvers.newton import newton_solve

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
               steps: int = 4, tol: float = TISSUE_TOL, max_cutbacks: int = 4) -> State:
    """The tissue brought from the ex-vivo mesh to the wall's axial stretch λz with the
    lumen and outer surfaces free (no pressure; residuals against the model's pressure
    floor), in ``steps`` equal increments of λz (the paper's ramp), each by Newton from
    the last scaled by the isotropic matrix's answer r ∝ 1/√λz; an increment that fails is
    halved, at most ``max_cutbacks`` times (a soft matrix with stiff fibres).  Returns the
    State of :func:`tissue_model` at λz; raises RuntimeError if an increment does not
    converge."""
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
        # soft tissue (c ≪ κ) takes up to ~60 iterations in the last increment
        trial, ok = newton_solve(model, trial, Control(pressure=0.0), tol=tol, max_iter=200)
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
                      bulk_modulus: float = 50e6, threads: int = 1) -> tuple[Model, SegmentContactTerm]:
    """The balloon sector (mid-surface radius ``radius``, one element of ``length`` long,
    plane strain) inside the tissue, frictionless node-to-segment contact of stiffness
    ``stiffness`` (Pa/m) between the balloon's nodes and the lumen.  Returns the Model
    (balloon nodes first) and the contact term; :func:`start` poses its first State."""
    bm = tube_mesh(radius, length, n_theta, 1, tm.angle)
    nb = bm.n_nodes
    membrane = MembraneTerm(bm, material, thickness, threads=threads)
    tissue = TissueTerm(tm, wall, wall.axial_stretch, length, bulk_modulus, first_node=nb)
    cutoff = wall.dense_thickness
    contact = SegmentContactTerm(np.arange(nb), bm.nodal_areas(), tm.lumen + nb, stiffness, cutoff)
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
