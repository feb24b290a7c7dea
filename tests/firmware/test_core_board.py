"""docs/serial-protocol.md's corner cases on the firmware core directly (no pty, the board's
own clock), running on the host HAL's simulated plant: every type with a wrong length, bad
CRCs, the seq wrapping, board-to-host types sent to the board, the estop input, ZERO, HOME,
speed limits, the watchdog counted in speed-loop ticks."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.boards.protocol import (
    REPLY_TYPES,
    Clear,
    Enable,
    ErrorReply,
    Estop,
    Feedback,
    Frame,
    FrameDecoder,
    Hello,
    HelloInfo,
    Home,
    Message,
    MessageType,
    Query,
    ResultCode,
    Speed,
    StatusBit,
    Zero,
    encode_frame,
    encode_raw_frame,
)
from backend.emulator.host_hal import FirmwareHost
from pedestal_core.drive import SpeedLoopDrive

REQUEST_TYPES = [t for t in MessageType if t not in REPLY_TYPES]
PAYLOAD = {
    MessageType.QUERY: 0, MessageType.HELLO: 1, MessageType.CLEAR: 0, MessageType.ZERO: 8,
    MessageType.ESTOP: 0, MessageType.DISABLE: 0, MessageType.SPEED: 4, MessageType.ENABLE: 0,
    MessageType.HOME: 0, MessageType.FEEDBACK: 27, MessageType.HELLO_INFO: 13,
    MessageType.ERROR: 2,
}  # fmt: skip
"""The message table of docs/serial-protocol.md, typed in again from the document."""


@pytest.fixture(scope="module")
def drive() -> SpeedLoopDrive:
    return SpeedLoopDrive(seed=0)


@pytest.fixture
def host(drive: SpeedLoopDrive) -> FirmwareHost:
    return FirmwareHost(drive, start_deg=(130.0, -110.0))


class Wire:
    """Frames in, decoded replies out (the host's codec decodes what the firmware sends)."""

    def __init__(self, host: FirmwareHost) -> None:
        self.host = host
        self.decoder = FrameDecoder()

    def raw(self, data: bytes) -> list[Frame]:
        return [f for out in self.host.receive(data) for f in self.decoder.feed(out)]

    def ask(self, seq: int, message: Message) -> Message:
        (frame,) = self.raw(encode_frame(seq, message))
        assert frame.seq == seq
        return frame.message


def test_the_payload_table_is_the_documents() -> None:
    from firmware.core import wire

    assert {MessageType(k): v for k, v in wire.PAYLOAD_BYTES.items()} == PAYLOAD


@pytest.mark.parametrize("message_type", REQUEST_TYPES, ids=lambda t: t.name)
def test_every_request_type_with_a_wrong_length_gets_bad_length_and_changes_nothing(
    host: FirmwareHost, message_type: MessageType
) -> None:
    wire = Wire(host)
    before = wire.ask(1, Query())
    size = PAYLOAD[message_type]
    for n, length in enumerate(sorted({0, 1, size - 1, size + 1, size + 4, 40} - {size, -1})):
        payload = bytes([0x10 + k for k in range(length)])  # SPEED-like, ZERO-like bytes
        (frame,) = wire.raw(encode_raw_frame(message_type, 100 + n, payload))
        assert frame == Frame(100 + n, ErrorReply(message_type, ResultCode.BAD_LENGTH))
    host.run_ticks(20)
    after = wire.ask(2, Query())
    assert after.status == before.status == StatusBit.ZEROED  # not enabled, not latched
    assert (after.counts1, after.counts2) == (before.counts1, before.counts2)
    assert host.board.malformed > 0


@pytest.mark.parametrize("message_type", sorted(REPLY_TYPES) + [MessageType.SPEED | 0x80,
                                                                MessageType.ENABLE | 0x80, 0xFF])
def test_a_board_to_host_type_sent_to_the_board_is_dropped_silently(
    host: FirmwareHost, message_type: int
) -> None:
    wire = Wire(host)
    wire.ask(1, Enable())
    lengths = {0, 4, PAYLOAD.get(message_type, 3)}
    for length in lengths:
        payload = (b"\xe8\x03" * length)[:length]  # 10 deg/s speeds, if read as a SPEED
        assert wire.raw(encode_raw_frame(message_type, 9, payload)) == []
    assert host.board.ignored_replies == len(lengths)
    host.run_ticks(10)
    fb = wire.ask(2, Query())
    assert fb.voltage1_v == fb.voltage2_v == 0.0  # enabled with zero references: nothing runs
    assert fb.status & StatusBit.ENABLED


@pytest.mark.parametrize("message", [Query(), Hello(), Clear(), Zero(5, 6), Estop(),
                                     Speed(10.0, 10.0), Enable(), Home()],
                         ids=lambda m: type(m).__name__)  # fmt: skip
def test_a_bad_crc_gets_no_reply_and_the_next_frame_is_answered(host, message) -> None:
    wire = Wire(host)
    for bit in range(8):
        frame = bytearray(encode_frame(33, message))
        frame[-2] ^= 1 << bit  # the CRC's low byte, still COBS-valid (nonzero) in most cases
        if 0 in frame[:-1]:
            continue
        assert wire.raw(bytes(frame)) == []
    assert host.board.reader.crc_errors > 0
    assert not wire.ask(34, Query()).status & (StatusBit.ENABLED | StatusBit.ESTOP)


def test_an_unknown_type_with_a_good_crc_gets_unknown_type(host: FirmwareHost) -> None:
    wire = Wire(host)
    (frame,) = wire.raw(encode_raw_frame(0x55, 17, b"\x01\x02"))
    assert frame == Frame(17, ErrorReply(0x55, ResultCode.UNKNOWN_TYPE))


def test_replies_carry_the_requests_seq_through_the_wrap_and_in_any_order(host) -> None:
    wire = Wire(host)
    for seq in (253, 254, 255, 0, 1, 2, 200, 7, 7):
        (frame,) = wire.raw(encode_frame(seq, Query()))
        assert frame.seq == seq and isinstance(frame.message, Feedback)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.binary(max_size=40), max_size=8), st.integers(0, 255))
