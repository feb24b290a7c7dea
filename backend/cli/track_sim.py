"""``pedestal simulate --track FILE.tle --observer LAT,LON,H --pass N [--json]``: a satellite
pass tracked offline in the closed-loop simulator, so a pass can be checked before it happens.

The passes are predicted from the TLE's epoch onwards (or from ``--from UNIX_S``) over
``--hours`` (24); ``--pass N`` picks the N-th (0 = the first). The element set's epoch and
age at the pass are printed; past the age limit for ``--beamwidth``
(pedestal_core/element_age.py) a warning, far past it a refusal unless ``--accept-stale``.
Prints the pass, the plan's departures (keyhole, wrap) and the pointing error (max, RMS)
over AOS..LOS. The ``simulate`` command (backend/cli/simulate_cmd.py) adds these options and
calls :func:`run_track`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from backend.cli import CliError
from pedestal_core.control import OuterLoopConfig
from pedestal_core.element_age import DEFAULT_BEAMWIDTH_DEG, ElementAge, ElementAgeLimits
from pedestal_core.geometry import Geometry
from pedestal_core.orbits import Observer, OrbitError, Satellite, parse_tle, predict_passes
from pedestal_core.plant import DEFAULT_PLANT, PlantParams, slider_speed_capacity_deg_s
from pedestal_core.trackplan import DEFAULT_LEAD_S, TrackLimits, envelope_cost
from pedestal_core.tracksim import simulate_pass
from pedestal_core.trajectory import TrajectoryError


def add_track_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--track", metavar="FILE.tle", help="track a satellite pass (2 or 3 lines)")
    p.add_argument("--observer", metavar="LAT,LON,H", help="with --track: degrees, degrees, m")
    p.add_argument("--pass", dest="pass_index", type=int, default=0, metavar="N",
                   help="with --track: which predicted pass (0 = first)")
    p.add_argument("--hours", type=float, default=24.0, metavar="H",
                   help="with --track: predict passes this far ahead (24)")
    p.add_argument("--from", dest="from_unix_s", type=float, metavar="UNIX_S",
                   help="with --track: predict from this POSIX time (default: the TLE epoch)")
    p.add_argument("--lead", type=float, default=DEFAULT_LEAD_S, metavar="S",
                   help=f"with --track: command lead over the target ({DEFAULT_LEAD_S} s)")
    p.add_argument("--beamwidth", type=float, default=DEFAULT_BEAMWIDTH_DEG, metavar="DEG",
                   help="with --track: the antenna's half-power beamwidth, which sets how old "
                        f"the element set may be ({DEFAULT_BEAMWIDTH_DEG:g} deg)")
    p.add_argument("--accept-stale", action="store_true",
                   help="with --track: use an element set past its age limit")
    p.add_argument("--compare-envelope", metavar="MIN,MAX",
                   help="with --track: also cost the passes' azimuth unwinds under this "
                        "azimuth range (e.g. -270,270)")


def parse_azimuth_range(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        low, high = (float(x) for x in text.replace(" ", "").split(","))
    except ValueError as exc:
        raise CliError(f"argument --compare-envelope: {text!r} is not MIN,MAX degrees") from exc
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise CliError(f"argument --compare-envelope: {text!r} needs finite MIN < MAX")
    return low, high


def parse_observer(text: str | None) -> Observer:
    if not text:
        raise CliError("argument --observer: required with --track (LAT,LON,H)")
    parts = text.replace(" ", "").split(",")
    if len(parts) not in (2, 3):
        raise CliError(f"argument --observer: {text!r} is not LAT,LON[,H]")
    try:
        values = [float(x) for x in parts]
    except ValueError as exc:
        raise CliError(f"argument --observer: {text!r} is not LAT,LON[,H] numbers") from exc
    try:
        return Observer(*values)
    except OrbitError as exc:
        raise CliError(f"argument --observer: {exc}") from exc


def run_track(
    args: argparse.Namespace,
    controller: OuterLoopConfig,
    plant: PlantParams | None,
    geometry: Geometry,
) -> int:
    observer = parse_observer(args.observer)
    try:
        text = Path(args.track).read_text(encoding="utf-8")
    except OSError as exc:
        raise CliError(f"argument --track: cannot read {args.track}: {exc.strerror}") from exc
    try:
        satellite = Satellite(parse_tle(text), observer)
        start = args.from_unix_s if args.from_unix_s is not None else satellite.epoch_unix_s
        if not math.isfinite(start):
            raise CliError(f"argument --from: {start} is not a finite number")
        passes = predict_passes(satellite, start, args.hours * 3600.0)
    except OrbitError as exc:
        raise CliError(f"argument --track: {exc}") from exc
    if not 0 <= args.pass_index < len(passes):
        raise CliError(f"argument --pass: {args.pass_index} is outside [0, {len(passes) - 1}] "
                       f"({len(passes)} passes in {args.hours:g} h)")
    try:
        limits = ElementAgeLimits.for_beamwidth(args.beamwidth)
    except ValueError as exc:
        raise CliError(f"argument --beamwidth: {exc}") from exc
    chosen = passes[args.pass_index]
    age = ElementAge(satellite.epoch_unix_s, chosen.aos_unix_s, limits)
    if age.status == "too_stale" and not args.accept_stale:
        raise CliError(f"argument --track: {age.message('--accept-stale')}")
    if age.status == "stale":
        sys.stderr.write(f"warning: {age.message()}\n")
    capacity = slider_speed_capacity_deg_s(plant or DEFAULT_PLANT, geometry)
    compare = parse_azimuth_range(args.compare_envelope)
    try:
        result = simulate_pass(satellite, chosen, TrackLimits(capacity),
                               controller, geometry=geometry, plant=plant, lead_s=args.lead,
                               seed=args.seed, controller_rate_hz=args.controller_rate)
        costs = [envelope_cost(satellite, passes, TrackLimits(capacity), geometry=geometry)]
        if compare is not None:
            costs.append(envelope_cost(satellite, passes, TrackLimits(capacity),
                                       geometry=geometry, azimuth_range_deg=compare))
    except (OrbitError, TrajectoryError) as exc:
        raise CliError(f"argument --pass: {exc}") from exc
    summary = {"satellite": satellite.tle.name, "observer": [observer.latitude_deg,
               observer.longitude_deg, observer.height_m], "controller": controller.mode,
               "element_set": age.public(), **result.summary(),
               "envelope_cost": {"hours": args.hours, "configured": costs[0].summary(),
                                 "compared": costs[1].summary() if compare else None}}
    if args.json:
        print(json.dumps(summary))
        return 0
    p, err = summary["pass"], summary["pointing_error_deg"]
    out = sys.stdout
    out.write(f"{satellite.tle.name}: pass {args.pass_index}, max elevation "
              f"{p['max_elevation_deg']:.1f} deg, {p['los_unix_s'] - p['aos_unix_s']:.0f} s\n")
    out.write(f"  element set epoch {summary['element_set']['epoch_utc']}, "
              f"{age.age_days:.1f} days old at AOS ({age.status})\n")
    for d in summary["plan"]["deviations"]:
        out.write(f"  planned departure ({d['cause']}): {d['duration_s']:.1f} s, up to "
                  f"{d['max_error_deg']:.2f} deg\n")
    out.write(f"  pointing error: max {err['max']:.3f} deg, RMS {err['rms']:.3f} deg\n")
    if err["rms_outside_planned_departures"] is not None:
        out.write(f"  outside the departures: max {err['max_outside_planned_departures']:.3f} "
                  f"deg, RMS {err['rms_outside_planned_departures']:.3f} deg\n")
    if summary["dish_lag_s"] is not None:
        out.write(f"  dish behind the satellite (fitted, outside departures): "
                  f"{summary['dish_lag_s']:.2f} s with a {args.lead:g} s lead\n")
    for cost, label in zip(costs, ("configured", "compared"), strict=False):
        out.write(f"  azimuth {cost.azimuth_min_deg:g}..{cost.azimuth_max_deg:g} ({label}): "
                  f"{cost.passes_with_unwind} of {len(cost.passes)} passes in {args.hours:g} h "
                  f"need a 360 deg unwind, {cost.unwind_s:.1f} s off target\n")
    return 0
