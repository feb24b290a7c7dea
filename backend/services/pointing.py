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

    def to_mechanical(self, pitch_deg: float, azimuth_deg: float) -> tuple[float, float]:
        """A sky direction as the pose the kinematics must reach; azimuth brought into the
        envelope modulo 360 where that is possible (else left for the goto to refuse)."""
        off = self.offset
        pitch = pitch_deg - off.pitch_deg
        azimuth = azimuth_deg - off.azimuth_deg
        env = self._envelope
        for candidate in (azimuth, azimuth - 360.0, azimuth + 360.0):
            if env.azimuth_min_deg <= candidate <= env.azimuth_max_deg:
                return pitch, candidate
        return pitch, azimuth
