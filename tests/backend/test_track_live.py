"""A satellite pass tracked live on a real console (uvicorn, simulated pedestal) whose UTC
clock the test sets (``ClockFrom``): the pose the state reports is compared with where the
satellite is at the time the trajectory's clock says (its UTC start + elapsed), and no lead
shows in it.

Each state sample also carries the loop's time ``t_s``; the test reads the service's UTC
clock and the loop's clock back to back in this process once, so every sample's real UTC
instant is known too: the difference is the trajectory's start latency (the tracker's sleep
until the start and the approach's last ticks), reported, not asserted (it grows with the
machine's load). The true pose of the simulated dish (the sliders behind the tooth
gap, which no board can read) is sampled beside it and reported, not asserted on."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from backend.clock import ClockFrom
from pedestal_core.orbits import Observer, Satellite, parse_tle
from pedestal_core.trackplan import angular_separation_deg
from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.backend.hamlib_clients import wrap_deg
from tests.backend.test_track_api import (
    CLOCK_START_UNIX_S,
    LONDON,
    TLE,
    _observer_under_the_track,
)

CLEAN_SAMPLES = 200
"""State samples wanted while tracking (every 0.1 s) in which the loop kept its deadlines:
no overrun since the sample before. On a loaded machine a late tick leaves the motors on the
old command for longer (the real-time loop's quality, measured in benchmarks/), and the test
samples on, up to MAX_SAMPLES, until it has these."""
MAX_SAMPLES = 1500
TARGET_RMS_DEG = 0.02
"""The target for the reported pose outside the plan's departures."""


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("live"), clock=ClockFrom(CLOCK_START_UNIX_S),
                     rotctld=False) as running:
        yield running


def test_post_track_costs_the_envelope_and_a_wider_one(console) -> None:
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 24,
                                          "start": False, "compare_envelope": {
                                              "azimuth_min_deg": -270, "azimuth_max_deg": 270}})
        assert reply.status_code == 202, reply.text
        body = reply.json()
        cost = body["envelope_cost"]
        configured, compared = cost["configured"], cost["compared"]
        assert (configured["azimuth_min_deg"], configured["azimuth_max_deg"]) == (-180, 180)
        assert configured["passes"] == len(body["passes"]) >= 4
        # the ISS from London crosses due south on some passes of a day, never on all
        assert 0 < configured["passes_with_unwind"] < configured["passes"]
        for row, p in zip(configured["per_pass"], body["passes"], strict=True):
            assert row["aos_unix_s"] == pytest.approx(p["aos_unix_s"])
            assert row["unwind_s"] == 0.0 or 13.0 < row["unwind_s"] < 18.0
        assert compared["passes_with_unwind"] == 0 and compared["unwind_s"] == 0.0
        alone = http.post("/track", json={"tle": TLE, "observer": LONDON, "start": False})
        assert alone.json()["envelope_cost"]["compared"] is None
        bad = http.post("/track", json={"tle": TLE, "observer": LONDON, "start": False,
                                        "compare_envelope": {"azimuth_min_deg": 0,
                                                             "azimuth_max_deg": 0}})
        assert bad.status_code == 422 and "azimuth_max_deg must be above" in bad.text
        worse = http.post("/track", json={"tle": TLE, "observer": LONDON, "start": False,
                                          "compare_envelope": {"azimuth_min_deg": -900,
                                                               "azimuth_max_deg": 270}})
        assert worse.status_code == 422
        assert "azimuth_min_deg" in worse.json()["detail"][0]["loc"]


def test_the_reported_pose_is_on_the_satellite_within_0_02_deg_rms(tmp_path) -> None:
    # A site the ISS passes near two minutes after the clock's start, on a console of its own
    # whose simulated pedestal rests where the satellite is at that start: the pass is in
    # progress, and the pre-positioning before the join is short (from (45, 0) it was a
    # 120 deg turn, longer than the samples below).
    site = _observer_under_the_track(CLOCK_START_UNIX_S + 120.0, offset_deg=6.0)
    look = Satellite(parse_tle(TLE), site).look_angles(CLOCK_START_UNIX_S)
    with run_console(tmp_path / "data", clock=ClockFrom(CLOCK_START_UNIX_S), rotctld=False,
                     sim_start_pitch_deg=round(float(look.elevation_deg[0]), 3),
                     sim_start_azimuth_deg=round(wrap_deg(float(look.azimuth_deg[0])), 3)
                     ) as console:
        _track_and_compare(console, site)


