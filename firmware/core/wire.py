"""The wire format of docs/serial-protocol.md, board side: COBS framing, CRC-16, type codes.

A frame is ``COBS(type | seq | payload | crc_hi crc_lo) 0x00``. MicroPython has no
``binascii.crc_hqx``, so :func:`crc16` is CRC-16/CCITT-FALSE from a 256-entry table built at
import (poly 0x1021, init 0xFFFF; check value 0x29B1 over ``b"123456789"``).

:class:`FrameReader` collects received bytes in one preallocated buffer and decodes a frame
in place when its 0x00 arrives; :func:`encode_into` builds a reply frame in a preallocated
buffer. Both run in the main loop, never in the speed loop's interrupt. The host's codec is
``backend/boards/protocol.py``; the tests check the two agree byte for byte.
"""

from array import array

PROTOCOL_VERSION = 1

# type codes: bit 7 clear host -> board, set board -> host
# read-only: never change anything on the board
QUERY = 0x01
HELLO = 0x02
# book-keeping and stopping: can stop the motors or clear latches, never start them
CLEAR = 0x03
ZERO = 0x0F
ESTOP = 0x12
DISABLE = 0x21
# motion: the only messages that can make a motor turn
SPEED = 0x5C
ENABLE = 0x6C
HOME = 0x74
# replies
FEEDBACK = 0xC1
HELLO_INFO = 0xC2
ERROR = 0x8F
REPLY_BIT = 0x80

PAYLOAD_BYTES = {
    QUERY: 0,
    HELLO: 1,
    CLEAR: 0,
    ZERO: 8,
    ESTOP: 0,
    DISABLE: 0,
    SPEED: 4,
    ENABLE: 0,
    HOME: 0,
    FEEDBACK: 27,
    HELLO_INFO: 13,
    ERROR: 2,
}
"""Fixed payload length of every type; a frame of another length is never decoded."""

FEEDBACK_FORMAT = "<BHIiihhhhhh"
HELLO_INFO_FORMAT = "<BBBHfHH"

# result / ERROR codes
OK = 0
BAD_LENGTH = 1
UNKNOWN_TYPE = 2
NOT_ENABLED = 3
LATCHED = 4
BAD_VALUE = 5
BUSY = 6
UNSUPPORTED = 7
VERSION = 8
WRONG_DIRECTION = 9

# status bits
ST_ENABLED = 1 << 0
ST_ESTOP = 1 << 1
ST_WATCHDOG = 1 << 2
ST_DRIVER_FAULT = 1 << 3
ST_ZEROED = 1 << 4
ST_HOMING = 1 << 5

# capability bits
CAP_ZERO = 1 << 0
CAP_HOME = 1 << 1
CAP_VOLTAGE = 1 << 2
CAP_CURRENT = 1 << 3

TYPE_NAMES = ("QUERY", "HELLO", "CLEAR", "ZERO", "ESTOP", "DISABLE", "SPEED", "ENABLE", "HOME",
              "FEEDBACK", "HELLO_INFO", "ERROR")  # fmt: skip
RESULT_NAMES = ("OK", "BAD_LENGTH", "UNKNOWN_TYPE", "NOT_ENABLED", "LATCHED", "BAD_VALUE", "BUSY",
                "UNSUPPORTED", "VERSION", "WRONG_DIRECTION")  # fmt: skip
STATUS_NAMES = ("ENABLED", "ESTOP", "WATCHDOG", "DRIVER_FAULT", "ZEROED", "HOMING")  # ST_*
CAPABILITY_NAMES = ("ZERO", "HOME", "VOLTAGE", "CURRENT")  # CAP_*
"""The names of the codes above: the host's codec (backend/boards/protocol.py) builds its
enums from them, so the two ends share one table."""

MAX_BODY_BYTES = 64
"""Longest body (type + seq + payload + CRC) accepted; a longer run of bytes is garbage."""
MAX_FRAME_BYTES = MAX_BODY_BYTES + 2
"""Room for the COBS code bytes of a body of ``MAX_BODY_BYTES``."""


