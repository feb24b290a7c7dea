"""Track plans for ISS passes over London: an ordinary pass is followed exactly, the zenith
keyhole and the azimuth wrap are planned within the sliders' speed and reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import slider_rates
from pedestal_core.orbits import Observer, OrbitError, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import (
    TrackLimits,
    angular_separation_deg,
    envelope_cost,
    plan_track,
)

DATA = Path(__file__).resolve().parent.parent / "data"
LIMITS = TrackLimits(max_slider_rate_deg_s=32.8)  # the plant's 85 rpm through an 8 mm pinion


@pytest.fixture(scope="module")
def iss() -> Satellite:
    return Satellite(parse_tle((DATA / "iss.tle").read_text()), Observer(51.5074, -0.1278, 35.0))


@pytest.fixture(scope="module")
def passes(iss):
    return predict_passes(iss, iss.epoch_unix_s, 86400.0)


def _crosses_south(p) -> bool:
    az = np.unwrap(np.radians([p.aos_azimuth_deg, p.culmination_azimuth_deg,
                               p.los_azimuth_deg]))
    return bool(np.any(np.diff(np.sign(np.degrees(az) - 180.0)) != 0))


def _slider_rates_of(plan) -> np.ndarray:
    step = float(plan.t_unix_s[1] - plan.t_unix_s[0])
    r1, r2 = slider_rates(np.radians(plan.command_pitch_deg),
                          np.gradient(plan.command_pitch_deg, step),
                          np.gradient(plan.command_azimuth_deg, step), TABLE_IV)
    return np.maximum(np.abs(r1), np.abs(r2))


def test_a_low_pass_that_stays_off_the_envelope_edge_is_followed_exactly(iss, passes) -> None:
    low = next(p for p in passes if p.max_elevation_deg < 15.0 and not _crosses_south(p))
    plan = plan_track(iss, low, LIMITS)
    assert plan.followable and plan.deviations == ()
    assert float(plan.planned_error_deg.max()) < 1e-3
    assert plan.azimuth_wrap_deg in (-360.0, 0.0, 360.0)
    assert np.all((-180.0 <= plan.command_azimuth_deg) & (plan.command_azimuth_deg <= 180.0))


def test_a_keyhole_pass_respects_the_slider_speed_limit_and_reports_its_departure(
    iss, passes
) -> None:
    top = max(passes, key=lambda p: p.max_elevation_deg)
    assert top.max_elevation_deg > 85.0
    # the target's own azimuth rate near culmination is far beyond what the sliders can do
    t = np.linspace(top.culmination_unix_s - 5.0, top.culmination_unix_s + 5.0, 101)
    az = np.unwrap(iss.look_angles(t).azimuth_deg, period=360.0)
    assert np.max(np.abs(np.gradient(az, t))) > LIMITS.max_slider_rate_deg_s
    plan = plan_track(iss, top, LIMITS)
    assert float(_slider_rates_of(plan).max()) <= LIMITS.plan_rate_deg_s
    assert plan.max_slider_rate_deg_s <= LIMITS.plan_rate_deg_s
    assert not plan.followable
    assert {d.cause for d in plan.deviations} == {"zenith keyhole"}
    for d in plan.deviations:
        assert top.culmination_unix_s - 30.0 < d.start_unix_s < d.end_unix_s
        assert d.end_unix_s < top.culmination_unix_s + 30.0
        # pointing error stays small: at 88+ deg elevation an azimuth lag costs cos(el)
        assert 0.05 < d.max_error_deg < 2.0
    assert sum(d.duration_s for d in plan.deviations) < 20.0


def test_a_pass_crossing_due_south_needs_an_unwind_that_the_plan_names(iss, passes) -> None:
    south = next(p for p in passes if _crosses_south(p))
    plan = plan_track(iss, south, LIMITS)
    assert float(_slider_rates_of(plan).max()) <= LIMITS.plan_rate_deg_s
    assert [d.cause for d in plan.deviations] == ["azimuth wrap"]
    # 360 deg of azimuth at 80 % of 32.8 deg/s takes 13.7 s (the error is larger than 0.05 deg
    # for a little longer than the unwind itself)
    assert 13.0 < plan.deviations[0].duration_s < 20.0
    wider = TABLE_IV.with_envelope(azimuth_min_deg=-270.0, azimuth_max_deg=270.0)
    assert plan_track(iss, south, LIMITS, geometry=wider).followable


def test_the_command_leads_the_target_by_the_latency(iss, passes) -> None:
    plan = plan_track(iss, passes[0], LIMITS, lead_s=0.25)
    assert np.allclose(plan.command_unix_s, plan.t_unix_s - 0.25)
    assert plan.t_unix_s[0] == pytest.approx(passes[0].aos_unix_s)


def test_preposition_time_is_the_slowest_sliders_slew_at_the_planning_rate(iss, passes) -> None:
    p = passes[0]
    plan = plan_track(iss, p, LIMITS, start_pose_deg=(45.0, 0.0))
    pitch, azimuth = plan.start_pose_deg
    assert pitch == pytest.approx(0.0, abs=0.01)
    assert plan.preposition_s is not None and 0.0 < plan.preposition_s < 15.0
    here = plan_track(iss, p, LIMITS, start_pose_deg=plan.start_pose_deg)
    assert here.preposition_s == pytest.approx(0.0, abs=1e-9)


def test_angular_separation_is_periodic_in_azimuth_and_vanishes_at_the_zenith() -> None:
    assert angular_separation_deg(10.0, 179.0, 10.0, -179.0) == pytest.approx(2 * np.cos(
        np.radians(10.0)), rel=1e-3)
    assert angular_separation_deg(90.0, 0.0, 90.0, 123.0) == pytest.approx(0.0, abs=1e-9)
    assert angular_separation_deg(0.0, 0.0, 0.0, 180.0) == pytest.approx(180.0)


def test_bad_plan_arguments_are_refused_by_name(iss, passes) -> None:
    with pytest.raises(OrbitError, match="lead_s"):
        plan_track(iss, passes[0], LIMITS, lead_s=-1.0)
    with pytest.raises(OrbitError, match="max_slider_rate_deg_s"):
        TrackLimits(max_slider_rate_deg_s=0.0)
    with pytest.raises(OrbitError, match="rate_fraction"):
        TrackLimits(max_slider_rate_deg_s=30.0, rate_fraction=1.5)


def _path_crosses_compass_deg(iss, p, edge_deg: float) -> bool:
    """Whether the pass's sky path (sampled every second) crosses this compass bearing."""
    t = np.arange(p.aos_unix_s, p.los_unix_s, 1.0)
    az = np.unwrap(iss.look_angles(t).azimuth_deg, period=360.0)
    turns = np.floor((az - edge_deg) / 360.0)
    return bool(np.any(np.diff(turns) != 0))


