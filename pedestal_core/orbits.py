"""Where a satellite is in the observer's sky, and when it passes: TLE, look angles, passes.

The orbit is propagated by the ``sgp4`` package (Vallado's SGP4, output in the TEME frame).
TEME is turned into Earth-fixed coordinates by the Greenwich mean sidereal time of the
IAU-1982 model (``sgp4.propagation.gstime``, the one SGP4's TEME is defined with); polar motion
(< 0.5 arcsec) and UT1 - UTC (< 0.9 s, < 0.004 deg of Earth rotation) are neglected, which is
far below the pedestal's pointing resolution. The observer is a WGS-84 geodetic position.
Azimuth is a compass bearing (0 = north, clockwise, 0..360), elevation above the horizon.

Times are POSIX seconds (UTC, float) throughout: no clock is read here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sgp4.api import SGP4_ERRORS, Satrec
from sgp4.propagation import gstime

_WGS84_A_KM = 6378.137
_WGS84_F = 1.0 / 298.257223563
_UNIX_EPOCH_JD = 2440587.5


class OrbitError(ValueError):
    """A TLE, observer or time span that cannot be used; names the field, value and limit."""


@dataclass(frozen=True, slots=True)
class Observer:
    """Geodetic position of the pedestal (WGS-84)."""

    latitude_deg: float
    longitude_deg: float
    height_m: float = 0.0

    def __post_init__(self) -> None:
        for name, low, high in (("latitude_deg", -90.0, 90.0), ("longitude_deg", -180.0, 360.0),
                                ("height_m", -500.0, 10000.0)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise OrbitError(f"observer.{name} = {value!r} must be a finite number")
            if not low <= value <= high:
                raise OrbitError(f"observer.{name} = {value:g} is outside [{low:g}, {high:g}]")

    def ecef_km(self) -> NDArray[np.float64]:
        lat, lon = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        e2 = _WGS84_F * (2.0 - _WGS84_F)
        n = _WGS84_A_KM / math.sqrt(1.0 - e2 * math.sin(lat) ** 2)
        h = self.height_m / 1000.0
        return np.array([
            (n + h) * math.cos(lat) * math.cos(lon),
            (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1.0 - e2) + h) * math.sin(lat),
        ])


def tle_checksum(line: str) -> int:
    """Modulo-10 checksum of a TLE line's first 68 characters (digits, '-' counts 1)."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


@dataclass(frozen=True, slots=True)
class Tle:
    name: str
    line1: str
    line2: str


def parse_tle(text: str) -> Tle:
    """Two lines (``1 ...``, ``2 ...``) or three (a name first); checksums are verified."""
    lines = [line.rstrip() for line in text.strip().splitlines() if line.strip()]
    if len(lines) == 3:
        name, line1, line2 = lines[0].strip(), lines[1], lines[2]
    elif len(lines) == 2:
        name, line1, line2 = "", lines[0], lines[1]
    else:
        raise OrbitError(f"tle has {len(lines)} non-empty lines; expected 2 or 3")
    for number, line in ((1, line1), (2, line2)):
        if not line.startswith(f"{number} ") or len(line) != 69:
            raise OrbitError(
                f"tle line {number} must start with '{number} ' and be 69 characters long "
                f"(is {len(line)}): {line!r}"
            )
        if not line[68].isdigit() or int(line[68]) != tle_checksum(line):
            raise OrbitError(
                f"tle line {number} checksum is {line[68]!r}, the line sums to "
                f"{tle_checksum(line)}"
            )
    if line1[2:7] != line2[2:7]:
        raise OrbitError(f"tle lines name different satellites: {line1[2:7]!r} and {line2[2:7]!r}")
    return Tle(name or line1[2:7].strip(), line1, line2)


PROPAGATION_CHUNK = 1024
"""Times propagated per sgp4 call. sgp4's compiled propagation holds the GIL for the whole of
a call (18.7 ms for the 29,040 times of a 240 h pass search at 30 s, measured); in calls of
1,024 times (0.6 ms each) a thread running a prediction lets the service's event loop have
the GIL between them. The positions are the same: each time is propagated on its own."""


