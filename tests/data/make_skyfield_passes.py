"""One-off tool (not run by the tests): the pass listing of tests/data's TLEs computed with an
independent propagator, skyfield, stored as tests/data/skyfield_passes.json.

tests/core/test_orbits.py compares ``pedestal_core.orbits.predict_passes`` against the stored
file, never against our own code. Run it again only when a TLE or an observer changes:

    .venv/bin/pip install skyfield==1.55        # dev-only, not a dependency of the product
    .venv/bin/python tests/data/make_skyfield_passes.py

skyfield finds the events to half a second (``EarthSatellite.find_events``); each is then
refined on skyfield's own altitude: rise and set by Brent's method to 0.1 ms, the culmination
by bounded minimisation on the offset from skyfield's estimate to 1 ms. skyfield's built-in
timescale (leap seconds, Delta T, UT1) is used: no file is downloaded.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

from scipy.optimize import brentq, minimize_scalar
from skyfield.api import EarthSatellite, load, wgs84

DATA = Path(__file__).resolve().parent
LONDON = (51.5074, -0.1278, 35.0)
HOURS = 24.0


def _passes(tle_file: str, observer: tuple[float, float, float], ts) -> list[dict]:
    name, line1, line2 = (DATA / tle_file).read_text().strip().splitlines()
    sat = EarthSatellite(line1, line2, name, ts)
    site = wgs84.latlon(*observer[:2], elevation_m=observer[2])
    topo = sat - site

    def at(unix_s: float):
        return ts.from_datetime(dt.datetime.fromtimestamp(unix_s, dt.UTC))

    def altitude(unix_s: float) -> float:
        return float(topo.at(at(unix_s)).altaz()[0].degrees)

    def azimuth(unix_s: float) -> float:
        return float(topo.at(at(unix_s)).altaz()[1].degrees)

    epoch_unix_s = sat.epoch.utc_datetime().timestamp()
    t0, t1 = at(epoch_unix_s), at(epoch_unix_s + HOURS * 3600.0)
    times, events = sat.find_events(site, t0, t1, altitude_degrees=0.0)
    rows: list[dict] = []
    current: dict = {}
    for t, event in zip(times, events, strict=True):
        guess = t.utc_datetime().timestamp()
        if event == 0:
            current = {"aos_unix_s": brentq(altitude, guess - 2.0, guess + 2.0, xtol=1e-4)}
        elif event == 1 and current:
            best = minimize_scalar(lambda dt, g=guess: -altitude(g + dt), bounds=(-2.0, 2.0),
                                   method="bounded", options={"xatol": 1e-3})
            current["culmination_unix_s"] = guess + float(best.x)
        elif event == 2 and "culmination_unix_s" in current:
            current["los_unix_s"] = brentq(altitude, guess - 2.0, guess + 2.0, xtol=1e-4)
            c = current["culmination_unix_s"]
            current |= {
                "max_elevation_deg": altitude(c),
                "aos_azimuth_deg": azimuth(current["aos_unix_s"]),
                "culmination_azimuth_deg": azimuth(c),
                "los_azimuth_deg": azimuth(current["los_unix_s"]),
            }
            rows.append(current)
            current = {}
    return rows


def _zenith_observer(tle_file: str, ts, hours_after_epoch: float) -> tuple[float, float, float]:
    """A site right under the satellite at some moment: a pass within a tenth of a degree of
    the zenith, the hardest case for the culmination."""
    name, line1, line2 = (DATA / tle_file).read_text().strip().splitlines()
    sat = EarthSatellite(line1, line2, name, ts)
    t = ts.from_datetime(sat.epoch.utc_datetime() + dt.timedelta(hours=hours_after_epoch))
    point = wgs84.subpoint_of(sat.at(t))
    return (round(float(point.latitude.degrees), 2), round(float(point.longitude.degrees), 2), 0.0)


def main() -> None:
    ts = load.timescale(builtin=True)
    cases = []
    for tle, observer in (("iss.tle", LONDON), ("noaa19.tle", LONDON),
                          ("iss.tle", _zenith_observer("iss.tle", ts, 5.0))):
        cases.append({"tle": tle, "observer": list(observer), "hours": HOURS,
                      "passes": _passes(tle, observer, ts)})
    out = {"generator": "tests/data/make_skyfield_passes.py", "skyfield": "1.55",
           "cases": cases}
    (DATA / "skyfield_passes.json").write_text(json.dumps(out, indent=1) + "\n")
    for case in cases:
        print(case["tle"], case["observer"], len(case["passes"]), "passes, max el",
              [round(p["max_elevation_deg"], 2) for p in case["passes"]])


if __name__ == "__main__":
    main()
