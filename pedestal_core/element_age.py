"""How old an element set (TLE) may be before its predictions stop being worth pointing at.

SGP4 reproduces a satellite's position only near the element set's epoch: for a low-orbit
satellite published comparisons against precise ephemerides (Kelso, "Validation of SGP4 and
IS-GPS-200D against GPS precision ephemerides", 2007; Vallado et al., "Revisiting
Spacetrack Report #3", 2006) put the error at about 1 km at epoch, growing by roughly
1-3 km a day, almost all of it along the track (atmospheric drag). We take the upper end of
that range, so the limits below are on the safe side:

    error_km(age) = ERROR_AT_EPOCH_KM + GROWTH_KM_PER_DAY * |age_days|

An along-track error of ``error_km`` seen at slant range ``rho`` is a pointing error of
``atan(error_km / rho)``. The worst case is the closest a low-orbit satellite comes: at the
zenith of a pass, ``rho`` = its altitude, 400 km for the ISS (``WORST_SLANT_RANGE_KM``).

The pointing loss of a beam of half-power width ``theta`` at an offset ``e`` is about
``12 (e / theta)^2`` dB, so:

* **warn** when the worst-case error reaches a tenth of the beamwidth (0.12 dB lost: the pass
  still works, but the operator should load a fresh set);
* **refuse** when it reaches half the beamwidth (3 dB: the beam's edge; the satellite may be
  outside it), unless the request says to accept a stale set.

For the console's default beamwidth of 10 deg (``antenna_beamwidth_deg``; the paper does not
size the antenna: 10 deg is a 16 cm dish near 13 GHz, or a 60 cm dish at 3.5 GHz) that is
warn after 2.0 days and refuse after 11.3 days. A satellite in a higher orbit is far less
sensitive; the limits are written for the low-orbit worst case on purpose.

Pure: no clock is read here; the caller gives the time of the pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Literal

ERROR_AT_EPOCH_KM = 1.0
"""Position error of a fresh low-orbit element set (see the module docstring)."""
GROWTH_KM_PER_DAY = 3.0
"""Growth of that error per day away from the epoch (upper end of 1-3 km/day)."""
WORST_SLANT_RANGE_KM = 400.0
"""The closest a low-orbit satellite comes: its altitude, at the zenith (ISS ~400-420 km)."""
WARN_FRACTION = 0.1
"""Warn at this fraction of the beamwidth (about 0.12 dB of pointing loss)."""
REFUSE_FRACTION = 0.5
"""Refuse at this fraction of the beamwidth (the half-power edge: 3 dB)."""
DEFAULT_BEAMWIDTH_DEG = 10.0

Status = Literal["fresh", "stale", "too_stale"]


def _age_for_error_days(error_deg: float) -> float:
    error_km = WORST_SLANT_RANGE_KM * math.tan(math.radians(error_deg))
    return max(error_km - ERROR_AT_EPOCH_KM, 0.0) / GROWTH_KM_PER_DAY


@dataclass(frozen=True, slots=True)
class ElementAgeLimits:
    """Ages (days, either side of the epoch) past which an element set is stale / refused."""

    warn_days: float
    refuse_days: float
    beamwidth_deg: float

    @classmethod
    def for_beamwidth(cls, beamwidth_deg: float = DEFAULT_BEAMWIDTH_DEG) -> ElementAgeLimits:
        """The limits for a half-power beamwidth (module docstring: the reasoning)."""
        if not (math.isfinite(beamwidth_deg) and 0.0 < beamwidth_deg <= 90.0):
            raise ValueError(f"beamwidth_deg = {beamwidth_deg!r} is outside (0, 90]")
        return cls(warn_days=_age_for_error_days(WARN_FRACTION * beamwidth_deg),
                   refuse_days=_age_for_error_days(REFUSE_FRACTION * beamwidth_deg),
                   beamwidth_deg=beamwidth_deg)


def worst_pointing_error_deg(age_days: float) -> float:
    """The worst-case pointing error of a low-orbit satellite at this element-set age."""
    error_km = ERROR_AT_EPOCH_KM + GROWTH_KM_PER_DAY * abs(age_days)
    return math.degrees(math.atan(error_km / WORST_SLANT_RANGE_KM))


def age_days(epoch_unix_s: float, at_unix_s: float) -> float:
    """An element set's age in days at ``at_unix_s`` (negative: before its epoch)."""
    return (at_unix_s - epoch_unix_s) / 86400.0


def utc_text(unix_s: float) -> str:
    return datetime.fromtimestamp(unix_s, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True, slots=True)
class ElementAge:
    """An element set's age at one instant, judged against the limits."""

    epoch_unix_s: float
    at_unix_s: float
    limits: ElementAgeLimits

    @property
    def age_days(self) -> float:
        """Days from the epoch to ``at_unix_s`` (negative: before the epoch)."""
        return age_days(self.epoch_unix_s, self.at_unix_s)

    @property
    def status(self) -> Status:
        age = abs(self.age_days)
        if age > self.limits.refuse_days:
            return "too_stale"
        return "stale" if age > self.limits.warn_days else "fresh"

    def message(self, accept_hint: str = '"accept_stale": true') -> str:
        """One line naming the epoch, the age and the limit ('' while fresh); a refusal says
        that ``accept_hint`` overrides it."""
        status = self.status
        if status == "fresh":
            return ""
        limit = self.limits.refuse_days if status == "too_stale" else self.limits.warn_days
        verdict = (f"refused ({accept_hint} uses it anyway)" if status == "too_stale"
                   else "stale")
        return (f"element set epoch {utc_text(self.epoch_unix_s)} is {abs(self.age_days):.1f} "
                f"days {'old' if self.age_days >= 0 else 'before its epoch'} at "
                f"{utc_text(self.at_unix_s)}, beyond the {limit:.1f}-day limit for a "
                f"{self.limits.beamwidth_deg:g} deg beam (worst-case pointing error "
                f"{worst_pointing_error_deg(self.age_days):.1f} deg): {verdict}; load a fresh "
                "element set")

    def public(self) -> dict[str, object]:
        return {
            "epoch_utc": utc_text(self.epoch_unix_s),
            "epoch_unix_s": self.epoch_unix_s,
            "at_unix_s": self.at_unix_s,
            "age_days": self.age_days,
            "status": self.status,
            "warn_age_days": self.limits.warn_days,
            "max_age_days": self.limits.refuse_days,
            "worst_pointing_error_deg": worst_pointing_error_deg(self.age_days),
            "message": self.message(),
        }
