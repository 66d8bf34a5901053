"""Ready-made models of the standard geometries, using their symmetry.  SI units.

Each returns a :class:`~warpballoon.model.Model` whose pressure term closes the open
mesh correctly (see :mod:`warpballoon.loads`).  ``threads=None`` picks the membrane kernels' threads
from the mesh size (:func:`auto_threads`).
"""

from __future__ import annotations

import os

import numpy as np

from . import mesh as meshes
from .bending import BendingTerm
from .loads import PressureTerm, pressure_forces_kernel, volume_hessian_kernel, volume_kernel
from .materials import Material
from .membrane import MembraneTerm, membrane_forces_kernel, membrane_hessian_kernel
from .model import Body, BoundaryConditions, Model, project_kernel
from .solvers.fire import fire_reduce_kernel, fire_update_kernel
from .springs import SpringTerm


def auto_threads(mesh) -> int:
    """Threads for the membrane kernels: two cores from a few thousand triangles on (below,
    the thread hand-off costs more than it saves)."""
    return min(2, os.cpu_count() or 1) if mesh.n_triangles >= 4096 else 1


def _elastic(m, material, thickness, model_kind, threads, tension_field=False):
    threads = auto_threads(m) if threads is None else threads
    if model_kind == "membrane":
        return MembraneTerm(m, material, thickness, threads=threads, tension_field=tension_field)
    if model_kind == "springs":
        return SpringTerm(m, material, thickness)
    raise ValueError(f"unknown model {model_kind!r}; choose 'membrane' or 'springs'")


def sphere_model(radius: float, thickness: float, material: Material, n: int, octants: int = 1,
                 model_kind: str = "membrane", threads: int | None = None, tension_field: bool = False,
                 bending: bool = False, density: float = 1.0, pole_grading: float = 0.0,
                 extra_terms=()) -> Model:
    """Spherical balloon; with ``octants`` < 8 the cut edges slide on symmetry planes.

    ``bending`` adds the discrete-shell hinge energy (:mod:`warpballoon.bending`), with
    mirror hinges across the symmetry planes.  ``density`` (kg/m³) sets the nodal masses
    that explicit dynamics uses; ``pole_grading`` refines the mesh at the poles
    (:func:`warpballoon.mesh.sphere`).  ``extra_terms`` (contact …) are added to the
    model's terms.
    """
    m = meshes.sphere(radius, n, octants, pole_grading)
    bc = BoundaryConditions(m.n_nodes)
    planes = []
    for axis, name in enumerate(("symmetry_x", "symmetry_y", "symmetry_z")):
        if name in m.node_sets:
            bc.plane(m.node_sets[name], np.eye(3)[axis])
            planes.append((np.zeros(3), np.eye(3)[axis]))
    terms = [_elastic(m, material, thickness, model_kind, threads, tension_field)]
    if bending:
        terms.append(BendingTerm(m, material, thickness, planes))
    terms += list(extra_terms)
    return Model(Body("membrane", m, material, thickness, density), terms, bc, PressureTerm(m, "closed"))


def clamped_disk_model(radius: float, thickness: float, material: Material, n_rings: int,
                       sector: str = "quarter", model_kind: str = "membrane", threads: int | None = None,
                       density: float = 1.0) -> Model:
    """Flat sheet in z = 0 clamped at its rim; the volume is measured above the base plane.
    ``density`` (kg/m³) sets the nodal masses that explicit dynamics uses."""
    m = meshes.disk(radius, n_rings, sector)
    bc = BoundaryConditions(m.n_nodes).fix(m.node_sets["rim"])
    for axis, name in enumerate(("symmetry_x", "symmetry_y")):
        if name in m.node_sets:
            bc.plane(m.node_sets[name], np.eye(3)[axis])
    return Model(Body("membrane", m, material, thickness, density),
                 [_elastic(m, material, thickness, model_kind, threads)], bc, PressureTerm(m, "base_z"))


def tube_model(radius: float, thickness: float, material: Material, length: float, n_theta: int, n_z: int,
               axial_stretch: float = 1.0, model_kind: str = "membrane", threads: int | None = None,
               extra_terms=(), sector_angle: float | None = None) -> Model:
    """Quarter of a long tube (or the sector 0 ≤ θ ≤ ``sector_angle``, rad) at fixed axial
    stretch: its ends slide on planes z = const, its long edges on the symmetry planes.

    The mesh is built at the stretched length, and the membrane's reference geometry at
    the unstretched one, so the tube starts pre-stretched axially by ``axial_stretch``.
    """
    m = tube_mesh(radius, length, n_theta, n_z, sector_angle)
    return Model(Body("membrane", m, material, thickness),
                 [_elastic(m, material, thickness, model_kind, threads), *extra_terms], tube_conditions(m),
                 PressureTerm(m, "tube_z"))


def tube_mesh(radius: float, length: float, n_theta: int, n_z: int, sector_angle: float | None = None):
    """The quarter (``sector_angle`` None) or sector tube mesh of :func:`tube_model`."""
    if sector_angle is None:
        return meshes.cylinder(radius, length, n_theta, n_z, "quarter")
    return meshes.cylinder(radius, length, n_theta, n_z, "sector", sector_angle)


def tube_conditions(m, bc: BoundaryConditions | None = None, first: int = 0) -> BoundaryConditions:
    """Ends on planes z = const and long edges on the symmetry planes through the axis, for
    a tube mesh whose node 0 is global node ``first`` of ``bc``."""
    bc = bc or BoundaryConditions(m.n_nodes)
    for name in ("end_0", "end_1"):
        bc.plane(m.node_sets[name] + first, (0.0, 0.0, 1.0))
    for name, normal in symmetry_planes(m).items():
        bc.plane(m.node_sets[name] + first, normal)
    return bc


def symmetry_planes(m) -> dict:
    """Normal of each symmetry plane through the z axis, by node-set name (the plane's
    direction from the mesh's own nodes on it)."""
    out = {}
    for name in ("symmetry_x", "symmetry_y", "symmetry_0", "symmetry_1"):
        if name in m.node_sets:
            p = m.vertices[m.node_sets[name]][:, :2]
            d = p[np.argmax(np.linalg.norm(p, axis=1))]
            d = d / np.linalg.norm(d)
            out[name] = (-d[1], d[0], 0.0)
    return out


def dome_guess(model: Model, volume: float) -> np.ndarray:
    """Paraboloid z = h (1 − r²/a²) with the given volume over a flat clamped disk.

    A flat, stress-free membrane has no stiffness against pressure, so the first load
    step of a bubble starts from this shape instead.
    """
    x = model.mesh.vertices.copy()
    r2 = np.sum(x[:, :2] ** 2, axis=1)
    a2 = r2.max()
    share = 0.25 if "symmetry_x" in model.mesh.node_sets else 1.0  # quarter disk or full
    x[:, 2] = 2.0 * volume / (np.pi * a2 * share) * (1.0 - r2 / a2)
    return x


def inflation(solver: str) -> list:
    """The kernels of a pressurised membrane (no contact, no bending) solved quasi-statically
    by ``solver``; FIRE's, Newton's fallback for a step it cannot solve, are left to load
    when such a step comes."""
    used = [membrane_forces_kernel, volume_kernel, pressure_forces_kernel, project_kernel]
    if solver == "fire":
        return used + [fire_reduce_kernel, fire_update_kernel]
    return used + [membrane_hessian_kernel, volume_hessian_kernel]