def _crc_table():
    table = array("H", [0] * 256)
    for n in range(256):
        crc = n << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
        table[n] = crc
    return table


_CRC_TABLE = _crc_table()


def crc16(data, start: int = 0, end: int = -1) -> int:
    """CRC-16/CCITT-FALSE of ``data[start:end]`` (``end`` -1: to the end), without a copy."""
    if end < 0:
        end = len(data)
    crc = 0xFFFF
    table = _CRC_TABLE
    for i in range(start, end):
        crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ data[i]) & 0xFF]
    return crc


def cobs_decode_in_place(buf, n: int) -> int:
    """Decode the COBS block ``buf[:n]`` (no delimiter) into ``buf`` itself; returns the
    decoded length, or -1 if the block is not valid COBS (a zero byte, a code past the end).

    The decoded bytes never overtake the encoded ones (each code byte is dropped or becomes
    one zero), so decoding in place is safe."""
    read = 0
    write = 0
    while read < n:
        code = buf[read]
        if code == 0 or read + code > n:
            return -1
        read += 1
        for _ in range(code - 1):
            b = buf[read]
            if b == 0:
                return -1
            buf[write] = b
            write += 1
            read += 1
        if code != 0xFF and read < n:
            buf[write] = 0
            write += 1
    return write


def cobs_encode_into(src, n: int, dst, at: int) -> int:
    """COBS-encode ``src[:n]`` into ``dst`` from index ``at``, append the 0x00 delimiter;
    returns the index after it. ``dst`` needs ``n + n // 254 + 2`` bytes from ``at``."""
    code_at = at
    out = at + 1
    code = 1
    for i in range(n):
        b = src[i]
        if b == 0:
            dst[code_at] = code
            code_at = out
            out += 1
            code = 1
        else:
            dst[out] = b
            out += 1
            code += 1
            if code == 0xFF:
                dst[code_at] = code
                code_at = out
                out += 1
                code = 1
    dst[code_at] = code
    dst[out] = 0
    return out + 1


class FrameReader:
    """Receiver of docs/serial-protocol.md's "Receiver rules": bytes in, whole bodies out.

    ``push(byte)`` returns the decoded body length when a frame with a good CRC is complete
    (its bytes are in :attr:`body`: type, seq, payload, CRC), else 0. A block that is not COBS,
    shorter than 4 bytes, longer than ``MAX_FRAME_BYTES`` or with a bad CRC is counted and
    dropped; decoding restarts after the next 0x00. Empty frames (0x00 0x00) are ignored.
    """

    def __init__(self) -> None:
        self.body = bytearray(MAX_FRAME_BYTES)
        self.n = 0
        self.overflowed = False
        self.frames = 0
        self.crc_errors = 0
        self.framing_errors = 0

    def push(self, byte: int) -> int:
        if byte != 0:
            if self.overflowed:
                return 0
            if self.n == MAX_FRAME_BYTES:
                self.framing_errors += 1
                self.overflowed = True
                self.n = 0
                return 0
            self.body[self.n] = byte
            self.n += 1
            return 0
        n = self.n
        self.n = 0
        if self.overflowed:
            self.overflowed = False
            return 0
        if n == 0:
            return 0
        size = cobs_decode_in_place(self.body, n)
        if size < 4:
            self.framing_errors += 1
            return 0
        body = self.body
        if crc16(body, 0, size - 2) != (body[size - 2] << 8) | body[size - 1]:
            self.crc_errors += 1
            return 0
        self.frames += 1
        return size


def encode_into(body, payload_bytes: int, dst) -> int:
    """Finish a reply whose type, seq and payload are in ``body[:2 + payload_bytes]``: append
    the CRC (big-endian), COBS-encode into ``dst`` with the delimiter; returns its length."""
    n = 2 + payload_bytes
    crc = crc16(body, 0, n)
    body[n] = crc >> 8
    body[n + 1] = crc & 0xFF
    return cobs_encode_into(body, n + 2, dst, 0)
