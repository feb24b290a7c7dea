"""POST /api/v1/track on a real console (uvicorn, simulated pedestal) whose clock the test
sets (``ClockFrom``: an hour after the shipped ISS TLE's epoch, then real time), so the passes
are the same whatever the day and hour the suite runs: passes from the TLE, a pass joined while
in progress, cancel, element-set age (reported, warned, refused), and every bad input."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from sgp4.propagation import gstime

from backend.clock import ClockFrom
from pedestal_core.orbits import Observer, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import angular_separation_deg
from tests.backend.conftest import RunningConsole, run_console, wait_for

TLE = (Path(__file__).resolve().parent.parent / "data" / "iss.tle").read_text()
LONDON = {"latitude_deg": 51.5074, "longitude_deg": -0.1278, "height_m": 35.0}
EPOCH_UNIX_S = Satellite(parse_tle(TLE), Observer(0.0, 0.0)).epoch_unix_s
CLOCK_START_UNIX_S = EPOCH_UNIX_S + 3600.0
"""The service's clock starts an hour after the element set's epoch (fresh: 0.04 days)."""


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    """One server for the module, on a clock set an hour after the TLE's epoch."""
    with run_console(tmp_path_factory.mktemp("track"),
                     clock=ClockFrom(CLOCK_START_UNIX_S)) as running:
        yield running


def _observer_under_the_track(at_unix_s: float, offset_deg: float) -> Observer:
    """A site the ISS passes near at ``at_unix_s`` (its sub-satellite point, shifted
    ``offset_deg`` in longitude so the pass culminates well below the zenith)."""
    probe = Satellite(parse_tle(TLE), Observer(0.0, 0.0, 0.0))
    r = probe.teme_km(at_unix_s)[0]
    jd = at_unix_s / 86400.0 + 2440587.5
    theta = gstime(jd)
    x = r[0] * math.cos(theta) + r[1] * math.sin(theta)
    y = -r[0] * math.sin(theta) + r[1] * math.cos(theta)
    lat = math.degrees(math.atan2(r[2], math.hypot(x, y)))
    lon = (math.degrees(math.atan2(y, x)) + offset_deg + 180.0) % 360.0 - 180.0
    return Observer(lat, lon, 0.0)


def test_passes_for_london_match_the_core_prediction(console) -> None:
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 12,
                                          "start": False})
    assert reply.status_code == 202, reply.text
    body = reply.json()
    assert body["satellite"] == "ISS (ZARYA)" and "job" not in body
    sat = Satellite(parse_tle(TLE), Observer(**LONDON))
    # the server predicted from its own clock a moment before this line
    core = predict_passes(sat, console.clock() - 5.0, 12 * 3600.0)
    served = body["passes"]
    assert 2 <= len(served) <= 10
    assert body["element_set"]["status"] == "fresh"
    assert body["element_set"]["epoch_utc"] == "2026-12-11T12:00:00Z"
    first = {round(p.aos_unix_s) for p in core}
    for p in served:
        assert any(abs(p["aos_unix_s"] - a) < 1.0 for a in first)
        assert 0.0 < p["max_elevation_deg"] <= 90.0
        assert p["duration_s"] == pytest.approx(p["los_unix_s"] - p["aos_unix_s"])


def test_a_pass_in_progress_is_joined_and_followed_then_cancelled(console) -> None:
    site = _observer_under_the_track(console.clock() + 120.0, offset_deg=6.0)
    observer = {"latitude_deg": site.latitude_deg, "longitude_deg": site.longitude_deg,
                "height_m": 0.0}
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "observer": observer, "hours": 1})
        assert reply.status_code == 202, reply.text
        job = reply.json()["job"]
        assert job["seconds_to_aos"] < 0 < job["seconds_to_los"]  # in progress
        assert job["joined_late_s"] > 0.0
        plan = job["plan"]
        assert plan["max_slider_rate_deg_s"] <= plan["slider_rate_limit_deg_s"]
        wait_for(lambda: http.get("/track").json()["phase"] == "tracking", timeout_s=90)
        assert http.get("/state").json()["mode"] == "trajectory"
        sat = Satellite(parse_tle(TLE), site)
        departures = plan["deviations"]

        def on_target() -> bool:
            state = http.get("/state").json()
            now = console.clock()
            if any(d["start_unix_s"] - 5 <= now <= d["end_unix_s"] + 5 for d in departures):
                return False
            look = sat.look_angles(now)
            err = angular_separation_deg(state["pitch_deg"], state["azimuth_deg"],
                                         float(look.elevation_deg[0]),
                                         float(look.azimuth_deg[0]))
            # the offline bound (0.3 deg, tests/core/test_tracksim.py) plus 0.2 deg for a real-time
            # loop on a loaded machine (measured: 0.08 deg with 1000 overruns behind it)
            return bool(np.all(err < 0.5))

        wait_for(on_target, timeout_s=90)
        assert http.delete("/track").status_code == 202
        wait_for(lambda: http.get("/track").json()["phase"] == "cancelled", timeout_s=60)
        wait_for(lambda: http.get("/state").json()["mode"] in ("hold", "idle"))


def test_a_goto_during_a_track_preempts_it_and_the_job_says_so(console) -> None:
    site = _observer_under_the_track(console.clock() + 120.0, offset_deg=6.0)
    observer = {"latitude_deg": site.latitude_deg, "longitude_deg": site.longitude_deg}
    with console.client() as http:
        assert http.post("/track", json={"tle": TLE, "observer": observer, "hours": 1}
                         ).status_code == 202
        wait_for(lambda: http.get("/track").json()["phase"] == "tracking", timeout_s=90)
        assert http.post("/goto", json={"pitch_deg": 45.0, "azimuth_deg": 0.0}
                         ).status_code == 202
        job = wait_for(lambda: (j := http.get("/track").json())["phase"] == "preempted" and j,
                       timeout_s=60)
        assert "took over" in job["detail"]
        assert http.post("/stop").status_code == 202  # leave the shared server at rest
        wait_for(lambda: http.get("/state").json()["mode"] in ("hold", "idle"))


