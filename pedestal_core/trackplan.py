"""A pointing plan for one satellite pass that the pedestal's sliders can actually follow.

Input: the look angles of a pass (:mod:`pedestal_core.orbits`). Output: time-stamped pitch and
azimuth commands that

* lead the target by the loop latency ``lead_s`` (the command for satellite time ``s`` is
  issued at ``s - lead_s``, so the dish, which lags its command by about that much, is on the
  target at ``s``);
* put the pass into the azimuth envelope with one multiple of 360 deg when the pass fits
  (azimuth wrap); when it does not (a pass crossing the envelope's edge, e.g. due south for
  -180..180), the pedestal must unwind 360 deg during the pass, which the plan says;
* never ask a slider for more than ``rate_fraction`` of its speed capacity. Through the
  Jacobian (paper Eq. 14) the slider rates are ``k pitch' +- azimuth'`` with ``k = dtheta/dphi``
  (Eq. 12), so the bound is ``k |pitch'| + |azimuth'| <= v``. Near the zenith (the keyhole of
  an az-el mount) the azimuth rate of the target grows like 1 / cos(elevation) and exceeds any
  bound; there the plan uses the best approximation a rate-limited axis can follow: with
  ``B(t) = integral of the available rate``, the largest B-Lipschitz function below the target
  (U) and the smallest above it (L) are found by two linear sweeps, and their mean (U + L) / 2
  has the smallest possible worst-case error (the classic McShane-Whitney construction). It
  starts the azimuth slew before culmination and ends it after, symmetric about the worst
  point. A moving average (``smoothing_s``) then rounds the corners of the slews (an average
  of rate-bounded functions is rate-bounded, so the bound still holds), and is applied only
  where the plan departs from the target, so ordinary tracking keeps its accuracy.

Every interval where the planned pointing (great-circle angle between command and target)
departs from the target by more than ``error_tolerance_deg`` is listed with its start,
duration, worst error and cause (``zenith keyhole``, ``azimuth wrap`` or ``slider rate``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError
from pedestal_core.kinematics import dtheta_dpitch, inverse, slider_rates
from pedestal_core.orbits import OrbitError, Pass, Satellite

DEFAULT_LEAD_S = 0.0
"""How far the command leads the target: none by default. The encoders follow the command
within 0.01 s, so a lead shows in every reported pose (the state, rotctld's ``p``) as an error
of lead x rate ahead of the satellite. What a lead would cancel is the dish's lag behind the
encoders, the tooth gap they cannot see (plant backlash 0.2 deg on the rail). Measured on the
simulated plant (pedestal_core.tracksim, dish = true slider positions, ISS over London): with
no lead the dish trails the satellite by 0.10 deg RMS on a 10 deg and a 24 deg pass, which is
a time lag of 0.45 s and 0.30 s fitted; a 0.5 s lead brings that to 0.037 and 0.082 deg RMS
but puts every reported pose 0.1-0.5 deg ahead. A lab that measures its pedestal's lag (a
Sun drift scan) may set ``track_lead_s``; the reported pose then leads the dish by it."""
KEYHOLE_ELEVATION_DEG = 75.0
"""A departure that happens above this elevation is blamed on the zenith keyhole."""


@dataclass(frozen=True, slots=True)
class TrackLimits:
    """What the plan may ask of the drive.

    | field                  | default | why                                                  |
    |------------------------|---------|------------------------------------------------------|
    | max_slider_rate_deg_s  | (given) | the slider's rail speed at rated motor speed          |
    |                        |         | (``pedestal_core.plant.slider_speed_capacity_deg_s``) |
    | rate_fraction          | 0.8     | the plan uses 80 %; the other 20 % is the closed      |
    |                        |         | loop's authority to remove errors (friction, load)    |
    | smoothing_s            | 1.0     | corner rounding of slews: slider acceleration at most |
    |                        |         | 2 v / smoothing_s                                     |
    | error_tolerance_deg    | 0.05    | departures below this are not reported; it is under   |
    |                        |         | a tenth of the tracking error the paper measures      |
    """

    max_slider_rate_deg_s: float
    rate_fraction: float = 0.8
    smoothing_s: float = 1.0
    error_tolerance_deg: float = 0.05

    def __post_init__(self) -> None:
        checks = (("max_slider_rate_deg_s", 0.0, 1000.0), ("rate_fraction", 0.0, 1.0),
                  ("smoothing_s", 0.0, 30.0), ("error_tolerance_deg", 0.0, 10.0))
        for name, low, high in checks:
            value = getattr(self, name)
            if not (math.isfinite(value) and low < value <= high) and not (
                name == "smoothing_s" and value == 0.0
            ):
                raise OrbitError(f"track limits: {name} = {value!r} is outside ({low}, {high}]")

    @property
    def plan_rate_deg_s(self) -> float:
        return self.max_slider_rate_deg_s * self.rate_fraction


@dataclass(frozen=True, slots=True)
class Deviation:
    """An interval in which the plan cannot point exactly at the target (satellite time)."""

    start_unix_s: float
    end_unix_s: float
    duration_s: float
    max_error_deg: float
    cause: str


@dataclass(frozen=True, slots=True)
class TrackPlan:
    """Samples on satellite time ``t_unix_s``; the command for sample k is issued at
    ``t_unix_s[k] - lead_s``. Target and command are in the pedestal's frame (azimuth inside
    the envelope, continuous)."""

    pass_: Pass
    lead_s: float
    t_unix_s: NDArray[np.float64]
    target_pitch_deg: NDArray[np.float64]
    target_azimuth_deg: NDArray[np.float64]
    command_pitch_deg: NDArray[np.float64]
    command_azimuth_deg: NDArray[np.float64]
    planned_error_deg: NDArray[np.float64]
    azimuth_wrap_deg: float
    max_slider_rate_deg_s: float
    slider_rate_limit_deg_s: float
    deviations: tuple[Deviation, ...]
    preposition_s: float | None

    @property
    def command_unix_s(self) -> NDArray[np.float64]:
        return self.t_unix_s - self.lead_s

    @property
    def followable(self) -> bool:
        return not self.deviations

    @property
    def start_pose_deg(self) -> tuple[float, float]:
        """(pitch, azimuth) to pre-position at before AOS."""
        return float(self.command_pitch_deg[0]), float(self.command_azimuth_deg[0])

    def summary(self) -> dict[str, Any]:
        return {
            "pass": asdict(self.pass_),
            "lead_s": self.lead_s,
            "samples": int(self.t_unix_s.size),
            "start_pose_deg": {"pitch_deg": self.start_pose_deg[0],
                               "azimuth_deg": self.start_pose_deg[1]},
            "preposition_s": self.preposition_s,
            "azimuth_wrap_deg": self.azimuth_wrap_deg,
            "max_slider_rate_deg_s": self.max_slider_rate_deg_s,
            "slider_rate_limit_deg_s": self.slider_rate_limit_deg_s,
            "followable": self.followable,
            "max_planned_error_deg": float(self.planned_error_deg.max()),
            "deviations": [asdict(d) for d in self.deviations],
        }


def angular_separation_deg(
    pitch1_deg: NDArray[np.float64], az1_deg: NDArray[np.float64],
    pitch2_deg: NDArray[np.float64], az2_deg: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Great-circle angle between two pointing directions (haversine form, exact near 0)."""
    e1, e2 = np.radians(pitch1_deg), np.radians(pitch2_deg)
    da = np.radians(np.asarray(az2_deg) - np.asarray(az1_deg))
    h = np.sin((e2 - e1) / 2.0) ** 2 + np.cos(e1) * np.cos(e2) * np.sin(da / 2.0) ** 2
    return np.degrees(2.0 * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0))))


