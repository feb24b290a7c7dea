"""The online setpoint generator behind goto, jog and stop (pedestal_core/setpoint.py)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.setpoint import AxisSetpoint, braking_rate, toward_position, toward_rate

DT = 0.005
positions = st.floats(-60, 60)
rates = st.floats(-20, 20)
v_maxes = st.floats(2, 20)
a_maxes = st.floats(5, 100)


@settings(max_examples=40, deadline=None)
@given(start=positions, vel=rates, goal=positions, v_max=v_maxes, a_max=a_maxes)
def test_a_goto_reaches_its_goal_at_rest_from_any_motion(start, vel, goal, v_max, a_max):
    sp = AxisSetpoint(start, vel)
    for _ in range(200_000):
        if toward_position(sp, goal, v_max, a_max, DT):
            break
    else:
        raise AssertionError("never arrived")
    assert (sp.pos, sp.vel) == (goal, 0.0)


@settings(max_examples=40, deadline=None)
@given(start=positions, goal=positions, v_max=v_maxes, a_max=a_maxes)
def test_a_goto_from_rest_keeps_rate_and_acceleration_within_limits(start, goal, v_max, a_max):
    sp = AxisSetpoint(start)
    previous = 0.0
    while not toward_position(sp, goal, v_max, a_max, DT):
        assert abs(sp.vel) <= v_max + 1e-9
        assert abs(sp.vel - previous) <= a_max * DT + 1e-9
        previous = sp.vel


@settings(max_examples=40, deadline=None)
@given(start=st.floats(-170, 170), wanted=rates, a_max=a_maxes)
def test_a_jog_never_crosses_the_envelope(start, wanted, a_max):
    sp = AxisSetpoint(start)
    for _ in range(4_000):
        toward_rate(sp, wanted, a_max, DT, -180.0, 180.0)
        assert -180.0 <= sp.pos <= 180.0


def test_a_stop_ramps_the_rate_to_zero_at_the_acceleration_limit():
    sp = AxisSetpoint(0.0, 10.0)
    steps = 0
    while sp.vel != 0.0:
        before = sp.vel
        toward_rate(sp, 0.0, 40.0, DT)
        assert before - sp.vel <= 40.0 * DT + 1e-12
        steps += 1
    assert steps <= math.ceil(10.0 / (40.0 * DT)) + 1  # + 1 for rounding
    assert math.isclose(sp.pos, 10.0**2 / (2 * 40.0), rel_tol=0.05)


def test_braking_rate_is_the_rate_that_stops_within_the_distance():
    assert braking_rate(1.25, 40.0) == 10.0
    assert braking_rate(-1.0, 40.0) == 0.0
