"""The kinematics lookup table: Eqs. 10 and 12 on a uniform theta grid, and the per-tick forward
kinematics that reads it inside its range and the exact functions outside."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pedestal_core.geometry import TABLE_IV, Envelope, GeometryError
from pedestal_core.kinematics import KinematicsError, dtheta_dpitch, forward, inverse
from pedestal_core.kinematics_table import (
    KIN_TABLE_POINTS,
    KinematicsTable,
    kinematics_samples,
    table_for,
    table_lookup,
    uniform_table,
)

NARROW = replace(TABLE_IV, envelope=Envelope(20.0, 60.0, -90.0, 90.0))
TABLES = {"table_iv": table_for(TABLE_IV), "narrow": table_for(NARROW)}

PITCH_TOL_DEG = 2e-7
"""Linear interpolation on 20,001 points: measured 1.2e-7 deg at most over Table IV's range."""
SLOPE_TOL = 1e-8
"""dtheta/dpitch: measured 6.5e-9 at most over the range (2.3e-9 inside the envelope)."""

inside = st.floats(min_value=0.0, max_value=1.0, exclude_min=True, exclude_max=True)
azimuths_deg = st.floats(min_value=-180.0, max_value=180.0)


def _sliders_deg(theta_rad: float, azimuth_deg: float) -> tuple[float, float]:
    theta_deg = math.degrees(theta_rad)
    return azimuth_deg + theta_deg, azimuth_deg - theta_deg


def _exact_deg(theta1_deg: float, theta2_deg: float, kin: KinematicsTable) -> tuple[float, ...]:
    pitch, azimuth = forward(
        math.radians(theta1_deg), math.radians(theta2_deg), kin.geometry, check_limits=False
    )
    k = float(np.asarray(dtheta_dpitch(pitch, kin.geometry, check_limits=False)))
    return math.degrees(pitch), math.degrees(azimuth), k


@pytest.mark.parametrize("name", sorted(TABLES))
@settings(max_examples=300, deadline=None)
@given(u=inside, azimuth_deg=azimuths_deg)
def test_inside_its_range_the_lookup_is_eq_10_and_eq_12_within_the_tables_accuracy(
    name, u, azimuth_deg
):
    kin = TABLES[name]
    theta = kin.theta_min_rad + u * (kin.theta_max_rad - kin.theta_min_rad)
    t1, t2 = _sliders_deg(theta, azimuth_deg)
    assume(kin.covers(math.radians(0.5 * (t1 - t2))))  # not rounded onto an end
    pitch, azimuth, k = kin.forward_deg(t1, t2)
    exact_pitch, exact_azimuth, exact_k = _exact_deg(t1, t2, kin)
    assert pitch == pytest.approx(exact_pitch, abs=PITCH_TOL_DEG)
    assert azimuth == pytest.approx(exact_azimuth, abs=1e-9)
    assert k == pytest.approx(exact_k, abs=SLOPE_TOL)
    assert kin.pitch_deg(t1, t2) == pitch


@pytest.mark.parametrize("name", sorted(TABLES))
@settings(max_examples=300, deadline=None)
@given(u=st.floats(min_value=0.0, max_value=1.0), azimuth_deg=azimuths_deg)
def test_the_range_covers_the_envelope_widened_and_the_lookup_inverts_the_inverse(
    name, u, azimuth_deg
):
    kin = TABLES[name]
    env = kin.geometry.envelope
    low, high = env.pitch_min_deg - 9.9, env.pitch_max_deg + 9.9  # widened by 10 deg
    pitch_deg = low + u * (high - low)
    t1, t2 = inverse(
        math.radians(pitch_deg), math.radians(azimuth_deg), kin.geometry, check_limits=False
    )
    assert kin.covers(0.5 * (t1 - t2))
    pitch, azimuth, _ = kin.forward_deg(math.degrees(t1), math.degrees(t2))
    assert pitch == pytest.approx(pitch_deg, abs=PITCH_TOL_DEG + 1e-9)
    assert azimuth == pytest.approx(azimuth_deg, abs=1e-9)


def test_the_range_is_one_grid_step_inside_the_tables_ends():
    kin = TABLES["table_iv"]
    x0, dx = kin.pitch_rad[0], kin.pitch_rad[1]
    assert len(kin.pitch_rad) == len(kin.dtheta_dpitch) == KIN_TABLE_POINTS + 2
    assert kin.dtheta_dpitch[0] == x0 and kin.dtheta_dpitch[1] == dx
    assert kin.theta_min_rad == x0 + dx
    assert kin.theta_max_rad == x0 + (KIN_TABLE_POINTS - 2) * dx
    assert not kin.covers(kin.theta_min_rad) and not kin.covers(kin.theta_max_rad)
    assert kin.covers(math.nextafter(kin.theta_min_rad, math.inf))
    assert kin.covers(math.nextafter(kin.theta_max_rad, -math.inf))


