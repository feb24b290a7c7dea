"""The real motor board over a serial port (pyserial), speaking docs/serial-protocol.md.

Threads: pyserial calls block, so none of them runs on the event loop. A *reader* thread owns
the port: it connects (open, HELLO, QUERY), reads with a timeout on every call, decodes
frames, and on a port error closes the port and reconnects with back-off (0.1 s doubling to
2 s). A *writer* thread writes the requests :meth:`SerialBoard.exchange` queues. The event loop
only takes a lock for a few microseconds to swap plain values; a tick never waits for the wire.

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

import logging
import math
import queue
import threading
import time
from collections import OrderedDict, deque
from typing import TYPE_CHECKING

import serial

from backend.boards.base import Board, BoardCommand, BoardFeedback, BoardLinkError
from backend.boards.protocol import (
    PROTOCOL_VERSION,
    Capability,
    Clear,
    Disable,
    Enable,
    ErrorReply,
    Estop,
    Feedback,
    Frame,
    FrameDecoder,
    Hello,
    HelloInfo,
    Malformed,
    Message,
    Query,
    ResultCode,
    Speed,
    StatusBit,
    Zero,
    encode_frame,
    status_names,
)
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
REPLY_TIMEOUT_S = 0.1
"""A request unanswered for this long is counted as lost (20 cycles; the wire takes 4 ms)."""
HANDSHAKE_TIMEOUT_S = 0.5
RECONNECT_MIN_S = 0.1
RECONNECT_MAX_S = 2.0
READ_TIMEOUT_S = 0.02
RTT_WINDOW = 1000


class SerialBoard(Board):
    """Board backend on a serial port; constructed from settings ``serial_port`` and
    ``serial_baud`` like every backend (``cls(settings, geometry)``)."""

    name = "serial"

    def __init__(
        self,
        settings: Settings,
        geometry: Geometry | None = None,
        *,
        port: str | None = None,
        baud: int | None = None,
        link_timeout_s: float = LINK_TIMEOUT_S,
        open_timeout_s: float = 10.0,
    ) -> None:
        super().__init__()
        self.port_path = port or (str(settings.serial_port) if settings.serial_port else None)
        if not self.port_path:
            raise ValueError("board = 'serial' needs serial_port (--serial-port PATH)")
        self.baud = baud or settings.serial_baud
        self.link_timeout_s = link_timeout_s
        self.open_timeout_s = open_timeout_s
        self.info: HelloInfo | None = None
        # shared between the threads and the event loop; guarded by _lock
        self._lock = threading.Lock()
        self._port: serial.Serial | None = None
        self._connected = False
        self._loss: str | None = None  # why the link went down, reported once by exchange
        self._refusal: str | None = None  # a refusal by the board, reported once by exchange
        self._latest: Feedback | None = None
        self._latest_seq: int | None = None  # seq of the request ``_latest`` answers
        self._waiting_since: float | None = None  # first request sent since the last frame
        self._listened_at = 0.0  # when the reader's last read returned (reader thread writes)
        self._pending: OrderedDict[int, tuple[float, str]] = OrderedDict()
        self._rtts: deque[float] = deque(maxlen=RTT_WINDOW)
        self._last_rtt_ms: float | None = None
        self._counts = dict.fromkeys(
            ("frames", "lost_replies", "error_replies", "link_losses", "reconnects",
             "connect_attempts"), 0)  # fmt: skip
        self._decoder = FrameDecoder()
        self._t_wrap = (0, 0)  # (last raw t_us, wraps)
        # event-loop side only
        self._seq = 0
        self._phase = "off"  # off -> [clearing ->] enabling -> on
        self._phase_seq: int | None = None  # seq of the phase's first CLEAR/ENABLE
        self._armed = False  # a cycle with enabled=False seen since the last loss
        self._estop_sent = False  # an ESTOP went out since the last CLEAR took effect
        self._delimit = True
        self._stale_cycles = 0  # cycles whose feedback answers an older request
        self._late_cycles = 0  # ... older than the one before the previous
        self._max_age_cycles = 0  # oldest feedback returned, in cycles beyond the usual one
        self._writes: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # ---- lifecycle (event loop) -------------------------------------------------------

    async def _open(self) -> None:
        import asyncio

        self._stop.clear()
        self._threads = [
            threading.Thread(target=self._reader, name="serial-board-reader", daemon=True),
            threading.Thread(target=self._writer, name="serial-board-writer", daemon=True),
        ]
        for t in self._threads:
            t.start()
        deadline = time.monotonic() + self.open_timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if self._connected:
                    return
            await asyncio.sleep(0.01)
        await self._close()
        raise BoardLinkError(
            f"no board answered on {self.port_path} at {self.baud} baud within "
            f"{self.open_timeout_s:g} s ({self.link.last_error or 'no reply to HELLO'})"
        )

    async def _close(self) -> None:
        import asyncio

        self._stop.set()
        self._writes.put(None)
        for t in self._threads:
            await asyncio.to_thread(t.join, 2.0)
        self._threads = []
        with self._lock:
            self._drop_port()
            self._connected = False

    async def exchange(self, command: BoardCommand) -> BoardFeedback:
        """One cycle (see the module docstring); link statistics follow the wire."""
        try:
            return await super().exchange(command)
        finally:
            self._publish_link()

    async def _exchange(self, command: BoardCommand) -> BoardFeedback:
        now = time.monotonic()
        with self._lock:
            connected, loss, refusal = self._connected, self._loss, self._refusal
            self._loss = self._refusal = None
            latest, latest_seq = self._latest, self._latest_seq
            waiting_since = self._waiting_since
            self._expire_pending(now)
        timeout = self.link_timeout_s
        if loss is not None or not connected:
            self._lost()
            raise BoardLinkError(loss or f"reconnecting to {self.port_path}")
        if refusal is not None:
            self._lost()
            self._send(Disable())
            raise BoardLinkError(refusal)
        # lost only if the reader thread itself listened that long in vain (a stall of this
        # process, which delays the reader too, is not the board's silence)
        listened_s = self._listened_at - waiting_since if waiting_since is not None else 0.0
        if latest is None or listened_s > timeout:
            reason = f"no reply from the board for {timeout * 1e3:g} ms"
            self._declare_lost(reason)
            raise BoardLinkError(reason)
        if latest_seq is not None:
            age = (self._seq - latest_seq) % 256  # 0: the reply to the previous cycle
            self._stale_cycles += age >= 1
            self._late_cycles += age >= 2
            self._max_age_cycles = max(self._max_age_cycles, age)
        self._send(self._request_for(command, latest, latest_seq))
        return self._feedback(latest)

    @property
    def supports_zero(self) -> bool:
        """The board said ZERO in its HELLO_INFO capabilities."""
        return bool(self.info and self.info.capabilities & Capability.ZERO)

    # ---- the cycle's request -------------------------------------------------------------

    def _request_for(
        self, command: BoardCommand, latest: Feedback, latest_seq: int | None
    ) -> Message:
        if command.estop:
            self._phase = "off"
            self._estop_sent = True
            return Estop()
        if not command.enabled:
            self._phase = "off"
            self._armed = True
            if latest.status & StatusBit.ENABLED:
                return Disable()
            if command.zero_theta_deg is not None and self.supports_zero and self.info:
                per_deg = self.info.counts_per_rev / 360.0
                return Zero(round(command.zero_theta_deg[0] * per_deg),
                            round(command.zero_theta_deg[1] * per_deg))  # fmt: skip
            return Query()
        if not self._armed:
            raise BoardLinkError(
                "board link was lost; motion resumes only after the operator's reset"
            )
        for name in ("speed1_ref_deg_s", "speed2_ref_deg_s"):
            value = getattr(command, name)
            limit = self.info.max_speed_deg_s if self.info else 0.0
            if not math.isfinite(value) or abs(value) > limit:
                self._phase = "off"
                self._send(Disable())
                raise BoardLinkError(
                    f"{name} = {value!r} refused: the board accepts |speed| <= {limit:g} deg/s;"
                    " motors disabled"
                )
        # CLEAR (if a latch shows) and ENABLE are repeated until a reply to one of them shows
        # their effect: a lost frame delays the motion by a cycle instead of faulting it
        latches = StatusBit.ESTOP | StatusBit.WATCHDOG
        if self._phase == "off":
            # our own ESTOP needs a CLEAR even while the newest feedback predates it (replies
            # running late): else the ENABLE would meet the latch and be refused
            clear = latest.status & latches or self._estop_sent
            self._phase = "clearing" if clear else "enabling"
            self._phase_seq = None
        if self._phase == "clearing":
            if not (self._answered_since(latest_seq) and not latest.status & latches):
                return self._phase_request(Clear())
            self._phase, self._phase_seq = "enabling", None
            self._estop_sent = False
        if self._phase == "enabling":
            if not (self._answered_since(latest_seq) and latest.status & StatusBit.ENABLED):
                return self._phase_request(Enable())
            self._phase = "on"
        return Speed(command.speed1_ref_deg_s, command.speed2_ref_deg_s)

    def _phase_request(self, message: Message) -> Message:
        if self._phase_seq is None:
            self._phase_seq = (self._seq + 1) % 256  # the seq _send gives it
        return message

    def _answered_since(self, latest_seq: int | None) -> bool:
        """The latest feedback answers the phase's first request or a later one."""
        if self._phase_seq is None or latest_seq is None:
            return False
        return (latest_seq - self._phase_seq) % 256 < 128

    def _send(self, message: Message) -> None:
        self._seq = (self._seq + 1) % 256
        wire = encode_frame(self._seq, message)
        if self._delimit:
            wire = b"\x00" + wire  # terminate whatever partial frame the board may hold
            self._delimit = False
        with self._lock:
            now = time.monotonic()
            self._pending[self._seq] = (now, type(message).__name__)
            if self._waiting_since is None:
                self._waiting_since = now
        self._writes.put(wire)

    def _lost(self) -> None:
        self._phase = "off"
        self._armed = False
        self._delimit = True

    def _declare_lost(self, reason: str) -> None:
        self._lost()
        with self._lock:
            self._counts["link_losses"] += 1
            self._drop_port()
            self._connected = False

    def _feedback(self, fb: Feedback) -> BoardFeedback:
        scale = 360.0 / self.info.counts_per_rev if self.info else 0.0
        raw, wraps = self._t_wrap
        if fb.t_us < raw:
            wraps += 1
        self._t_wrap = (fb.t_us, wraps)
        return BoardFeedback(
            t_s=(fb.t_us + wraps * 2**32) * 1e-6,
            theta1_deg=fb.counts1 * scale,
            theta2_deg=fb.counts2 * scale,
            speed1_deg_s=fb.speed1_deg_s,
            speed2_deg_s=fb.speed2_deg_s,
            voltage1_v=fb.voltage1_v,
            voltage2_v=fb.voltage2_v,
            current1_a=fb.current1_a,
            current2_a=fb.current2_a,
            status=status_names(fb.status),
        )

    def _expire_pending(self, now: float) -> None:
        """(lock held) Requests unanswered for REPLY_TIMEOUT_S are lost."""
        while self._pending:
            seq, (sent, _) = next(iter(self._pending.items()))
            if now - sent < REPLY_TIMEOUT_S:
                break
            del self._pending[seq]
            self._counts["lost_replies"] += 1
            self._delimit = True

    def _publish_link(self) -> None:
        with self._lock:
            c = dict(self._counts)
            d = self._decoder.stats
            rtts = sorted(self._rtts)
            connected = self._connected
            last_rtt_ms = self._last_rtt_ms
        link = self.link
        link.connected = connected
        link.frames = c["frames"]
        link.errors = d.errors + c["lost_replies"] + c["error_replies"] + c["link_losses"]
        link.details.update(
            port=self.port_path,
            baud=self.baud,
            crc_errors=d.crc_errors,
            framing_errors=d.framing_errors,
            malformed=d.malformed,
            lost_replies=c["lost_replies"],
            error_replies=c["error_replies"],
            link_losses=c["link_losses"],
            reconnects=c["reconnects"],
            stale_cycles=self._stale_cycles,
            late_cycles=self._late_cycles,
            max_age_cycles=self._max_age_cycles,
            rtt_p50_ms=_quantile(rtts, 0.5),
            rtt_p99_ms=_quantile(rtts, 0.99),
        )
        if last_rtt_ms is not None:
            link.rtt_ms = last_rtt_ms
        if self.info is not None:  # what the board said in HELLO_INFO (commissioning checks)
            link.details.update(
                protocol_version=self.info.protocol_version,
                firmware=f"{self.info.firmware_major}.{self.info.firmware_minor}",
                counts_per_rev=self.info.counts_per_rev,
                watchdog_ms=self.info.watchdog_ms,
                max_speed_deg_s=self.info.max_speed_deg_s,
                can_zero=self.supports_zero,
            )

    # ---- threads ----------------------------------------------------------------------

    def _drop_port(self) -> None:
        """(lock held) Close the port; the reader reconnects."""
        if self._port is not None:
            try:
                self._port.close()
            except Exception:  # closing a vanished device may fail; it is gone either way
                pass
            self._port = None

    def _fail(self, reason: str) -> None:
        with self._lock:
            was_connected = self._connected
            if was_connected:  # else the port was closed on purpose (declared lost, closing)
                self._counts["link_losses"] += 1
                self._loss = reason
                self.link.last_error = reason
            self._connected = False
            self._drop_port()
        if was_connected:
            log.warning("serial board: %s", reason,
                        extra=event("link_lost", board="serial", reason=reason))  # fmt: skip

    def _writer(self) -> None:
        while not self._stop.is_set():
            data = self._writes.get()
            if data is None:
                continue
            with self._lock:
                port = self._port if self._connected else None
            if port is None:
                continue  # link down: the request is lost (and counted by its missing reply)
            try:
                port.write(data)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                self._fail(f"serial write failed: {exc}")

    def _reader(self) -> None:
        backoff = RECONNECT_MIN_S
        while not self._stop.is_set():
            with self._lock:
                port = self._port if self._connected else None
            if port is None:
                if self._connect():
                    backoff = RECONNECT_MIN_S
                else:
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2.0, RECONNECT_MAX_S)
                continue
            try:
                data = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                if not self._stop.is_set():
                    self._fail(f"serial port {self.port_path}: {exc}")
                continue
            self._listened_at = time.monotonic()  # read returns at least every READ_TIMEOUT_S
            if data:
                self._receive(data)

    def _receive(self, data: bytes) -> None:
        now = time.monotonic()
        frames = self._decoder.feed(data)
        with self._lock:
            for frame in frames:
                if isinstance(frame, Malformed):
                    continue
                self._counts["frames"] += 1
                self._waiting_since = None
                sent = self._pending.pop(frame.seq, None)
                # the board answers in order: anything sent before this request is lost
                while self._pending:
                    seq, (t, _) = next(iter(self._pending.items()))
                    if sent is None or t > sent[0]:
                        break
                    del self._pending[seq]
                    self._counts["lost_replies"] += 1
                    self._delimit = True
                if sent is not None:
                    rtt_ms = (now - sent[0]) * 1e3
                    self._rtts.append(rtt_ms)
                    self._last_rtt_ms = rtt_ms
                if isinstance(frame.message, Feedback):
                    self._latest_seq = frame.seq
                self._take(frame.message, sent[1] if sent else "?")

    def _take(self, message: Message, request: str) -> None:
        """(lock held) Act on one reply."""
        if isinstance(message, Feedback):
            self._latest = message
            if message.result is not ResultCode.OK:
                self._counts["error_replies"] += 1
                if request in ("Speed", "Enable", "Clear"):  # a CLEAR: estop switch open
                    why = ", ".join(sorted(status_names(message.status))) or "no status"
                    self._refusal = (
                        f"board refused {request.upper()}: {message.result.name} ({why})"
                    )
        elif isinstance(message, ErrorReply):
            self._counts["error_replies"] += 1

    def _connect(self) -> bool:
        """Open the port, HELLO and QUERY; True when connected. Runs on the reader thread."""
        with self._lock:
            self._counts["connect_attempts"] += 1
        try:
            port = serial.Serial(
                self.port_path, self.baud, timeout=READ_TIMEOUT_S, write_timeout=0.5
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            with self._lock:
                self.link.last_error = f"cannot open {self.port_path}: {exc}"
            return False
        try:
            port.reset_input_buffer()
            decoder = FrameDecoder()
            info = self._handshake(port, decoder, 250, Hello(PROTOCOL_VERSION))
            if isinstance(info, ErrorReply) and info.code is ResultCode.VERSION:
                raise BoardLinkError(
                    f"the board on {self.port_path} does not speak protocol version "
                    f"{PROTOCOL_VERSION}"
                )
            if not isinstance(info, HelloInfo):
                raise BoardLinkError(f"no HELLO_INFO from {self.port_path}")
            fb = self._handshake(port, decoder, 251, Query())
            if not isinstance(fb, Feedback):
                raise BoardLinkError(f"no FEEDBACK from {self.port_path}")
        except (BoardLinkError, serial.SerialException, OSError) as exc:
            port.close()
            with self._lock:
                self.link.last_error = str(exc)
            return False
        with self._lock:
            self.info = info
            self._port = port
            self._latest, self._latest_seq = fb, None
            self._pending.clear()
            self._waiting_since = None
            self._connected = True
            if self._counts["connect_attempts"] > 1:
                self._counts["reconnects"] += 1
        log.info(
            "serial board on %s: protocol %d, firmware %d.%d, watchdog %d ms",
            self.port_path, info.protocol_version, info.firmware_major, info.firmware_minor,
            info.watchdog_ms,
            extra=event("link_recovered" if self._counts["connect_attempts"] > 1 else "link_up",
                        board="serial", port=str(self.port_path)),
        )  # fmt: skip
        return True

    def _handshake(
        self, port: serial.Serial, decoder: FrameDecoder, seq: int, message: Message
    ) -> Message | None:
        port.write(b"\x00" + encode_frame(seq, message))
        deadline = time.monotonic() + HANDSHAKE_TIMEOUT_S
        while time.monotonic() < deadline and not self._stop.is_set():
            for frame in decoder.feed(port.read(port.in_waiting or 1)):
                if isinstance(frame, Frame) and frame.seq == seq:
                    return frame.message
        return None


def _quantile(sorted_values: list[float], q: float) -> float:
    if not sorted_values:
        return 0.0
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]
