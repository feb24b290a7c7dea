"""Pass prediction and look angles for the TLEs shipped in tests/data, checked against sgp4
called directly and against geometry any pass must obey."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from sgp4.api import Satrec, jday
from sgp4.propagation import gstime

from pedestal_core.orbits import (
    PROPAGATION_CHUNK,
    Observer,
    OrbitError,
    Satellite,
    parse_tle,
    predict_passes,
    tle_checksum,
)

DATA = Path(__file__).resolve().parent.parent / "data"
LONDON = Observer(51.5074, -0.1278, 35.0)


@pytest.fixture(scope="module")
def iss() -> Satellite:
    return Satellite(parse_tle((DATA / "iss.tle").read_text()), LONDON)


@pytest.fixture(scope="module")
def iss_passes(iss):
    return predict_passes(iss, iss.epoch_unix_s, 86400.0)


def _elevation_from_sgp4_directly(tle_path: Path, observer: Observer, unix_s: float) -> float:
    """An independent oracle: scalar sgp4, rotation by GMST and a spherical-trig elevation
    (the angle between the site's geodetic up and the line of sight)."""
    lines = tle_path.read_text().splitlines()
    sat = Satrec.twoline2rv(lines[1], lines[2])
    import datetime as dt

    when = dt.datetime.fromtimestamp(unix_s, dt.UTC)
    jd, fr = jday(when.year, when.month, when.day, when.hour, when.minute,
                  when.second + when.microsecond * 1e-6)
    err, r, _ = sat.sgp4(jd, fr)
    assert err == 0
    theta = gstime(jd + fr)
    x = r[0] * math.cos(theta) + r[1] * math.sin(theta)
    y = -r[0] * math.sin(theta) + r[1] * math.cos(theta)
    z = r[2]
    lat, lon = math.radians(observer.latitude_deg), math.radians(observer.longitude_deg)
    a, f = 6378.137, 1 / 298.257223563
    e2 = f * (2 - f)
    n = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    h = observer.height_m / 1000
    site = ((n + h) * math.cos(lat) * math.cos(lon), (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1 - e2) + h) * math.sin(lat))
    los = (x - site[0], y - site[1], z - site[2])
    up = (math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat))
    dot = sum(p * q for p, q in zip(los, up, strict=True))
    return math.degrees(math.asin(dot / math.sqrt(sum(p * p for p in los))))


def test_shipped_tles_have_valid_checksums_and_parse_with_or_without_a_name() -> None:
    for name in ("iss.tle", "noaa19.tle"):
        text = (DATA / name).read_text()
        lines = text.splitlines()
        assert tle_checksum(lines[1]) == int(lines[1][68])
        assert tle_checksum(lines[2]) == int(lines[2][68])
        assert parse_tle(text).name == lines[0]
        assert parse_tle("\n".join(lines[1:])).line1 == lines[1]


def test_a_tle_with_a_wrong_checksum_is_refused_naming_the_line() -> None:
    lines = (DATA / "iss.tle").read_text().splitlines()
    bad = lines[2][:68] + str((int(lines[2][68]) + 1) % 10)
    with pytest.raises(OrbitError, match="tle line 2 checksum"):
        parse_tle("\n".join([lines[0], lines[1], bad]))
    with pytest.raises(OrbitError, match="expected 2 or 3"):
        parse_tle(lines[1])


@pytest.mark.parametrize(
    ("field", "value"), [("latitude_deg", 91.0), ("longitude_deg", float("nan")),
                         ("height_m", 1e6)])
def test_an_impossible_observer_is_refused_by_field(field, value) -> None:
    kwargs = {"latitude_deg": 0.0, "longitude_deg": 0.0, "height_m": 0.0, field: value}
    with pytest.raises(OrbitError, match=f"observer.{field}"):
        Observer(**kwargs)


def test_passes_are_found_every_orbit_or_so(iss_passes) -> None:
    # ISS, 15.5 revolutions a day, from 51.5 N: 4 to 7 passes above the horizon a day.
    assert 4 <= len(iss_passes) <= 8
    for p in iss_passes:
        assert p.aos_unix_s < p.culmination_unix_s < p.los_unix_s
        assert 0.0 < p.duration_s < 12 * 60  # an ISS pass lasts at most about 11 minutes
        assert 0.0 < p.max_elevation_deg <= 90.0


def test_aos_los_and_culmination_agree_with_sgp4_directly(iss, iss_passes) -> None:
    tle = DATA / "iss.tle"
    for p in iss_passes:
        assert _elevation_from_sgp4_directly(tle, LONDON, p.aos_unix_s) == pytest.approx(
            0.0, abs=0.01)
        assert _elevation_from_sgp4_directly(tle, LONDON, p.los_unix_s) == pytest.approx(
            0.0, abs=0.01)
        # 1 s either side of AOS the satellite is below, then above the horizon
        assert _elevation_from_sgp4_directly(tle, LONDON, p.aos_unix_s - 1.0) < 0.0
        assert _elevation_from_sgp4_directly(tle, LONDON, p.aos_unix_s + 1.0) > 0.0
        peak = _elevation_from_sgp4_directly(tle, LONDON, p.culmination_unix_s)
        assert peak == pytest.approx(p.max_elevation_deg, abs=0.01)
        for dt in (-5.0, 5.0):
            assert _elevation_from_sgp4_directly(tle, LONDON, p.culmination_unix_s + dt) < peak


