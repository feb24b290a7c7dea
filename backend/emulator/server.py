"""The emulator's loop: pty bytes in -> line timing -> fault injection -> the firmware (its
own frame decoder, state machine and replies) -> fault injection -> line timing -> pty bytes
out, with the firmware's speed-loop interrupt and the plant run in real time in between.

Single-threaded, waiting on the board's end of the line (the pty master, or an in-process
:func:`~backend.boards.serial.loopback.null_modem` end) with a timeout no longer than
``POLL_S`` so the
speed loops and the plant keep up with the clock (one interrupt per millisecond, caught up
after each wait) and the firmware's watchdog trips on time even when nothing arrives.
Events are written to ``log`` (stderr) as one line each.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, TextIO

from backend.boards.serial.loopback import LineClosed
from backend.emulator.host_hal import FirmwareHost
from backend.emulator.line import FaultConfig, Manipulator, Wire

POLL_S = 0.002
"""Longest sleep between catching the speed loops and the plant up with the clock."""


class BoardEnd(Protocol):
    """The board's end of the line: :class:`~backend.emulator.pty_port.PtyPort` or a
    :class:`~backend.boards.serial.loopback.LoopbackPort`."""

    def wait_readable(self, timeout_s: float) -> bool: ...

    def read(self) -> bytes: ...

    def write(self, data: bytes) -> object: ...


@dataclass
class ServerStats:
    requests: int = 0
    replies: int = 0


class EmulatorServer:
    """Serves one :class:`FirmwareHost` on one line until closed or told to stop (or, on an
    in-process line, until the host hangs up)."""

    def __init__(
        self,
        board: FirmwareHost,
        port: BoardEnd,
        *,
        baud: int,
        faults: FaultConfig,
        log: TextIO,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.board = board
        self.port = port
        self.faults = faults
        self.log = log
        self.clock = clock
        self.inbound = Wire(baud)
        self.outbound = Wire(baud)
        self.manipulator = Manipulator(faults)
        self.stats = ServerStats()
        self._partial = bytearray()
        self._stop = False
        self._silent = False
        self._estop_changed = False

    def stop(self) -> None:
        self._stop = True

    def set_estop_input(self, is_open: bool) -> None:
        """Open or close the board's emergency-stop switch (from a signal handler)."""
        self.board.hal.estop_open = is_open
        self._estop_changed = True

    def _say(self, text: str) -> None:
        self.log.write(f"board-emulator: {text}\n")
        self.log.flush()

    def run(self) -> str:
        """Serve until stopped or ``close_after_s``; returns why it ended."""
        try:
            return self._serve()
        except LineClosed:
            self._say("the host hung up the line")
            return "hung up"

    def _serve(self) -> str:
        start = self.clock()
        f = self.faults
        loops = self.board.board.loops
        while not self._stop:
            now = self.clock()
            elapsed = now - start
            if f.close_after_s is not None and elapsed >= f.close_after_s:
                self._say(f"closing the port after {f.close_after_s:g} s (--close-after)")
                return "closed"
            if f.silent_after_s is not None and elapsed >= f.silent_after_s and not self._silent:
                self._silent = True
                self.inbound.clear()
                self.outbound.clear()
                self._say(f"silent after {f.silent_after_s:g} s (--silent-after)")
            timeout = POLL_S
            for due in (self.inbound.next_due_s(), self.outbound.next_due_s()):
                if due is not None:
                    timeout = min(timeout, max(0.0, due - now))
            readable = self.port.wait_readable(timeout)
            now = self.clock()
            trips = (loops.watchdog_trips, loops.estop_trips)
            self.board.advance_to(now)
            if readable:
                data = self.port.read()
                if data and not self._silent:
                    self.inbound.send(data, now)
            self._process(self.inbound.due(now), now)
            out = self.outbound.due(now)
            if out:
                self.port.write(out)
            if loops.watchdog_trips != trips[0]:
                self._say(
                    f"watchdog: no SPEED/ENABLE for {self.board.config.watchdog_ms} ms;"
                    " motors stopped"
                )
            if self._estop_changed:
                self._estop_changed = False
                state = "open" if self.board.hal.estop_open else "closed"
                self._say(f"estop switch {state} (signal)")
            if loops.estop_trips != trips[1]:
                self._say("estop input open: motors cut, ESTOP latched")
        return "stopped"

    def _process(self, data: bytes, now: float) -> None:
        """Split arrived bytes into frames at each 0x00, pass each through the manipulator,
        hand it to the firmware, and send its replies."""
        if not data:
            return
        self._partial += data
        while True:
            end = self._partial.find(0)
            if end < 0:
                return
            chunk = bytes(self._partial[: end + 1])
            del self._partial[: end + 1]
            mangled = self.manipulator.apply(chunk) if len(chunk) > 1 else chunk
            if mangled is None:
                continue
            loops = self.board.board.loops
            was_estop = loops.estop
            self.stats.requests += 1
            replies = self.board.receive(mangled)
            if loops.estop and not was_estop:
                self._say("ESTOP: motors cut, latched until CLEAR")
            if self._silent:
                continue
            for reply in replies:
                wire = self.manipulator.apply(reply)
                if wire is not None:
                    self.stats.replies += 1
                    self.outbound.send(wire, now, self.faults.latency_s)
