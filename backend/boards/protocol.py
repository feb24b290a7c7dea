"""The motor board's wire protocol (docs/serial-protocol.md): framing, CRC and message codecs.

A frame on the wire is ``COBS(type | seq | payload | crc16) 0x00``. COBS (Consistent Overhead
Byte Stuffing) removes every 0x00 from the body, so the 0x00 delimiter marks frame ends
unambiguously and a receiver that lost sync (garbage, a dropped byte, a board reset) is back
in step at the next 0x00. The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, as
``binascii.crc_hqx``), big-endian, over type, seq and payload. Each message type has one fixed
payload length; a frame whose length does not match its type is refused, never decoded.

No query can be parsed as a motion command: type codes of the three classes (read-only,
stopping/book-keeping, motion) differ in at least 4 bits, lengths are checked per type, the
board only obeys speed references while enabled, and enabling is a separate message. This
module is pure (no I/O, no clock); :mod:`backend.boards.serial` and the tests use it.
The codes and the payload lengths are the reference firmware's (``firmware/core/wire.py``),
so host and board share one table.
"""

from __future__ import annotations

import binascii
import enum
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

from cobs import cobs

from firmware.core import wire as board_wire

PROTOCOL_VERSION = board_wire.PROTOCOL_VERSION
DELIMITER = b"\x00"
MAX_BODY_BYTES = board_wire.MAX_BODY_BYTES
"""Longest frame body (type+seq+payload+crc) any message has, with room: longer is garbage."""

SPEED_SCALE = 100.0
"""Speeds travel as int16 hundredths of a degree per second: +-327.67 deg/s, 0.01 deg/s steps."""
SPEED_LIMIT_DEG_S = 32767 / SPEED_SCALE
VOLTAGE_SCALE = 1000.0  # int16 millivolts: +-32.767 V
CURRENT_SCALE = 1000.0  # int16 milliamperes: +-32.767 A


class ProtocolError(ValueError):
    """A value that the protocol cannot carry, naming the field, the value and the limit."""

    def __init__(self, field_name: str, value: object, limit: str) -> None:
        super().__init__(f"{field_name}={value!r} cannot be sent: {limit}")
        self.field = field_name
        self.value = value
        self.limit = limit


class MessageType(enum.IntEnum):
    """Type byte of a frame (``firmware/core/wire.py``'s table). Host->board
    codes have bit 7 clear, board->host codes set: read-only QUERY, HELLO; book-keeping and
    stopping CLEAR, ZERO, ESTOP, DISABLE (can stop the motors, never start them); motion SPEED,
    ENABLE, HOME (the only ones that can make a motor turn); replies FEEDBACK, HELLO_INFO,
    ERROR."""

    QUERY = board_wire.QUERY
    HELLO = board_wire.HELLO
    CLEAR = board_wire.CLEAR
    ZERO = board_wire.ZERO
    ESTOP = board_wire.ESTOP
    DISABLE = board_wire.DISABLE
    SPEED = board_wire.SPEED
    ENABLE = board_wire.ENABLE
    HOME = board_wire.HOME
    FEEDBACK = board_wire.FEEDBACK
    HELLO_INFO = board_wire.HELLO_INFO
    ERROR = board_wire.ERROR


MOTION_TYPES = frozenset({MessageType.SPEED, MessageType.ENABLE, MessageType.HOME})
READ_ONLY_TYPES = frozenset({MessageType.QUERY, MessageType.HELLO})
REPLY_TYPES = frozenset({MessageType.FEEDBACK, MessageType.HELLO_INFO, MessageType.ERROR})


class ResultCode(enum.IntEnum):
    """``result`` of a FEEDBACK reply and ``code`` of an ERROR reply."""

    OK = board_wire.OK
    BAD_LENGTH = board_wire.BAD_LENGTH
    UNKNOWN_TYPE = board_wire.UNKNOWN_TYPE
    NOT_ENABLED = board_wire.NOT_ENABLED
    LATCHED = board_wire.LATCHED
    BAD_VALUE = board_wire.BAD_VALUE
    BUSY = board_wire.BUSY
    UNSUPPORTED = board_wire.UNSUPPORTED
    VERSION = board_wire.VERSION
    WRONG_DIRECTION = board_wire.WRONG_DIRECTION


class StatusBit(enum.IntFlag):
    """FEEDBACK ``status`` bits; their lower-case names are
    ``BoardFeedback.status`` strings."""

    ENABLED = board_wire.ST_ENABLED
    ESTOP = board_wire.ST_ESTOP
    WATCHDOG = board_wire.ST_WATCHDOG
    DRIVER_FAULT = board_wire.ST_DRIVER_FAULT
    ZEROED = board_wire.ST_ZEROED
    HOMING = board_wire.ST_HOMING