def test_garbage_between_frames_never_moves_a_motor(drive, junk: list[bytes], seq: int) -> None:
    """Random bytes (any length, any zeros) between requests: at most ERROR replies, never
    a motion, and the next good frame is answered."""
    host = FirmwareHost(drive, start_deg=(130.0, -110.0))
    wire = Wire(host)
    for chunk in junk:
        for frame in wire.raw(chunk):
            assert isinstance(frame.message, ErrorReply)
        host.run_ticks(3)
    (frame,) = wire.raw(b"\x00" + encode_frame(seq, Query()))
    assert frame.seq == seq and not frame.message.status & StatusBit.ENABLED
    assert frame.message.voltage1_v == frame.message.voltage2_v == 0.0


def test_a_frame_split_into_single_bytes_is_decoded(host: FirmwareHost) -> None:
    wire = Wire(host)
    replies = [f for byte in encode_frame(5, Hello()) for f in wire.raw(bytes([byte]))]
    assert len(replies) == 1 and isinstance(replies[0].message, HelloInfo)


def test_hello_reports_the_boards_figures_and_disables(host: FirmwareHost) -> None:
    wire = Wire(host)
    wire.ask(1, Enable())
    info = wire.ask(2, Hello())
    assert info.protocol_version == 1 and (info.firmware_major, info.firmware_minor) == (1, 0)
    assert info.counts_per_rev == pytest.approx(87216.48, abs=0.01)
    assert info.watchdog_ms == 200 and info.max_speed_deg_s == pytest.approx(327.67)
    assert not wire.ask(3, Query()).status & StatusBit.ENABLED
    assert wire.ask(4, Hello(protocol_version=2)) == ErrorReply(MessageType.HELLO,
                                                                ResultCode.VERSION)


def test_speed_beyond_max_speed_is_refused_and_zeroes_both_references(drive) -> None:
    host = FirmwareHost(drive, start_deg=(130.0, -110.0))
    host.board.max_speed = 2000  # a board limited to 20 deg/s
    wire = Wire(host)
    wire.ask(1, Enable())
    assert wire.ask(2, Speed(10.0, 10.0)).result == ResultCode.OK
    assert wire.ask(3, Speed(10.0, 20.01)).result == ResultCode.BAD_VALUE
    assert (host.board.loops.m1.ref, host.board.loops.m2.ref) == (0, 0)


