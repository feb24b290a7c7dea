"""The rail torus and the dish mesh have the dimensions asked for."""

from __future__ import annotations

import numpy as np

from backend.viewer.meshes import paraboloid_dish, torus


def test_torus_tube_centre_circle_has_the_rail_radius():
    vertices, faces = torus(0.12424, 0.004)
    radial = np.hypot(vertices[:, 0], vertices[:, 1])
    tube = np.hypot(radial - 0.12424, vertices[:, 2])
    np.testing.assert_allclose(tube, 0.004, rtol=1e-5)
    assert faces.max() == len(vertices) - 1


def test_dish_is_a_paraboloid_opening_along_plus_y_with_its_rim_at_d2_over_16f():
    diameter, focal = 0.16, 0.064
    vertices, faces = paraboloid_dish(diameter, focal)
    r = np.hypot(vertices[:, 0], vertices[:, 2])
    np.testing.assert_allclose(vertices[:, 1], r**2 / (4 * focal), atol=1e-7)
    assert abs(r.max() - diameter / 2) < 1e-7
    assert vertices[:, 1].max() == np.float32(diameter**2 / (16 * focal))
    assert faces.max() == len(vertices) - 1 and faces.min() == 0
