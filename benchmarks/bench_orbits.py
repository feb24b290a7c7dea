"""Pass prediction and track planning for the shipped ISS TLE, against a naive baseline: one
scalar sgp4 call per second of the day, rising edges found by sign change."""

from __future__ import annotations

from pathlib import Path

from benchmarks.timing import best_of, row
from pedestal_core.orbits import Observer, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import TrackLimits, plan_track

TLE = Path(__file__).resolve().parent.parent / "tests" / "data" / "iss.tle"


def run() -> None:
    sat = Satellite(parse_tle(TLE.read_text()), Observer(51.5074, -0.1278, 35.0))
    start = sat.epoch_unix_s

    naive_span_s = 7200  # two hours, scaled to a day (the full day takes ~20 s)

    def naive_day() -> int:
        rises, above = 0, False
        for k in range(0, naive_span_s, 1):
            now = sat.elevation_deg(start + k) > 0.0
            rises += now and not above
            above = now
        return rises

    t_naive = best_of(naive_day, repeat=1) * 86400 / naive_span_s
    t_pred = best_of(lambda: predict_passes(sat, start, 86400.0), repeat=3)
    row("naive 1 s scalar scan, per day (baseline)", t_naive * 1e3, "ms")
    row("predict_passes, one day (30 s scan + Brent)", t_pred * 1e3, "ms", t_naive * 1e3)
    top = max(predict_passes(sat, start, 86400.0), key=lambda p: p.max_elevation_deg)
    t_plan = best_of(lambda: plan_track(sat, top, TrackLimits(32.8)), repeat=3)
    row(f"plan_track, {top.max_elevation_deg:.1f} deg keyhole pass, 0.2 s steps", t_plan * 1e3,
        "ms")
