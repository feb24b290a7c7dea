"""Hamlib's rotctld network protocol: parse one request line, format one reply (no I/O).

What the real daemon does (Hamlib ``tests/rotctl_parse.c``, ``doc/man1/rotctld.1``, and a
session captured against Debian's rotctld 4.5.4, ``docs/rotctld.md``):

* One command per line, ``\\n`` or ``\\r\\n``; a command is one character (``P``) or a
  backslash and its long name (``\\set_pos``), then arguments separated by blanks.
* A leading ``+`` asks for the extended response protocol with ``\\n`` as separator; any
  other leading punctuation character (``;``, ``|``, ``,``) asks for it with that character
  as separator. The extended reply echoes ``name: args``, labels each value and always ends
  with ``RPRT n\\n``.
* The plain reply of a *set* command (``P``, ``S``, ``K``, ``R``, ``M``) is ``RPRT n``; a
  *get* command (``p``, ``_``, ``s``) prints only its values, or ``RPRT n`` when it fails.
* ``q`` / ``Q`` close the connection without a reply.

Where we deliberately differ from the daemon: an unknown command is answered ``RPRT -11``
(the daemon says nothing, and Gpredict then blocks forever on its recv); a position outside
the limits is ``RPRT -21`` (Hamlib >= 4.6, RIG_ELIMIT); a move speed outside 1..100 is refused
(``RPRT -1``) rather than passed on; and a comma is accepted as decimal mark (``P 1,5 2,5``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import IntEnum


class RigError(IntEnum):
    """Hamlib's ``enum rig_errcode_e``; a reply carries ``RPRT -value``."""

    OK = 0
    EINVAL = 1
    ENIMPL = 4
    ETIMEOUT = 5
    EIO = 6
    EINTERNAL = 7
    EPROTO = 8
    ERJCTED = 9
    ENAVAIL = 11
    ELIMIT = 21


@dataclass(frozen=True, slots=True)
class CommandSpec:
    """One entry of rotctl_parse.c's ``test_list``: short char, long name, argument labels."""

    short: str
    name: str
    in_args: tuple[str, ...] = ()
    out_labels: tuple[str, ...] = ()
    implemented: bool = True


_SPECS: tuple[CommandSpec, ...] = (
    CommandSpec("P", "set_pos", ("Azimuth", "Elevation")),
    CommandSpec("p", "get_pos", (), ("Azimuth", "Elevation")),
    CommandSpec("K", "park"),
    CommandSpec("S", "stop"),
    CommandSpec("R", "reset", ("Reset",)),
    CommandSpec("M", "move", ("Direction", "Speed")),
    CommandSpec("_", "get_info", (), ("Info",)),
    CommandSpec("s", "get_status", (), ("Status flags",)),
    CommandSpec("1", "dump_caps"),
    CommandSpec("", "dump_state"),
    # Known to Hamlib, not offered by this pedestal: answered RPRT -4 (not implemented).
    *(
        CommandSpec(short, name, implemented=False)
        for short, name in (
            ("V", "set_level"), ("v", "get_level"), ("U", "set_func"), ("u", "get_func"),
            ("X", "set_parm"), ("x", "get_parm"), ("C", "set_conf"), ("w", "send_cmd"),
            ("L", "lonlat2loc"), ("l", "loc2lonlat"), ("D", "dms2dec"), ("d", "dec2dms"),
            ("E", "dmmm2dec"), ("e", "dec2dmmm"), ("B", "qrb"), ("A", "a_sp2a_lp"),
            ("a", "d_sp2d_lp"), ("", "pause"),
        )
    ),
)
BY_SHORT: dict[str, CommandSpec] = {s.short: s for s in _SPECS if s.short}
BY_NAME: dict[str, CommandSpec] = {s.name: s for s in _SPECS}


@dataclass(frozen=True, slots=True)
class Request:
    """One parsed line. ``spec`` is None for a command Hamlib does not know (``token`` says
    what was typed); ``separator`` is None for the plain (non-extended) protocol."""

    spec: CommandSpec | None
    token: str
    args: tuple[str, ...]
    separator: str | None = None

    @property
    def extended(self) -> bool:
        return self.separator is not None


class Quit:
    """``q`` / ``Q``: close the connection, no reply."""


QUIT = Quit()