def test_no_pass_is_missed_by_a_one_second_scan(iss, iss_passes) -> None:
    start = iss.epoch_unix_s
    t = np.arange(start, start + 86400.0, 1.0)
    above = iss.look_angles(t).elevation_deg > 0.0
    rises = int(np.count_nonzero(~above[:-1] & above[1:]))
    assert rises == len([p for p in iss_passes if p.aos_unix_s >= start])


def test_overhead_pass_is_seen_at_the_orbits_altitude(iss, iss_passes) -> None:
    high = max(iss_passes, key=lambda p: p.max_elevation_deg)
    assert high.max_elevation_deg > 85.0
    look = iss.look_angles(high.culmination_unix_s)
    # the ISS flies at about 400-430 km: straight up, the slant range is the altitude
    assert 380.0 < float(look.range_km[0]) < 450.0


def test_noaa_polar_orbit_passes_cross_north_south(iss) -> None:
    noaa = Satellite(parse_tle((DATA / "noaa19.tle").read_text()), LONDON)
    passes = predict_passes(noaa, noaa.epoch_unix_s, 86400.0)
    high = [p for p in passes if p.max_elevation_deg > 45.0]
    assert high, "a polar orbiter passes high over London at least once a day"
    for p in high:
        # a high pass of a near-polar orbit rises in the north or the south, sets in the other
        north = [az < 90.0 or az > 270.0 for az in (p.aos_azimuth_deg, p.los_azimuth_deg)]
        assert north[0] != north[1]
        assert p.duration_s < 16 * 60


def test_prediction_arguments_are_checked(iss) -> None:
    with pytest.raises(OrbitError, match="duration_s"):
        predict_passes(iss, iss.epoch_unix_s, -1.0)
    with pytest.raises(OrbitError, match="min_elevation_deg"):
        predict_passes(iss, iss.epoch_unix_s, 3600.0, min_elevation_deg=95.0)


SKYFIELD = json.loads((DATA / "skyfield_passes.json").read_text())


def _direction_error_deg(el1: float, az1: float, el2: float, az2: float) -> float:
    """Great-circle angle between two directions (an azimuth near the zenith means little)."""
    e1, e2, da = math.radians(el1), math.radians(el2), math.radians(az2 - az1)
    h = math.sin((e2 - e1) / 2) ** 2 + math.cos(e1) * math.cos(e2) * math.sin(da / 2) ** 2
    return math.degrees(2 * math.asin(math.sqrt(min(max(h, 0.0), 1.0))))


@pytest.mark.parametrize("case", SKYFIELD["cases"],
                         ids=[f"{c['tle']}@{c['observer'][0]},{c['observer'][1]}"
                              for c in SKYFIELD["cases"]])
def test_every_pass_agrees_with_skyfield_within_0_1_s_and_0_02_deg(case) -> None:
    # tests/data/skyfield_passes.json was computed once by tests/data/make_skyfield_passes.py
    # with skyfield (an independent propagator and frame chain), near-zenith passes included
    sat = Satellite(parse_tle((DATA / case["tle"]).read_text()), Observer(*case["observer"]))
    passes = predict_passes(sat, sat.epoch_unix_s, case["hours"] * 3600.0)
    expected = [r for r in case["passes"] if r["aos_unix_s"] >= sat.epoch_unix_s]
    ours = [p for p in passes if p.aos_unix_s >= sat.epoch_unix_s]
    assert len(ours) == len(expected)
    for p, ref in zip(ours, expected, strict=True):
        for name in ("aos_unix_s", "culmination_unix_s", "los_unix_s"):
            assert getattr(p, name) == pytest.approx(ref[name], abs=0.1), name
        assert p.max_elevation_deg == pytest.approx(ref["max_elevation_deg"], abs=0.02)
        assert _direction_error_deg(p.max_elevation_deg, p.culmination_azimuth_deg,
                                    ref["max_elevation_deg"],
                                    ref["culmination_azimuth_deg"]) <= 0.02
        for name in ("aos_azimuth_deg", "los_azimuth_deg"):  # on the horizon: azimuth is all
            assert abs((getattr(p, name) - ref[name] + 180.0) % 360.0 - 180.0) <= 0.02, name
    assert any(r["max_elevation_deg"] > 89.5 for c in SKYFIELD["cases"] for r in c["passes"])


@pytest.mark.parametrize("n", [1, PROPAGATION_CHUNK - 1, PROPAGATION_CHUNK,
                               PROPAGATION_CHUNK + 1, 3 * PROPAGATION_CHUNK + 7])
def test_positions_propagated_in_chunks_are_sgp4s_own(iss, n):
    """teme_km calls sgp4 PROPAGATION_CHUNK times at a time (so a prediction in a thread
    hands the GIL back); the positions are bit for bit those of one call over all times."""
    tle = parse_tle((DATA / "iss.tle").read_text())
    t = iss.epoch_unix_s + 37.0 * np.arange(n)
    days = t / 86400.0
    jd = np.floor(days) + 2440587.5
    err, r, _v = Satrec.twoline2rv(tle.line1, tle.line2).sgp4_array(jd, days - np.floor(days))
    assert not err.any()
    assert np.array_equal(iss.teme_km(t), r)


def test_a_pickled_satellite_is_rebuilt_with_the_same_look_angles(iss):
    """Sent to the pass predictor's process as its element set and observer."""
    copy = pickle.loads(pickle.dumps(iss))
    assert copy.tle == iss.tle and copy.observer == iss.observer
    t = iss.epoch_unix_s + np.arange(0.0, 7200.0, 60.0)
    a, b = iss.look_angles(t), copy.look_angles(t)
    np.testing.assert_array_equal(a.azimuth_deg, b.azimuth_deg)
    np.testing.assert_array_equal(a.elevation_deg, b.elevation_deg)