def test_zero_home_and_the_estop_input(host: FirmwareHost) -> None:
    wire = Wire(host)
    fb = wire.ask(1, Zero(-123456, 654321))
    assert fb.result == ResultCode.OK and (fb.counts1, fb.counts2) == (-123456, 654321)
    assert wire.ask(2, Home()).result == ResultCode.UNSUPPORTED
    wire.ask(3, Enable())
    assert wire.ask(4, Zero(0, 0)).result == ResultCode.BUSY
    for _ in range(40):
        wire.ask(5, Speed(10.0, 10.0))
        host.run_ticks(5)
    host.hal.estop_open = True  # the switch opens: cut in the next tick, whatever the host says
    host.run_ticks(1)
    assert host.hal.duty == [0, 0]
    fb = wire.ask(6, Speed(10.0, 10.0))
    assert fb.result == ResultCode.NOT_ENABLED and fb.status & StatusBit.ESTOP
    assert wire.ask(7, Enable()).result == ResultCode.LATCHED
    assert wire.ask(8, Clear()).result == ResultCode.LATCHED  # still open: stays latched
    host.hal.estop_open = False
    assert wire.ask(9, Enable()).result == ResultCode.LATCHED  # closing does not unlatch
    assert not wire.ask(10, Clear()).status & StatusBit.ESTOP
    assert wire.ask(11, Enable()).result == ResultCode.OK


def test_the_board_clock_counts_speed_loop_ticks(host: FirmwareHost) -> None:
    wire = Wire(host)
    t0 = wire.ask(1, Query()).t_us
    host.run_ticks(1234)
    assert wire.ask(2, Query()).t_us - t0 == 1_234_000


def test_the_watchdog_trips_exactly_watchdog_ms_after_the_last_speed_command(host) -> None:
    """Enabled and moving, the last SPEED at tick 1000 (1 kHz speed loop): at tick 1199 it
    still runs, at tick 1200 both motors are off and the trip is latched; QUERY does not
    feed it, and a SPEED after the trip is refused."""
    wire = Wire(host)
    assert wire.ask(1, Enable()).result == ResultCode.OK
    for _ in range(200):
        host.run_ticks(5)
        assert wire.ask(2, Speed(10.0, 10.0)).result == ResultCode.OK
    host.run_ticks(199)
    fb = wire.ask(3, Query())
    assert fb.status & StatusBit.ENABLED and fb.voltage1_v != 0.0
    host.run_ticks(1)
    fb = wire.ask(4, Query())
    assert not fb.status & StatusBit.ENABLED and fb.status & StatusBit.WATCHDOG
    assert fb.voltage1_v == fb.voltage2_v == 0.0 and host.hal.duty == [0, 0]
    assert wire.ask(5, Speed(10.0, 10.0)).result == ResultCode.NOT_ENABLED
    assert host.board.loops.watchdog_trips == 1


def test_an_interrupt_that_stops_ticking_is_a_driver_fault(host: FirmwareHost) -> None:
    """The main loop watches the speed-loop interrupt: ticking, nothing happens however long
    the main loop waits; standing still for more than 20 ms while moving, both motors are cut
    and DRIVER_FAULT latches; ENABLE is refused from then on."""
    wire = Wire(host)
    wire.ask(1, Enable())
    for _ in range(50):
        wire.ask(2, Speed(10.0, 10.0))
        host.run_ticks(5)
        host.board.watch_interrupt(5)
    assert not host.board.fault and host.hal.duty != [0, 0]
    for _ in range(4):  # the interrupt has stopped: 4 x 6 ms without a tick
        host.board.watch_interrupt(6)
    assert host.hal.duty == [0, 0]
    fb = wire.ask(3, Query())
    assert fb.status & StatusBit.DRIVER_FAULT and not fb.status & StatusBit.ENABLED
    assert wire.ask(4, Enable()).result == ResultCode.LATCHED
