"""Clocks the service reads the time of day from (POSIX seconds, UTC).

The service reads the date only where the sky needs it: satellite passes and tracking
(``Console.clock``, ``time.time`` by default). :class:`ClockFrom` is a clock set to a chosen
instant that then advances at the rate of the machine's monotonic clock, as the control loop
does: with it a test (or a rehearsal of a past pass on the simulated pedestal) predicts and
tracks the same passes whatever the day and hour it runs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class ClockFrom:
    """Reads ``start_unix_s`` when made, then advances with ``monotonic``."""

    def __init__(
        self, start_unix_s: float, monotonic: Callable[[], float] = time.monotonic
    ) -> None:
        if not math.isfinite(start_unix_s):
            raise ValueError(f"start_unix_s = {start_unix_s!r} must be finite")
        self._start_unix_s = start_unix_s
        self._monotonic = monotonic
        self._t0 = monotonic()

    def __call__(self) -> float:
        return self._start_unix_s + (self._monotonic() - self._t0)
