"""POST /api/v1/track on a real console (uvicorn, simulated pedestal, the wall clock): passes
from the shipped ISS TLE, a pass joined while in progress, cancel, and every bad input."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from sgp4.propagation import gstime

from pedestal_core.orbits import Observer, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import angular_separation_deg
from tests.backend.conftest import wait_for

TLE = (Path(__file__).resolve().parent.parent / "data" / "iss.tle").read_text()
LONDON = {"latitude_deg": 51.5074, "longitude_deg": -0.1278, "height_m": 35.0}


def _observer_under_the_track(seconds_ahead: float, offset_deg: float) -> Observer:
    """A site the ISS passes near ``seconds_ahead`` from now (its sub-satellite point, shifted
    ``offset_deg`` in longitude so the pass culminates well below the zenith)."""
    probe = Satellite(parse_tle(TLE), Observer(0.0, 0.0, 0.0))
    t = time.time() + seconds_ahead
    r = probe.teme_km(t)[0]
    jd = t / 86400.0 + 2440587.5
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
    core = predict_passes(sat, time.time() - 5.0, 12 * 3600.0)
    served = body["passes"]
    assert 2 <= len(served) <= 10
    first = {round(p.aos_unix_s) for p in core}
    for p in served:
        assert any(abs(p["aos_unix_s"] - a) < 1.0 for a in first)
        assert 0.0 < p["max_elevation_deg"] <= 90.0
        assert p["duration_s"] == pytest.approx(p["los_unix_s"] - p["aos_unix_s"])


def test_a_pass_in_progress_is_joined_and_followed_then_cancelled(console) -> None:
    site = _observer_under_the_track(seconds_ahead=120.0, offset_deg=6.0)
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
            now = time.time()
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
    site = _observer_under_the_track(seconds_ahead=120.0, offset_deg=6.0)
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
    import json

    with console.client() as http:
        reply = http.post("/track", content=json.dumps(body).replace("Infinity", "1e999"),
                          headers={"content-type": "application/json"})
    assert reply.status_code == 422, reply.text
    detail = reply.json()["detail"]
    assert any(field in [str(x) for x in d["loc"]] and text in d["msg"] for d in detail), detail
    with console.client() as http:
        assert http.get("/state").json()["mode"] == "idle"  # nothing moved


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
                              observer_height_m=LONDON["height_m"], rotctld=False)
    with running.client() as http:
        default = http.post("/track", json={"tle": TLE, "hours": 12, "start": False})
        given = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 12,
                                          "start": False})
    assert default.status_code == 202, default.text
    aos = [p["aos_unix_s"] for p in default.json()["passes"]]
    assert aos == pytest.approx([p["aos_unix_s"] for p in given.json()["passes"]], abs=2.0)
