"""``pedestal board-emulator``: a motor board behind a pseudo-terminal (docs/serial-protocol.md).

Opens a pty, prints its device path on stdout (first line, once the plant is ready) and with
``--link PATH`` points a symbolic link there, then serves the protocol until SIGTERM/SIGINT
or ``--close-after``. The board is the reference firmware (firmware/core: protocol, state
machine, watchdog, PD speed loops) on the host HAL, the simulated plant; the fault flags drop
or corrupt frames, add latency, or make it go silent or close.

    pedestal serve --board serial --serial-port /tmp/pedestal-board &
    pedestal board-emulator --link /tmp/pedestal-board --drop 0.01 --latency-ms 2

``kill -USR1 PID`` opens the board's emergency-stop switch (the firmware latches ESTOP in its
next speed-loop period), ``kill -USR2 PID`` closes it again.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from backend.cli import CliError

DEFAULT_BAUD = 115200


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "board-emulator", help="emulate the motor board on a pseudo-terminal (serial protocol)"
    )
    p.add_argument("--link", type=Path, metavar="PATH", help="symlink PATH to the pty device")
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, metavar="N",
                   help="line rate the emulator paces both directions at (default 115200)")
    p.add_argument("--watchdog-ms", type=float, default=200.0, metavar="MS",
                   help="stop both motors when no SPEED/ENABLE arrived for this long (200)")
    p.add_argument("--start-pitch", type=float, default=45.0, metavar="DEG",
                   help="pose the pedestal rests at on start (default 45, as the sim board)")
    p.add_argument("--start-azimuth", type=float, default=0.0, metavar="DEG")
    p.add_argument("--geometry", metavar="FILE", help="geometry TOML (default: Table IV)")
    p.add_argument("--seed", type=int, default=0, help="plant seed and fault injection seed")
    faults = p.add_argument_group("fault injection")
    faults.add_argument("--drop", type=float, default=0.0, metavar="FRACTION",
                        help="drop this fraction of frames, each direction")
    faults.add_argument("--corrupt", type=float, default=0.0, metavar="FRACTION",
                        help="flip one bit in this fraction of frames, each direction")
    faults.add_argument("--latency-ms", type=float, default=0.0, metavar="MS",
                        help="delay every reply by this long")
    faults.add_argument("--silent-after", type=float, metavar="S",
                        help="stop reading and answering after S seconds (watchdog still runs)")
    faults.add_argument("--close-after", type=float, metavar="S",
                        help="close the port and exit after S seconds")
    p.set_defaults(func=_run)  # fmt: skip


def _run(args: argparse.Namespace) -> int:
    from backend.emulator.line import FaultConfig

    if not 50 <= args.baud <= 4_000_000:
        raise CliError(f"argument --baud: {args.baud} must lie in [50, 4000000]")
    if not (math.isfinite(args.watchdog_ms) and 10 <= args.watchdog_ms <= 10_000):
        raise CliError(f"argument --watchdog-ms: {args.watchdog_ms} must lie in [10, 10000]")
    if args.link is not None and args.link.exists() and not args.link.is_symlink():
        raise CliError(f"argument --link: {args.link} exists and is not a symbolic link")
    try:
        faults = FaultConfig(
            drop=args.drop,
            corrupt=args.corrupt,
            latency_s=args.latency_ms / 1e3,
            silent_after_s=args.silent_after,
            close_after_s=args.close_after,
            seed=args.seed,
        )
    except ValueError as exc:
        raise CliError(f"argument {exc}") from None
    board = _make_board(args)

    from backend.emulator.pty_port import PtyPort
    from backend.emulator.server import EmulatorServer

    port = PtyPort(args.link)
    server = EmulatorServer(board, port, baud=args.baud, faults=faults, log=sys.stderr)
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: server.stop())
    # the emergency-stop switch of the board: SIGUSR1 opens it, SIGUSR2 closes it
    signal.signal(signal.SIGUSR1, lambda *_: server.set_estop_input(True))
    signal.signal(signal.SIGUSR2, lambda *_: server.set_estop_input(False))
    sys.stdout.write(port.device_path + "\n")
    sys.stdout.flush()
    if args.link is not None:
        sys.stderr.write(f"board-emulator: {args.link} -> {port.device_path}\n")
    sys.stderr.write(
        f"board-emulator: {args.baud} baud, watchdog {args.watchdog_ms:g} ms, "
        f"drop {args.drop:g}, corrupt {args.corrupt:g}, latency {args.latency_ms:g} ms\n"
    )
    sys.stderr.flush()
    try:
        server.run()
    finally:
        port.close()
    return 0


def _make_board(args: argparse.Namespace):  # -> FirmwareHost (import kept lazy)
    from backend.emulator.host_hal import firmware_host_at
    from pedestal_core.geometry import TABLE_IV, GeometryError
    from pedestal_core.geometry_loader import load_geometry
    from pedestal_core.kinematics import KinematicsError

    geometry = TABLE_IV
    if args.geometry:
        try:
            geometry = load_geometry(args.geometry)
        except (OSError, GeometryError) as exc:
            raise CliError(f"argument --geometry {args.geometry}: {exc}") from exc
    try:
        return firmware_host_at(
            geometry, pitch_deg=args.start_pitch, azimuth_deg=args.start_azimuth,
            seed=args.seed, watchdog_ms=round(args.watchdog_ms),
        )  # fmt: skip
    except KinematicsError as exc:
        raise CliError(f"argument --start-pitch/--start-azimuth: {exc}") from exc
