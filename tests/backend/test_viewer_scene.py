"""The scene on a real viser server, read back from its handles (no browser needed).

Every check composes the poses stored in the scene's own handles (what viser sends to the
browsers), never the kinematics' points. viser skips a pose assignment within
``numpy.allclose`` of the node's current pose (about 1 um here), so each pose under test is
approached from an anchor pose far away: every node then really receives the new pose.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import viser
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from viser.transforms import SO3

from backend.viewer.poses import MM_PER_UNIT
from backend.viewer.scene import MechanismScene
from pedestal_core.geometry import TABLE_IV

L_MM = TABLE_IV.L_mm


@pytest.fixture(scope="module")
def scene():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield MechanismScene(server)
    finally:
        server.stop()


def _to_world(*chain, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A point given in the frame of the last handle of ``chain``, in world scene units."""
    p = np.asarray(point, dtype=np.float64)
    for handle in reversed(chain):
        p = SO3(np.asarray(handle.wxyz)).apply(p) + np.asarray(handle.position)
    return p


def _rod_ends_mm(nodes, rod):
    half = np.array([0.0, 0.0, 0.5 * rod.height])
    chain = (nodes.root, rod)
    return _to_world(*chain, point=-half) * MM_PER_UNIT, _to_world(*chain, point=half) * MM_PER_UNIT


def _anchor(pitch: float, azimuth: float) -> tuple[float, float]:
    return (pitch + 45.0 if pitch < 45.0 else pitch - 45.0, math.remainder(azimuth + 90.0, 360.0))


def _show_from_afar(scene, pitch, azimuth, target=None):
    far_target = None if target is None else _anchor(*target)
    scene.show(*_anchor(pitch, azimuth), far_target)
    scene.show(pitch, azimuth, target)


def _check_rods(nodes):
    for rod, slider, ball, hinge in (
        (nodes.rod_d, nodes.slider_d, nodes.ball_d, nodes.hinge_p2),
        (nodes.rod_a, nodes.slider_a, nodes.ball_a, nodes.hinge_p1),
    ):
        ball_mm = _to_world(nodes.root, slider, ball) * MM_PER_UNIT
        hinge_mm = _to_world(nodes.root, nodes.column, nodes.platform, hinge) * MM_PER_UNIT
        assert np.linalg.norm(hinge_mm - ball_mm) == pytest.approx(L_MM, abs=1e-6)
        bottom, top = _rod_ends_mm(nodes, rod)
        np.testing.assert_allclose(bottom, ball_mm, atol=1e-6)
        np.testing.assert_allclose(top, hinge_mm, atol=1e-6)


def _boresight_world(nodes) -> np.ndarray:
    start, end = np.asarray(nodes.boresight.points[0], dtype=np.float64)
    chain = (nodes.root, nodes.column, nodes.platform, nodes.boresight)
    return _to_world(*chain, point=end) - _to_world(*chain, point=start)


def _elevation_bearing_deg(v: np.ndarray) -> tuple[float, float]:
    return (
        math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))),
        math.degrees(math.atan2(v[0], v[1])),
    )


pitches = st.floats(0.0, 90.0)
azimuths = st.floats(-180.0, 180.0)


@settings(max_examples=40, deadline=None)
@given(pitch=pitches, azimuth=azimuths, target_pitch=pitches, target_azimuth=azimuths)
def test_rods_in_the_scene_join_ball_joint_to_hooke_joint_and_are_L_long(
    scene, pitch, azimuth, target_pitch, target_azimuth
):
    assume(abs(target_pitch - pitch) > 1.0 or abs(target_azimuth - azimuth) > 1.0)
    _show_from_afar(scene, pitch, azimuth, (target_pitch, target_azimuth))
    assert scene.ghost.root.visible is True
    _check_rods(scene.actual)
    _check_rods(scene.ghost)


@settings(max_examples=40, deadline=None)
@given(pitch=st.floats(0.0, 89.0), azimuth=azimuths)
def test_the_boresight_ray_has_elevation_pitch_and_compass_bearing_azimuth(scene, pitch, azimuth):
    _show_from_afar(scene, pitch, azimuth)
    elevation, bearing = _elevation_bearing_deg(_boresight_world(scene.actual))
    assert elevation == pytest.approx(pitch, abs=1e-6)
    assert math.remainder(bearing - azimuth, 360.0) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("pitch, azimuth", [(0.0, 0.0), (30.0, 100.0), (60.0, -135.0)])
def test_the_dish_itself_opens_along_the_boresight(scene, pitch, azimuth):
    _show_from_afar(scene, pitch, azimuth)
    dish = scene.actual.dish
    vertices = np.asarray(dish.vertices, dtype=np.float64)
    chain = (scene.actual.root, scene.actual.column, scene.actual.platform, dish)
    axis = _to_world(*chain, point=vertices[1:].mean(axis=0)) - _to_world(*chain, point=vertices[0])
    elevation, bearing = _elevation_bearing_deg(axis)
    assert elevation == pytest.approx(pitch, abs=1e-4)
    assert math.remainder(bearing - azimuth, 360.0) == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("letter, bearing", [("N", 0.0), ("E", 90.0), ("S", 180.0), ("W", -90.0)])
def test_the_dish_points_at_the_compass_label_of_its_azimuth(scene, letter, bearing):
    _show_from_afar(scene, 10.0, bearing)
    label = np.asarray(scene.compass[letter].position)
    ray = _boresight_world(scene.actual)
    horizontal = ray[:2] / np.linalg.norm(ray[:2])
    assert np.dot(horizontal, label[:2] / np.linalg.norm(label[:2])) == pytest.approx(1.0, abs=1e-9)


def test_the_ghost_shows_the_target_and_hides_without_one(scene):
    _show_from_afar(scene, 20.0, 10.0, (70.0, -40.0))
    assert scene.ghost.root.visible is True
    elevation, bearing = _elevation_bearing_deg(_boresight_world(scene.ghost))
    assert (elevation, bearing) == (pytest.approx(70.0, abs=1e-6), pytest.approx(-40.0, abs=1e-6))
    scene.show(20.0, 10.0, None)
    assert scene.ghost.root.visible is False
    assert scene.actual.root.visible is True


def test_the_ghost_hides_while_the_dish_is_on_target(scene):
    scene.show(20.0, 10.0, (70.0, -40.0))
    assert scene.ghost.root.visible is True
    scene.show(20.0, 179.95, (20.1, -179.95))
    assert scene.ghost.root.visible is False


def test_the_trail_grows_while_the_dish_moves_and_not_at_rest(scene):
    scene.trail.clear()
    for i in range(20):
        scene.show(10.0 + 2.0 * i, 30.0, None)
    grown = len(scene.trail)
    assert grown == 20
    for _ in range(10):
        scene.show(48.0, 30.0 + 0.01 * _, None)
    assert len(scene.trail) == grown
    points = np.asarray(scene.trail_handle.points)
    assert points.shape == (grown - 1, 2, 3)
    tip = points[-1, 1].astype(np.float64)
    centre = np.array([0.0, 0.0, TABLE_IV.H0_mm / MM_PER_UNIT])
    elevation, bearing = _elevation_bearing_deg(tip - centre)
    assert elevation == pytest.approx(48.0, abs=1e-4)
    assert bearing == pytest.approx(30.0, abs=1e-4)


def test_an_unchanged_state_sends_nothing(scene):
    assert scene.show(33.0, 44.0, (55.0, 66.0)) is True
    assert scene.show(33.0, 44.0, (55.0, 66.0)) is False
    assert scene.show(33.0, 44.5, (55.0, 66.0)) is True