def parse_line(line: str) -> Request | Quit | None:
    """Parse one line (without or with its ``\\r\\n``). None for a blank or ``#`` comment line,
    which the daemon also skips without a reply."""
    text = line.strip("\r\n").strip()
    if not text or text.startswith("#"):
        return None
    separator: str | None = None
    first = text[0]
    if first == "+":
        separator, text = "\n", text[1:]
    elif first not in "\\_#" and not first.isalnum() and first.isprintable() and len(text) > 1:
        separator, text = first, text[1:]
    if not text:
        return Request(None, first, ())
    if text[0] == "\\":
        name, rest = _split_name(text[1:])
        return Request(BY_NAME.get(name), "\\" + name, tuple(rest.split()), separator)
    command, rest = text[0], text[1:]
    if command in "qQ" and not rest.strip():
        return QUIT
    return Request(BY_SHORT.get(command), command, tuple(rest.split()), separator)


def _split_name(text: str) -> tuple[str, str]:
    """A long name is ``[A-Za-z0-9_]+`` (rotctl_parse.c reads it char by char)."""
    end = 0
    while end < len(text) and (text[end].isalnum() or text[end] == "_"):
        end += 1
    return text[:end], text[end:]


class ArgumentError(ValueError):
    """An argument that does not parse or is out of range; carries the RPRT code."""

    def __init__(self, message: str, code: RigError = RigError.EINVAL) -> None:
        super().__init__(message)
        self.code = code


_DECIMAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def parse_number(label: str, text: str) -> float:
    """A finite decimal number; a comma is accepted as decimal mark (``1,5`` = 1.5). Only
    digits, one mark, a sign and an exponent: Python's ``1_0`` (= 10), ``inf`` and ``nan``
    are refused."""
    plain = text.strip().replace(",", ".")
    if not _DECIMAL.fullmatch(plain):
        raise ArgumentError(f"{label} = {text[:40]!r} is not a decimal number")
    try:
        value = float(plain)
    except ValueError as exc:
        raise ArgumentError(f"{label} = {text!r} is not a number") from exc
    if not math.isfinite(value):
        raise ArgumentError(f"{label} = {text!r} is not a finite number")
    return value


def map_azimuth(azimuth_deg: float, low_deg: float, high_deg: float) -> float:
    """Bring a client's azimuth into the pedestal's range [low, high] (e.g. -180..180).

    SatNOGS and rotctl with a 0..360 rotator send 270 for what the pedestal calls -90: the
    value itself is used if it is inside the range, else the value -360 or +360 that is.
    Anything else raises :class:`ArgumentError` with RIG_ELIMIT.
    """
    for candidate in (azimuth_deg, azimuth_deg - 360.0, azimuth_deg + 360.0):
        if low_deg <= candidate <= high_deg:
            return candidate + 0.0
    raise ArgumentError(
        f"Azimuth = {azimuth_deg:g} deg is outside [{low_deg:g}, {high_deg:g}] deg "
        "(also taken modulo 360)",
        RigError.ELIMIT,
    )


# Directions of ``M dir speed`` (Hamlib ROT_MOVE_*): (pitch sign, azimuth sign).
_MOVE_CODES: dict[int, tuple[int, int]] = {
    2: (1, 0), 4: (-1, 0), 8: (0, -1), 16: (0, 1),
    32: (1, -1), 64: (1, 1), 128: (-1, -1), 256: (-1, 1),
}
_MOVE_WORDS: dict[str, int] = {
    "UP": 2, "DOWN": 4, "LEFT": 8, "CCW": 8, "RIGHT": 16, "CW": 16,
    "UP_LEFT": 32, "UP_CCW": 32, "UP_RIGHT": 64, "UP_CW": 64,
    "DOWN_LEFT": 128, "DOWN_CCW": 128, "DOWN_RIGHT": 256, "DOWN_CW": 256,
}
MOVE_SPEED_UNCHANGED = -1


def parse_move(direction: str, speed: str) -> tuple[tuple[int, int], int]:
    """``M`` arguments -> ((pitch sign, azimuth sign), speed 1..100 or -1 for unchanged)."""
    word = direction.strip().upper()
    code = _MOVE_WORDS.get(word)
    if code is None:
        try:
            code = int(word)
        except ValueError as exc:
            raise ArgumentError(f"Direction = {direction!r} is not a direction") from exc
    if code not in _MOVE_CODES:
        raise ArgumentError(
            f"Direction = {direction!r} is not one of {sorted(_MOVE_CODES)} or "
            f"{', '.join(sorted(_MOVE_WORDS))}"
        )
    try:
        value = int(speed)
    except ValueError as exc:
        raise ArgumentError(f"Speed = {speed!r} is not an integer") from exc
    if value != MOVE_SPEED_UNCHANGED and not 1 <= value <= 100:
        raise ArgumentError(f"Speed = {value} is outside 1..100 (or -1 for unchanged)")
    return _MOVE_CODES[code], value


