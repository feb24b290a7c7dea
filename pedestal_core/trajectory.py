"""Desired attitude trajectories and their feasibility check (paper Eqs. 22 and 25).

Every trajectory answers ``sample(t_s) -> (pitch_deg, azimuth_deg, pitch_rate_deg_s,
azimuth_rate_deg_s)`` for a scalar or an array of times, knows its ``duration_s`` and can be
checked before it runs (:meth:`Trajectory.check`): against the envelope and against the
slider speed the motors can deliver, through the Jacobian of Eq. 14
(``theta1' = dtheta/dpitch pitch' + azimuth'``, ``theta2' = -dtheta/dpitch pitch' + azimuth'``).
A violation raises :class:`TrajectoryError` naming the time, the axis, the value and the limit.

Kinds (build any of them from a plain mapping with :func:`trajectory_from_spec`):

* ``paper-sim``, Eq. 22: ``pitch = 45 cos(0.06 t) + 45``, ``azimuth = 150 sin(0.03 t)``.
* ``paper-exp``, Eq. 25: ``pitch = 22.5 cos(0.6 t) + 67.5``,
  ``azimuth = 45 sin(0.3 t - 45 deg) + 45`` (the "-45" is a phase in degrees).
* ``sine``: ``offset + amplitude * sin|cos(omega t + phase)`` per axis.
* ``point-to-point``: a straight move in (pitch, azimuth) with rate and acceleration limits per
  axis; acceleration ramps as sin^2, so it has no step (finite jerk) and starts and ends at 0.
* ``waypoints``: (t, pitch, azimuth) rows joined by a clamped cubic spline (continuous
  acceleration, at rest at both ends); :func:`waypoints_from_csv` reads them from CSV.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pedestal_core.geometry import TABLE_IV, Geometry
from pedestal_core.kinematics import KinematicsError, dtheta_dpitch
from pedestal_core.plant import DEFAULT_PLANT, slider_speed_capacity_deg_s

Samples = tuple[Any, Any, Any, Any]
"""(pitch_deg, azimuth_deg, pitch_rate_deg_s, azimuth_rate_deg_s), floats or arrays."""

_DEG = math.pi / 180.0
CHECK_STEP_S = 0.01
"""The check samples every trajectory at least this often, over its whole duration."""
_CHECK_CHUNK = 200_000
MAX_DURATION_S = 2 * 3600.0
"""Longest trajectory taken (2 h; a satellite pass lasts minutes, Eq. 22's period is 210 s):
its check samples 720,000 times at :data:`CHECK_STEP_S` (about 0.1 s), in a worker thread."""
MAX_OMEGA_RAD_S = 10.0
"""Fastest sinusoid (period 0.63 s, 63 check samples per period)."""
MAX_WAYPOINTS = 100_000
SEGMENT_SAMPLES = 16
"""A waypoint segment is sampled at this many points at least, however short it is."""
MIN_RATE_DEG_S = 0.01
"""Slowest rate (and acceleration) a point-to-point move may be given: 360 deg in 10 h."""
MAX_RATE_DEG_S = 100.0
MAX_ACCEL_DEG_S2 = 1000.0
_MIN_MOVE_DEG = 1e-9
"""A point-to-point move shorter than this (far below one encoder count) is no move."""


class TrajectoryError(ValueError):
    """A trajectory that must not run; ``time_s``, ``axis``, ``value`` and ``limit`` say why.

    For a malformed specification ``time_s`` is ``None`` and ``axis`` names the field.
    """

    def __init__(
        self,
        axis: str,
        value: float | str,
        limit: str,
        *,
        time_s: float | None = None,
    ) -> None:
        self.time_s = time_s
        self.axis = axis
        self.value = value
        self.limit = limit
        shown = f"{value:.6g}" if isinstance(value, float) else repr(value)
        where = f"at t = {time_s:.3f} s: " if time_s is not None else ""
        super().__init__(f"{where}{axis} = {shown} is {limit}")


@dataclass(frozen=True, slots=True)
class TrajectoryLimits:
    """What the check enforces besides the geometry's envelope.

    ``slider_speed_max_deg_s``: speed one slider may be asked for on the rail (default: the
    motor's rated speed through pinion and ring gear, :func:`slider_speed_capacity_deg_s`,
    32.8 deg/s). ``margin``: fraction of it the trajectory may use (the rest is left to the
    feedback loops).
    """

    slider_speed_max_deg_s: float = field(
        default_factory=lambda: slider_speed_capacity_deg_s(DEFAULT_PLANT)
    )
    margin: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.slider_speed_max_deg_s) and self.slider_speed_max_deg_s > 0):
            raise TrajectoryError(
                "slider_speed_max_deg_s", float(self.slider_speed_max_deg_s), "not > 0"
            )
        if not (0.0 < self.margin <= 1.0):
            raise TrajectoryError("margin", float(self.margin), "outside (0, 1]")


@dataclass(frozen=True, slots=True)
class TrajectoryPreview:
    """The path sampled on ``n`` times, plus the slider speeds it asks for (Eq. 14)."""

    t_s: NDArray[np.float64]
    pitch_deg: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]
    pitch_rate_deg_s: NDArray[np.float64]
    azimuth_rate_deg_s: NDArray[np.float64]
    speed1_deg_s: NDArray[np.float64]
    speed2_deg_s: NDArray[np.float64]

    def as_dict(self) -> dict[str, list[float]]:
        return {name: getattr(self, name).tolist() for name in self.__slots__}


class Trajectory:
    """Base of every trajectory: ``name``, ``duration_s``, ``sample``, ``check``, ``preview``."""

    name: str = "trajectory"
    duration_s: float = 0.0

    def sample(self, t_s: ArrayLike) -> Samples:  # pragma: no cover - abstract
        raise NotImplementedError

    def spec(self) -> dict[str, Any]:  # pragma: no cover - abstract
        """The mapping :func:`trajectory_from_spec` rebuilds this trajectory from."""
        raise NotImplementedError

    def start_pose_deg(self) -> tuple[float, float]:
        p, a, _, _ = self.sample(0.0)
        return float(p), float(a)

    def sample_array(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """:meth:`sample` as four float arrays of the shape of ``t_s`` (also for constants)."""
        t = np.asarray(t_s, dtype=np.float64)
        out = self.sample(t)
        return tuple(np.broadcast_to(np.asarray(x, dtype=np.float64), t.shape) for x in out)

    def critical_times(self) -> NDArray[np.float64]:
        """Times where this kind of trajectory can peak between the regular samples (knots,
        analytic extrema); the check samples them too. Empty by default."""
        return np.empty(0)

    def check_times(self) -> NDArray[np.float64]:
        """The times :meth:`check` samples: every :data:`CHECK_STEP_S` over the whole
        duration, the end, and :meth:`critical_times`, sorted and unique."""
        n = int(math.ceil(self.duration_s / CHECK_STEP_S)) + 1
        grid = np.linspace(0.0, self.duration_s, max(n, 2))
        extra = self.critical_times()
        extra = extra[(extra >= 0.0) & (extra <= self.duration_s)]
        return np.unique(np.concatenate([grid, extra])) if extra.size else grid

    def check(self, geometry: Geometry = TABLE_IV, limits: TrajectoryLimits | None = None) -> None:
        """Refuse a trajectory that leaves the envelope or outruns a slider (Eq. 14).

        Samples the whole duration at :meth:`check_times` (at least every 10 ms, plus each
        kind's knots and analytic extrema), in chunks so memory stays bounded. Raises
        :class:`TrajectoryError` at the first offending sample.
        """
        limits = limits or TrajectoryLimits()
        times = self.check_times()
        for i in range(0, times.size, _CHECK_CHUNK):
            self._check_samples(times[i : i + _CHECK_CHUNK], geometry, limits)

    def _check_samples(
        self, t: NDArray[np.float64], geometry: Geometry, limits: TrajectoryLimits
    ) -> None:
        pitch, azimuth, pitch_rate, azimuth_rate = self.sample_array(t)
        for axis, values in (
            ("pitch_deg", pitch),
            ("azimuth_deg", azimuth),
            ("pitch_rate_deg_s", pitch_rate),
            ("azimuth_rate_deg_s", azimuth_rate),
        ):
            bad = ~np.isfinite(values)
            if bad.any():
                j = int(np.argmax(bad))
                raise TrajectoryError(axis, float(values[j]), "not finite", time_s=float(t[j]))
        env = geometry.envelope
        tol = 1e-9
        for axis, values, low, high in (
            ("pitch_deg", pitch, env.pitch_min_deg, env.pitch_max_deg),
            ("azimuth_deg", azimuth, env.azimuth_min_deg, env.azimuth_max_deg),
        ):
            bad = (values < low - tol) | (values > high + tol)
            if bad.any():
                j = int(np.argmax(bad))
                raise TrajectoryError(
                    axis,
                    float(values[j]),
                    f"outside the envelope [{low:g}, {high:g}] deg",
                    time_s=float(t[j]),
                )
        s1, s2 = _slider_speeds(pitch, pitch_rate, azimuth_rate, geometry)
        vmax = limits.slider_speed_max_deg_s * limits.margin
        for axis, values in (("speed1_deg_s (slider D)", s1), ("speed2_deg_s (slider A)", s2)):
            bad = np.abs(values) > vmax
            if bad.any():
                j = int(np.argmax(bad))
                raise TrajectoryError(
                    axis,
                    float(values[j]),
                    f"beyond the slider speed limit +-{vmax:.4g} deg/s (Eq. 14 at pitch "
                    f"{pitch[j]:.3f} deg)",
                    time_s=float(t[j]),
                )

    def preview(self, n: int = 200, geometry: Geometry = TABLE_IV) -> TrajectoryPreview:
        """``n`` evenly spaced samples over the whole duration, with slider speeds."""
        if n < 2:
            raise TrajectoryError("n", float(n), "below 2")
        t = np.linspace(0.0, self.duration_s, n)
        pitch, azimuth, pitch_rate, azimuth_rate = self.sample_array(t)
        try:
            s1, s2 = _slider_speeds(pitch, pitch_rate, azimuth_rate, geometry)
        except KinematicsError:
            s1 = s2 = np.full_like(t, np.nan)
        return TrajectoryPreview(
            t, pitch.copy(), azimuth.copy(), pitch_rate.copy(), azimuth_rate.copy(), s1, s2
        )


def _number(
    name: str, value: Any, *, low: float = -math.inf, high: float = math.inf
) -> float:
    """A finite number (not a string, not a boolean) in [low, high]; else TrajectoryError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TrajectoryError(name, _shown(value), "not a number")
    try:
        number = float(value)
    except OverflowError:
        raise TrajectoryError(name, _shown(value), "not a finite number") from None
    if not math.isfinite(number):
        raise TrajectoryError(name, number, "not finite")
    if not low <= number <= high:
        raise TrajectoryError(name, number, f"outside [{low:g}, {high:g}]")
    return number


def _shown(value: Any) -> Any:
    """``value`` itself when its repr is short, else a cut string (errors stay small)."""
    if isinstance(value, int) and value.bit_length() > 200:
        return _Shown("<a huge int>")
    text = repr(value)
    return value if len(text) <= 60 else _Shown(text[:57] + "...")


class _Shown(str):
    """An excerpt shown as is (not quoted again) in a :class:`TrajectoryError`."""

    def __repr__(self) -> str:
        return str(self)


def _slider_speeds(
    pitch_deg: NDArray[np.float64],
    pitch_rate: NDArray[np.float64],
    azimuth_rate: NDArray[np.float64],
    geometry: Geometry,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    k = np.asarray(dtheta_dpitch(np.radians(pitch_deg), geometry, check_limits=False))
    return k * pitch_rate + azimuth_rate, -k * pitch_rate + azimuth_rate


# ---- sinusoids (Eqs. 22 and 25 are two of them) ---------------------------------------------


@dataclass(frozen=True, slots=True)
class AxisSine:
    """``offset + amplitude * f(omega t + phase)`` with f = sin or cos; degrees, rad/s."""

    offset_deg: float = 0.0
    amplitude_deg: float = 0.0
    omega_rad_s: float = 0.0
    phase_deg: float = 0.0
    function: str = "sin"

    def __post_init__(self) -> None:
        for name in ("offset_deg", "amplitude_deg", "phase_deg"):
            _number(name, getattr(self, name), low=-360.0, high=360.0)
        _number("omega_rad_s", self.omega_rad_s, low=-MAX_OMEGA_RAD_S, high=MAX_OMEGA_RAD_S)
        if not isinstance(self.function, str) or self.function not in ("sin", "cos"):
            raise TrajectoryError("function", _shown(self.function), "not one of 'sin', 'cos'")

    def extreme_times(self, duration_s: float) -> NDArray[np.float64]:
        """Times in [0, duration] where the position or the rate peaks: omega t + phase is a
        multiple of pi/2 (both sin and cos)."""
        if self.omega_rad_s == 0.0:
            return np.empty(0)
        phase = math.radians(self.phase_deg)
        ends = sorted((phase, self.omega_rad_s * duration_s + phase))
        k = np.arange(math.ceil(ends[0] / (math.pi / 2)), math.floor(ends[1] / (math.pi / 2)) + 1)
        return np.asarray((k * (math.pi / 2) - phase) / self.omega_rad_s, dtype=np.float64)

    def sample(self, t: NDArray[np.float64]) -> tuple[Any, Any]:
        arg = self.omega_rad_s * t + math.radians(self.phase_deg)
        if self.function == "sin":
            return (
                self.offset_deg + self.amplitude_deg * np.sin(arg),
                self.amplitude_deg * self.omega_rad_s * np.cos(arg),
            )
        return (
            self.offset_deg + self.amplitude_deg * np.cos(arg),
            -self.amplitude_deg * self.omega_rad_s * np.sin(arg),
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "offset_deg": self.offset_deg,
            "amplitude_deg": self.amplitude_deg,
            "omega_rad_s": self.omega_rad_s,
            "phase_deg": self.phase_deg,
            "function": self.function,
        }


class SineTrajectory(Trajectory):
    """One sinusoid per axis (the paper's Eqs. 22 and 25 are named instances)."""

    def __init__(
        self, pitch: AxisSine, azimuth: AxisSine, duration_s: float, name: str = "sine"
    ) -> None:
        self.pitch = pitch
        self.azimuth = azimuth
        self.duration_s = _duration(duration_s)
        self.name = name

    def critical_times(self) -> NDArray[np.float64]:
        """Each axis' analytic extrema of position and rate."""
        return np.concatenate(
            [self.pitch.extreme_times(self.duration_s), self.azimuth.extreme_times(self.duration_s)]
        )

    def sample(self, t_s: ArrayLike) -> Samples:
        t = np.asarray(t_s, dtype=np.float64)
        p, pr = self.pitch.sample(t)
        a, ar = self.azimuth.sample(t)
        return _out(p), _out(a), _out(pr), _out(ar)

    def spec(self) -> dict[str, Any]:
        if self.name in PAPER_TRAJECTORIES:
            return {"kind": self.name, "duration_s": self.duration_s}
        return {
            "kind": "sine",
            "duration_s": self.duration_s,
            "pitch": self.pitch.as_dict(),
            "azimuth": self.azimuth.as_dict(),
        }


PAPER_SIM_DURATION_S = 210.0
"""Eq. 22's azimuth period is 2 pi / 0.03 = 209.4 s; 210 s covers one (Figs. 11, 15-18)."""
PAPER_EXP_DURATION_S = 60.0
"""Not given in the paper; 60 s is about three azimuth periods of Eq. 25 (2 pi / 0.3 s)."""


def paper_sim(duration_s: float = PAPER_SIM_DURATION_S) -> SineTrajectory:
    """Eq. 22: pitch = 45 cos(0.06 t) + 45, azimuth = 150 sin(0.03 t)."""
    return SineTrajectory(
        AxisSine(45.0, 45.0, 0.06, 0.0, "cos"),
        AxisSine(0.0, 150.0, 0.03, 0.0, "sin"),
        duration_s,
        "paper-sim",
    )


def paper_exp(duration_s: float = PAPER_EXP_DURATION_S) -> SineTrajectory:
    """Eq. 25: pitch = 22.5 cos(0.6 t) + 67.5, azimuth = 45 sin(0.3 t - 45 deg) + 45."""
    return SineTrajectory(
        AxisSine(67.5, 22.5, 0.6, 0.0, "cos"),
        AxisSine(45.0, 45.0, 0.3, -45.0, "sin"),
        duration_s,
        "paper-exp",
    )


PAPER_TRAJECTORIES = {"paper-sim": paper_sim, "paper-exp": paper_exp}


# ---- point to point -------------------------------------------------------------------------


class PointToPoint(Trajectory):
    """A straight move in (pitch, azimuth) at rest at both ends.

    Both axes follow one profile s(t) in [0, 1], so they arrive together. The acceleration is
    ``a_peak sin^2(pi t / T_a)`` while speeding up (and mirrored while slowing down): no step in
    acceleration, peak acceleration and cruise rate within each axis' limits.
    """

    name = "point-to-point"

    def __init__(
        self,
        start_deg: tuple[float, float],
        end_deg: tuple[float, float],
        *,
        max_rate_deg_s: float = 10.0,
        max_accel_deg_s2: float = 20.0,
        dwell_s: float = 0.0,
    ) -> None:
        for name, value in (
            ("start.pitch_deg", start_deg[0]),
            ("start.azimuth_deg", start_deg[1]),
            ("end.pitch_deg", end_deg[0]),
            ("end.azimuth_deg", end_deg[1]),
        ):
            _number(name, value, low=-360.0, high=360.0)
        _number("max_rate_deg_s", max_rate_deg_s, low=MIN_RATE_DEG_S, high=MAX_RATE_DEG_S)
        _number("max_accel_deg_s2", max_accel_deg_s2, low=MIN_RATE_DEG_S, high=MAX_ACCEL_DEG_S2)
        _number("dwell_s", dwell_s, low=0.0, high=MAX_DURATION_S)
        self.start = (float(start_deg[0]), float(start_deg[1]))
        self.end = (float(end_deg[0]), float(end_deg[1]))
        self.max_rate_deg_s = float(max_rate_deg_s)
        self.max_accel_deg_s2 = float(max_accel_deg_s2)
        self.dwell_s = float(dwell_s)
        dist = max(abs(self.end[0] - self.start[0]), abs(self.end[1] - self.start[1]))
        self._dist = dist
        if dist < _MIN_MOVE_DEG:  # no move (and 1/dist would overflow for a subnormal one)
            self._ta = self._tc = 0.0
            self._v = self._a = 0.0
        else:
            v = self.max_rate_deg_s / dist  # in s-units per second
            a = self.max_accel_deg_s2 / dist  # peak of the sin^2 acceleration
            ta = 2.0 * v / a
            if v * ta > 1.0:  # no room to cruise: lower the cruise speed
                v = math.sqrt(a / 2.0)
                ta = 2.0 * v / a
            self._v, self._a, self._ta = v, a, ta
            self._tc = (1.0 - v * ta) / v
        self.move_s = 2.0 * self._ta + self._tc
        self.duration_s = self.move_s + self.dwell_s
        if self.duration_s > MAX_DURATION_S:
            raise TrajectoryError("duration_s", self.duration_s, f"above {MAX_DURATION_S:g} s")

    def critical_times(self) -> NDArray[np.float64]:
        """The ends of the acceleration, cruise and deceleration phases."""
        return np.array([self._ta, self._ta + self._tc, self.move_s])

    def _profile(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self._dist < _MIN_MOVE_DEG:  # already there: at the end pose, at rest
            return np.ones_like(t), np.zeros_like(t)
        ta, tc, a, v = self._ta, self._tc, self._a, self._v
        w = 2.0 * math.pi / ta

        def accel_phase(tt: NDArray[np.float64]) -> tuple[Any, Any]:
            s = a * (tt * tt / 4.0 + (np.cos(w * tt) - 1.0) / (2.0 * w * w))
            ds = a * (tt / 2.0 - np.sin(w * tt) / (2.0 * w))
            return s, ds

        tt = np.clip(t, 0.0, self.move_s)
        s_up, v_up = accel_phase(np.minimum(tt, ta))
        s_down, v_down = accel_phase(np.clip(self.move_s - tt, 0.0, ta))
        s_mid = v * ta / 2.0 + v * (tt - ta)
        s = np.where(tt <= ta, s_up, np.where(tt >= ta + tc, 1.0 - s_down, s_mid))
        ds = np.where(tt <= ta, v_up, np.where(tt >= ta + tc, v_down, v))
        ds = np.where((t < 0.0) | (t > self.move_s), 0.0, ds)
        return s, ds

    def sample(self, t_s: ArrayLike) -> Samples:
        t = np.asarray(t_s, dtype=np.float64)
        s, ds = self._profile(t)
        dp = self.end[0] - self.start[0]
        da = self.end[1] - self.start[1]
        return (
            _out(self.start[0] + dp * s),
            _out(self.start[1] + da * s),
            _out(dp * ds),
            _out(da * ds),
        )

    def spec(self) -> dict[str, Any]:
        return {
            "kind": "point-to-point",
            "start": {"pitch_deg": self.start[0], "azimuth_deg": self.start[1]},
            "end": {"pitch_deg": self.end[0], "azimuth_deg": self.end[1]},
            "max_rate_deg_s": self.max_rate_deg_s,
            "max_accel_deg_s2": self.max_accel_deg_s2,
            "dwell_s": self.dwell_s,
        }


# ---- waypoints ------------------------------------------------------------------------------


class Waypoints(Trajectory):
    """(t_s, pitch_deg, azimuth_deg) rows joined by a clamped cubic spline (scipy).

    Times must start at 0 and rise strictly. The spline has continuous acceleration and zero
    rate at the first and last point; it may overshoot between points, which :meth:`check`
    catches at the envelope.
    """

    name = "waypoints"

    def __init__(self, points: Sequence[Sequence[float]]) -> None:
        from scipy.interpolate import CubicSpline  # here: scipy.interpolate costs 0.4 s to import

        arr = _points_array(points)
        self.points = arr
        self.duration_s = float(arr[-1, 0])
        self._pitch = CubicSpline(arr[:, 0], arr[:, 1], bc_type="clamped")
        self._azimuth = CubicSpline(arr[:, 0], arr[:, 2], bc_type="clamped")

    def sample(self, t_s: ArrayLike) -> Samples:
        t = np.clip(np.asarray(t_s, dtype=np.float64), 0.0, self.duration_s)
        return (
            _out(self._pitch(t)),
            _out(self._azimuth(t)),
            _out(self._pitch(t, 1)),
            _out(self._azimuth(t, 1)),
        )

    def critical_times(self) -> NDArray[np.float64]:
        """The knots, :data:`SEGMENT_SAMPLES` points inside every segment however short, and
        each cubic piece's analytic extrema of position (roots of the first derivative) and
        of rate (roots of the second): no overshoot or rate peak falls between samples."""
        x = self.points[:, 0]
        fractions = np.arange(1, SEGMENT_SAMPLES) / SEGMENT_SAMPLES
        inside = (x[:-1, None] + np.diff(x)[:, None] * fractions).ravel()
        roots = [
            spline.derivative(order).roots(extrapolate=False)
            for spline in (self._pitch, self._azimuth)
            for order in (1, 2)
        ]
        roots = [r[np.isfinite(r)] for r in roots]
        return np.concatenate([x, inside, *roots])

    def spec(self) -> dict[str, Any]:
        return {"kind": "waypoints", "points": self.points.tolist()}


def _points_array(points: Sequence[Sequence[float]]) -> NDArray[np.float64]:
    if isinstance(points, str | bytes | Mapping) or not isinstance(points, Sequence):
        raise TrajectoryError("points", _shown(points), "not a list of [t_s, pitch, azimuth]")
    if len(points) < 2:
        raise TrajectoryError("points", f"{len(points)} rows", "fewer than the 2 needed")
    if len(points) > MAX_WAYPOINTS:
        raise TrajectoryError("points", f"{len(points)} rows", f"more than {MAX_WAYPOINTS}")
    rows = []
    for j, row in enumerate(points):
        if isinstance(row, str | bytes | Mapping) or not isinstance(row, Sequence) or len(row) != 3:
            raise TrajectoryError(f"points[{j}]", _shown(row), "not (t_s, pitch_deg, azimuth_deg)")
        rows.append([
            _number(f"points[{j}].t_s", row[0], low=0.0, high=MAX_DURATION_S),
            _number(f"points[{j}].pitch_deg", row[1], low=-360.0, high=360.0),
            _number(f"points[{j}].azimuth_deg", row[2], low=-360.0, high=360.0),
        ])
    arr = np.array(rows)
    if arr[0, 0] != 0.0:
        raise TrajectoryError("points[0].t_s", float(arr[0, 0]), "not 0 (time starts at 0)")
    steps = np.diff(arr[:, 0])
    if (steps <= 0).any():
        j = int(np.argmax(steps <= 0)) + 1
        raise TrajectoryError(
            f"points[{j}].t_s",
            float(arr[j, 0]),
            f"not after the previous time {arr[j - 1, 0]:g} s",
        )
    return arr


def waypoints_from_csv(text: str) -> Waypoints:
    """Read ``t_s, pitch_deg, azimuth_deg`` rows (a header line with those names is optional;
    blank lines and lines starting with ``#`` are skipped)."""
    rows: list[list[float]] = []
    reader = csv.reader(text.splitlines())  # any line ending, a lone \r included
    for lineno, raw in enumerate(_csv_rows(reader), start=1):
        cells = [c.strip() for c in raw]
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        if not rows and not _is_number(cells[0]):
            if [c.lower() for c in cells] != ["t_s", "pitch_deg", "azimuth_deg"]:
                raise TrajectoryError(
                    f"csv line {lineno}",
                    ",".join(cells),
                    "not the header t_s,pitch_deg,azimuth_deg",
                )
            continue
        if len(cells) != 3:
            raise TrajectoryError(
                f"csv line {lineno}", ",".join(cells), "not 3 columns (t_s,pitch_deg,azimuth_deg)"
            )
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise TrajectoryError(
                f"csv line {lineno}", ",".join(cells), "not three numbers"
            ) from None
    return Waypoints(rows)


def _csv_rows(reader: Any) -> Any:
    """The reader's rows; a CSV the module cannot parse (a NUL byte) is a TrajectoryError."""
    try:
        yield from reader
    except csv.Error as exc:
        raise TrajectoryError(f"csv line {reader.line_num + 1}", str(exc)[:60], "not CSV") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ---- building from a mapping ----------------------------------------------------------------


def trajectory_from_spec(spec: Mapping[str, Any]) -> Trajectory:
    """Build a trajectory from a plain mapping (what the API's POST /trajectories carries).

    ``{"kind": "paper-sim" | "paper-exp", "duration_s"?: s}``;
    ``{"kind": "sine", "duration_s": s, "pitch": {offset_deg, amplitude_deg, omega_rad_s,
    phase_deg, function}, "azimuth": {...}}``;
    ``{"kind": "point-to-point", "start": {pitch_deg, azimuth_deg}, "end": {...},
    "max_rate_deg_s"?, "max_accel_deg_s2"?, "dwell_s"?}``;
    ``{"kind": "waypoints", "points": [[t_s, pitch_deg, azimuth_deg], ...]}``;
    ``{"kind": "csv", "text": "t_s,pitch_deg,azimuth_deg\\n..."}``.
    Unknown kinds or keys are refused by name.
    """
    if not isinstance(spec, Mapping):
        raise TrajectoryError("spec", str(spec), "not a mapping")
    kind = spec.get("kind")
    if not isinstance(kind, str):
        kind = _Shown(repr(_shown(kind)))
    allowed: dict[str, set[str]] = {
        "paper-sim": {"duration_s"},
        "paper-exp": {"duration_s"},
        "sine": {"duration_s", "pitch", "azimuth"},
        "point-to-point": {"start", "end", "max_rate_deg_s", "max_accel_deg_s2", "dwell_s"},
        "waypoints": {"points"},
        "csv": {"text"},
    }
    if kind not in allowed:
        raise TrajectoryError("kind", str(kind), f"not one of {', '.join(allowed)}")
    extra = set(spec) - allowed[kind] - {"kind"}
    if extra:
        raise TrajectoryError(
            sorted(extra)[0], "given", f"not a field of {kind} ({', '.join(sorted(allowed[kind]))})"
        )
    if kind in PAPER_TRAJECTORIES:
        builder = PAPER_TRAJECTORIES[kind]
        return builder(spec["duration_s"]) if "duration_s" in spec else builder()
    if kind == "sine":
        return SineTrajectory(
            _axis(spec.get("pitch", {}), "pitch"),
            _axis(spec.get("azimuth", {}), "azimuth"),
            _required(spec, "duration_s"),
        )
    if kind == "point-to-point":
        start = _pose(spec, "start")
        end = _pose(spec, "end")
        kwargs = {
            k: spec[k] for k in ("max_rate_deg_s", "max_accel_deg_s2", "dwell_s") if k in spec
        }
        return PointToPoint(start, end, **kwargs)
    if kind == "waypoints":
        points: Any = spec.get("points")  # checked by Waypoints, which names the field
        return Waypoints(points)
    text = spec.get("text")
    if not isinstance(text, str):
        raise TrajectoryError("text", str(text), "not CSV text")
    return waypoints_from_csv(text)


def _required(spec: Mapping[str, Any], key: str) -> Any:
    if key not in spec:
        raise TrajectoryError(key, "missing", "required")
    return spec[key]


def _axis(data: Any, axis: str) -> AxisSine:
    if not isinstance(data, Mapping):
        raise TrajectoryError(axis, str(data), "not a mapping")
    allowed = {"offset_deg", "amplitude_deg", "omega_rad_s", "phase_deg", "function"}
    extra = set(map(str, data)) - allowed
    if extra:
        raise TrajectoryError(f"{axis}.{sorted(extra)[0]}", "given", "not a sine field")
    try:
        return AxisSine(**data)
    except TrajectoryError as exc:
        raise TrajectoryError(f"{axis}.{exc.axis}", exc.value, exc.limit) from None


def _pose(spec: Mapping[str, Any], key: str) -> tuple[float, float]:
    data = _required(spec, key)
    if not isinstance(data, Mapping) or set(data) != {"pitch_deg", "azimuth_deg"}:
        raise TrajectoryError(key, str(data), "not {pitch_deg, azimuth_deg}")
    return data["pitch_deg"], data["azimuth_deg"]


MIN_DURATION_S = 0.01


def _duration(value: Any) -> float:
    return _number("duration_s", value, low=MIN_DURATION_S, high=MAX_DURATION_S)


def _out(x: Any) -> Any:
    return float(x) if np.ndim(x) == 0 else x