@pytest.mark.parametrize("name", sorted(TABLES))
@settings(max_examples=300, deadline=None)
@given(u=st.floats(min_value=0.0, max_value=1.0), azimuth_deg=azimuths_deg, end=st.booleans())
def test_from_the_range_s_ends_outward_the_exact_functions_answer(name, u, azimuth_deg, end):
    kin = TABLES[name]
    dx = kin.pitch_rad[1]
    theta = kin.theta_max_rad + u * 2 * dx if end else kin.theta_min_rad - u * 2 * dx
    t1, t2 = _sliders_deg(theta, azimuth_deg)
    assume(not kin.covers(math.radians(0.5 * (t1 - t2))))  # not rounded back inside
    assert kin.forward_deg(t1, t2) == _exact_deg(t1, t2, kin)


@pytest.mark.parametrize(
    ("theta_deg", "words"), [(160.0, "no pose reaches"), (60.0, "other solution")]
)
def test_a_slider_pair_no_pose_reaches_is_refused(theta_deg, words):
    with pytest.raises(KinematicsError, match=words):
        TABLES["table_iv"].forward_deg(10.0 + theta_deg, 10.0 - theta_deg)


def test_kinematics_table_matches_eq_10_and_eq_12():
    kin = KinematicsTable.build(TABLE_IV)
    pitch = np.radians(np.linspace(0.0, 90.0, 181))
    t1, t2 = inverse(pitch, 0.3, TABLE_IV)
    for j in range(0, 181, 7):
        th = 0.5 * (t1[j] - t2[j])
        assert math.degrees(table_lookup(kin.pitch_rad, th)) == pytest.approx(
            math.degrees(pitch[j]), abs=1e-6
        )
        assert table_lookup(kin.dtheta_dpitch, th) == pytest.approx(
            dtheta_dpitch(pitch[j]), abs=1e-7
        )
    phi, _ = forward(t1[50], t2[50])
    assert kin.pitch_deg(math.degrees(t1[50]), math.degrees(t2[50])) == pytest.approx(
        math.degrees(phi), abs=1e-6
    )


@settings(max_examples=300, deadline=None)
@given(
    x0=st.floats(min_value=-10.0, max_value=10.0),
    dx=st.floats(min_value=1e-3, max_value=1.0),
    n=st.integers(min_value=2, max_value=50),
    slope=st.floats(min_value=-5.0, max_value=5.0),
    u=st.floats(min_value=-0.5, max_value=1.5),
)
def test_table_lookup_interpolates_linearly_and_holds_its_end_values_outside(x0, dx, n, slope, u):
    grid = x0 + dx * np.arange(n)
    table = uniform_table(grid, 1.0 + slope * (grid - x0))
    x = x0 + u * (n - 1) * dx
    value = table_lookup(table, x)
    if u <= 0.0:
        assert value == table[2]
    elif u >= 1.01:
        assert value == table[-1]
    else:  # at the last point the end value holds or the last cell interpolates onto it
        assert value == pytest.approx(1.0 + slope * (min(x, grid[-1]) - x0), abs=1e-9)


def test_one_table_per_geometry_built_once():
    assert table_for(TABLE_IV) is table_for(TABLE_IV)
    built = KinematicsTable.build(TABLE_IV)
    np.testing.assert_array_equal(table_for(TABLE_IV).pitch_rad, built.pitch_rad)
    np.testing.assert_array_equal(table_for(TABLE_IV).dtheta_dpitch, built.dtheta_dpitch)


def test_samples_span_the_envelope_widened_where_the_rods_close():
    pitch, theta, k = kinematics_samples(TABLE_IV, 401)
    assert math.degrees(pitch[0]) == pytest.approx(-10.0)
    assert math.degrees(pitch[-1]) == pytest.approx(100.0)
    assert np.all(np.diff(theta) > 0.0) and np.all(k > 0.0)


def test_a_geometry_that_cannot_serve_its_envelope_gets_no_table():
    short_rods = replace(TABLE_IV, L_mm=120.0)
    with pytest.raises(GeometryError, match="cannot serve its pitch envelope"):
        KinematicsTable.build(short_rods)