@pytest.mark.parametrize(
    ("body", "field", "text"),
    [
        ({"tle": "1 25544U nonsense", "observer": LONDON}, "tle", "expected 2 or 3"),
        ({"tle": TLE.replace("45673", "45674"), "observer": LONDON}, "tle", "checksum"),
        ({"tle": TLE, "observer": {"latitude_deg": 95, "longitude_deg": 0}}, "latitude_deg",
         "less than or equal to 90"),
        ({"tle": TLE, "observer": LONDON, "pass_index": 500}, "pass_index", "beyond"),
        ({"tle": TLE}, "observer", "is required"),
        ({"tle": TLE, "observer": LONDON, "hours": float("inf")}, "hours", ""),
    ],
)
def test_bad_track_requests_get_422_naming_the_field(console, body, field, text) -> None:
    with console.client() as http:
        before = http.get("/state").json()
        reply = http.post("/track", content=json.dumps(body).replace("Infinity", "1e999"),
                          headers={"content-type": "application/json"})
        assert reply.status_code == 422, reply.text
        detail = reply.json()["detail"]
        assert any(field in [str(x) for x in d["loc"]] and text in d["msg"] for d in detail), \
            detail
        after = http.get("/state").json()
    assert after["mode"] == before["mode"] and after["mode"] in ("idle", "hold")  # nothing moved


def test_pointing_offset_is_checked_and_shared(console) -> None:
    with console.client() as http:
        assert http.get("/pointing/offset").json() == {"pitch_deg": 0.0, "azimuth_deg": 0.0}
        bad = http.put("/pointing/offset", json={"pitch_deg": 11.0, "azimuth_deg": 0.0})
        assert bad.status_code == 422 and "pitch_deg" in bad.json()["detail"][0]["loc"]
        ok = http.put("/pointing/offset", json={"pitch_deg": 0.5, "azimuth_deg": -1.0})
        assert ok.json() == {"pitch_deg": 0.5, "azimuth_deg": -1.0}
        assert http.get("/pointing/offset").json() == {"pitch_deg": 0.5, "azimuth_deg": -1.0}


def test_the_configured_observer_is_the_default(console_factory) -> None:
    running = console_factory(observer_latitude_deg=LONDON["latitude_deg"],
                              observer_longitude_deg=LONDON["longitude_deg"],
                              observer_height_m=LONDON["height_m"], rotctld=False,
                              clock=ClockFrom(CLOCK_START_UNIX_S))
    with running.client() as http:
        default = http.post("/track", json={"tle": TLE, "hours": 12, "start": False})
        given = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 12,
                                          "start": False})
    assert default.status_code == 202, default.text
    aos = [p["aos_unix_s"] for p in default.json()["passes"]]
    assert len(aos) >= 2
    assert aos == pytest.approx([p["aos_unix_s"] for p in given.json()["passes"]], abs=2.0)


def test_passes_from_a_given_time_report_the_element_sets_age(console) -> None:
    """``from_unix_s`` predicts from another time; every pass carries the set's age."""
    start = EPOCH_UNIX_S + 1.5 * 86400.0  # 1.5 days on: fresh (warn at 2.0 days)
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 12,
                                          "start": False, "from_unix_s": start})
    assert reply.status_code == 202, reply.text
    body = reply.json()
    sat = Satellite(parse_tle(TLE), Observer(**LONDON))
    core = predict_passes(sat, start, 12 * 3600.0)
    assert [round(p["aos_unix_s"]) for p in body["passes"]] == [round(p.aos_unix_s)
                                                                 for p in core]
    for p in body["passes"]:
        assert p["element_set_age_days"] == pytest.approx(
            (p["aos_unix_s"] - EPOCH_UNIX_S) / 86400.0)
    es = body["element_set"]
    assert es["age_days"] == pytest.approx((core[0].aos_unix_s - EPOCH_UNIX_S) / 86400.0)
    assert es["warn_age_days"] == pytest.approx(1.99, abs=0.01)
    assert es["max_age_days"] == pytest.approx(11.33, abs=0.01)


def test_a_stale_element_set_is_served_with_a_warning(console) -> None:
    start = EPOCH_UNIX_S + 5 * 86400.0
    with console.client() as http:
        reply = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 12,
                                          "start": False, "from_unix_s": start})
    assert reply.status_code == 202, reply.text
    es = reply.json()["element_set"]
    assert es["status"] == "stale"
    assert "2026-12-11T12:00:00Z" in es["message"] and "2.0-day limit" in es["message"]


def test_a_set_far_past_its_limit_is_refused_unless_accepted(console) -> None:
    start = EPOCH_UNIX_S + 30 * 86400.0
    body = {"tle": TLE, "observer": LONDON, "hours": 48, "start": False, "from_unix_s": start}
    with console.client() as http:
        refused = http.post("/track", json=body)
        assert refused.status_code == 422, refused.text
        detail = refused.json()["detail"][0]
        assert "tle" in detail["loc"]
        for part in ("2026-12-11T12:00:00Z", "30.0 days old", "11.3-day limit", "accept_stale"):
            assert part in detail["msg"], detail["msg"]
        accepted = http.post("/track", json=body | {"accept_stale": True})
        assert accepted.status_code == 202, accepted.text
        assert accepted.json()["element_set"]["status"] == "too_stale"