def _jd(unix_s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    days = unix_s / 86400.0
    whole = np.floor(days)
    return whole + _UNIX_EPOCH_JD, days - whole


@dataclass(frozen=True, slots=True)
class LookAngles:
    """Arrays over the requested times: compass azimuth 0..360, elevation, slant range."""

    azimuth_deg: NDArray[np.float64]
    elevation_deg: NDArray[np.float64]
    range_km: NDArray[np.float64]


class Satellite:
    """An SGP4-propagated satellite seen from one observer."""

    def __init__(self, tle: Tle, observer: Observer) -> None:
        self.tle = tle
        self.observer = observer
        self._satrec = Satrec.twoline2rv(tle.line1, tle.line2)
        if self._satrec.error:
            raise OrbitError(f"tle does not initialise SGP4: {SGP4_ERRORS[self._satrec.error]}")
        self._site = observer.ecef_km()
        lat, lon = math.radians(observer.latitude_deg), math.radians(observer.longitude_deg)
        # Rows: east, north, up unit vectors in Earth-fixed coordinates.
        self._enu = np.array([
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ])

    def __reduce__(self) -> tuple[type[Satellite], tuple[Tle, Observer]]:
        """Pickled as its element set and observer (SGP4's record is rebuilt from them): a
        satellite can be sent to another process."""
        return (Satellite, (self.tle, self.observer))

    @property
    def epoch_unix_s(self) -> float:
        jd = self._satrec.jdsatepoch - _UNIX_EPOCH_JD + self._satrec.jdsatepochF
        return float(jd * 86400.0)

    def teme_km(self, unix_s: ArrayLike) -> NDArray[np.float64]:
        """TEME position, shape (n, 3), straight from sgp4."""
        t = np.atleast_1d(np.asarray(unix_s, dtype=np.float64))
        jd, fr = _jd(t)
        parts = [self._satrec.sgp4_array(jd[k:k + PROPAGATION_CHUNK], fr[k:k + PROPAGATION_CHUNK])
                 for k in range(0, max(len(t), 1), PROPAGATION_CHUNK)]  # fmt: skip
        err = np.concatenate([p[0] for p in parts])
        r = np.concatenate([p[1] for p in parts])
        if np.any(err):
            code = int(err[err != 0][0])
            raise OrbitError(f"sgp4 failed at t = {t[err != 0][0]:.0f} s: {SGP4_ERRORS[code]}")
        return np.asarray(r)

    def look_angles(self, unix_s: ArrayLike) -> LookAngles:
        t = np.atleast_1d(np.asarray(unix_s, dtype=np.float64))
        r = self.teme_km(t)
        jd, fr = _jd(t)
        gmst = np.array([gstime(a + b) for a, b in zip(jd, fr, strict=True)])
        c, s = np.cos(gmst), np.sin(gmst)
        ecef = np.stack([c * r[:, 0] + s * r[:, 1], -s * r[:, 0] + c * r[:, 1], r[:, 2]], -1)
        east, north, up = self._enu @ (ecef - self._site).T
        az = np.degrees(np.arctan2(east, north)) % 360.0
        el = np.degrees(np.arctan2(up, np.hypot(east, north)))
        return LookAngles(az, el, np.sqrt(east**2 + north**2 + up**2))

    def elevation_deg(self, unix_s: float) -> float:
        return float(self.look_angles(unix_s).elevation_deg[0])


@dataclass(frozen=True, slots=True)
class Pass:
    """One pass above the minimum elevation: acquisition (AOS), culmination and loss (LOS)."""

    aos_unix_s: float
    los_unix_s: float
    culmination_unix_s: float
    max_elevation_deg: float
    aos_azimuth_deg: float
    culmination_azimuth_deg: float
    los_azimuth_deg: float

    @property
    def duration_s(self) -> float:
        return self.los_unix_s - self.aos_unix_s


CULMINATION_XATOL_S = 1e-3
"""The culmination is refined to 1 ms (the elevation changes by < 1e-6 deg in that)."""


def _culmination_unix_s(satellite: Satellite, aos_unix_s: float, los_unix_s: float) -> float:
    """The time of the highest elevation between AOS and LOS: the best of a 1 s grid, refined
    by bounded minimisation on the *offset* from that grid point. (On absolute POSIX seconds,
    about 1.8e9, scipy's relative tolerance is some 27 s and the search stopped after one
    evaluation: culminations were up to 27 s and 0.3 deg off near the zenith.)"""
    grid = np.linspace(aos_unix_s, los_unix_s, max(int(los_unix_s - aos_unix_s), 3))
    k = int(np.argmax(satellite.look_angles(grid).elevation_deg))
    centre = float(grid[k])
    low = float(grid[max(k - 1, 0)]) - centre
    high = float(grid[min(k + 1, grid.size - 1)]) - centre
    if high - low <= CULMINATION_XATOL_S:
        return centre
    from scipy.optimize import minimize_scalar  # here: scipy.optimize costs 0.3-0.5 s to import

    best = minimize_scalar(lambda dt: -satellite.elevation_deg(centre + dt), bounds=(low, high),
                           method="bounded", options={"xatol": CULMINATION_XATOL_S})
    return centre + float(best.x)


def predict_passes(
    satellite: Satellite,
    start_unix_s: float,
    duration_s: float,
    *,
    min_elevation_deg: float = 0.0,
    step_s: float = 30.0,
) -> list[Pass]:
    """Passes whose AOS or LOS lies in [start, start + duration] (a pass in progress at the
    start is included, with its true AOS). Elevation is sampled every ``step_s`` (30 s is
    short enough for LEO: the shortest pass worth tracking lasts minutes) and each crossing
    is refined with Brent's method to 1 ms; the culmination is the best of a 1 s grid refined
    to 1 ms by bounded minimisation on the offset from it (:func:`_culmination_unix_s`)."""
    from scipy.optimize import brentq  # as minimize_scalar in _culmination_unix_s

    if not (math.isfinite(duration_s) and 0.0 < duration_s <= 30 * 86400.0):
        raise OrbitError(f"duration_s = {duration_s!r} is outside (0, 2592000] s (30 days)")
    if not -10.0 <= min_elevation_deg < 90.0:
        raise OrbitError(f"min_elevation_deg = {min_elevation_deg!r} is outside [-10, 90)")
    if not 1.0 <= step_s <= 120.0:
        raise OrbitError(f"step_s = {step_s!r} is outside [1, 120] s")
    # Reach back one hour so a pass in progress at the start gets its real AOS.
    t = np.arange(start_unix_s - 3600.0, start_unix_s + duration_s + 3600.0 + step_s, step_s)
    h = satellite.look_angles(t).elevation_deg - min_elevation_deg

    def height(x: float) -> float:
        return satellite.elevation_deg(x) - min_elevation_deg

    rises = np.flatnonzero((h[:-1] < 0.0) & (h[1:] >= 0.0))
    sets = np.flatnonzero((h[:-1] >= 0.0) & (h[1:] < 0.0))
    passes: list[Pass] = []
    for i in rises:
        later = sets[sets >= i]
        if later.size == 0:
            break
        j = int(later[0])
        aos = float(brentq(height, t[i], t[i + 1], xtol=1e-3))
        los = float(brentq(height, t[j], t[j + 1], xtol=1e-3))
        if los < start_unix_s or aos > start_unix_s + duration_s:
            continue
        culm = _culmination_unix_s(satellite, aos, los)
        look = satellite.look_angles(np.array([aos, culm, los]))
        passes.append(Pass(aos, los, culm, float(look.elevation_deg[1]),
                           float(look.azimuth_deg[0]), float(look.azimuth_deg[1]),
                           float(look.azimuth_deg[2])))
    return passes
