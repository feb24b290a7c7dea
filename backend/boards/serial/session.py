"""The host side of the serial link without any I/O: what to send each cycle and what the
replies mean (docs/serial-protocol.md, "Host behaviour").

:class:`LinkSession` holds the phase machine (off -> [clearing ->] enabling -> on), the
requests awaiting a reply, the newest feedback and the link statistics. It never touches a
port, a thread or the clock: every method takes the instant it runs at (``now``, monotonic
seconds), and the frames it wants sent collect in an outbox that the caller writes to its
transport (:mod:`backend.boards.serial.transport`). It is not thread-safe: the caller
serialises access (:class:`~backend.boards.serial.board.SerialBoard` holds the transport's
lock around every call).
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque

from backend.boards.base import BoardCommand, BoardFeedback, BoardLinkError, LinkStatus
from backend.boards.protocol import (
    Capability,
    Clear,
    Disable,
    Enable,
    ErrorReply,
    Estop,
    Feedback,
    FrameDecoder,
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

REPLY_TIMEOUT_S = 0.1
"""A request unanswered for this long is counted as lost (20 cycles; the wire takes 4 ms)."""
RTT_WINDOW = 1000
COUNTS = ("frames", "lost_replies", "error_replies", "link_losses", "reconnects",
          "connect_attempts")  # fmt: skip


class LinkSilent(BoardLinkError):
    """No valid frame for the link timeout: the link is declared lost (the transport drops
    the port and reconnects)."""


class LinkSession:
    """One host's conversation with one board (see the module docstring)."""

    def __init__(self, reply_timeout_s: float = REPLY_TIMEOUT_S) -> None:
        self.reply_timeout_s = reply_timeout_s
        """A request unanswered this long is counted as lost."""
        self.info: HelloInfo | None = None
        self.latest: Feedback | None = None
        self.latest_seq: int | None = None  # seq of the request ``latest`` answers
        self.waiting_since: float | None = None  # first request sent since the last frame
        self.refusal: str | None = None  # a refusal by the board, reported once by cycle
        self.pending: OrderedDict[int, tuple[float, str]] = OrderedDict()
        self.rtts: deque[float] = deque(maxlen=RTT_WINDOW)
        self.last_rtt_ms: float | None = None
        self.counts = dict.fromkeys(COUNTS, 0)
        self.decoder = FrameDecoder()
        self.outbox: list[bytes] = []
        self._t_wrap = (0, 0)  # (last raw t_us, wraps)
        self._seq = 0
        self._phase = "off"  # off -> [clearing ->] enabling -> on
        self._phase_seq: int | None = None  # seq of the phase's first CLEAR/ENABLE
        self._armed = False  # a cycle with enabled=False seen since the last loss
        self._estop_sent = False  # an ESTOP went out since the last CLEAR took effect
        self._delimit = True
        self.stale_cycles = 0  # cycles whose feedback answers an older request
        self.late_cycles = 0  # ... older than the one before the previous
        self.max_age_cycles = 0  # oldest feedback returned, in cycles beyond the usual one

    @property
    def supports_zero(self) -> bool:
        """The board said ZERO in its HELLO_INFO capabilities."""
        return bool(self.info and self.info.capabilities & Capability.ZERO)

    # ---- the link coming and going --------------------------------------------------------

    def connected(self, info: HelloInfo, feedback: Feedback) -> None:
        """The handshake succeeded: ``info`` answered HELLO, ``feedback`` answered QUERY."""
        self.info = info
        self.latest, self.latest_seq = feedback, None
        self.pending.clear()
        self.waiting_since = None
        if self.counts["connect_attempts"] > 1:
            self.counts["reconnects"] += 1

    def lost(self) -> None:
        """Motion needs a motors-off cycle, then CLEAR and ENABLE again; the next frame starts
        with a delimiter."""
        self._phase = "off"
        self._armed = False
        self._delimit = True

    def take_outbox(self) -> list[bytes]:
        out, self.outbox = self.outbox, []
        return out

    # ---- one control cycle ----------------------------------------------------------------

    def cycle(
        self, command: BoardCommand, now: float, listened_at: float, timeout_s: float
    ) -> BoardFeedback:
        """Queue this cycle's request in the outbox and return the newest feedback received.

        ``listened_at`` is when the transport's last read returned: the link is lost only if
        the reader itself listened ``timeout_s`` in vain since the first unanswered request (a
        stall of this process, which delays the reader too, is not the board's silence).
        Raises :class:`~backend.boards.base.BoardLinkError` on a refusal by the board, on a
        speed it cannot take, and (:class:`LinkSilent`) on silence. The caller expires the
        pending requests first (:meth:`expire_pending`), connected or not."""
        refusal, self.refusal = self.refusal, None
        if refusal is not None:
            self.lost()
            self.send(Disable(), now)
            raise BoardLinkError(refusal)
        latest, latest_seq = self.latest, self.latest_seq
        waiting_since = self.waiting_since
        listened_s = listened_at - waiting_since if waiting_since is not None else 0.0
        if latest is None or listened_s > timeout_s:
            self.lost()
            self.counts["link_losses"] += 1
            raise LinkSilent(f"no reply from the board for {timeout_s * 1e3:g} ms")
        if latest_seq is not None:
            age = (self._seq - latest_seq) % 256  # 0: the reply to the previous cycle
            self.stale_cycles += age >= 1
            self.late_cycles += age >= 2
            self.max_age_cycles = max(self.max_age_cycles, age)
        self.send(self._request_for(command, latest, latest_seq, now), now)
        return self._feedback(latest)

    def _request_for(
        self, command: BoardCommand, latest: Feedback, latest_seq: int | None, now: float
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
                self.send(Disable(), now)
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
            self._phase_seq = (self._seq + 1) % 256  # the seq send gives it
        return message

    def _answered_since(self, latest_seq: int | None) -> bool:
        """The latest feedback answers the phase's first request or a later one."""
        if self._phase_seq is None or latest_seq is None:
            return False
        return (latest_seq - self._phase_seq) % 256 < 128

    def send(self, message: Message, now: float) -> None:
        """Give ``message`` the next seq, await its reply, and put its frame in the outbox."""
        self._seq = (self._seq + 1) % 256
        wire = encode_frame(self._seq, message)
        if self._delimit:
            wire = b"\x00" + wire  # terminate whatever partial frame the board may hold
            self._delimit = False
        self.pending[self._seq] = (now, type(message).__name__)
        if self.waiting_since is None:
            self.waiting_since = now
        self.outbox.append(wire)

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

    def expire_pending(self, now: float) -> None:
        """Requests unanswered for :attr:`reply_timeout_s` are lost."""
        while self.pending:
            seq, (sent, _) = next(iter(self.pending.items()))
            if now - sent < self.reply_timeout_s:
                break
            del self.pending[seq]
            self.counts["lost_replies"] += 1
            self._delimit = True

    # ---- what the board sends -------------------------------------------------------------

    def receive(self, data: bytes, now: float) -> None:
        """Bytes read from the line: decode the frames and match them to their requests."""
        for frame in self.decoder.feed(data):
            if isinstance(frame, Malformed):
                continue
            self.counts["frames"] += 1
            self.waiting_since = None
            sent = self.pending.pop(frame.seq, None)
            # the board answers in order: anything sent before this request is lost
            while self.pending:
                seq, (t, _) = next(iter(self.pending.items()))
                if sent is None or t > sent[0]:
                    break
                del self.pending[seq]
                self.counts["lost_replies"] += 1
                self._delimit = True
            if sent is not None:
                rtt_ms = (now - sent[0]) * 1e3
                self.rtts.append(rtt_ms)
                self.last_rtt_ms = rtt_ms
            if isinstance(frame.message, Feedback):
                self.latest_seq = frame.seq
            self._take(frame.message, sent[1] if sent else "?")

    def _take(self, message: Message, request: str) -> None:
        """Act on one reply."""
        if isinstance(message, Feedback):
            self.latest = message
            if message.result is not ResultCode.OK:
                self.counts["error_replies"] += 1
                if request in ("Speed", "Enable", "Clear"):  # a CLEAR: estop switch open
                    why = ", ".join(sorted(status_names(message.status))) or "no status"
                    self.refusal = (
                        f"board refused {request.upper()}: {message.result.name} ({why})"
                    )
        elif isinstance(message, ErrorReply):
            self.counts["error_replies"] += 1

    # ---- statistics -----------------------------------------------------------------------

    def publish(self, link: LinkStatus) -> None:
        """Copy the statistics into ``link`` (frames, errors, round trips, HELLO_INFO)."""
        c = self.counts
        d = self.decoder.stats
        rtts = sorted(self.rtts)
        link.frames = c["frames"]
        link.errors = d.errors + c["lost_replies"] + c["error_replies"] + c["link_losses"]
        link.details.update(
            crc_errors=d.crc_errors,
            framing_errors=d.framing_errors,
            malformed=d.malformed,
            lost_replies=c["lost_replies"],
            error_replies=c["error_replies"],
            link_losses=c["link_losses"],
            reconnects=c["reconnects"],
            stale_cycles=self.stale_cycles,
            late_cycles=self.late_cycles,
            max_age_cycles=self.max_age_cycles,
            rtt_p50_ms=_quantile(rtts, 0.5),
            rtt_p99_ms=_quantile(rtts, 0.99),
        )
        if self.last_rtt_ms is not None:
            link.rtt_ms = self.last_rtt_ms
        if self.info is not None:  # what the board said in HELLO_INFO (commissioning checks)
            link.details.update(
                protocol_version=self.info.protocol_version,
                firmware=f"{self.info.firmware_major}.{self.info.firmware_minor}",
                counts_per_rev=self.info.counts_per_rev,
                watchdog_ms=self.info.watchdog_ms,
                max_speed_deg_s=self.info.max_speed_deg_s,
                can_zero=self.supports_zero,
            )


def _quantile(sorted_values: list[float], q: float) -> float:
    if not sorted_values:
        return 0.0
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]
