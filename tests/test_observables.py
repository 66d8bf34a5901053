"""Observables with closed-form answers: sub-triangle level-set areas."""

import numpy as np

from warpballoon.mesh import disk
from warpballoon.observables import level_set_area


def test_level_set_area_is_exact_for_a_linear_field(rng):
    m = disk(1.0, 12, "full")
    x = m.vertices
    total = m.triangle_areas().sum()
    assert level_set_area(x, m.triangles, np.ones(m.n_nodes)) == total
    assert level_set_area(x, m.triangles, -np.ones(m.n_nodes)) == 0.0
    # A straight cut through the polygonal disk: the area beyond it, clipped exactly.
    for c in rng.uniform(-0.8, 0.8, 5):
        inside = level_set_area(x, m.triangles, x[:, 0] - c)
        outside = level_set_area(x, m.triangles, c - x[:, 0])
        assert abs(inside + outside - total) < 1e-12 * total
        # and the polygonal disk is close to the circle: the area beyond the cut is near the circular segment
        seg = np.arccos(c) - c * np.sqrt(1 - c * c)
        assert abs(inside / seg - 1) < 0.03


def test_level_set_area_of_a_disk_converges_quadratically():
    errors = []
    for n in (8, 16, 32):
        m = disk(1.0, n, "full")
        r = np.linalg.norm(m.vertices[:, :2], axis=1)
        errors.append(abs(level_set_area(m.vertices, m.triangles, 0.55 - r) / (np.pi * 0.55**2) - 1))
    assert errors[2] < 2e-3 and errors[2] < 0.4 * errors[1] < 0.4**2 * errors[0]


def test_principal_stretches_in_closed_form_and_cached_frames(rng):
    """The 2×2 eigenvalues in closed form agree with LAPACK's, for random, equibiaxial
    and strongly anisotropic stretches; the reference frames kept on a mesh follow a
    change of its vertices."""
    from warpballoon.membrane import _reference_frames, principal_stretches, reference_frames
    from warpballoon.mesh import sphere as sphere_mesh

    mesh = sphere_mesh(1.0, 6, octants=1)
    d, a = reference_frames(mesh)
    assert reference_frames(mesh)[0] is d and not d.flags.writeable  # kept, and shared read-only
    for x in (mesh.vertices * 1.7, mesh.vertices * 1.7 + 0.05 * rng.normal(size=mesh.vertices.shape),
              mesh.vertices * np.array([4.0, 1.0, 0.3])):
        lam = principal_stretches(mesh, x, d)
        t = mesh.triangles
        f = np.stack([x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]], axis=2) @ d
        ref = np.sqrt(np.linalg.eigvalsh(np.transpose(f, (0, 2, 1)) @ f)[:, ::-1])
        assert np.abs(lam - ref).max() < 1e-13 * ref.max()
    mesh.vertices = mesh.vertices * 2.0
    d2, a2 = reference_frames(mesh)
    assert np.allclose(a2, 4.0 * a) and np.allclose(d2, _reference_frames(mesh)[0])
