"""Telemetry fan-out for the WebSocket clients, paced by the control loop's own ticks.

One tick listener (:meth:`TelemetryHub._on_tick`, a few comparisons per client, nothing
else inside the tick) marks each subscription whose next frame is due; the client's writer
task then sends the newest snapshot's JSON (encoded once per tick for everybody, outside the
tick). No timer per client and none per frame: 20 clients at 50 Hz cost 1000 wake-ups a
second, not 3000 timer operations.

A client that cannot keep up skips frames: a frame that falls due while the previous one is
still being written is not queued (``skipped`` counts them). One whose write has not
completed within :data:`STALL_LIMIT_S` is dropped (its writer task is cancelled). Either way
the control loop never waits for a client.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass, field

from backend.control_loop import TickSample
from backend.motion import MotionClient

log = logging.getLogger(__name__)

STALL_LIMIT_S = 2.0


@dataclass(eq=False)
class Subscription:
    """One client's schedule: ``rate_hz`` frames per second, on the loop's ticks."""

    rate_hz: float
    next_due_s: float = 0.0
    busy_since_s: float | None = None
    skipped: int = 0
    ready: asyncio.Event = field(default_factory=asyncio.Event)
    writer: asyncio.Task[None] | None = None

    def set_rate(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz


class TelemetryHub:
    """Marks due subscriptions on every tick; see the module docstring."""

    def __init__(self, loop: MotionClient) -> None:
        self._loop = loop
        self._subscriptions: list[Subscription] = []
        loop.add_tick_listener(self._on_tick)

    def subscribe(self, rate_hz: float) -> Subscription:
        sub = Subscription(rate_hz=rate_hz)
        self._subscriptions.append(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        if sub in self._subscriptions:
            self._subscriptions.remove(sub)

    @property
    def clients(self) -> int:
        return len(self._subscriptions)

    def now_s(self) -> float:
        return self._loop.now_s()

    def _on_tick(self, sample: TickSample) -> None:
        t = sample.t_s
        for sub in self._subscriptions:
            if t < sub.next_due_s:
                continue
            # the next frame one interval on, never a burst to catch up after a stall
            sub.next_due_s = max(sub.next_due_s + 1.0 / sub.rate_hz, t)
            if sub.busy_since_s is None:
                sub.ready.set()
                continue
            sub.skipped += 1
            if t - sub.busy_since_s > STALL_LIMIT_S and sub.writer is not None:
                log.warning("telemetry: a WebSocket client stuck %.1f s in one frame's send "
                            "is dropped (%d frames skipped)", t - sub.busy_since_s,
                            sub.skipped)  # fmt: skip
                sub.writer.cancel()  # a client stuck this long is dropped
                sub.writer = None