class Capability(enum.IntFlag):
    """HELLO_INFO ``capabilities`` bits."""

    ZERO = board_wire.CAP_ZERO
    HOME = board_wire.CAP_HOME
    VOLTAGE = board_wire.CAP_VOLTAGE
    CURRENT = board_wire.CAP_CURRENT


def _same_table(codes: type[enum.Enum], names: tuple[str, ...]) -> None:
    """The enums name the firmware's codes (``firmware/core/wire.py``'s ``*_NAMES``): a code
    added to one end only fails here, at import."""
    if tuple(codes.__members__) != names:
        raise ImportError(f"{codes.__name__} {tuple(codes.__members__)} != firmware {names}")


_same_table(MessageType, board_wire.TYPE_NAMES)
_same_table(ResultCode, board_wire.RESULT_NAMES)
_same_table(StatusBit, board_wire.STATUS_NAMES)
_same_table(Capability, board_wire.CAPABILITY_NAMES)


def status_names(status: int) -> frozenset[str]:
    """The set bits of a status word as lower-case names (``{"enabled", "zeroed"}``)."""
    return frozenset(bit.name.lower() for bit in StatusBit if status & bit and bit.name)


# ----------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class Query:
    """Read the feedback; changes nothing."""


@dataclass(frozen=True)
class Hello:
    """Start of a session: the host's protocol version; the reply is HELLO_INFO."""

    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class Clear:
    """Clear the ESTOP and WATCHDOG latches; never enables."""


@dataclass(frozen=True)
class Zero:
    """Set both encoder counters (refused while enabled)."""

    counts1: int
    counts2: int


@dataclass(frozen=True)
class Estop:
    """Cut both motors now and latch ESTOP until CLEAR."""


@dataclass(frozen=True)
class Disable:
    """Both motors to zero volts; speed references forgotten."""


@dataclass(frozen=True)
class Speed:
    """Speed references for the two inner PD loops (obeyed only while enabled), deg/s of rail."""

    speed1_ref_deg_s: float
    speed2_ref_deg_s: float


@dataclass(frozen=True)
class Enable:
    """Energise the speed loops with zero references; clears WATCHDOG, refused while ESTOP."""


@dataclass(frozen=True)
class Home:
    """Run the board's homing routine (capability HOME)."""


@dataclass(frozen=True)
class Feedback:
    """The board's reply to every request except HELLO."""

    result: ResultCode
    status: int
    t_us: int
    counts1: int
    counts2: int
    speed1_deg_s: float
    speed2_deg_s: float
    voltage1_v: float
    voltage2_v: float
    current1_a: float
    current2_a: float


@dataclass(frozen=True)
class HelloInfo:
    """Reply to HELLO: versions, capabilities, encoder scale, watchdog and speed limit."""

    protocol_version: int
    firmware_major: int
    firmware_minor: int
    capabilities: int
    counts_per_rev: float
    watchdog_ms: int
    max_speed_deg_s: float


@dataclass(frozen=True)
class ErrorReply:
    """Reply to a frame with a valid CRC that could not be obeyed or decoded."""

    request_type: int
    code: ResultCode


Message = (
    Query | Hello | Clear | Zero | Estop | Disable | Speed | Enable | Home | Feedback | HelloInfo
    | ErrorReply
)


@dataclass(frozen=True)
class Frame:
    """A decoded frame: sequence number and message."""

    seq: int
    message: Message


@dataclass(frozen=True)
class Malformed:
    """A frame whose CRC was right but whose type or length was not: the board answers ERROR."""

    seq: int
    type_code: int
    code: ResultCode


# ----------------------------------------------------------------------------- codecs

_FEEDBACK = struct.Struct(board_wire.FEEDBACK_FORMAT)
_HELLO_INFO = struct.Struct(board_wire.HELLO_INFO_FORMAT)
_SPEED = struct.Struct("<hh")
_ZERO = struct.Struct("<ii")
_HELLO = struct.Struct("<B")
_ERROR = struct.Struct("<BB")
_CRC = struct.Struct(">H")

_EMPTY_TYPES: dict[type, MessageType] = {
    Query: MessageType.QUERY,
    Clear: MessageType.CLEAR,
    Estop: MessageType.ESTOP,
    Disable: MessageType.DISABLE,
    Enable: MessageType.ENABLE,
    Home: MessageType.HOME,
}
_EMPTY_CLASSES = {code: cls for cls, code in _EMPTY_TYPES.items()}

