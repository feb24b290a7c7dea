"""Trajectories of Eqs. 22 and 25 and the generic kinds, with the feasibility check."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pedestal_core.geometry import TABLE_IV
from pedestal_core.trajectory import (
    CHECK_STEP_S,
    MAX_DURATION_S,
    MAX_OMEGA_RAD_S,
    SEGMENT_SAMPLES,
    AxisSine,
    PointToPoint,
    SineTrajectory,
    TrajectoryError,
    TrajectoryLimits,
    Waypoints,
    paper_exp,
    paper_sim,
    trajectory_from_spec,
    waypoints_from_csv,
)


def test_paper_sim_is_eq_22():
    traj = paper_sim()
    t = np.array([0.0, 10.0, 100.0])
    p, a, pr, ar = traj.sample(t)
    np.testing.assert_allclose(p, 45 * np.cos(0.06 * t) + 45)
    np.testing.assert_allclose(a, 150 * np.sin(0.03 * t))
    np.testing.assert_allclose(pr, -45 * 0.06 * np.sin(0.06 * t))
    np.testing.assert_allclose(ar, 150 * 0.03 * np.cos(0.03 * t))
    assert traj.duration_s == 210.0


def test_paper_exp_is_eq_25_with_the_minus_45_as_degrees():
    traj = paper_exp()
    p, a, _, _ = traj.sample(0.0)
    assert p == pytest.approx(90.0)
    assert a == pytest.approx(
        45 * math.sin(math.radians(-45)) + 45
    )  # 13.18 deg, not 45 sin(-45 rad)
    t = 3.7
    _, a, _, ar = traj.sample(t)
    assert a == pytest.approx(45 * math.sin(0.3 * t - math.pi / 4) + 45)
    assert ar == pytest.approx(45 * 0.3 * math.cos(0.3 * t - math.pi / 4))


@given(st.floats(0.0, 200.0))
@settings(max_examples=40, deadline=None)
def test_sine_rates_are_the_derivative_of_the_positions(t):
    traj = paper_exp(200.0)
    h = 1e-5
    p0, a0, pr, ar = traj.sample(t)
    p1, a1, _, _ = traj.sample(t + h)
    pm, am, _, _ = traj.sample(t - h)
    assert (p1 - pm) / (2 * h) == pytest.approx(pr, abs=1e-5)
    assert (a1 - am) / (2 * h) == pytest.approx(ar, abs=1e-5)


def test_both_paper_trajectories_pass_the_check():
    paper_sim().check()
    paper_exp().check()


def test_a_too_fast_trajectory_is_refused_naming_time_axis_value_and_limit():
    fast = SineTrajectory(
        AxisSine(45, 40, 2.0, 0, "sin"), AxisSine(0, 10, 0.1, 0, "sin"), 10.0, "fast"
    )
    with pytest.raises(TrajectoryError) as exc:
        fast.check()
    err = exc.value
    assert err.time_s == 0.0 and err.axis.startswith("speed1_deg_s")
    assert err.value == pytest.approx(0.4850557 * 80 + 1.0, rel=1e-4)
    assert "beyond the slider speed limit +-32.84 deg/s" in str(err)
    assert str(err).startswith("at t = 0.000 s: speed1_deg_s")


def test_leaving_the_envelope_is_refused_at_the_first_sample_outside():
    high = SineTrajectory(AxisSine(80, 20, 0.1, 0, "sin"), AxisSine(), 30.0)
    with pytest.raises(TrajectoryError) as exc:
        high.check()
    err = exc.value
    assert err.axis == "pitch_deg" and err.value > 90.0
    assert err.time_s == pytest.approx(math.asin(0.5) / 0.1, abs=0.011)
    assert "outside the envelope [0, 90] deg" in str(err)
    narrow = TABLE_IV.with_envelope(azimuth_min_deg=-100.0, azimuth_max_deg=100.0)
    with pytest.raises(TrajectoryError, match="azimuth_deg = .* outside the envelope"):
        paper_sim().check(narrow)


def test_limits_margin_tightens_the_speed_check():
    paper_exp().check(limits=TrajectoryLimits(margin=1.0))
    with pytest.raises(TrajectoryError, match="speed"):
        paper_exp().check(limits=TrajectoryLimits(margin=0.5))


def test_point_to_point_respects_limits_and_has_no_step_in_acceleration():
    move = PointToPoint((10.0, -30.0), (70.0, 20.0), max_rate_deg_s=8.0, max_accel_deg_s2=4.0)
    t = np.linspace(0, move.duration_s, 20001)
    p, a, pr, ar = move.sample(t)
    assert p[0] == 10.0 and a[0] == -30.0
    assert p[-1] == pytest.approx(70.0) and a[-1] == pytest.approx(20.0)
    assert pr[0] == 0.0 and pr[-1] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(pr).max() == pytest.approx(8.0, rel=1e-6)  # the longer axis cruises
    acc = np.gradient(pr, t)
    assert np.abs(acc).max() <= 4.0 * 1.001
    jerk_step = np.abs(np.diff(acc)).max()
    assert jerk_step < 0.01  # continuous acceleration: no jump between samples 3 ms apart
    np.testing.assert_allclose(np.gradient(p, t), pr, atol=2e-3)
    move.check()


def test_short_point_to_point_never_reaches_cruise_rate():
    move = PointToPoint((45.0, 0.0), (46.0, 0.0), max_rate_deg_s=10.0, max_accel_deg_s2=2.0)
    _, _, pr, _ = move.sample(np.linspace(0, move.duration_s, 2001))
    assert np.abs(pr).max() < 10.0
    assert move.sample(move.duration_s)[0] == pytest.approx(46.0)


def test_point_to_point_to_the_same_pose_stays_put():
    move = PointToPoint((45.0, 0.0), (45.0, 0.0), dwell_s=1.0)
    assert move.duration_s == 1.0
    assert move.sample(0.5) == (45.0, 0.0, 0.0, 0.0)


def test_waypoints_pass_through_their_points_and_rest_at_both_ends():
    wp = Waypoints([[0, 10, 0], [5, 30, 20], [12, 20, 40]])
    p, a, pr, ar = wp.sample(np.array([0.0, 5.0, 12.0]))
    np.testing.assert_allclose(p, [10, 30, 20])
    np.testing.assert_allclose(a, [0, 20, 40])
    assert pr[0] == pytest.approx(0) and ar[-1] == pytest.approx(0)
    assert wp.duration_s == 12.0


def test_csv_import_reads_header_comments_and_rows():
    text = "t_s,pitch_deg,azimuth_deg\n# a comment\n0,10,0\n\n4,20,5\n8,30,10\n"
    wp = waypoints_from_csv(text)
    assert wp.duration_s == 8.0
    assert wp.sample(4.0)[0] == pytest.approx(20.0)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("0,10,0\n4,x,5\n", "csv line 2"),
        ("0,10\n4,20\n", "not 3 columns"),
        ("time,p,a\n0,1,2\n", "not the header"),
        ("0,10,0\n4,20,5\n3,30,10\n", "points[2].t_s = 3 is not after the previous time 4 s"),
        ("1,10,0\n4,20,5\n", "points[0].t_s = 1 is not 0"),
        ("0,10,0\n", "fewer than the 2 needed"),
    ],
)
def test_bad_csv_is_refused_with_the_line_or_row(text, words):
    with pytest.raises(TrajectoryError) as exc:
        waypoints_from_csv(text)
    assert words in str(exc.value)


@pytest.mark.parametrize(
    "spec",
    [
        {"kind": "paper-sim"},
        {"kind": "paper-exp", "duration_s": 30.0},
        {
            "kind": "sine",
            "duration_s": 20.0,
            "pitch": {"offset_deg": 45, "amplitude_deg": 10, "omega_rad_s": 0.5},
            "azimuth": {"amplitude_deg": 30, "omega_rad_s": 0.2, "function": "cos"},
        },
        {
            "kind": "point-to-point",
            "start": {"pitch_deg": 10, "azimuth_deg": 0},
            "end": {"pitch_deg": 60, "azimuth_deg": 90},
            "max_rate_deg_s": 5.0,
        },
        {"kind": "waypoints", "points": [[0, 10, 0], [10, 20, 30]]},
    ],
)
def test_spec_round_trip_rebuilds_the_same_trajectory(spec):
    traj = trajectory_from_spec(spec)
    again = trajectory_from_spec(traj.spec())
    t = np.linspace(0, traj.duration_s, 50)
    np.testing.assert_allclose(np.array(traj.sample(t)), np.array(again.sample(t)))
    assert again.duration_s == traj.duration_s


def test_csv_spec_builds_waypoints():
    traj = trajectory_from_spec({"kind": "csv", "text": "0,10,0\n5,20,10\n"})
    assert traj.duration_s == 5.0


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"kind": "spiral"}, "kind = 'spiral' is not one of"),
        ({"kind": "paper-sim", "speed": 2}, "speed = 'given' is not a field of paper-sim"),
        ({"kind": "paper-sim", "duration_s": -5.0}, "duration_s = -5 is outside [0.01, 7200]"),
        ({"kind": "paper-sim", "duration_s": 1e308}, "duration_s = 1e+308 is outside"),
        ({"kind": "paper-sim", "duration_s": 10**400}, "duration_s = <a huge int> is not a finite"),
        ({"kind": "paper-sim", "duration_s": "5"}, "duration_s = '5' is not a number"),
        ({"kind": ["sine"]}, "kind = \"['sine']\" is not one of"),
        ({"kind": {"a": 1}}, "kind = \"{'a': 1}\" is not one of"),
        ({"kind": "waypoints", "points": [1, 2, 3]}, "points[0] = 1 is not (t_s"),
        ({"kind": "waypoints", "points": "abc"}, "points = 'abc' is not a list"),
        ({"kind": "waypoints", "points": None}, "points = None is not a list"),
        ({"kind": "waypoints", "points": [[0, 1, 2], [True, 1, 2]]}, "points[1].t_s = True"),
        ({"kind": "sine", "duration_s": 5, "pitch": {"omega_rad_s": 1e3}}, "pitch.omega_rad_s"),
        (
            {"kind": "point-to-point", "start": {"pitch_deg": 1, "azimuth_deg": 0},
             "end": {"pitch_deg": 2, "azimuth_deg": 0}, "dwell_s": "1"},
            "dwell_s = '1' is not a number",
        ),
        (
            {"kind": "point-to-point", "start": {"pitch_deg": 1, "azimuth_deg": 0},
             "end": {"pitch_deg": 2, "azimuth_deg": 0}, "dwell_s": None},
            "dwell_s = None is not a number",
        ),
        ({"kind": "sine", "duration_s": 5, "pitch": {"amp": 1}}, "pitch.amp"),
        ({"kind": "sine", "duration_s": 5, "pitch": {"function": "tan"}}, "pitch.function"),
        ({"kind": "sine", "pitch": {}}, "duration_s = 'missing' is required"),
        ({"kind": "point-to-point", "start": {"pitch_deg": 1}}, "start"),
        (
            {
                "kind": "point-to-point",
                "start": {"pitch_deg": 1, "azimuth_deg": 0},
                "end": {"pitch_deg": 2, "azimuth_deg": 0},
                "max_rate_deg_s": 0,
            },
            "max_rate_deg_s",
        ),
        ({"kind": "waypoints", "points": [[0, 1, 2], [1, float("nan"), 2]]}, "points[1].pitch_deg"),
    ],
)
def test_bad_specs_are_refused_naming_the_field(spec, words):
    with pytest.raises(TrajectoryError) as exc:
        trajectory_from_spec(spec)
    assert words in str(exc.value)


def test_preview_samples_the_path_and_its_slider_speeds():
    prev = paper_exp().preview(n=61)
    assert prev.t_s[0] == 0.0 and prev.t_s[-1] == 60.0 and len(prev.t_s) == 61
    assert prev.pitch_deg[0] == pytest.approx(90.0)
    k = 0.3955793  # dtheta/dpitch at 90 deg
    assert prev.speed1_deg_s[0] == pytest.approx(
        k * prev.pitch_rate_deg_s[0] + prev.azimuth_rate_deg_s[0]
    )
    assert set(prev.as_dict()) >= {"t_s", "pitch_deg", "speed2_deg_s"}
    assert np.abs(prev.speed1_deg_s).max() < 22.0


@given(
    st.tuples(st.floats(0, 90), st.floats(-180, 180)),
    st.tuples(st.floats(0, 90), st.floats(-180, 180)),
    st.floats(0.5, 30.0),
    st.floats(0.5, 50.0),
)
@example(start=(0.0, 0.0), end=(0.0, 2.225073858507e-311), rate=1.0, accel=1.0)  # subnormal
@settings(max_examples=40, deadline=None)
def test_any_point_to_point_ends_on_target_within_its_limits(start, end, rate, accel):
    move = PointToPoint(start, end, max_rate_deg_s=rate, max_accel_deg_s2=accel)
    t = np.linspace(0.0, move.duration_s, 4001)
    p, a, pr, ar = move.sample(t)
    assert p[-1] == pytest.approx(end[0], abs=1e-9) and a[-1] == pytest.approx(end[1], abs=1e-9)
    assert np.abs(pr).max() <= rate * (1 + 1e-9) and np.abs(ar).max() <= rate * (1 + 1e-9)
    if move.duration_s > 0:
        dt = t[1] - t[0]
        assert np.abs(np.diff(pr)).max() <= accel * dt * 1.01
        assert np.abs(np.diff(ar)).max() <= accel * dt * 1.01


def test_a_step_between_two_close_waypoints_cannot_slip_between_the_check_samples():
    """35 deg in 5 ms once passed a check that sampled every 10 ms with two points."""
    fast = trajectory_from_spec({"kind": "waypoints", "points": [[0, 45, 0], [0.005, 80, 0]]})
    with pytest.raises(TrajectoryError) as exc:
        fast.check()
    assert "slider speed limit" in str(exc.value)
    assert fast.check_times().size >= SEGMENT_SAMPLES


@settings(max_examples=60, deadline=None)
@given(
    gap_s=st.floats(1e-4, 50.0),
    pitch_deg=st.floats(10.0, 80.0),
    rise_deg=st.floats(-9.0, 9.0),
    tail_s=st.floats(0.001, 50.0),
)
def test_the_check_sees_every_waypoint_overshoot_and_rate_peak(gap_s, pitch_deg, rise_deg, tail_s):
    """Whatever the spacing, the checked samples reach the spline's true extrema of position
    and rate (analytic roots) to 1e-9: nothing peaks between two samples."""
    traj = Waypoints([[0, pitch_deg, 0], [gap_s, pitch_deg + rise_deg, 5],
                      [gap_s + tail_s, pitch_deg, 0]])
    t = traj.check_times()
    p, a, pr, ar = traj.sample_array(t)
    fine = np.linspace(0.0, traj.duration_s, 200_001)
    fp, fa, fpr, far = traj.sample_array(fine)
    for checked, dense in ((p, fp), (a, fa), (pr, fpr), (ar, far)):
        assert checked.max() >= dense.max() - 1e-9
        assert checked.min() <= dense.min() + 1e-9


@settings(max_examples=40, deadline=None)
@given(
    omega=st.floats(0.01, MAX_OMEGA_RAD_S),
    phase=st.floats(-180.0, 180.0),
    duration=st.floats(0.05, 30.0),
)
def test_the_check_samples_a_sines_exact_extrema(omega, phase, duration):
    axis = AxisSine(40.0, 10.0, omega, phase, "sin")
    traj = SineTrajectory(axis, AxisSine(), duration)
    p, _, pr, _ = traj.sample_array(traj.check_times())
    arg = omega * np.linspace(0.0, duration, 100_001) + np.radians(phase)
    assert p.max() >= (40.0 + 10.0 * np.sin(arg)).max() - 1e-9
    assert np.abs(pr).max() >= np.abs(10.0 * omega * np.cos(arg)).max() - 1e-9


def test_a_long_trajectory_is_checked_at_10_ms_over_its_whole_duration():
    traj = paper_sim(MAX_DURATION_S)
    t = traj.check_times()
    assert t[-1] == MAX_DURATION_S and np.diff(t).max() <= CHECK_STEP_S + 1e-9
