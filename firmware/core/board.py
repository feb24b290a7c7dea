"""The board's state machine (docs/serial-protocol.md, "Board behaviour"), run by the main loop.

:class:`Board` owns the :class:`~firmware.core.speed.SpeedLoops` (the interrupt's state), a
:class:`~firmware.core.wire.FrameReader` and one transmit buffer. :meth:`Board.receive`
takes bytes as they come off the serial line and writes each reply through ``hal.write``.

States: DISABLED (motors 0 V) and ENABLED (speed loops run on the last SPEED); latches ESTOP
(request or estop input) and WATCHDOG (no SPEED/ENABLE for ``watchdog_ms``, tripped by the
interrupt); DRIVER_FAULT (the main loop saw the interrupt stop, :meth:`driver_fault`).
"""

import struct

from firmware.core import wire
from firmware.core.speed import SpeedLoops

_U32 = 0xFFFFFFFF
INTERRUPT_STALL_MS = 20
"""The speed-loop interrupt not running for this long (20 periods) is a DRIVER_FAULT."""


class Board:
    """One board: protocol in, speed loops out. ``hal`` gives ``read_counts(m)``,
    ``set_duty(m, duty)``, ``estop_input()`` (interrupt side), ``current_ma(m)`` and
    ``write(data)`` (main-loop side)."""

    def __init__(self, config, hal) -> None:
        self.config = config
        self.hal = hal
        self.loops = SpeedLoops(config, hal)
        self.reader = wire.FrameReader()
        self.tx_body = bytearray(wire.MAX_BODY_BYTES)
        self.tx = bytearray(wire.MAX_FRAME_BYTES + 2)
        self.offsets = [0, 0]  # reported counts = raw + offset (ZERO)
        self.zeroed = 0
        self.fault = 0  # DRIVER_FAULT: latched until power-off
        self.ignored_replies = 0
        self.malformed = 0
        self.requests = 0
        self.clock_ticks = 0  # unwrapped speed-loop ticks (main loop; may grow past 2**30)
        self._seen_ticks = 0
        self._watched_ticks = -1
        self._stalled_ms = 0
        self.max_speed = round(config.max_speed_deg_s * 100.0)
        self.tick_us = 1000000 // config.loop_rate_hz

    # ---- bytes in, replies out ----------------------------------------------------------

    def receive(self, data) -> None:
        """Feed received bytes; every complete frame is obeyed and answered at once."""
        reader = self.reader
        for byte in data:
            size = reader.push(byte)
            if size:
                self._obey(reader.body, size)

    def _obey(self, body, size: int) -> None:
        kind = body[0]
        seq = body[1]
        payload_bytes = size - 4
        self.requests += 1
        if kind & wire.REPLY_BIT:  # a reply, an echo or a loop-back: never obeyed
            self.ignored_replies += 1
            return
        expected = wire.PAYLOAD_BYTES.get(kind, -1)
        if expected < 0:
            self.malformed += 1
            self._error(seq, kind, wire.UNKNOWN_TYPE)
            return
        if expected != payload_bytes:
            self.malformed += 1
            self._error(seq, kind, wire.BAD_LENGTH)
            return
        if kind == wire.HELLO:
            self.loops.disable()
            if body[2] != wire.PROTOCOL_VERSION:
                self._error(seq, kind, wire.VERSION)
            else:
                self._hello_info(seq)
            return
        self._feedback(seq, self._result(kind, body))

    def _result(self, kind: int, body) -> int:
        loops = self.loops
        if kind == wire.QUERY:
            return wire.OK
        if kind == wire.ESTOP:
            loops.disable()
            loops.estop = 1
            return wire.OK
        if kind == wire.DISABLE:
            loops.disable()
            return wire.OK
        if kind == wire.CLEAR:
            loops.watchdog = 0
            if self.hal.estop_input():
                return wire.LATCHED  # the switch is still open: ESTOP stays
            loops.estop = 0
            return wire.OK
        if kind == wire.ZERO:
            if loops.enabled:
                return wire.BUSY
            c1, c2 = struct.unpack_from("<ii", body, 2)
            self.zero(c1, c2)
            return wire.OK
        if kind == wire.ENABLE:
            if loops.estop or self.fault or self.hal.estop_input():
                return wire.LATCHED
            if not loops.enabled:
                loops.enable()
            else:
                loops.feed()
            return wire.OK
        if kind == wire.SPEED:
            if not loops.enabled:
                return wire.NOT_ENABLED
            r1, r2 = struct.unpack_from("<hh", body, 2)
            if abs(r1) > self.max_speed or abs(r2) > self.max_speed:
                loops.m1.ref = 0
                loops.m2.ref = 0
                return wire.BAD_VALUE
            loops.m1.ref = r1
            loops.m2.ref = r2
            loops.feed()
            return wire.OK
        return wire.UNSUPPORTED  # HOME: no index switch on this board (capability HOME clear)

    def zero(self, counts1: int, counts2: int) -> None:
        """Set both counters (the ZERO request; refused by the caller while enabled)."""
        self.offsets[0] = counts1 - self.loops.m1.counts
        self.offsets[1] = counts2 - self.loops.m2.counts
        self.zeroed = 1

    def driver_fault(self) -> None:
        """The board can no longer control its motors: both off, DRIVER_FAULT latched."""
        self.loops.disable()
        self.fault = 1

    def watch_interrupt(self, elapsed_ms: int) -> None:
        """Called by the main loop with the ms since its previous call: if the speed-loop
        interrupt has not ticked for ``INTERRUPT_STALL_MS`` (an exception in it disables it
        on MicroPython, leaving the PWM as it was), cut the motors and latch DRIVER_FAULT."""
        ticks = self.loops.ticks
        if ticks != self._watched_ticks:
            self._watched_ticks = ticks
            self._stalled_ms = 0
            return
        self._stalled_ms += elapsed_ms
        if self._stalled_ms > INTERRUPT_STALL_MS and not self.fault:
            self.driver_fault()

    # ---- state and clock ----------------------------------------------------------------

    def status(self) -> int:
        loops = self.loops
        bits = 0
        if loops.enabled:
            bits |= wire.ST_ENABLED
        if loops.estop:
            bits |= wire.ST_ESTOP
        if loops.watchdog:
            bits |= wire.ST_WATCHDOG
        if self.fault:
            bits |= wire.ST_DRIVER_FAULT
        if self.zeroed:
            bits |= wire.ST_ZEROED
        return bits

    def t_us(self) -> int:
        """The board's clock in microseconds, from the speed-loop ticks (wraps at 2**32)."""
        now = self.loops.ticks
        self.clock_ticks += (now - self._seen_ticks) & ((1 << 30) - 1)
        self._seen_ticks = now
        return (self.clock_ticks * self.tick_us) & _U32

    def counts(self, m: int) -> int:
        motor = self.loops.m1 if m == 0 else self.loops.m2
        return motor.counts + self.offsets[m]

    # ---- replies ------------------------------------------------------------------------

    def _send(self, kind: int, seq: int, payload_bytes: int) -> None:
        body = self.tx_body
        body[0] = kind
        body[1] = seq
        n = wire.encode_into(body, payload_bytes, self.tx)
        self.hal.write(memoryview(self.tx)[:n])

    def _error(self, seq: int, kind: int, code: int) -> None:
        self.tx_body[2] = kind
        self.tx_body[3] = code
        self._send(wire.ERROR, seq, 2)

    def _feedback(self, seq: int, result: int) -> None:
        m1 = self.loops.m1
        m2 = self.loops.m2
        struct.pack_into(
            wire.FEEDBACK_FORMAT, self.tx_body, 2,
            result, self.status(), self.t_us(), self.counts(0), self.counts(1),
            m1.speed, m2.speed, _i16(m1.u_mv), _i16(m2.u_mv),
            _i16(self.hal.current_ma(0)), _i16(self.hal.current_ma(1)),
        )  # fmt: skip
        self._send(wire.FEEDBACK, seq, wire.PAYLOAD_BYTES[wire.FEEDBACK])

    def _hello_info(self, seq: int) -> None:
        c = self.config
        struct.pack_into(
            wire.HELLO_INFO_FORMAT, self.tx_body, 2,
            wire.PROTOCOL_VERSION, c.firmware_major, c.firmware_minor, c.capabilities,
            c.counts_per_rev, c.watchdog_ms, self.max_speed,
        )  # fmt: skip
        self._send(wire.HELLO_INFO, seq, wire.PAYLOAD_BYTES[wire.HELLO_INFO])


def _i16(value: int) -> int:
    if value > 32767:
        return 32767
    if value < -32767:
        return -32767
    return value
