"""rotctld request parsing and reply formatting, against bytes captured from Hamlib 4.5.4's
rotctld (docs/rotctld.md) and the differences we chose (RPRT -11, -21, comma)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.sky.rotctld_protocol import (
    QUIT,
    ArgumentError,
    RigError,
    RotatorLimits,
    format_angle,
    format_dump_caps,
    format_dump_state,
    format_reply,
    format_status,
    map_azimuth,
    parse_line,
    parse_move,
    parse_number,
)

DUMMY_LIMITS = RotatorLimits(-180.0, 450.0, 0.0, 90.0)


def _reply(line: str, code: int = 0, values: tuple[str, ...] = ()) -> bytes:
    request = parse_line(line)
    assert request is not None and request is not QUIT
    return format_reply(request, code, values)


@pytest.mark.parametrize(
    ("line", "code", "values", "expected"),
    [
        ("p\n", 0, ("0.00", "0.00"), b"0.00\n0.00\n"),
        ("P 123.4 45.6\n", 0, (), b"RPRT 0\n"),
        ("P 10 95\n", RigError.EINVAL, (), b"RPRT -1\n"),
        ("S\n", 0, (), b"RPRT 0\n"),
        ("K\n", 0, (), b"RPRT 0\n"),
        ("R 1\n", 0, (), b"RPRT 0\n"),
        ("M 8 50\n", 0, (), b"RPRT 0\n"),
        ("_\n", 0, ("Dummy rotator",), b"Dummy rotator\n"),
        ("\\get_info\n", 0, ("Dummy rotator",), b"Dummy rotator\n"),
        ("s\n", 0, ("",), b"\n"),
        ("+p\n", 0, ("-27.01", "0.00"), b"get_pos:\nAzimuth: -27.01\nElevation: 0.00\nRPRT 0\n"),
        ("+P 10 20\n", 0, (), b"set_pos: 10 20\nRPRT 0\n"),
        (";p\n", 0, ("-21.60", "5.41"), b"get_pos:;Azimuth: -21.60;Elevation: 5.41;RPRT 0\n"),
        ("|\\get_pos\n", 0, ("-16.19", "10.82"),
         b"get_pos:|Azimuth: -16.19|Elevation: 10.82|RPRT 0\n"),
        ("+K\n", 0, (), b"park:\nRPRT 0\n"),
        ("+S\n", 0, (), b"stop:\nRPRT 0\n"),
        ("+_\n", 0, ("Dummy rotator",), b"get_info:\nInfo: Dummy rotator\nRPRT 0\n"),
        ("+s\n", 0, ("",), b"get_status:\nStatus flags: \nRPRT 0\n"),
        (";s\n", 0, ("",), b"get_status:;Status flags: ;RPRT 0\n"),
        ("+M 8 50\n", 0, (), b"move: 8 50\nRPRT 0\n"),
        ("+R 1\n", 0, (), b"reset: 1\nRPRT 0\n"),
        (";P 1 2\n", 0, (), b"set_pos: 1 2;RPRT 0\n"),
        ("+P 10 95\n", RigError.EINVAL, (), b"set_pos: 10 95\nRPRT -1\n"),
        ("+\\move UP 50\n", 0, (), b"move: UP 50\nRPRT 0\n"),
        ("+P 1,5 2,5\n", 0, (), b"set_pos: 1,5 2,5\nRPRT 0\n"),
        ("P 10 20\r\n", 0, (), b"RPRT 0\n"),
        ("+R x\n", RigError.EINVAL, (), b"reset: x\nRPRT -1\n"),
    ],
)
def test_reply_bytes_match_hamlib_rotctld(line, code, values, expected) -> None:
    assert _reply(line, code, values) == expected


def test_a_failed_get_prints_only_its_rprt_code() -> None:
    assert _reply("p\n", RigError.ERJCTED) == b"RPRT -9\n"
    assert _reply("+p\n", RigError.ERJCTED) == b"get_pos:\nRPRT -9\n"


def test_unknown_command_is_answered_rprt_minus_11_not_silence() -> None:
    request = parse_line("Z\n")
    assert request is not None and request is not QUIT and request.spec is None
    assert format_reply(request, RigError.ENAVAIL) == b"RPRT -11\n"
    long_unknown = parse_line("\\frobnicate 1 2\n")
    assert long_unknown.spec is None and long_unknown.token == "\\frobnicate"


def test_hamlib_commands_we_do_not_offer_are_known_but_not_implemented() -> None:
    request = parse_line("\\set_level SPEED 3\n")
    assert request.spec is not None and request.spec.name == "set_level"
    assert not request.spec.implemented


def test_long_and_short_names_parse_to_the_same_command() -> None:
    pairs = [("P 1 2", "\\set_pos 1 2"), ("p", "\\get_pos"), ("S", "\\stop"), ("K", "\\park"),
             ("M 2 50", "\\move 2 50"), ("_", "\\get_info"), ("s", "\\get_status"),
             ("1", "\\dump_caps"), ("R 1", "\\reset 1")]
    for short, long in pairs:
        a, b = parse_line(short), parse_line(long)
        assert a.spec is b.spec and a.args == b.args


@pytest.mark.parametrize("line", ["q\n", "Q\n", "q\r\n"])
def test_q_closes_without_reply(line) -> None:
    assert parse_line(line) is QUIT


@pytest.mark.parametrize("line", ["\n", "\r\n", "   \n", "# a comment\n"])
def test_blank_and_comment_lines_are_skipped_like_the_daemon(line) -> None:
    assert parse_line(line) is None


def test_dump_state_bytes_match_hamlib_rotctld() -> None:
    assert format_dump_state(parse_line("\\dump_state\n"), DUMMY_LIMITS) == (
        b"1\n1\nmin_az=-180.000000\nmax_az=450.000000\nmin_el=0.000000\nmax_el=90.000000\n"
        b"south_zero=0\nrot_type=AzEl\ndone\n"
    )
    assert format_dump_state(parse_line("+\\dump_state\n"), DUMMY_LIMITS) == (
        b"dump_state:\nrotctld Protocol Ver: 1\nRotor Model: 1\nMinimum Azimuth: -180.000000\n"
        b"Maximum Azimuth: 450.000000\nMinimum Elevation: 0.000000\nMaximum Elevation: "
        b"90.000000\nSouth Zero: 0\nrot_type=AzEl\ndone\nRPRT 0\n"
    )
    assert format_dump_state(parse_line(";\\dump_state\n"), DUMMY_LIMITS) == (
        b"dump_state:;rotctld Protocol Ver: 1;Rotor Model: 1;Minimum Azimuth: -180.000000;"
        b"Maximum Azimuth: 450.000000;Minimum Elevation: 0.000000;Maximum Elevation: 90.000000;"
        b"South Zero: 0;rot_type=AzEl;done;RPRT 0\n"
    )


def test_dump_caps_lists_the_limits_and_ends_with_rprt_0() -> None:
    text = format_dump_caps(parse_line("1\n"), DUMMY_LIMITS, "pedestal").decode()
    assert text.startswith("Caps dump for model:\t1\nModel name:\t\tpedestal\n")
    assert "Min Azimuth:\t\t-180.00\nMax Azimuth:\t\t450.00\n" in text
    assert "Can Park:\t\tY\n" in text
    assert text.endswith("\nOverall backend warnings: 0\nRPRT 0\n")
    assert format_dump_caps(parse_line("+1\n"), DUMMY_LIMITS, "x").startswith(b"dump_caps:\n")


def test_comma_is_a_decimal_mark_and_garbage_names_the_argument() -> None:
    assert parse_number("Azimuth", "1,5") == 1.5
    with pytest.raises(ArgumentError, match="Azimuth = 'abc'"):
        parse_number("Azimuth", "abc")
    for lax in ("nan", "inf", "1_0", "0x10", "1e999", " ", "1.2.3"):
        with pytest.raises(ArgumentError, match="not a (decimal|finite) number"):
            parse_number("Elevation", lax)
    assert parse_number("Elevation", "-1.5e1") == -15.0


@pytest.mark.parametrize(
    ("client_deg", "pedestal_deg"),
    [(0.0, 0.0), (90.0, 90.0), (180.0, 180.0), (270.0, -90.0), (359.5, -0.5), (360.0, 0.0),
     (-90.0, -90.0), (-180.0, -180.0)],
)
def test_azimuth_0_to_360_maps_onto_minus_180_to_180(client_deg, pedestal_deg) -> None:
    assert map_azimuth(client_deg, -180.0, 180.0) == pytest.approx(pedestal_deg)


@pytest.mark.parametrize("client_deg", [540.1, -540.1, 1000.0])
def test_azimuth_out_of_every_mapping_is_a_limit_error(client_deg) -> None:
    with pytest.raises(ArgumentError, match="outside") as info:
        map_azimuth(client_deg, -180.0, 180.0)
    assert info.value.code is RigError.ELIMIT


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=-180.0, max_value=360.0))
def test_mapped_azimuth_points_the_same_way(client_deg) -> None:
    mapped = map_azimuth(client_deg, -180.0, 180.0)
    assert -180.0 <= mapped <= 180.0
    assert (mapped - client_deg) % 360.0 == pytest.approx(0.0, abs=1e-9) or (
        mapped - client_deg
    ) % 360.0 == pytest.approx(360.0, abs=1e-9)


def test_move_directions_codes_and_keywords() -> None:
    assert parse_move("2", "50") == ((1, 0), 50)
    assert parse_move("8", "100") == ((0, -1), 100)
    assert parse_move("LEFT", "50") == ((0, -1), 50)
    assert parse_move("cw", "-1") == ((0, 1), -1)
    assert parse_move("256", "1") == ((-1, 1), 1)
    for direction, speed, match in [("3", "50", "Direction = '3'"), ("x", "50", "Direction"),
                                    ("8", "500", "Speed = 500 is outside 1..100"),
                                    ("8", "0", "Speed = 0"), ("8", "fast", "Speed = 'fast'")]:
        with pytest.raises(ArgumentError, match=match):
            parse_move(direction, speed)


def test_status_flags_print_in_hamlib_order_each_with_a_space() -> None:
    assert format_status(frozenset()) == ""
    assert format_status({"MOVING_AZ", "MOVING"}) == "MOVING MOVING_AZ "
    with pytest.raises(ValueError, match="WOBBLING"):
        format_status({"WOBBLING"})


def test_angles_print_with_two_decimals_and_no_negative_zero() -> None:
    assert format_angle(-0.001) == "0.00"
    assert format_angle(123.456) == "123.46"
    assert format_angle(-27.006) == "-27.01"


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=60))
def test_any_line_parses_to_something_that_can_be_answered(text) -> None:
    line = text.replace("\n", " ") + "\n"
    request = parse_line(line)
    if request is None or request is QUIT:
        return
    for code in (RigError.OK, RigError.EINVAL, RigError.ENAVAIL):
        values = tuple("x" for _ in request.spec.out_labels) if request.spec else ()
        reply = format_reply(request, code, values)
        assert reply.endswith(b"\n") and reply.count(b"RPRT") <= 1

