"""The firmware's framing agrees with the host's codec byte for byte (CRC-16 without
binascii.crc_hqx, COBS in place), and its receiver follows docs/serial-protocol.md's
receiver rules on garbage, short, long and corrupted frames."""

from __future__ import annotations

import binascii

from cobs import cobs
from hypothesis import given
from hypothesis import strategies as st

from backend.boards import protocol
from firmware.core import wire


def test_crc16_has_the_documented_check_value() -> None:
    assert wire.crc16(b"123456789") == 0x29B1


@given(st.binary(max_size=80))
def test_crc16_is_ccitt_false_as_binascii_computes_it(data: bytes) -> None:
    assert wire.crc16(data) == binascii.crc_hqx(data, 0xFFFF)
    if len(data) > 2:
        assert wire.crc16(data, 1, len(data) - 1) == binascii.crc_hqx(data[1:-1], 0xFFFF)


@given(st.binary(max_size=300))
def test_cobs_encoding_matches_the_cobs_package_and_decodes_back(data: bytes) -> None:
    out = bytearray(len(data) + len(data) // 254 + 2)
    n = wire.cobs_encode_into(data, len(data), out, 0)
    assert bytes(out[:n]) == cobs.encode(data) + b"\x00"
    block = bytearray(out[: n - 1])
    assert wire.cobs_decode_in_place(block, len(block)) == len(data)
    assert bytes(block[: len(data)]) == data


@given(st.binary(min_size=1, max_size=70).filter(lambda b: 0 not in b))
def test_cobs_decoding_refuses_what_the_cobs_package_refuses(block: bytes) -> None:
    buf = bytearray(block)
    size = wire.cobs_decode_in_place(buf, len(buf))
    try:
        expected = cobs.decode(block)
    except cobs.DecodeError:
        assert size == -1
    else:
        assert size == len(expected) and bytes(buf[:size]) == expected


def test_type_codes_lengths_and_formats_are_the_hosts() -> None:
    assert wire.PROTOCOL_VERSION == protocol.PROTOCOL_VERSION
    for message_type, size in protocol.PAYLOAD_BYTES.items():
        assert wire.PAYLOAD_BYTES[int(message_type)] == size
        assert getattr(wire, message_type.name) == int(message_type)
    assert set(wire.PAYLOAD_BYTES) == {int(t) for t in protocol.PAYLOAD_BYTES}
    for code in protocol.ResultCode:
        assert getattr(wire, code.name) == int(code)
    for bit in protocol.StatusBit:
        assert getattr(wire, "ST_" + bit.name) == int(bit)
    for cap in protocol.Capability:
        assert getattr(wire, "CAP_" + cap.name) == int(cap)


def _feed(reader: wire.FrameReader, data: bytes) -> list[bytes]:
    bodies = []
    for byte in data:
        size = reader.push(byte)
        if size:
            bodies.append(bytes(reader.body[:size]))
    return bodies


@given(st.integers(0, 255), st.sampled_from(list(protocol.PAYLOAD_BYTES)), st.data())
def test_every_host_frame_comes_out_of_the_reader_whole(seq, message_type, data) -> None:
    payload = data.draw(st.binary(min_size=protocol.PAYLOAD_BYTES[message_type],
                                  max_size=protocol.PAYLOAD_BYTES[message_type]))  # fmt: skip
    frame = protocol.encode_raw_frame(message_type, seq, payload)
    reader = wire.FrameReader()
    (body,) = _feed(reader, frame)
    assert body[0] == message_type and body[1] == seq and body[2:-2] == payload
    assert reader.frames == 1


def test_the_reader_drops_bad_crc_short_garbage_and_overlong_runs_and_resyncs() -> None:
    good = protocol.encode_frame(7, protocol.Query())
    bad_crc = bytearray(good)
    bad_crc[-2] ^= 0x40
    reader = wire.FrameReader()
    stream = (
        b"\x00\x00"  # empty frames: ignored, not errors
        + bytes(bad_crc)
        + b"\x02\x01\x00"  # decodes to 1 byte: too short
        + b"\x05\x01\x00"  # COBS code past the end
        + b"\x11" * 200 + b"\x00"  # far longer than any frame
        + good
    )
    assert _feed(reader, stream) == [bytes(cobs.decode(good[:-1]))]
    assert (reader.crc_errors, reader.framing_errors, reader.frames) == (1, 3, 1)