def _track_and_compare(console: RunningConsole, site: Observer) -> None:
    loop = console.app.state.console.control_loop
    unix_minus_loop_s = console.clock() - loop.now_s()
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "hours": 1, "observer": {
            "latitude_deg": site.latitude_deg, "longitude_deg": site.longitude_deg}})
        assert reply.status_code == 202, reply.text
        assert reply.json()["job"]["plan"]["lead_s"] == 0.0
        wait_for(lambda: http.get("/track").json()["phase"] == "tracking", timeout_s=90)
        job = http.get("/track").json()
        departures = job["plan"]["deviations"]
        start_unix_s = job["trajectory_start_unix_s"]
        rows, overruns, clean = [], None, 0
        for _ in range(MAX_SAMPLES):
            state = http.get("/state").json()
            # the simulated board's true pose (behind the tooth gap), from the tick stream (the
            # board runs in the motion process); this tick's sample is within a tick of the state
            sample = loop.latest
            t1, t2 = sample.pitch_true_deg, sample.azimuth_true_deg
            on_time = state["loop"]["overruns"] == overruns
            overruns = state["loop"]["overruns"]
            running = (state["mode"] == "trajectory"
                       and state["trajectory"]["phase"] == "running")
            if not running and rows:
                break  # LOS, or the job ended
            if running and on_time:
                rows.append((sample.t_s + unix_minus_loop_s, sample.pitch_deg,
                             sample.azimuth_deg, t1, t2, sample.trajectory_elapsed_s))
                clean += sample.trajectory_elapsed_s > 4.0
                if clean >= CLEAN_SAMPLES:
                    break
            time.sleep(0.1)
        http.delete("/track")
    data = np.array(rows)
    # the satellite time each sample's reference was planned for: the trajectory's own clock
    # (its UTC start + elapsed); the instant the tick really happened is data[:, 0], later by
    # the trajectory's start latency (reported below, not asserted: it grows with the load)
    t = start_unix_s + data[:, 5]
    latency_s = float(np.median(data[:, 0] - t))
    keep = data[:, 5] > 4.0  # the join (2 s from the pre-positioned pose) and its settling
    for d in departures:
        keep &= ~((t >= d["start_unix_s"] - 5.0) & (t <= d["end_unix_s"] + 5.0))
    assert keep.sum() >= CLEAN_SAMPLES // 2
    sat = Satellite(parse_tle(TLE), site)
    look = sat.look_angles(t[keep])
    reported = angular_separation_deg(data[keep, 1], data[keep, 2], look.elevation_deg,
                                      look.azimuth_deg)
    dish = data[keep][:, 3:5]  # the true pose (pitch, azimuth) the loop computed per tick
    true_error = angular_separation_deg(dish[:, 0], dish[:, 1], look.elevation_deg,
                                        look.azimuth_deg)
    rms = float(np.sqrt(np.mean(reported**2)))
    real = sat.look_angles(data[keep, 0])
    real_error = angular_separation_deg(data[keep, 1], data[keep, 2], real.elevation_deg,
                                        real.azimuth_deg)
    print(f"reported pose vs satellite: max {reported.max():.4f} deg, RMS {rms:.4f} deg; "
          f"true dish: max {true_error.max():.4f} deg, "
          f"RMS {float(np.sqrt(np.mean(true_error**2))):.4f} deg ({keep.sum()} samples); "
          f"trajectory start latency {latency_s * 1e3:.0f} ms, against the satellite at the "
          f"tick's real instant RMS {float(np.sqrt(np.mean(real_error**2))):.4f} deg")
    assert rms <= TARGET_RMS_DEG
