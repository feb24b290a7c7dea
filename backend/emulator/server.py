"""The emulator's loop: pty bytes in -> line timing -> fault injection -> frame decoder ->
board -> encoder -> fault injection -> line timing -> pty bytes out, plus the watchdog.

Single-threaded, ``select`` on the pty master with a timeout no longer than ``POLL_S`` so the
plant keeps running in real time and the watchdog trips on time even when nothing arrives.
Events are written to ``log`` (stderr) as one line each.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

from backend.boards.protocol import FrameDecoder, encode_frame
from backend.emulator.board import EmulatedBoard
from backend.emulator.line import FaultConfig, Manipulator, Wire
from backend.emulator.pty_port import PtyPort

STALL_S = 0.05
"""A loop iteration later than this (POLL_S is 2 ms) is a stall of the emulator process."""
POLL_S = 0.002
"""Longest sleep between plant updates and watchdog checks (the trip itself is placed at its
exact instant by :meth:`EmulatedBoard.advance_to`)."""


@dataclass
class ServerStats:
    requests: int = 0
    replies: int = 0


class EmulatorServer:
    """Serves one :class:`EmulatedBoard` on one :class:`PtyPort` until closed or told to stop."""

    def __init__(
        self,
        board: EmulatedBoard,
        port: PtyPort,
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
        self.decoder = FrameDecoder()
        self.stats = ServerStats()
        self._partial = bytearray()
        self.stalls = 0
        self._stop = False
        self._silent = False

    def stop(self) -> None:
        self._stop = True

    def _say(self, text: str) -> None:
        self.log.write(f"board-emulator: {text}\n")
        self.log.flush()

    def run(self) -> str:
        """Serve until stopped or ``close_after_s``; returns why it ended."""
        start = self.clock()
        f = self.faults
        previous = start
        while not self._stop:
            now = self.clock()
            if now - previous > STALL_S:
                # this process was not scheduled (a loaded machine); a board's MCU would have
                # run: the watchdog must not count time in which the emulator read nothing
                self.board.last_motion_s += now - previous
                self.stalls += 1
            previous = now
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
            readable, _, _ = select.select([self.port.master_fd], [], [], timeout)
            now = self.clock()
            if readable:
                data = self.port.read()
                if data and not self._silent:
                    self.inbound.send(data, now)
            self._process(self.inbound.due(now), now)
            out = self.outbound.due(now)
            if out:
                self.port.write(out)
            if self.board.advance_to(now):
                self._say(
                    f"watchdog: no SPEED/ENABLE for {self.board.config.watchdog_s * 1e3:g} ms;"
                    " motors stopped"
                )
        return "stopped"

    def _process(self, data: bytes, now: float) -> None:
        """Split arrived bytes into frames, pass each through the manipulator, decode, obey."""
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
            for frame in self.decoder.feed(mangled):
                self.stats.requests += 1
                was_estop = self.board.estop_latched
                reply = self.board.handle(frame, now)
                if self.board.estop_latched and not was_estop:
                    self._say("ESTOP: motors cut, latched until CLEAR")
                if reply is None or self._silent:
                    continue
                wire = self.manipulator.apply(encode_frame(frame.seq, reply))
                if wire is not None:
                    self.stats.replies += 1
                    self.outbound.send(wire, now, self.faults.latency_s)
