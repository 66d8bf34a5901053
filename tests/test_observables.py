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