PAYLOAD_BYTES: dict[MessageType, int] = {
    **{code: 0 for code in _EMPTY_CLASSES},
    MessageType.HELLO: _HELLO.size,
    MessageType.ZERO: _ZERO.size,
    MessageType.SPEED: _SPEED.size,
    MessageType.FEEDBACK: _FEEDBACK.size,
    MessageType.HELLO_INFO: _HELLO_INFO.size,
    MessageType.ERROR: _ERROR.size,
}


def wire_bytes(message_type: MessageType) -> int:
    """Bytes one frame of this type takes on the wire: COBS code + type + seq + payload + CRC +
    delimiter (COBS adds exactly one byte to bodies shorter than 254 bytes)."""
    return 1 + 2 + PAYLOAD_BYTES[message_type] + 2 + 1


def _scaled(field_name: str, value: float, scale: float, unit: str) -> int:
    if not math.isfinite(value):
        raise ProtocolError(field_name, value, "must be a finite number")
    scaled = round(value * scale)
    if not -32767 <= scaled <= 32767:
        limit = 32767 / scale
        raise ProtocolError(field_name, value, f"|{field_name}| <= {limit:g} {unit}")
    return scaled


def _int32(field_name: str, value: int) -> int:
    if not -(2**31) <= value < 2**31:
        raise ProtocolError(field_name, value, "must fit a signed 32-bit integer")
    return value


def encode_payload(message: Message) -> tuple[MessageType, bytes]:
    """The type code and payload bytes of a message (ProtocolError if a value does not fit)."""
    if type(message) in _EMPTY_TYPES:
        return _EMPTY_TYPES[type(message)], b""
    if isinstance(message, Speed):
        s1 = _scaled("speed1_ref_deg_s", message.speed1_ref_deg_s, SPEED_SCALE, "deg/s")
        s2 = _scaled("speed2_ref_deg_s", message.speed2_ref_deg_s, SPEED_SCALE, "deg/s")
        return MessageType.SPEED, _SPEED.pack(s1, s2)
    if isinstance(message, Zero):
        c1, c2 = _int32("counts1", message.counts1), _int32("counts2", message.counts2)
        return MessageType.ZERO, _ZERO.pack(c1, c2)
    if isinstance(message, Hello):
        return MessageType.HELLO, _HELLO.pack(message.protocol_version)
    if isinstance(message, Feedback):
        return MessageType.FEEDBACK, _FEEDBACK.pack(
            int(message.result),
            message.status,
            message.t_us % 2**32,
            _int32("counts1", message.counts1),
            _int32("counts2", message.counts2),
            _saturated(message.speed1_deg_s, SPEED_SCALE),
            _saturated(message.speed2_deg_s, SPEED_SCALE),
            _saturated(message.voltage1_v, VOLTAGE_SCALE),
            _saturated(message.voltage2_v, VOLTAGE_SCALE),
            _saturated(message.current1_a, CURRENT_SCALE),
            _saturated(message.current2_a, CURRENT_SCALE),
        )
    if isinstance(message, HelloInfo):
        return MessageType.HELLO_INFO, _HELLO_INFO.pack(
            message.protocol_version,
            message.firmware_major,
            message.firmware_minor,
            message.capabilities,
            message.counts_per_rev,
            message.watchdog_ms,
            _scaled("max_speed_deg_s", message.max_speed_deg_s, SPEED_SCALE, "deg/s"),
        )
    if isinstance(message, ErrorReply):
        return MessageType.ERROR, _ERROR.pack(message.request_type, int(message.code))
    raise TypeError(f"not a protocol message: {message!r}")


def _saturated(value: float, scale: float) -> int:
    """Board-side measurement encoding: saturate at the int16 range (documented)."""
    if not math.isfinite(value):
        return 0
    return max(-32767, min(32767, round(value * scale)))


def decode_payload(message_type: MessageType, payload: bytes) -> Message:
    """The message of a type code and payload whose length has been checked."""
    if message_type in _EMPTY_CLASSES:
        return _EMPTY_CLASSES[message_type]()
    if message_type is MessageType.SPEED:
        s1, s2 = _SPEED.unpack(payload)
        return Speed(s1 / SPEED_SCALE, s2 / SPEED_SCALE)
    if message_type is MessageType.ZERO:
        return Zero(*_ZERO.unpack(payload))
    if message_type is MessageType.HELLO:
        return Hello(*_HELLO.unpack(payload))
    if message_type is MessageType.FEEDBACK:
        result, status, t_us, c1, c2, s1, s2, v1, v2, i1, i2 = _FEEDBACK.unpack(payload)
        return Feedback(
            _result(result), status, t_us, c1, c2,
            s1 / SPEED_SCALE, s2 / SPEED_SCALE,
            v1 / VOLTAGE_SCALE, v2 / VOLTAGE_SCALE,
            i1 / CURRENT_SCALE, i2 / CURRENT_SCALE,
        )  # fmt: skip
    if message_type is MessageType.HELLO_INFO:
        proto, major, minor, caps, cpr, wd_ms, vmax = _HELLO_INFO.unpack(payload)
        return HelloInfo(proto, major, minor, caps, cpr, wd_ms, vmax / SPEED_SCALE)
    request_type, code = _ERROR.unpack(payload)
    return ErrorReply(request_type, _result(code))


