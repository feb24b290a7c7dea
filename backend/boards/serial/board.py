"""The real motor board over a serial port (pyserial), speaking docs/serial-protocol.md.

:class:`SerialBoard` joins a :class:`~backend.boards.serial.transport.SerialTransport` (the
port, its reader and writer threads, reconnection) and a
:class:`~backend.boards.serial.session.LinkSession` (the phase machine, the requests awaiting
a reply, the statistics; no I/O). The event loop takes the transport's lock only for the
session's arithmetic of one cycle; a tick never waits for the wire.

Pipelining: each ``exchange`` queues this cycle's request and returns the newest feedback
already received, normally the reply to the previous cycle's request (about one period
older than what :class:`~backend.boards.sim_board.SimulatedBoard` returns; see the protocol
document for the 200 Hz budget). Safety rules (docs/serial-protocol.md, "Host behaviour"):

- no valid frame for ``link_timeout_s``, a port error, or a refusal by the board while the
  loop wants motion (watchdog trip, NOT_ENABLED, LATCHED; a CLEAR refused because the estop
  switch is still open) raise
  :class:`~backend.boards.base.BoardLinkError`, so the control loop goes to ``fault``;
- after a loss, motion needs a cycle with ``enabled=False`` first (the loop sends that in
  ``fault`` and after the operator's reset), then CLEAR, ENABLE and SPEED;
- a speed reference the board does not accept (beyond its ``max_speed``, NaN) stops the
  motors and raises rather than being sent or clipped.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import TYPE_CHECKING

from backend.boards.base import Board, BoardCommand, BoardFeedback, BoardLinkError
from backend.boards.protocol import Feedback, HelloInfo
from backend.boards.serial.session import REPLY_TIMEOUT_S, LinkSession, LinkSilent
from backend.boards.serial.transport import PortOpener, SerialTransport, pyserial_opener
from backend.logs import event

if TYPE_CHECKING:
    from backend.settings import Settings
    from pedestal_core.geometry import Geometry

log = logging.getLogger(__name__)

LINK_TIMEOUT_S = 0.25
"""No valid frame while the reader listened this long after a request is a lost link (50
cycles at 200 Hz). Longer
than the board's 200 ms watchdog on purpose: a console stall shorter than the watchdog (a
loaded machine, a garbage collection) never faults, and a longer one trips the board's
watchdog, which the next reply reports (NOT_ENABLED) and which faults the loop anyway."""


class SerialBoard(Board):
    """Board backend on a serial port; constructed from settings ``serial_port`` and
    ``serial_baud`` like every backend (``cls(settings, geometry)``).

    ``opener`` replaces pyserial's port (an in-process
    :func:`~backend.boards.serial.loopback.null_modem` end, say); ``port`` then only names
    it in messages."""

    name = "serial"

    def __init__(
        self,
        settings: Settings,
        geometry: Geometry | None = None,
        *,
        port: str | None = None,
        baud: int | None = None,
        link_timeout_s: float = LINK_TIMEOUT_S,
        reply_timeout_s: float = REPLY_TIMEOUT_S,
        open_timeout_s: float = 10.0,
        opener: PortOpener | None = None,
    ) -> None:
        super().__init__()
        port_path = port or (str(settings.serial_port) if settings.serial_port else None)
        if not port_path:
            raise ValueError("board = 'serial' needs serial_port (--serial-port PATH)")
        self.port_path: str = port_path
        self.baud = baud or settings.serial_baud
        self.link_timeout_s = link_timeout_s
        self.open_timeout_s = open_timeout_s
        self.session = LinkSession(reply_timeout_s)
        self.transport = SerialTransport(
            opener or pyserial_opener(self.port_path, self.baud), self.port_path, self
        )

    @property
    def info(self) -> HelloInfo | None:
        """What the board said in HELLO_INFO (None before the first connection)."""
        return self.session.info

    @property
    def supports_zero(self) -> bool:
        """The board said ZERO in its HELLO_INFO capabilities."""
        return self.session.supports_zero

    # ---- lifecycle (event loop) -------------------------------------------------------

    async def _open(self) -> None:
        self.transport.start()
        deadline = time.monotonic() + self.open_timeout_s
        while time.monotonic() < deadline:
            with self.transport.lock:
                if self.transport.connected:
                    return
            await asyncio.sleep(0.01)
        await self._close()
        raise BoardLinkError(
            f"no board answered on {self.port_path} at {self.baud} baud within "
            f"{self.open_timeout_s:g} s ({self.link.last_error or 'no reply to HELLO'})"
        )

    async def _close(self) -> None:
        await asyncio.to_thread(self.transport.stop)

    async def exchange(self, command: BoardCommand) -> BoardFeedback:
        """One cycle (see the module docstring); link statistics follow the wire."""
        try:
            return await super().exchange(command)
        finally:
            self._publish_link()

    async def _exchange(self, command: BoardCommand) -> BoardFeedback:
        now = time.monotonic()
        transport, session = self.transport, self.session
        with transport.lock:
            try:
                session.expire_pending(now)
                loss = transport.take_loss()
                if loss is not None or not transport.connected:
                    session.refusal = None  # a refusal before the loss dies with the link
                    session.lost()
                    raise BoardLinkError(loss or f"reconnecting to {self.port_path}")
                try:
                    return session.cycle(command, now, transport.listened_at,
                                         self.link_timeout_s)  # fmt: skip
                except LinkSilent:
                    transport.disconnect()
                    raise
            finally:
                for wire in session.take_outbox():
                    transport.write(wire)

    def _lost(self) -> None:
        """As after a lost link: motion needs a motors-off cycle first."""
        with self.transport.lock:
            self.session.lost()

    def _publish_link(self) -> None:
        link = self.link
        with self.transport.lock:
            link.connected = self.transport.connected
            link.details.update(port=self.port_path, baud=self.baud)
            self.session.publish(link)

    # ---- what the transport reports (its lock held) -----------------------------------

    def link_connecting(self) -> None:
        self.session.counts["connect_attempts"] += 1

    def link_connected(self, info: HelloInfo, feedback: Feedback) -> None:
        self.session.connected(info, feedback)
        log.info(
            "serial board on %s: protocol %d, firmware %d.%d, watchdog %d ms",
            self.port_path, info.protocol_version, info.firmware_major, info.firmware_minor,
            info.watchdog_ms,
            extra=event("link_recovered" if self.session.counts["connect_attempts"] > 1
                        else "link_up", board="serial", port=str(self.port_path)),
        )  # fmt: skip

    def link_received(self, data: bytes, now: float) -> None:
        self.session.receive(data, now)

    def link_failed(self, reason: str) -> None:
        self.session.counts["link_losses"] += 1
        self.link.last_error = reason

    def link_error(self, reason: str) -> None:
        self.link.last_error = reason