# Hamlib's rot_status_t flags in bit order (rot_sprintf_status prints each with a space).
STATUS_FLAGS: tuple[str, ...] = (
    "BUSY", "MOVING", "MOVING_AZ", "MOVING_LEFT", "MOVING_RIGHT", "MOVING_EL", "MOVING_UP",
    "MOVING_DOWN", "LIMIT_UP", "LIMIT_DOWN", "LIMIT_LEFT", "LIMIT_RIGHT",
)


def format_status(flags: set[str] | frozenset[str]) -> str:
    unknown = set(flags) - set(STATUS_FLAGS)
    if unknown:
        raise ValueError(f"unknown rotator status flag(s) {sorted(unknown)}")
    return "".join(f"{name} " for name in STATUS_FLAGS if name in flags)


def format_angle(value_deg: float) -> str:
    """Two decimals as rotctld prints them, never ``-0.00``."""
    text = f"{value_deg:.2f}"
    return "0.00" if text == "-0.00" else text


def format_reply(
    request: Request, code: RigError | int = RigError.OK, values: tuple[str, ...] = ()
) -> bytes:
    """The whole reply to one request, as the daemon writes it (one send)."""
    code = int(code)
    rprt = f"RPRT {-code if code > 0 else code}\n"
    spec = request.spec
    if spec is None:
        return rprt.encode()
    if request.separator is not None:
        sep = request.separator
        head = spec.name + ":" + "".join(" " + a for a in request.args) + sep
        body = ""
        if code == 0:
            body = "".join(f"{label}: {value}{sep}" for label, value in zip(spec.out_labels,
                                                                             values, strict=True))
        return (head + body + rprt).encode()
    if spec.out_labels and code == 0:
        return "".join(f"{value}\n" for value in values).encode()
    return rprt.encode()


@dataclass(frozen=True, slots=True)
class RotatorLimits:
    """What ``dump_state`` advertises (clients such as ``rotctl -m 2`` check against it)."""

    min_az_deg: float
    max_az_deg: float
    min_el_deg: float
    max_el_deg: float


PROTOCOL_VERSION = 1
ROTOR_MODEL = 1
"""rotctld prints the Hamlib model number of the rotator it drives; the pedestal is not a
Hamlib model, so we print 1 (the dummy rotator), which every client accepts."""


def format_dump_state(request: Request, limits: RotatorLimits) -> bytes:
    """``\\dump_state`` as rotctld 4.5 writes it (netrotctl reads version, model, key=value)."""
    if request.separator is None:
        lines = [
            str(PROTOCOL_VERSION), str(ROTOR_MODEL),
            f"min_az={limits.min_az_deg:f}", f"max_az={limits.max_az_deg:f}",
            f"min_el={limits.min_el_deg:f}", f"max_el={limits.max_el_deg:f}",
            "south_zero=0", "rot_type=AzEl", "done",
        ]
        return ("".join(line + "\n" for line in lines)).encode()
    sep = request.separator
    lines = [
        "dump_state:", f"rotctld Protocol Ver: {PROTOCOL_VERSION}", f"Rotor Model: {ROTOR_MODEL}",
        f"Minimum Azimuth: {limits.min_az_deg:f}", f"Maximum Azimuth: {limits.max_az_deg:f}",
        f"Minimum Elevation: {limits.min_el_deg:f}", f"Maximum Elevation: {limits.max_el_deg:f}",
        "South Zero: 0", "rot_type=AzEl", "done",
    ]
    return ("".join(line + sep for line in lines) + "RPRT 0\n").encode()


def format_dump_caps(request: Request, limits: RotatorLimits, model_name: str) -> bytes:
    """``\\dump_caps`` (``1``): the daemon's tab-separated capability dump, then RPRT 0."""
    lines = [
        f"Caps dump for model:\t{ROTOR_MODEL}",
        f"Model name:\t\t{model_name}",
        "Mfg name:\t\tpedestal",
        "Backend status:\t\tStable",
        "Rot type:\t\tAz-El",
        "Port type:\t\tNetwork link",
        "Status flags: " + format_status(frozenset(STATUS_FLAGS[1:8])),
        f"Min Azimuth:\t\t{limits.min_az_deg:.2f}",
        f"Max Azimuth:\t\t{limits.max_az_deg:.2f}",
        f"Min Elevation:\t\t{limits.min_el_deg:.2f}",
        f"Max Elevation:\t\t{limits.max_el_deg:.2f}",
        "Can set Position:\tY",
        "Can get Position:\tY",
        "Can Stop:\t\tY",
        "Can Park:\t\tY",
        "Can Reset:\t\tY",
        "Can Move:\t\tY",
        "Can get Info:\t\tY",
        "Can get Status:\t\tY",
        "",
        "Overall backend warnings: 0",
    ]
    head = "dump_caps:" + request.separator if request.separator is not None else ""
    return (head + "".join(line + "\n" for line in lines) + "RPRT 0\n").encode()
