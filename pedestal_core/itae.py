"""The performance index of the paper: ITAE (Eq. 23) and error bands, on recorded arrays.

``J_ITAE = integral_0^T t |e(t)| dt`` (Eq. 23), per axis, with attitude errors in degrees and
time in seconds, so ITAE is in deg.s^2. On samples it is the left rectangle sum
``sum_k t_k |e_k| (t_{k+1} - t_k)`` (the last interval repeats the one before), which is what
the simulator's compiled loop accumulates at its controller rate (:mod:`pedestal_core.simulate`);
the same function scores a recording of the real pedestal, whose samples need not be evenly
spaced. The error band is (min, max) of the signed error, as the paper quotes its ranges
(e.g. pitch error within [-1.5, 1.3] deg under PI, section 5.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


class ItaeError(ValueError):
    """Input the index cannot be computed on; names the argument and the problem."""


def _checked(t_s: ArrayLike, error: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t_s, dtype=np.float64)
    e = np.asarray(error, dtype=np.float64)
    if t.ndim != 1 or e.shape != t.shape:
        raise ItaeError(f"t_s and error must be 1-D of one length (got {t.shape} and {e.shape})")
    if t.size < 2:
        raise ItaeError(f"t_s has {t.size} samples; at least 2 are needed")
    if not (np.isfinite(t).all() and np.isfinite(e).all()):
        raise ItaeError("t_s and error must be finite")
    if (np.diff(t) <= 0).any():
        j = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ItaeError(f"t_s[{j}] = {t[j]} is not after t_s[{j - 1}] = {t[j - 1]}")
    return t, e


def itae(t_s: ArrayLike, error: ArrayLike) -> float:
    """Eq. 23 on samples (left rectangle rule), in (unit of error) x s^2."""
    t, e = _checked(t_s, error)
    dt = np.diff(t)
    dt = np.append(dt, dt[-1])
    return float(np.sum(t * np.abs(e) * dt))


def error_band(error: ArrayLike) -> tuple[float, float]:
    """(min, max) of the signed error."""
    e = np.asarray(error, dtype=np.float64)
    if e.size == 0:
        raise ItaeError("error is empty")
    return float(e.min()), float(e.max())


@dataclass(frozen=True, slots=True)
class AxisScore:
    """ITAE (deg.s^2) and error band (deg) of one axis."""

    itae: float
    band_deg: tuple[float, float]


def score(
    t_s: ArrayLike, pitch_error_deg: ArrayLike, azimuth_error_deg: ArrayLike
) -> dict[str, AxisScore]:
    """ITAE and error band of both axes: ``{"pitch": AxisScore, "azimuth": AxisScore}``."""
    return {
        "pitch": AxisScore(itae(t_s, pitch_error_deg), error_band(pitch_error_deg)),
        "azimuth": AxisScore(itae(t_s, azimuth_error_deg), error_band(azimuth_error_deg)),
    }
