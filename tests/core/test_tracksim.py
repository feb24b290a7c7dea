"""Offline tracks of a high (keyhole) and a low ISS pass over London in the closed-loop
simulator, with pointing-error bounds derived as follows.

* Outside the plan's own departures the loop's error is bounded by the tooth gap the motor
  encoders cannot see: half of the plant's 0.2 deg rail backlash per slider, through the
  Jacobian at most 0.1 / min(dtheta/dpitch) = 0.1 / 0.3956 = 0.25 deg, plus 0.05 deg for what
  the lead does not cancel of the loop's lag: **0.3 deg**.
* Over the keyhole the plan gives up up to its reported ``max_error_deg`` on purpose, and the
  loop lags the fast azimuth slew in addition. The bound there is a link budget: pointing
  loss is 12 (error / beamwidth)^2 dB, and 0.25 dB for the 9 deg beam of a 1 m dish at
  2.4 GHz allows 9 x sqrt(0.25 / 12) = **1.3 deg**.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pedestal_core.control import TABLE_III, TABLE_III_PI
from pedestal_core.orbits import Observer, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import TrackLimits
from pedestal_core.tracksim import simulate_pass

DATA = Path(__file__).resolve().parent.parent / "data"
LIMITS = TrackLimits(max_slider_rate_deg_s=32.8)
LOOP_BOUND_DEG = 0.3
KEYHOLE_BOUND_DEG = 1.3


@pytest.fixture(scope="module")
def iss() -> Satellite:
    return Satellite(parse_tle((DATA / "iss.tle").read_text()), Observer(51.5074, -0.1278, 35.0))


@pytest.fixture(scope="module")
def passes(iss):
    return predict_passes(iss, iss.epoch_unix_s, 86400.0)


def test_a_low_pass_is_tracked_within_the_backlash_bound(iss, passes) -> None:
    def one_side_of_south(p) -> bool:  # no azimuth unwind in a -180..180 envelope
        sides = {az > 180.0 for az in (p.aos_azimuth_deg, p.culmination_azimuth_deg,
                                       p.los_azimuth_deg)}
        return len(sides) == 1

    low = next(p for p in passes if p.max_elevation_deg < 15.0 and one_side_of_south(p))
    result = simulate_pass(iss, low, LIMITS, replace(TABLE_III, inference="lut"))
    summary = result.summary()
    assert summary["plan"]["followable"]
    err = summary["pointing_error_deg"]
    assert err["max"] < LOOP_BOUND_DEG
    assert err["rms"] < err["max"]
    assert result.t_unix_s[0] == pytest.approx(low.aos_unix_s)
    assert result.t_unix_s[-1] > low.los_unix_s - 1.0


def test_a_high_pass_through_the_keyhole_stays_within_the_link_budget(iss, passes) -> None:
    top = max(passes, key=lambda p: p.max_elevation_deg)
    assert top.max_elevation_deg > 85.0
    result = simulate_pass(iss, top, LIMITS, TABLE_III_PI)
    summary = result.summary()
    err = summary["pointing_error_deg"]
    assert not summary["plan"]["followable"]
    assert err["max"] < KEYHOLE_BOUND_DEG
    # away from culmination (more than a minute) the loop's own bound holds
    far = np.abs(result.t_unix_s - top.culmination_unix_s) > 60.0
    assert float(result.pointing_error_deg[far].max()) < LOOP_BOUND_DEG
    assert err["rms_outside_planned_departures"] < LOOP_BOUND_DEG
