"""The board protocol's codec (docs/serial-protocol.md): round trips, resynchronisation after
garbage, bad CRCs counted and skipped, refusals, and the sizes the 200 Hz budget rests on."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.boards.protocol import (
    MOTION_TYPES,
    READ_ONLY_TYPES,
    REPLY_TYPES,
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
    Home,
    Malformed,
    MessageType,
    ProtocolError,
    Query,
    ResultCode,
    Speed,
    Zero,
    crc16,
    encode_frame,
    encode_payload,
    encode_raw_frame,
    status_names,
    wire_bytes,
)

speeds = st.integers(-32767, 32767).map(lambda n: n / 100)
int32 = st.integers(-(2**31), 2**31 - 1)
int16_milli = st.integers(-32767, 32767).map(lambda n: n / 1000)
seqs = st.integers(0, 255)

messages = st.one_of(
    st.builds(Query),
    st.builds(Hello, st.integers(0, 255)),
    st.builds(Clear),
    st.builds(Zero, int32, int32),
    st.builds(Estop),
    st.builds(Disable),
    st.builds(Speed, speeds, speeds),
    st.builds(Enable),
    st.builds(Home),
    st.builds(
        Feedback,
        st.sampled_from(ResultCode),
        st.integers(0, 0xFFFF),
        st.integers(0, 2**32 - 1),
        int32,
        int32,
        speeds,
        speeds,
        int16_milli,
        int16_milli,
        int16_milli,
        int16_milli,
    ),
    st.builds(
        HelloInfo,
        st.integers(0, 255),
        st.integers(0, 255),
        st.integers(0, 255),
        st.integers(0, 0xFFFF),
        st.floats(1.0, 1e7, width=32),
        st.integers(0, 0xFFFF),
        st.integers(0, 32767).map(lambda n: n / 100),
    ),
    st.builds(ErrorReply, st.integers(0, 255), st.sampled_from(ResultCode)),
)


def test_crc_is_ccitt_false_with_its_published_check_value() -> None:
    assert crc16(b"123456789") == 0x29B1


@settings(max_examples=300, deadline=None)
@given(seq=seqs, message=messages)
def test_every_message_round_trips_through_one_frame(seq: int, message: object) -> None:
    wire = encode_frame(seq, message)
    assert wire.count(0) == 1 and wire.endswith(b"\x00")
    decoder = FrameDecoder()
    assert decoder.feed(wire) == [Frame(seq, message)]
    assert decoder.stats.errors == 0


@settings(max_examples=100, deadline=None)
@given(seq=seqs, message=messages)
def test_frame_length_on_the_wire_is_fixed_per_type(seq: int, message: object) -> None:
    message_type, _ = encode_payload(message)
    assert len(encode_frame(seq, message)) == wire_bytes(message_type)


@settings(max_examples=200, deadline=None)
@given(
    frames=st.lists(st.tuples(seqs, messages), min_size=1, max_size=6),
    garbage=st.lists(st.binary(min_size=0, max_size=80), min_size=7, max_size=7),
    chunk=st.integers(1, 40),
)
def test_decoder_resynchronises_after_garbage_between_frames(
    frames: list[tuple[int, object]], garbage: list[bytes], chunk: int
) -> None:
    """Whatever garbage lies between frames, each frame after a 0x00 comes out intact, whatever
    the chunking of reads; the garbage never yields a frame that was not sent (CRC)."""
    stream = b""
    for (seq, message), junk in zip(frames, garbage, strict=False):
        stream += junk + b"\x00" + encode_frame(seq, message)
    decoder = FrameDecoder()
    out = []
    for i in range(0, len(stream), chunk):
        out += decoder.feed(stream[i : i + chunk])
    sent = [Frame(seq, m) for seq, m in frames]
    good = [f for f in out if isinstance(f, Frame)]
    # garbage may (with probability ~2^-16 per chunk) pass the CRC; every sent frame arrives
    it = iter(good)
    assert all(any(g == s for g in it) for s in sent)


def test_a_bad_crc_is_counted_and_skipped_and_the_next_frame_decodes() -> None:
    first = bytearray(encode_frame(1, Speed(12.5, -3.0)))
    first[3] ^= 0x10  # one flipped bit inside the payload
    second = encode_frame(2, Query())
    decoder = FrameDecoder()
    assert decoder.feed(bytes(first) + second) == [Frame(2, Query())]
    assert decoder.stats.crc_errors == 1
    assert decoder.stats.frames == 1


@settings(max_examples=200, deadline=None)
@given(seq=seqs, message=messages, data=st.data())
def test_any_single_flipped_bit_is_rejected(seq: int, message: object, data) -> None:
    wire = bytearray(encode_frame(seq, message))
    position = data.draw(st.integers(0, len(wire) - 2))
    wire[position] ^= 1 << data.draw(st.integers(0, 7))
    decoder = FrameDecoder()
    out = decoder.feed(bytes(wire) + encode_frame(7, Query()))
    assert out[-1] == Frame(7, Query())
    assert Frame(seq, message) not in out[:-1]
    assert all(not isinstance(f, Frame) for f in out[:-1])
    assert decoder.stats.errors >= 1


def test_a_truncated_frame_is_a_framing_error_then_sync_is_regained() -> None:
    wire = encode_frame(3, Speed(1.0, 2.0))
    decoder = FrameDecoder()
    out = decoder.feed(wire[:5] + b"\x00" + encode_frame(4, Estop()))
    assert out == [Frame(4, Estop())]
    assert decoder.stats.framing_errors + decoder.stats.crc_errors == 1


def test_an_endless_run_without_delimiter_is_dropped_as_garbage() -> None:
    decoder = FrameDecoder()
    assert decoder.feed(b"\x55" * 1000) == []
    assert decoder.feed(b"\x00" + encode_frame(9, Query())) == [Frame(9, Query())]
    assert decoder.stats.garbage_bytes >= 1000


def test_a_query_carrying_a_speed_payload_is_refused_as_bad_length_not_decoded() -> None:
    """The query that looks like a command: QUERY's type with SPEED's payload bytes."""
    speed_payload = encode_frame(5, Speed(100.0, 100.0))
    payload = FrameDecoder().feed(speed_payload)  # sanity: it is a speed frame
    assert payload == [Frame(5, Speed(100.0, 100.0))]
    raw = encode_raw_frame(MessageType.QUERY, 5, (10000).to_bytes(2, "little") * 2)
    decoder = FrameDecoder()
    assert decoder.feed(raw) == [Malformed(5, MessageType.QUERY, ResultCode.BAD_LENGTH)]
    assert decoder.stats.frames == 0


def test_an_unknown_type_with_a_good_crc_comes_back_as_malformed_with_its_seq() -> None:
    decoder = FrameDecoder()
    assert decoder.feed(encode_raw_frame(0x7E, 42, b"")) == [
        Malformed(42, 0x7E, ResultCode.UNKNOWN_TYPE)
    ]


def test_type_codes_of_queries_and_stops_differ_from_motion_codes_in_at_least_4_bits() -> None:
    others = [t for t in MessageType if t not in MOTION_TYPES]
    distances = [bin(a ^ b).count("1") for a, b in itertools.product(others, MOTION_TYPES)]
    assert min(distances) >= 4
    assert all(t & 0x80 for t in REPLY_TYPES)
    assert not any(t & 0x80 for t in MessageType if t not in REPLY_TYPES)
    assert READ_ONLY_TYPES.isdisjoint(MOTION_TYPES)


def test_a_200_hz_cycle_fits_115200_baud_with_over_40_percent_to_spare() -> None:
    bytes_per_s = 115200 / 10  # 8N1: 10 bits per byte
    feedback = wire_bytes(MessageType.FEEDBACK) * 200 / bytes_per_s
    command = wire_bytes(MessageType.SPEED) * 200 / bytes_per_s
    assert (wire_bytes(MessageType.SPEED), wire_bytes(MessageType.FEEDBACK)) == (10, 33)
    assert feedback < 0.6 and command < 0.2


@pytest.mark.parametrize(
    ("message", "field", "limit"),
    [
        (Speed(400.0, 0.0), "speed1_ref_deg_s", "327.67"),
        (Speed(0.0, float("nan")), "speed2_ref_deg_s", "finite"),
        (Speed(0.0, -327.7), "speed2_ref_deg_s", "327.67"),
        (Zero(2**31, 0), "counts1", "32-bit"),
    ],
)
def test_a_value_the_protocol_cannot_carry_is_refused_naming_field_and_limit(
    message: object, field: str, limit: str
) -> None:
    with pytest.raises(ProtocolError) as info:
        encode_frame(0, message)
    assert info.value.field == field
    assert limit in str(info.value)


def test_seq_outside_a_byte_is_refused() -> None:
    with pytest.raises(ProtocolError, match="seq"):
        encode_frame(256, Query())


def test_status_word_names_the_set_bits() -> None:
    assert status_names(0b10001) == frozenset({"enabled", "zeroed"})
    assert status_names(0) == frozenset()