def _result(code: int) -> ResultCode:
    try:
        return ResultCode(code)
    except ValueError:
        return ResultCode.UNKNOWN_TYPE


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): check value 0x29B1 for b"123456789"."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(seq: int, message: Message) -> bytes:
    """One frame ready for the wire, delimiter included."""
    if not 0 <= seq <= 255:
        raise ProtocolError("seq", seq, "0 <= seq <= 255")
    message_type, payload = encode_payload(message)
    body = bytes((message_type, seq)) + payload
    return cobs.encode(body + _CRC.pack(crc16(body))) + DELIMITER


def encode_raw_frame(type_code: int, seq: int, payload: bytes) -> bytes:
    """A frame with any type byte and payload (a valid CRC): for tests of the refusal paths."""
    body = bytes((type_code, seq)) + payload
    return cobs.encode(body + _CRC.pack(crc16(body))) + DELIMITER


# ----------------------------------------------------------------------------- decoder


@dataclass
class DecoderStats:
    """What a :class:`FrameDecoder` has seen: good frames and each kind of error."""

    frames: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    malformed: int = 0
    garbage_bytes: int = 0

    @property
    def errors(self) -> int:
        return self.crc_errors + self.framing_errors + self.malformed


@dataclass
class FrameDecoder:
    """Incremental decoder: ``feed`` bytes as they arrive, get whole frames back.

    Garbage, truncated frames and bad CRCs are counted and skipped; decoding resumes at the
    byte after the next 0x00. A frame with a good CRC but an unknown type or a wrong length
    comes back as :class:`Malformed` (so the board can answer ERROR with its seq).
    """

    stats: DecoderStats = field(default_factory=DecoderStats)
    _buffer: bytearray = field(default_factory=bytearray)
    _overflowed: bool = False

    def feed(self, data: bytes) -> list[Frame | Malformed]:
        return list(self._frames(data))

    def _frames(self, data: bytes) -> Iterator[Frame | Malformed]:
        start = 0
        while True:
            end = data.find(DELIMITER, start)
            if end < 0:
                self._append(data[start:])
                return
            self._append(data[start:end])
            chunk, overflowed = bytes(self._buffer), self._overflowed
            self._buffer.clear()
            self._overflowed = False
            start = end + 1
            if overflowed:
                continue
            if chunk:
                decoded = self._decode(chunk)
                if decoded is not None:
                    yield decoded

    def _append(self, data: bytes) -> None:
        if self._overflowed:
            self.stats.garbage_bytes += len(data)
            return
        self._buffer += data
        if len(self._buffer) > MAX_BODY_BYTES + 2:
            self.stats.framing_errors += 1
            self.stats.garbage_bytes += len(self._buffer)
            self._buffer.clear()
            self._overflowed = True

    def _decode(self, chunk: bytes) -> Frame | Malformed | None:
        try:
            body = cobs.decode(chunk)
        except cobs.DecodeError:
            self._framing_error(chunk)
            return None
        if len(body) < 4:
            self._framing_error(chunk)
            return None
        content, (crc,) = body[:-2], _CRC.unpack(body[-2:])
        if crc16(content) != crc:
            self.stats.crc_errors += 1
            self.stats.garbage_bytes += len(chunk) + 1
            return None
        type_code, seq, payload = content[0], content[1], content[2:]
        try:
            message_type = MessageType(type_code)
        except ValueError:
            self.stats.malformed += 1
            return Malformed(seq, type_code, ResultCode.UNKNOWN_TYPE)
        if len(payload) != PAYLOAD_BYTES[message_type]:
            self.stats.malformed += 1
            return Malformed(seq, type_code, ResultCode.BAD_LENGTH)
        self.stats.frames += 1
        return Frame(seq, decode_payload(message_type, payload))

    def _framing_error(self, chunk: bytes) -> None:
        self.stats.framing_errors += 1
        self.stats.garbage_bytes += len(chunk) + 1