def _envelope_fit(
    target_az_deg: NDArray[np.float64], low: float, high: float, near_deg: float | None
) -> tuple[NDArray[np.float64], float]:
    """The pass's azimuths in the envelope: one multiple of 360 if that fits, else wrapped
    sample by sample into [low, low + 360) (the jump is the unwind the plan must make)."""
    unwrapped = np.unwrap(target_az_deg, period=360.0)
    lo_n = math.ceil((low - unwrapped.min()) / 360.0 - 1e-12)
    hi_n = math.floor((high - unwrapped.max()) / 360.0 + 1e-12)
    if lo_n <= hi_n:
        choices = range(lo_n, hi_n + 1)
        ref = near_deg if near_deg is not None else 0.5 * (low + high)
        n = min(choices, key=lambda m: abs(unwrapped[0] + 360.0 * m - ref))
        return unwrapped + 360.0 * n, 360.0 * n
    wrapped = (unwrapped - low) % 360.0 + low
    return np.minimum(wrapped, high), float("nan")


def _lipschitz_mean(
    f: NDArray[np.float64], budget: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(U + L) / 2: the best uniform approximation of samples ``f`` by a function whose
    change between samples i-1 and i is at most ``budget[i]`` (budget[0] unused)."""
    n = f.size
    upper_minorant = f.copy()
    lower_majorant = f.copy()
    for i in range(1, n):
        upper_minorant[i] = min(upper_minorant[i], upper_minorant[i - 1] + budget[i])
        lower_majorant[i] = max(lower_majorant[i], lower_majorant[i - 1] - budget[i])
    for i in range(n - 2, -1, -1):
        upper_minorant[i] = min(upper_minorant[i], upper_minorant[i + 1] + budget[i + 1])
        lower_majorant[i] = max(lower_majorant[i], lower_majorant[i + 1] - budget[i + 1])
    return 0.5 * (upper_minorant + lower_majorant)


def _smooth_where_departing(
    target: NDArray[np.float64], plan: NDArray[np.float64], window: int
) -> NDArray[np.float64]:
    """Moving average of ``plan`` over ``window`` samples where it departs from ``target``
    (and ``window`` samples around), the plan itself elsewhere."""
    if window < 2:
        return plan
    departing = np.abs(plan - target) > 1e-9
    if not departing.any():
        return plan
    kernel = np.ones(window) / window
    padded = np.pad(plan, (window, window), mode="edge")
    averaged = np.convolve(padded, kernel, mode="same")[window:-window]
    near = np.convolve(departing.astype(float), np.ones(2 * window + 1), mode="same") > 0
    return np.where(near, averaged, plan)


def _unwind_ramps(az: NDArray[np.float64], step_budget_deg: float) -> NDArray[np.float64]:
    """Replace each 360 deg jump of a wrapped pass by a straight unwind at the full rate,
    centred on the jump (the fastest way back into the envelope; a minimax fit would take
    twice as long)."""
    out = az.copy()
    for j in (np.flatnonzero(np.abs(np.diff(az)) > 180.0) + 1).tolist():
        half = int(math.ceil(abs(az[j] - az[j - 1]) / step_budget_deg / 2.0)) + 1
        a, b = max(j - half, 0), min(j + half, az.size - 1)
        out[a:b + 1] = np.linspace(az[a], az[b], b - a + 1)
    return out


def _intervals(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def plan_track(
    satellite: Satellite,
    pass_: Pass,
    limits: TrackLimits,
    *,
    geometry: Geometry = TABLE_IV,
    lead_s: float = DEFAULT_LEAD_S,
    step_s: float = 0.2,
    start_pose_deg: tuple[float, float] | None = None,
) -> TrackPlan:
    """Plan the pointing for ``pass_`` (see the module docstring).

    ``start_pose_deg`` (pitch, azimuth) is where the pedestal is now: it picks the azimuth
    wrap nearest to it and gives ``preposition_s``, the time the slew to the start pose takes
    at the planning rate."""
    if not (math.isfinite(lead_s) and 0.0 <= lead_s <= 5.0):
        raise OrbitError(f"lead_s = {lead_s!r} is outside [0, 5] s")
    if not (math.isfinite(step_s) and 0.01 <= step_s <= 5.0):
        raise OrbitError(f"step_s = {step_s!r} is outside [0.01, 5] s")
    env = geometry.envelope
    t = np.arange(pass_.aos_unix_s, pass_.los_unix_s + 0.5 * step_s, step_s)
    look = satellite.look_angles(t)
    target_pitch = np.clip(look.elevation_deg, env.pitch_min_deg, env.pitch_max_deg)
    near = start_pose_deg[1] if start_pose_deg is not None else None
    target_az, wrap = _envelope_fit(look.azimuth_deg, env.azimuth_min_deg, env.azimuth_max_deg,
                                    near)

    # 1 % below the planning rate: room for the corner rounding and the varying k.
    v = 0.99 * limits.plan_rate_deg_s
    k_max = float(np.max(dtheta_dpitch(np.radians(target_pitch), geometry)))
    # A quarter of the rate budget is the pitch axis's (LEO elevation rates stay near 1 deg/s,
    # far below it); the azimuth gets what pitch leaves, sample by sample.
    pitch_budget = np.full(t.size, 0.25 * v / k_max * step_s)
    command_pitch = _lipschitz_mean(target_pitch, pitch_budget)
    k = dtheta_dpitch(np.radians(command_pitch), geometry)
    pitch_rate = np.abs(np.diff(command_pitch, prepend=command_pitch[0])) / step_s
    az_budget = np.maximum(v - k * pitch_rate, 0.0) * step_s
    command_az = _lipschitz_mean(_unwind_ramps(target_az, v * step_s), az_budget)

    window = int(round(limits.smoothing_s / step_s))
    command_pitch = _smooth_where_departing(target_pitch, command_pitch, window)
    command_az = _smooth_where_departing(target_az, command_az, window)
    command_pitch = np.clip(command_pitch, env.pitch_min_deg, env.pitch_max_deg)
    command_az = np.clip(command_az, env.azimuth_min_deg, env.azimuth_max_deg)

    r1, r2 = slider_rates(np.radians(command_pitch), np.gradient(command_pitch, step_s),
                          np.gradient(command_az, step_s), geometry)
    max_rate = float(np.max(np.maximum(np.abs(r1), np.abs(r2))))

    error = angular_separation_deg(command_pitch, command_az, look.elevation_deg,
                                   look.azimuth_deg)
    deviations = []
    jumps = np.abs(np.diff(target_az)) > 180.0
    for i, j in _intervals(error > limits.error_tolerance_deg):
        if jumps[max(i - 1, 0):j + 1].any():
            cause = "azimuth wrap"
        elif look.elevation_deg[i:j + 1].max() >= KEYHOLE_ELEVATION_DEG:
            cause = "zenith keyhole"
        else:
            cause = "slider rate"
        deviations.append(Deviation(float(t[i]), float(t[j]), float(t[j] - t[i]),
                                    float(error[i:j + 1].max()), cause))

    preposition_s = None
    if start_pose_deg is not None:
        start_pitch_rad, start_az_rad = np.radians(start_pose_deg)
        a1, a2 = inverse(start_pitch_rad, start_az_rad, geometry)
        b1, b2 = inverse(np.radians(command_pitch[0]), np.radians(command_az[0]), geometry)
        preposition_s = math.degrees(max(abs(float(b1 - a1)), abs(float(b2 - a2)))) / v
    return TrackPlan(
        pass_=pass_, lead_s=lead_s, t_unix_s=t, target_pitch_deg=target_pitch,
        target_azimuth_deg=target_az, command_pitch_deg=command_pitch,
        command_azimuth_deg=command_az, planned_error_deg=error, azimuth_wrap_deg=wrap,
        max_slider_rate_deg_s=max_rate, slider_rate_limit_deg_s=limits.plan_rate_deg_s,
        deviations=tuple(deviations), preposition_s=preposition_s,
    )


@dataclass(frozen=True, slots=True)
class PassUnwind:
    """One pass under one envelope: how long the plan is off target to unwind (0: none)."""

    aos_unix_s: float
    max_elevation_deg: float
    unwind_s: float
    max_unwind_error_deg: float


@dataclass(frozen=True, slots=True)
class EnvelopeCost:
    """What an azimuth envelope costs over a list of passes: the passes that cross its edge
    need a 360 deg unwind, off target for ``unwind_s`` each (the plan's ``azimuth wrap``
    departures)."""

    azimuth_min_deg: float
    azimuth_max_deg: float
    passes: tuple[PassUnwind, ...]

    @property
    def passes_with_unwind(self) -> int:
        return sum(1 for p in self.passes if p.unwind_s > 0.0)

    @property
    def unwind_s(self) -> float:
        return float(sum(p.unwind_s for p in self.passes))

    def summary(self) -> dict[str, Any]:
        return {"azimuth_min_deg": self.azimuth_min_deg, "azimuth_max_deg": self.azimuth_max_deg,
                "passes": len(self.passes), "passes_with_unwind": self.passes_with_unwind,
                "unwind_s": self.unwind_s, "per_pass": [asdict(p) for p in self.passes]}


def envelope_cost(
    satellite: Satellite,
    passes: list[Pass],
    limits: TrackLimits,
    *,
    geometry: Geometry = TABLE_IV,
    azimuth_range_deg: tuple[float, float] | None = None,
) -> EnvelopeCost:
    """Plan every pass under the geometry's envelope, or with its azimuth range replaced by
    ``azimuth_range_deg`` (min, max), each pass on its own (the wrap nearest the envelope's
    middle), and add up the unwinds (:func:`plan_track`'s ``azimuth wrap`` departures)."""
    if azimuth_range_deg is not None:
        low, high = azimuth_range_deg
        try:
            envelope = replace(geometry.envelope, azimuth_min_deg=low, azimuth_max_deg=high)
        except GeometryError as exc:
            raise OrbitError(f"azimuth_range_deg: {exc}") from exc
        geometry = replace(geometry, envelope=envelope)
    rows = []
    for p in passes:
        plan = plan_track(satellite, p, limits, geometry=geometry, lead_s=0.0, step_s=0.5)
        wraps = [d for d in plan.deviations if d.cause == "azimuth wrap"]
        rows.append(PassUnwind(p.aos_unix_s, p.max_elevation_deg,
                               float(sum(d.duration_s for d in wraps)),
                               max((d.max_error_deg for d in wraps), default=0.0)))
    env = geometry.envelope
    return EnvelopeCost(env.azimuth_min_deg, env.azimuth_max_deg, tuple(rows))
