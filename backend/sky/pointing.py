"""Sky pointing: the az/el offset (sync) between where the pedestal's kinematics say it points
and where the antenna's beam really points, shared by rotctld and the REST track/sync routes.

A sync says "the beam is on this known target now" (a geostationary beacon, the Sun): the
offset becomes ``known - measured`` per axis. Sky coordinates are then
``sky = mechanical + offset`` and a sky command is sent to the motors as
``mechanical = sky - offset``. rotctld reports and accepts sky coordinates; the REST goto and
the state stay mechanical (they drive the mechanism, not the beam).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from backend.services.commands import CommandInvalid
from pedestal_core.geometry import Envelope

MAX_OFFSET_DEG = 10.0
"""A larger offset is a mis-sync (wrong target), not a calibration: refused."""


@dataclass(frozen=True, slots=True)
class PointingOffset:
    pitch_deg: float = 0.0
    azimuth_deg: float = 0.0


def _check(field: str, value: float, limit: float) -> float:
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise CommandInvalid(field, value, "must be a finite number")
    if abs(value) > limit:
        raise CommandInvalid(field, value, f"is outside the limit [-{limit:g}, {limit:g}] deg")
    return float(value)


def wrap_azimuth_deg(azimuth_deg: float) -> float:
    """Into [-180, 180)."""
    return (azimuth_deg + 180.0) % 360.0 - 180.0


class PointingCalibration:
    """The offset in force; set by :meth:`set_offset` or :meth:`sync` (thread-safe)."""

    def __init__(self, envelope: Envelope, offset: PointingOffset | None = None) -> None:
        self._envelope = envelope
        self._lock = threading.Lock()  # viser's thread may read while a route writes
        self._offset = offset or PointingOffset()

    @property
    def offset(self) -> PointingOffset:
        with self._lock:
            return self._offset

    def set_offset(self, pitch_deg: float, azimuth_deg: float) -> PointingOffset:
        new = PointingOffset(_check("pitch_deg", pitch_deg, MAX_OFFSET_DEG),
                             _check("azimuth_deg", azimuth_deg, MAX_OFFSET_DEG))
        with self._lock:
            self._offset = new
        return new

    def sync(
        self, known_pitch_deg: float, known_azimuth_deg: float,
        measured_pitch_deg: float, measured_azimuth_deg: float,
    ) -> PointingOffset:
        """The beam is on a target at (known pitch, known azimuth) while the pedestal reads
        (measured pitch, measured azimuth): the offset becomes their difference."""
        _check("pitch_deg", known_pitch_deg, 90.0)
        _check("azimuth_deg", known_azimuth_deg, 360.0)
        d_az = wrap_azimuth_deg(known_azimuth_deg - measured_azimuth_deg)
        return self.set_offset(known_pitch_deg - measured_pitch_deg, d_az)

    def to_sky(self, pitch_deg: float, azimuth_deg: float) -> tuple[float, float]:
        off = self.offset
        return pitch_deg + off.pitch_deg, wrap_azimuth_deg(azimuth_deg + off.azimuth_deg)

    def to_mechanical(
        self, pitch_deg: float, azimuth_deg: float, *, near_azimuth_deg: float | None = None
    ) -> tuple[float, float]:
        """A sky direction as the pose the kinematics must reach; azimuth brought into the
        envelope modulo 360 where that is possible (else left for the goto to refuse).

        With ``near_azimuth_deg`` (where the pedestal is), of the azimuths that point the same
        way the in-envelope one nearest to it (:func:`envelope_azimuth_deg`): at +180, a
        command for -180 stays put instead of turning 360 deg."""
        off = self.offset
        pitch = pitch_deg - off.pitch_deg
        azimuth = azimuth_deg - off.azimuth_deg
        env = self._envelope
        if near_azimuth_deg is not None:
            return pitch, envelope_azimuth_deg(azimuth, env, near_azimuth_deg)
        for candidate in (azimuth, azimuth - 360.0, azimuth + 360.0):
            if env.azimuth_min_deg <= candidate <= env.azimuth_max_deg:
                return pitch, candidate
        return pitch, azimuth


SEAM_TOLERANCE_DEG = 0.5
"""A command this little beyond the envelope's edge (modulo 360) is held at the edge, an error
of at most 0.5 deg, rather than unwinding 360 deg for it; a client that goes on past the
edge then forces the unwind (about 20 s) a little later."""


def envelope_azimuth_deg(azimuth_deg: float, envelope: Envelope, near_deg: float) -> float:
    """Where to send the pedestal, at ``near_deg``, for a direction ``azimuth_deg``: the short
    way if it is inside the envelope, or beyond an edge by at most SEAM_TOLERANCE_DEG (then
    that edge); else, of ``azimuth_deg + 360 n`` inside the envelope, the one nearest
    ``near_deg`` (the long way: an unwind); else ``azimuth_deg`` unchanged (the goto refuses
    it, naming the limit)."""
    low, high = envelope.azimuth_min_deg, envelope.azimuth_max_deg
    short = near_deg + wrap_azimuth_deg(azimuth_deg - near_deg)
    if low <= short <= high:
        return short + 0.0
    if high < short <= high + SEAM_TOLERANCE_DEG:
        return high
    if low - SEAM_TOLERANCE_DEG <= short < low:
        return low
    first = azimuth_deg + 360.0 * math.ceil((low - azimuth_deg) / 360.0)
    inside = [first + 360.0 * n for n in range(int((high - low) // 360.0) + 2)
              if first + 360.0 * n <= high]
    if inside:
        return min(inside, key=lambda a: abs(a - near_deg)) + 0.0
    return azimuth_deg


def unwind_deg(from_azimuth_deg: float, to_azimuth_deg: float) -> float:
    """How much further than the short way a turn goes (0 for a turn of at most 180 deg)."""
    turn = abs(to_azimuth_deg - from_azimuth_deg)
    return max(turn - abs(wrap_azimuth_deg(to_azimuth_deg - from_azimuth_deg)), 0.0)


def goto_duration_s(distance_deg: float, rate_deg_s: float, accel_deg_s2: float) -> float:
    """How long a goto of ``distance_deg`` takes on one axis under the loop's setpoint law
    (:func:`pedestal_core.setpoint.toward_position`: rate limit, then acceleration limit):
    a trapezoid, or a triangle when the axis never reaches the rate."""
    d = abs(distance_deg)
    if d >= rate_deg_s**2 / accel_deg_s2:
        return d / rate_deg_s + rate_deg_s / accel_deg_s2
    return 2.0 * math.sqrt(d / accel_deg_s2)
