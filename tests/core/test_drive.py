"""SpeedLoopDrive: two motors under their PD speed loops, as a motor board runs them."""

import math

import pytest

from pedestal_core.drive import DriveError, SpeedGains, SpeedLoopDrive
from pedestal_core.plant import DEFAULT_PLANT


@pytest.fixture(scope="module")
def drive() -> SpeedLoopDrive:
    return SpeedLoopDrive(seed=0)


def test_reset_puts_the_sliders_at_rest_where_asked(drive):
    fb = drive.reset(theta1_deg=133.3, theta2_deg=-113.3)
    assert fb.t_s == 0.0
    assert fb.theta1_deg == pytest.approx(133.3, abs=0.005)
    assert fb.theta2_deg == pytest.approx(-113.3, abs=0.005)
    assert fb.speed1_deg_s == fb.speed2_deg_s == 0.0
    assert drive.true_rail_deg() == pytest.approx((133.3, -113.3))


def test_speed_reference_is_tracked_with_the_pd_loops_steady_error(drive):
    drive.reset(theta1_deg=133.3, theta2_deg=-113.3)
    drive.advance(10.0, 10.0, 0.3)
    start = drive.feedback()
    fb = drive.advance(10.0, 10.0, 1.0)
    speed1 = (fb.theta1_deg - start.theta1_deg) / 1.0
    speed2 = (fb.theta2_deg - start.theta2_deg) / 1.0
    assert 8.5 < speed1 < 10.0 and 8.5 < speed2 < 10.0  # PD only: a few % slow
    assert fb.t_s == pytest.approx(1.3)
    assert 0.0 < fb.voltage1_v < 12.0 and fb.current1_a > 0.0


def test_feedforward_off_leaves_a_larger_speed_error():
    slow = SpeedLoopDrive(speed_gains=SpeedGains(feedforward=False))
    slow.reset(theta1_deg=133.3, theta2_deg=-113.3)
    slow.advance(10.0, 10.0, 0.3)
    start = slow.feedback()
    fb = slow.advance(10.0, 10.0, 1.0)
    assert fb.theta1_deg - start.theta1_deg < 8.0


def test_opposite_speeds_load_the_two_motors_asynchronously(drive):
    drive.reset(theta1_deg=133.3, theta2_deg=-113.3)
    drive.advance(8.0, -8.0, 0.5)  # pitch rises
    t1, t2 = drive.load_torques_motor_nm()
    assert t1 > 0 > t2 or (t1 == 0.0 or t2 == 0.0)  # zero only while a pinion is in the gap
    drive.advance(8.0, -8.0, 0.5)
    t1, t2 = drive.load_torques_motor_nm()
    assert t1 > 0 > t2


def test_disabled_drive_applies_zero_volts_and_the_sliders_coast_to_rest(drive):
    drive.reset(theta1_deg=133.3, theta2_deg=-113.3)
    drive.advance(10.0, -10.0, 0.3)
    fb = drive.advance(10.0, -10.0, 0.5, enabled=False)
    assert fb.voltage1_v == fb.voltage2_v == 0.0
    assert abs(fb.speed1_deg_s) < 0.5 and abs(fb.speed2_deg_s) < 0.5


def test_zero_reference_holds_the_pose(drive):
    drive.reset(theta1_deg=100.0, theta2_deg=-100.0)
    fb = drive.advance(0.0, 0.0, 2.0)
    assert fb.theta1_deg == pytest.approx(100.0, abs=0.1)
    assert fb.theta2_deg == pytest.approx(-100.0, abs=0.1)


def test_durations_below_one_plant_step_accumulate(drive):
    drive.reset(theta1_deg=133.3, theta2_deg=-113.3)
    assert drive.advance(1.0, 1.0, 0.0004).t_s == 0.0
    assert drive.advance(1.0, 1.0, 0.0004).t_s == 0.0
    assert drive.advance(1.0, 1.0, 0.0004).t_s == pytest.approx(0.001)


def test_same_seed_same_feedback():
    a = SpeedLoopDrive(seed=3)
    b = SpeedLoopDrive(seed=3)
    for d in (a, b):
        d.reset(theta1_deg=133.3, theta2_deg=-113.3)
        d.advance(5.0, -7.0, 0.2)
    assert a.feedback() == b.feedback()


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda d: d.advance(float("nan"), 0.0, 0.1), "speed1_ref_deg_s"),
        (lambda d: d.advance(0.0, 0.0, -1.0), "duration_s = -1.0"),
        (lambda d: d.reset(theta1_deg=float("inf"), theta2_deg=0.0), "theta1_deg"),
    ],
)
def test_bad_commands_are_refused_by_name(drive, call, words):
    with pytest.raises(DriveError) as exc:
        call(drive)
    assert words in str(exc.value)


def test_bad_settings_are_refused_by_name():
    with pytest.raises(DriveError, match="kp_v_per_deg_s"):
        SpeedGains(kp_v_per_deg_s=-1.0)
    with pytest.raises(DriveError, match="plant_step_s"):
        SpeedLoopDrive(plant_step_s=0.5)
    with pytest.raises(DriveError, match="speed_window_s"):
        SpeedLoopDrive(speed_gains=SpeedGains(speed_window_s=1.0))
    assert math.isfinite(DEFAULT_PLANT.motor.supply_v)
