"""Mechanism dimensions and motion envelope of the parallel antenna pedestal (paper section 2).

The defaults are the prototype's structural parameters, paper Table IV. ``alpha`` is derived as
arcsin(d / Rp) (paper, after Eq. 3), never taken from the table's rounded 12.83 deg.

Conventions used throughout ``pedestal_core``:

* Lengths in millimetres (``_mm``), angles in radians inside the maths, degrees at the edges
  (``_deg``).
* Azimuth ``gamma`` and the slider rail angles ``theta1`` (slider D) and ``theta2`` (slider A)
  are measured clockwise seen from above, like a compass bearing. Azimuth 0 points the dish
  north. The rail's zero mark faces south (bearing 180 deg), so a slider at rail angle ``a``
  sits at compass bearing ``a + 180 deg``; this puts the Hooke hinges on the back of the dish,
  as in paper Fig. 2.
* Pitch ``phi`` is the dish's elevation, 0 (horizon) to 90 deg (zenith) by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any


class GeometryError(ValueError):
    """A mechanism or envelope the kinematics cannot serve; the message says which value and why."""


@dataclass(frozen=True, slots=True)
class Envelope:
    """Configurable motion limits of the antenna attitude, in degrees."""

    pitch_min_deg: float = 0.0
    pitch_max_deg: float = 90.0
    azimuth_min_deg: float = -180.0
    azimuth_max_deg: float = 180.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise GeometryError(f"envelope.{f.name} = {value!r} must be a finite number")
        if not self.pitch_min_deg < self.pitch_max_deg:
            raise GeometryError(
                f"envelope.pitch_min_deg = {self.pitch_min_deg} must be below "
                f"pitch_max_deg = {self.pitch_max_deg}"
            )
        if not self.azimuth_min_deg < self.azimuth_max_deg:
            raise GeometryError(
                f"envelope.azimuth_min_deg = {self.azimuth_min_deg} must be below "
                f"azimuth_max_deg = {self.azimuth_max_deg}"
            )
        if self.pitch_min_deg < -90.0 or self.pitch_max_deg > 180.0:
            raise GeometryError(
                f"envelope pitch range [{self.pitch_min_deg}, {self.pitch_max_deg}] deg must lie "
                "within [-90, 180] deg"
            )


@dataclass(frozen=True, slots=True)
class Geometry:
    """Structural parameters of the pedestal (paper Table I and Table IV), lengths in mm.

    | field   | paper symbol | meaning                                   | Table IV |
    |---------|--------------|-------------------------------------------|----------|
    | R_mm    | R            | radius of the circular rail               | 124.24   |
    | Rp_mm   | Rp           | equivalent rotation radius of the antenna | 42.31    |
    | d_mm    | d            | height difference of the Hooke hinges     | 9.4      |
    | H0_mm   | H0           | equivalent height of the middle column    | 124.8    |
    | L_mm    | L            | rod length                                | 147.72   |
    | d1_mm   | d1           | half of P1P2                              | 127      |
    """

    R_mm: float = 124.24
    Rp_mm: float = 42.31
    d_mm: float = 9.4
    H0_mm: float = 124.8
    L_mm: float = 147.72
    d1_mm: float = 127.0
    envelope: Envelope = field(default_factory=Envelope)

    def __post_init__(self) -> None:
        for name in ("R_mm", "Rp_mm", "d_mm", "H0_mm", "L_mm", "d1_mm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise GeometryError(f"geometry.{name} = {value!r} must be a finite number")
            if value <= 0.0 and name != "d_mm":
                raise GeometryError(f"geometry.{name} = {value} must be > 0 mm")
        if not 0.0 <= self.d_mm < self.Rp_mm:
            raise GeometryError(
                f"geometry.d_mm = {self.d_mm} must satisfy 0 <= d < Rp = {self.Rp_mm} mm "
                "(alpha = arcsin(d / Rp))"
            )

    @property
    def alpha_rad(self) -> float:
        """alpha = arcsin(d / Rp) (paper, after Eq. 3)."""
        return math.asin(self.d_mm / self.Rp_mm)

    @property
    def alpha_deg(self) -> float:
        return math.degrees(self.alpha_rad)

    def with_envelope(self, **limits: float) -> Geometry:
        """A copy with some envelope limits replaced (keyword names as in :class:`Envelope`)."""
        return replace(self, envelope=replace(self.envelope, **limits))

    def as_dict(self) -> dict[str, Any]:
        """Plain mapping in the same shape
        :func:`pedestal_core.geometry_loader.geometry_from_mapping` reads."""
        dims = {name: getattr(self, name) for name in DIMENSION_NAMES}
        env = {f.name: getattr(self.envelope, f.name) for f in fields(self.envelope)}
        return {"geometry": dims, "limits": env, "alpha_deg": self.alpha_deg}


DIMENSION_NAMES = ("R_mm", "Rp_mm", "d_mm", "H0_mm", "L_mm", "d1_mm")
"""The keys of a geometry file's ``[geometry]`` table (:mod:`pedestal_core.geometry_loader`)."""
ENVELOPE_NAMES = tuple(f.name for f in fields(Envelope))
"""The keys of its ``[limits]`` table."""

TABLE_IV = Geometry()
"""The prototype of the paper, Table IV."""


