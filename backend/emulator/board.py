"""The emulated board's behaviour (docs/serial-protocol.md, "Board behaviour"), given the time.

:class:`EmulatedBoard` holds the drive (two motors under their inner PD speed loops, paper
Eq. 15, :class:`pedestal_core.drive.SpeedLoopDrive`), the DISABLED/ENABLED state, the ESTOP
and WATCHDOG latches and the encoder counters. It does no I/O and reads no clock: the server
passes ``now_s`` (its monotonic clock) to every call, and the drive is advanced in real time
up to that instant under the references in force. The watchdog trip is placed at its exact
instant (last accepted SPEED/ENABLE + ``watchdog_s``), not at the next poll.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from backend.boards.protocol import (
    PROTOCOL_VERSION,
    REPLY_TYPES,
    Capability,
    Clear,
    Disable,
    Enable,
    ErrorReply,
    Estop,
    Feedback,
    Frame,
    Hello,
    HelloInfo,
    Home,
    Malformed,
    Message,
    Query,
    ResultCode,
    Speed,
    StatusBit,
    Zero,
)
from pedestal_core.drive import DriveFeedback, SpeedLoopDrive

FIRMWARE_VERSION = (1, 0)


@dataclass(frozen=True)
class BoardConfig:
    """What the emulated board reports in HELLO_INFO and how it behaves."""

    counts_per_rev: float
    watchdog_s: float = 0.2
    max_speed_deg_s: float = 327.67


class EmulatedBoard:
    """A motor board behind the protocol; every method takes the current time ``now_s``."""

    def __init__(self, drive: SpeedLoopDrive, config: BoardConfig, *, now_s: float) -> None:
        self.drive = drive
        self.config = config
        self.enabled = False
        self.estop_latched = False
        self.watchdog_latched = False
        self.zeroed = True  # the emulator starts zeroed at its start pose
        self.refs = (0.0, 0.0)
        self.last_motion_s = now_s
        self.watchdog_trips = 0
        self.ignored_replies = 0
        self._offsets = (0, 0)
        self._now_s = now_s
        self._fb: DriveFeedback = drive.feedback()

    # ---- time --------------------------------------------------------------------------

    def advance_to(self, now_s: float) -> bool:
        """Run the plant up to ``now_s``; returns True if the watchdog tripped meanwhile."""
        tripped = False
        deadline = self.last_motion_s + self.config.watchdog_s
        if self.enabled and now_s > deadline:
            self._run_until(max(deadline, self._now_s))
            self.enabled = False
            self.watchdog_latched = True
            self.refs = (0.0, 0.0)
            self.watchdog_trips += 1
            tripped = True
        self._run_until(now_s)
        return tripped

    def _run_until(self, t_s: float) -> None:
        dt = t_s - self._now_s
        if dt <= 0.0:
            return
        self._fb = self.drive.advance(self.refs[0], self.refs[1], dt, enabled=self.enabled)
        self._now_s = t_s

    # ---- requests ----------------------------------------------------------------------

    def handle(self, frame: Frame | Malformed, now_s: float) -> Message | None:
        """The reply to one decoded frame (None: drop silently)."""
        self.advance_to(now_s)
        if isinstance(frame, Malformed):
            if frame.type_code & 0x80:
                self.ignored_replies += 1
                return None
            return ErrorReply(frame.type_code, frame.code)
        message = frame.message
        if type(message) in _REPLY_CLASSES:
            self.ignored_replies += 1
            return None
        if isinstance(message, Hello):
            if message.protocol_version != PROTOCOL_VERSION:
                self._disable()
                return ErrorReply(0x02, ResultCode.VERSION)
            self._disable()
            return HelloInfo(
                PROTOCOL_VERSION,
                *FIRMWARE_VERSION,
                int(Capability.ZERO | Capability.VOLTAGE | Capability.CURRENT),
                self.config.counts_per_rev,
                round(self.config.watchdog_s * 1000),
                self.config.max_speed_deg_s,
            )
        return self.feedback(self._obey(message, now_s))

    def _obey(self, message: Message, now_s: float) -> ResultCode:
        if isinstance(message, Query):
            return ResultCode.OK
        if isinstance(message, Estop):
            self._disable()
            self.estop_latched = True
            return ResultCode.OK
        if isinstance(message, Disable):
            self._disable()
            return ResultCode.OK
        if isinstance(message, Clear):
            self.estop_latched = False
            self.watchdog_latched = False
            return ResultCode.OK
        if isinstance(message, Zero):
            if self.enabled:
                return ResultCode.BUSY
            fb = self._fb
            self._offsets = (
                message.counts1 - self._raw_counts(fb.theta1_deg),
                message.counts2 - self._raw_counts(fb.theta2_deg),
            )
            self.zeroed = True
            return ResultCode.OK
        if isinstance(message, Enable):
            if self.estop_latched:
                return ResultCode.LATCHED
            if not self.enabled:
                self.refs = (0.0, 0.0)
            self.enabled = True
            self.watchdog_latched = False
            self.last_motion_s = now_s
            return ResultCode.OK
        if isinstance(message, Speed):
            if not self.enabled:
                return ResultCode.NOT_ENABLED
            limit = self.config.max_speed_deg_s
            if max(abs(message.speed1_ref_deg_s), abs(message.speed2_ref_deg_s)) > limit:
                self.refs = (0.0, 0.0)
                return ResultCode.BAD_VALUE
            self.refs = (message.speed1_ref_deg_s, message.speed2_ref_deg_s)
            self.last_motion_s = now_s
            return ResultCode.OK
        if isinstance(message, Home):
            return ResultCode.UNSUPPORTED
        return ResultCode.UNKNOWN_TYPE

    def _disable(self) -> None:
        self.enabled = False
        self.refs = (0.0, 0.0)

    # ---- feedback ----------------------------------------------------------------------

    def status(self) -> int:
        bits = StatusBit(0)
        if self.enabled:
            bits |= StatusBit.ENABLED
        if self.estop_latched:
            bits |= StatusBit.ESTOP
        if self.watchdog_latched:
            bits |= StatusBit.WATCHDOG
        if self.zeroed:
            bits |= StatusBit.ZEROED
        return int(bits)

    def _raw_counts(self, theta_deg: float) -> int:
        return round(theta_deg * self.config.counts_per_rev / 360.0)

    def feedback(self, result: ResultCode = ResultCode.OK) -> Feedback:
        fb = self._fb
        return Feedback(
            result=result,
            status=self.status(),
            t_us=round(fb.t_s * 1e6),
            counts1=self._raw_counts(fb.theta1_deg) + self._offsets[0],
            counts2=self._raw_counts(fb.theta2_deg) + self._offsets[1],
            speed1_deg_s=fb.speed1_deg_s,
            speed2_deg_s=fb.speed2_deg_s,
            voltage1_v=fb.voltage1_v,
            voltage2_v=fb.voltage2_v,
            current1_a=fb.current1_a,
            current2_a=fb.current2_a,
        )


_REPLY_CLASSES = (Feedback, HelloInfo, ErrorReply)
assert len(_REPLY_CLASSES) == len(REPLY_TYPES)


def counts_per_rev_of(drive: SpeedLoopDrive) -> float:
    """Encoder counts per rail revolution of the drive's plant: pulses x quadrature x gear
    ratio x (rail radius / pinion radius); 87,216.5 for the prototype (plant.py)."""
    m = drive.plant_params.motor
    ratio = drive.geometry.R_mm / drive.plant_params.drive_train.pinion_radius_mm
    value = m.encoder_pulses_per_rev * m.encoder_quadrature * m.gear_ratio * ratio
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"counts_per_rev = {value!r} must be a positive number")
    return struct.unpack("<f", struct.pack("<f", value))[0]  # as HELLO_INFO carries it
