"""The 3D view's node poses agree with the kinematics (pure maths, no viser server)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from viser.transforms import SO3

from backend.viewer.poses import (
    MM_PER_UNIT,
    hinges_on_platform_mm,
    mechanism_poses,
    segment_pose,
)
from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import KinematicsError, inverse, joint_positions

pitches = st.floats(0.0, 90.0)
azimuths = st.floats(-180.0, 180.0)


def _platform_point_mm(poses, local_mm):
    """A point fixed on the platform, carried through the column and platform poses."""
    column, platform = SO3(poses.column.wxyz), SO3(poses.platform.wxyz)
    in_column = platform.apply(np.asarray(local_mm)) + poses.platform.position * MM_PER_UNIT
    return column.apply(in_column) + poses.column.position * MM_PER_UNIT


def _segment_ends_mm(pose, length_mm):
    half = SO3(pose.wxyz).apply(np.array([0.0, 0.0, 0.5 * length_mm]))
    centre = pose.position * MM_PER_UNIT
    return centre - half, centre + half


@settings(max_examples=60, deadline=None)
@given(pitch=pitches, azimuth=azimuths)
def test_hinges_fixed_on_the_platform_land_where_the_kinematics_put_them(pitch, azimuth):
    poses = mechanism_poses(pitch, azimuth)
    joints = joint_positions(math.radians(pitch), math.radians(azimuth))
    p1, p2 = hinges_on_platform_mm()
    np.testing.assert_allclose(_platform_point_mm(poses, p1), joints.hinge_p1, atol=1e-9)
    np.testing.assert_allclose(_platform_point_mm(poses, p2), joints.hinge_p2, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(pitch=pitches, azimuth=azimuths)
def test_rods_run_from_the_sliders_to_the_hinges_and_are_L_long(pitch, azimuth):
    poses = mechanism_poses(pitch, azimuth)
    p1, p2 = hinges_on_platform_mm()
    for rod, slider, hinge in (
        (poses.rod_d, poses.slider_d, p2),
        (poses.rod_a, poses.slider_a, p1),
    ):
        bottom, top = _segment_ends_mm(rod, TABLE_IV.L_mm)
        np.testing.assert_allclose(bottom, slider.position * MM_PER_UNIT, atol=1e-9)
        np.testing.assert_allclose(top, _platform_point_mm(poses, hinge), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(pitch=pitches, azimuth=azimuths)
def test_sliders_sit_on_the_rail_at_rail_angle_plus_180_deg(pitch, azimuth):
    poses = mechanism_poses(pitch, azimuth)
    theta1, theta2 = inverse(math.radians(pitch), math.radians(azimuth))
    for slider, rail_angle in ((poses.slider_d, theta1), (poses.slider_a, theta2)):
        xyz = slider.position * MM_PER_UNIT
        assert math.hypot(xyz[0], xyz[1]) == pytest.approx(TABLE_IV.R_mm, abs=1e-9)
        assert xyz[2] == pytest.approx(0.0, abs=1e-12)
        bearing = math.atan2(xyz[0], xyz[1])
        assert math.remainder(bearing - (rail_angle + math.pi), 2 * math.pi) == pytest.approx(
            0.0, abs=1e-12
        )


@settings(max_examples=60, deadline=None)
@given(pitch=st.floats(0.0, 89.0), azimuth=azimuths)
def test_platform_boresight_has_elevation_pitch_and_bearing_azimuth(pitch, azimuth):
    poses = mechanism_poses(pitch, azimuth)
    forward = _platform_point_mm(poses, [0.0, 1.0, 0.0]) - _platform_point_mm(poses, [0, 0, 0])
    elevation = math.degrees(math.atan2(forward[2], math.hypot(forward[0], forward[1])))
    bearing = math.degrees(math.atan2(forward[0], forward[1]))
    assert elevation == pytest.approx(pitch, abs=1e-9)
    assert math.remainder(bearing - azimuth, 360.0) == pytest.approx(0.0, abs=1e-9)


def test_segment_pose_handles_vertical_segments_both_ways():
    for end in ([0.0, 0.0, 5.0], [0.0, 0.0, -5.0]):
        pose = segment_pose(np.zeros(3), np.array(end))
        bottom, top = _segment_ends_mm(pose, 5.0)
        np.testing.assert_allclose(top, end, atol=1e-12)
        np.testing.assert_allclose(bottom, 0.0, atol=1e-12)


def test_segment_pose_refuses_a_zero_length_segment():
    with pytest.raises(ValueError, match="coincide"):
        segment_pose(np.ones(3), np.ones(3))


def test_an_unreachable_pitch_is_refused_not_drawn():
    with pytest.raises(KinematicsError, match="pitch_deg"):
        mechanism_poses(-30.0, 0.0)