def test_the_envelope_cost_counts_the_passes_crossing_its_edge(iss, passes) -> None:
    narrow = envelope_cost(iss, passes, LIMITS)
    assert (narrow.azimuth_min_deg, narrow.azimuth_max_deg) == (-180.0, 180.0)
    crossing = [_path_crosses_compass_deg(iss, p, 180.0) for p in passes]
    assert any(crossing) and not all(crossing)
    for row, crosses in zip(narrow.passes, crossing, strict=True):
        # an unwind at the plan's rate (26 deg/s) and its ramps: 14-17 s off target
        assert (row.unwind_s > 0.0) == crosses
        assert row.unwind_s == 0.0 or 13.0 < row.unwind_s < 18.0
    assert narrow.passes_with_unwind == sum(crossing)
    assert narrow.unwind_s == pytest.approx(sum(r.unwind_s for r in narrow.passes))
    # 540 deg of cable wrap holds any pass (an LEO pass turns less than 180 deg in azimuth)
    wide = envelope_cost(iss, passes, LIMITS, azimuth_range_deg=(-270.0, 270.0))
    assert wide.passes_with_unwind == 0 and wide.unwind_s == 0.0
    summary = wide.summary()
    assert summary["passes"] == len(passes) and len(summary["per_pass"]) == len(passes)
    with pytest.raises(OrbitError, match="azimuth_range_deg"):
        envelope_cost(iss, passes, LIMITS, azimuth_range_deg=(90.0, -90.0))
