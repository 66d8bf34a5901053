"""Discrete-shell bending: exact gradient, Hessian, continuum limit and mirror hinges."""

import numpy as np
import pytest
import warp as wp

from warpballoon.bending import BendingTerm, plate_stiffness
from warpballoon.materials import NeoHookean
from warpballoon.mesh import Mesh, sphere
from warpballoon.model import Model

MAT = NeoHookean(1e6)
H = 1e-3
D = plate_stiffness(MAT, H)
PLANES = [((0.0, 0.0, 0.0), np.eye(3)[a]) for a in range(3)]


def lattice(n: int, size: float, angle: float) -> Mesh:
    """Equilateral triangles filling about a size × size square, rotated by ``angle``."""
    a = size / n
    rows = int(round(size / (a * np.sqrt(3) / 2)))
    pts = [((i + 0.5 * (j % 2)) * a, j * a * np.sqrt(3) / 2) for j in range(rows + 1) for i in range(n + 1)]
    p = np.array(pts) - 0.5 * size
    c, s = np.cos(angle), np.sin(angle)
    p = p @ np.array([[c, s], [-s, c]])
    tris = []
    for j in range(rows):
        for i in range(n):
            v0, v1 = j * (n + 1) + i, j * (n + 1) + i + 1
            u0, u1 = v0 + n + 1, v1 + n + 1
            tris += [(v0, v1, u0), (v1, u1, u0)] if j % 2 == 0 else [(v0, v1, u1), (v0, u1, u0)]
    return Mesh(np.column_stack([p, np.zeros(len(p))]), tris)


def bent_energy(m: Mesh, x: np.ndarray) -> float:
    t = BendingTerm(m, MAT, H)
    return Model(m, [t]).energy_forces(x, project=False)[0]


def assert_first_order_convergence(errors):
    """The error (missing hinges along the boundary) halves with h, and the Richardson
    extrapolation of the two finest meshes lands on the continuum value."""
    e = np.abs(errors)
    assert e[2] < 0.6 * e[1] < 0.6**2 * e[0]
    assert abs(2 * errors[2] - errors[1]) < 3e-3


def test_forces_and_hessian_match_finite_differences(rng):
    m = sphere(1.0, 4, 1)
    model = Model(m, [BendingTerm(m, MAT, H, PLANES)])
    x = m.vertices * 1.2 + 0.03 * rng.standard_normal(m.vertices.shape)
    for axis, name in enumerate(("symmetry_x", "symmetry_y", "symmetry_z")):
        x[m.node_sets[name], axis] = 0.0
    e, f = model.energy_forces(x, project=False)
    assert e > 0
    h = 1e-6
    fd = np.zeros_like(x)
    for i in range(m.n_nodes):
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += h
            xm[i, c] -= h
            fd[i, c] = -(model.energy_forces(xp, False)[0] - model.energy_forces(xm, False)[0]) / (2 * h)
    assert np.abs(fd - f).max() < 1e-7 * np.abs(f).max()
    k, _ = model.hessians(x)
    dx = rng.standard_normal(x.shape) * 1e-6
    df = model.energy_forces(x + dx, False)[1] - model.energy_forces(x - dx, False)[1]
    assert np.allclose(-0.5 * df.ravel(), k @ dx.ravel(), rtol=0, atol=1e-6 * np.abs(df).max())


def test_rigid_motion_and_reference_cost_nothing(rng):
    m = sphere(1.0, 5, 8)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    x = m.vertices @ q.T * 1.7 + rng.standard_normal(3)
    e = bent_energy(m, x)
    assert abs(e) < 1e-20 * D + 1e-24
    assert bent_energy(m, m.vertices * np.array([1.0, 1.0, 1.3])) > 1e-3 * D


@pytest.mark.parametrize("angle", [0.0, 0.3, np.pi / 2])
def test_cylinder_bending_converges_to_plate_energy(angle):
    """A flat sheet rolled isometrically onto a cylinder: E → D/2 κ² A for any orientation."""
    radius, size, errors = 1.0, 0.4, []
    for n in (10, 20, 40):
        m = lattice(n, size, angle)
        u, v = m.vertices[:, 0], m.vertices[:, 1]
        x = np.column_stack([radius * np.sin(u / radius), v, radius * (1 - np.cos(u / radius))])
        exact = 0.5 * D / radius**2 * m.triangle_areas().sum()
        errors.append(bent_energy(m, x) / exact - 1)
    assert_first_order_convergence(errors)


def test_sphere_bending_has_effective_poisson_minus_one_third():
    """A flat patch mapped onto a sphere: E → D/2 (κ1² + κ2² − 2/3 κ1κ2) A (ν_eff = −1/3)."""
    radius, size, errors = 1.0, 0.2, []
    for n in (10, 20, 40):
        m = lattice(n, size, 0.2)
        u, v = m.vertices[:, 0], m.vertices[:, 1]
        r = np.hypot(u, v)
        phi = r / radius
        s = np.where(r > 0, np.sin(phi) / np.where(r > 0, r, 1), 1.0 / radius) * radius
        x = np.column_stack([u * s, v * s, radius * (1 - np.cos(phi))])
        exact = 0.5 * D * (4.0 / 3.0) / radius**2 * m.triangle_areas().sum()
        errors.append(bent_energy(m, x) / exact - 1)
    assert_first_order_convergence(errors)


def test_octant_with_mirror_hinges_has_an_eighth_of_the_whole():
    stretch = np.array([1.3, 0.8, 1.1])
    full = sphere(1.0, 8, 8)
    part = sphere(1.0, 8, 1)
    e_full = bent_energy(full, full.vertices * stretch)
    t = BendingTerm(part, MAT, H, PLANES)
    e_part = Model(part, [t]).energy_forces(part.vertices * stretch, project=False)[0]
    assert e_full > 0
    assert abs(8 * e_part / e_full - 1) < 1e-12
    without = Model(part, [BendingTerm(part, MAT, H)]).energy_forces(part.vertices * stretch, project=False)[0]
    assert abs(8 * without / e_full - 1) > 1e-3


def test_bad_input():
    m = sphere(1.0, 3, 8)
    with pytest.raises(ValueError, match="thickness"):
        BendingTerm(m, MAT, -1e-3)
    with pytest.raises(ValueError, match="stiffness"):
        BendingTerm(m, MAT, 1e-3, stiffness=-1.0)
