"""The boresight trail keeps where the dish pointed and fades by age."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.viewer.trail import BoresightTrail

RED = (230, 90, 20)
WHITE = (255, 255, 255)


def _direction(elevation_deg: float, bearing_deg: float) -> np.ndarray:
    e, b = math.radians(elevation_deg), math.radians(bearing_deg)
    return np.array([math.cos(e) * math.sin(b), math.cos(e) * math.cos(b), math.sin(e)])


def _trail(**kw) -> BoresightTrail:
    return BoresightTrail(center=np.array([0.0, 0.0, 0.1]), radius=0.3, color=RED, **kw)


def test_a_dish_at_rest_adds_nothing_after_its_first_tip():
    trail = _trail(min_step_deg=0.25)
    assert trail.add(_direction(30, 40)) is True
    for _ in range(100):
        assert trail.add(_direction(30, 40.1)) is False
    assert len(trail) == 1


def test_tips_lie_on_the_sphere_around_the_pivot_along_the_boresight():
    trail = _trail()
    for bearing in range(0, 90, 5):
        trail.add(_direction(20, bearing))
    tips = trail.tips()
    assert len(tips) == 18
    np.testing.assert_allclose(np.linalg.norm(tips - trail.center, axis=1), 0.3, atol=1e-12)
    np.testing.assert_allclose((tips[-1] - trail.center) / 0.3, _direction(20, 85), atol=1e-12)


def test_trail_keeps_the_newest_max_points_and_fades_oldest_to_background():
    trail = _trail(max_points=10, background=WHITE)
    for bearing in range(0, 100, 2):
        trail.add(_direction(10, bearing))
    assert len(trail) == 10
    points, colors = trail.segments()
    assert points.shape == (9, 2, 3) and colors.shape == (9, 2, 3)
    assert tuple(colors[0, 0]) == WHITE
    assert tuple(colors[-1, 1]) == RED
    # Consecutive segments join, and the newest ends at the latest tip.
    np.testing.assert_allclose(points[1:, 0], points[:-1, 1])
    np.testing.assert_allclose(points[-1, 1], trail.tips()[-1], atol=1e-6)
    # Redness rises monotonically with age rank.
    green = colors[:, 0, 1].astype(int)
    assert np.all(np.diff(green) <= 0)


def test_an_empty_trail_gives_one_degenerate_segment():
    points, colors = _trail().segments()
    assert points.shape == (1, 2, 3) and colors.shape == (1, 2, 3)


@pytest.mark.parametrize("kw", [{"max_points": 1}, {"radius": 0.0}])
def test_bad_trail_settings_are_refused_by_name(kw):
    args = {"center": np.zeros(3), "radius": 0.3} | kw
    with pytest.raises(ValueError, match=next(iter(kw))):
        BoresightTrail(**args)
