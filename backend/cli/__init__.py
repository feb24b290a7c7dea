"""The ``pedestal`` command line: one entry point, one module per sub-command.

Each module in :data:`COMMAND_MODULES` exposes ``register(subparsers)`` which adds its
sub-command and sets ``func`` on the parsed namespace. Bad input exits with status 2 and a
single line on stderr that names the argument and the limit.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMAND_MODULES: tuple[str, ...] = (
    "kinematics", "board_emulator", "serve", "sessions", "ctl", "fuzzy", "simulate", "paper",
    "tune", "config", "calibrate", "firmware",
)


class CliError(Exception):
    """A usage error: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (no usage dump) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def command_name(module: str) -> str:
    """The sub-command a module of :data:`COMMAND_MODULES` registers (``board_emulator``:
    ``board-emulator``)."""
    return module.replace("_", "-")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Every sub-command, or with ``only`` (a sub-command's name) that one alone: importing
    the others (numba, scipy) would cost a second at each start, which ``pedestal ctl``
    and ``pedestal sessions`` do not need."""
    parser = OneLineParser(prog="pedestal", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for name in COMMAND_MODULES:
        if only is None or command_name(name) == only:
            importlib.import_module(f"backend.cli.{name}_cmd").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    known = {command_name(name) for name in COMMAND_MODULES}
    parser = build_parser(words[0] if words and words[0] in known else None)
    args = parser.parse_args(words)
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        sys.stderr.write(f"pedestal {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
