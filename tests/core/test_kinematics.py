"""Kinematics of paper section 3: reference values, round trips, Jacobian, joint positions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import (
    KinematicsError,
    attitude_rates,
    dtheta_dpitch,
    forward,
    inverse,
    jacobian,
    joint_positions,
    slider_rates,
    theta_rad,
)

pitches = st.floats(0.0, 90.0, allow_nan=False)
azimuths = st.floats(-180.0, 180.0, allow_nan=False)


@pytest.mark.parametrize(
    ("pitch_deg", "theta_deg", "slope"),
    [(0.0, 99.415981, 0.6490647), (45.0, 123.306018, 0.4850557), (90.0, 143.673952, 0.3955793)],
)
def test_reference_values_from_the_note(pitch_deg, theta_deg, slope):
    phi = math.radians(pitch_deg)
    assert math.degrees(theta_rad(phi)) == pytest.approx(theta_deg, abs=1e-6)
    assert dtheta_dpitch(phi) == pytest.approx(slope, abs=1e-7)


def test_alpha_is_derived_not_the_rounded_table_value():
    assert TABLE_IV.alpha_deg == pytest.approx(12.8365, abs=1e-4)


def test_sliders_are_azimuth_plus_and_minus_theta():
    t1, t2 = inverse(math.radians(30.0), math.radians(20.0))
    theta = math.degrees(theta_rad(math.radians(30.0)))
    assert math.degrees(t1) == pytest.approx(20.0 + theta)
    assert math.degrees(t2) == pytest.approx(20.0 - theta)


@settings(max_examples=300, deadline=None)
@given(pitches, azimuths)
def test_inverse_then_forward_round_trip(pitch_deg, azimuth_deg):
    t1, t2 = inverse(math.radians(pitch_deg), math.radians(azimuth_deg))
    phi, gamma = forward(t1, t2)
    assert abs(math.degrees(phi) - pitch_deg) < 1e-9
    assert abs(math.degrees(gamma) - azimuth_deg) < 1e-9


def test_round_trip_vectorised_over_the_envelope():
    p, a = np.meshgrid(np.linspace(0, 90, 181), np.linspace(-180, 180, 73))
    t1, t2 = inverse(np.radians(p), np.radians(a))
    assert t1.shape == p.shape
    phi, gamma = forward(t1, t2)
    assert np.abs(np.degrees(phi) - p).max() < 1e-9
    assert np.abs(np.degrees(gamma) - a).max() < 1e-9


@settings(max_examples=200, deadline=None)
@given(st.floats(0.01, 89.99))
def test_jacobian_matches_finite_difference(pitch_deg):
    phi = math.radians(pitch_deg)
    h = 1e-6
    fd = (theta_rad(phi + h) - theta_rad(phi - h)) / (2 * h)
    assert abs(fd - dtheta_dpitch(phi)) < 1e-6


def test_theta_rises_monotonically_with_pitch():
    theta = theta_rad(np.radians(np.linspace(0, 90, 2001)))
    assert np.all(np.diff(theta) > 0)


@settings(max_examples=100, deadline=None)
@given(pitches, st.floats(-50, 50), st.floats(-50, 50))
def test_jacobian_and_its_inverse_are_inverse_maps(pitch_deg, pitch_rate, azimuth_rate):
    phi = math.radians(pitch_deg)
    r1, r2 = slider_rates(phi, pitch_rate, azimuth_rate)
    back_p, back_a = attitude_rates(phi, r1, r2)
    assert back_p == pytest.approx(pitch_rate, abs=1e-9)
    assert back_a == pytest.approx(azimuth_rate, abs=1e-9)
    j = jacobian(phi)
    assert np.allclose(j @ np.array([pitch_rate, azimuth_rate]), [r1, r2])


def test_equal_slider_rates_turn_azimuth_only():
    pitch_rate, azimuth_rate = attitude_rates(math.radians(40), 2.0, 2.0)
    assert pitch_rate == 0.0
    assert azimuth_rate == 2.0


@settings(max_examples=200, deadline=None)
@given(pitches, azimuths)
def test_every_rod_is_exactly_L_long(pitch_deg, azimuth_deg):
    j = joint_positions(math.radians(pitch_deg), math.radians(azimuth_deg))
    rod_a, rod_d = j.rod_lengths_mm()
    assert abs(rod_a - TABLE_IV.L_mm) < 1e-9
    assert abs(rod_d - TABLE_IV.L_mm) < 1e-9


@settings(max_examples=200, deadline=None)
@given(pitches, st.floats(-179.0, 179.0))
def test_boresight_elevation_is_pitch_and_bearing_is_azimuth(pitch_deg, azimuth_deg):
    b = joint_positions(math.radians(pitch_deg), math.radians(azimuth_deg)).boresight
    assert np.linalg.norm(b) == pytest.approx(1.0)
    assert math.degrees(math.asin(b[2])) == pytest.approx(pitch_deg, abs=1e-7)
    if pitch_deg < 89.0:
        bearing = math.degrees(math.atan2(b[0], b[1]))
        assert bearing == pytest.approx(azimuth_deg, abs=1e-7)


def test_joint_positions_match_the_slider_angles():
    phi, gamma = math.radians(30), math.radians(50)
    j = joint_positions(phi, gamma)
    t1, t2 = inverse(phi, gamma)
    # rail angle a sits at compass bearing a + 180 deg
    for point, angle in ((j.slider_d, t1), (j.slider_a, t2)):
        bearing = math.atan2(point[0], point[1])
        assert math.remainder(bearing - (angle + math.pi), 2 * math.pi) == pytest.approx(
            0, abs=1e-12
        )
        assert point[2] == 0.0
    assert np.allclose(j.pivot, [0, 0, TABLE_IV.H0_mm])


def test_joint_positions_vectorised():
    j = joint_positions(np.radians(np.linspace(0, 90, 50)), np.radians(np.linspace(-180, 180, 50)))
    assert j.slider_d.shape == (50, 3)
    rod_a, rod_d = j.rod_lengths_mm()
    assert np.abs(rod_a - TABLE_IV.L_mm).max() < 1e-9
    assert np.abs(rod_d - TABLE_IV.L_mm).max() < 1e-9


@pytest.mark.parametrize(
    ("pitch_deg", "azimuth_deg", "quantity", "words"),
    [
        (900.0, 0.0, "pitch_deg", "[0, 90]"),
        (-0.5, 0.0, "pitch_deg", "[0, 90]"),
        (float("nan"), 0.0, "pitch_deg", "finite"),
        (float("inf"), 0.0, "pitch_deg", "finite"),
        (10.0, 181.0, "azimuth_deg", "[-180, 180]"),
        (10.0, float("-inf"), "azimuth_deg", "finite"),
    ],
)
def test_out_of_envelope_input_is_refused_by_name(pitch_deg, azimuth_deg, quantity, words):
    with pytest.raises(KinematicsError) as info:
        inverse(math.radians(pitch_deg), math.radians(azimuth_deg))
    assert info.value.quantity == quantity
    assert quantity in str(info.value) and words in str(info.value)


def test_one_bad_pose_in_an_array_is_named():
    with pytest.raises(KinematicsError, match="pitch_deg = 95"):
        inverse(np.radians([10.0, 95.0, 20.0]), 0.0)


@pytest.mark.parametrize(
    ("theta1_deg", "theta2_deg", "words"),
    [
        (0.0, 0.0, "no pose reaches"),
        (float("nan"), 0.0, "finite"),
        (99.0, -99.0, "[0, 90]"),  # theta just below theta(0): pitch < 0
        (150.0, -150.0, "[0, 90]"),  # beyond theta(90)
        (320.0, 80.0, "azimuth_deg"),  # theta 120, gamma 200
    ],
)
def test_forward_refuses_slider_pairs_no_pose_reaches(theta1_deg, theta2_deg, words):
    with pytest.raises(KinematicsError) as info:
        forward(math.radians(theta1_deg), math.radians(theta2_deg))
    assert words in str(info.value)


def test_forward_without_limits_reports_an_overshoot():
    phi, gamma = forward(math.radians(200.0), math.radians(-80.0), check_limits=False)
    assert math.degrees(gamma) == pytest.approx(60.0)
    assert 0 < math.degrees(phi) < 90


def test_forward_refuses_the_other_assembly_branch():
    # theta about 44.6 deg solves Eq. 5 at pitch 0 on the other branch
    with pytest.raises(KinematicsError):
        forward(math.radians(44.6), math.radians(-44.6))
