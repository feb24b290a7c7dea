"""The serial line's timing and the fault injector of the board emulator.

A pseudo-terminal moves bytes instantly, whatever baud rate is set on it, so the emulator
paces both directions itself: :class:`Wire` releases bytes at ``baud / 10`` bytes/s (8N1, ten
bit times per byte) after the previous bytes, as a UART would. A request therefore reaches the
board ``len * 10 / baud`` seconds after the host wrote it, and the reply reaches the host
``len * 10 / baud`` seconds after the board started sending.

:class:`Manipulator` plays the role of pymodbus's test "manipulator": it sits on the real data
path and drops or corrupts a fraction of whole frames (either direction) and adds latency to
replies, driven by a seeded random generator so a failing run can be repeated.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field


@dataclass
class Wire:
    """One direction of the line: bytes go out back to back at ``baud``; ``due`` pops what has
    fully arrived by ``now_s``."""

    baud: int
    _free_at_s: float = 0.0
    _pending: deque[tuple[float, bytes]] = field(default_factory=deque)

    @property
    def byte_time_s(self) -> float:
        return 10.0 / self.baud

    def send(self, data: bytes, now_s: float, delay_s: float = 0.0) -> float:
        """Queue ``data`` starting no earlier than ``now_s + delay_s``; returns its arrival."""
        start = max(self._free_at_s, now_s + delay_s)
        self._free_at_s = start + len(data) * self.byte_time_s
        self._pending.append((self._free_at_s, data))
        return self._free_at_s

    def due(self, now_s: float) -> bytes:
        out = bytearray()
        while self._pending and self._pending[0][0] <= now_s:
            out += self._pending.popleft()[1]
        return bytes(out)

    def next_due_s(self) -> float | None:
        return self._pending[0][0] if self._pending else None

    def clear(self) -> None:
        self._pending.clear()


@dataclass(frozen=True)
class FaultConfig:
    """Fault injection flags of ``pedestal board-emulator``.

    ``drop`` and ``corrupt`` are fractions of frames (each direction, independently) that
    vanish or get one bit flipped; ``latency_s`` delays every reply; after ``silent_after_s``
    the board neither reads nor answers (its watchdog still runs); after ``close_after_s``
    it closes the port and exits.
    """

    drop: float = 0.0
    corrupt: float = 0.0
    latency_s: float = 0.0
    silent_after_s: float | None = None
    close_after_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"--{name} {value}: must be a fraction in [0, 1]")
        if self.drop + self.corrupt > 1.0:
            raise ValueError(f"--drop {self.drop} + --corrupt {self.corrupt} must not exceed 1")
        if not 0.0 <= self.latency_s <= 10.0:
            raise ValueError(f"--latency-ms {self.latency_s * 1e3:g}: must lie in [0, 10000]")
        for name in ("silent_after_s", "close_after_s"):
            value = getattr(self, name)
            if value is not None and value < 0.0:
                flag = "--" + name.removesuffix("_s").replace("_", "-")
                raise ValueError(f"{flag} {value}: must be >= 0 seconds")


@dataclass
class Manipulator:
    """Drops or corrupts whole frames (bytes up to and including the 0x00 delimiter)."""

    faults: FaultConfig
    dropped: int = 0
    corrupted: int = 0
    _rng: random.Random = field(init=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.faults.seed)

    def apply(self, frame: bytes) -> bytes | None:
        """The frame as it goes over the line: unchanged, corrupted (one bit of the body
        flipped) or None (dropped)."""
        if not (self.faults.drop or self.faults.corrupt):
            return frame
        x = self._rng.random()
        if x < self.faults.drop:
            self.dropped += 1
            return None
        if x < self.faults.drop + self.faults.corrupt and len(frame) > 1:
            self.corrupted += 1
            data = bytearray(frame)
            data[self._rng.randrange(len(frame) - 1)] ^= 1 << self._rng.randrange(8)
            return bytes(data)
        return frame
