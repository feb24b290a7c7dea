"""``pedestal serve``: the console service (REST + WebSocket API, control loop, dashboard).

Flags win over ``PEDESTAL_*`` environment variables, which win over ``--config FILE``, which
wins over the defaults (backend/settings.py). Prints the address it serves once it listens.
"""

from __future__ import annotations

import argparse

from backend.cli import CliError
from backend.logs import configure_logging
from backend.settings import SettingsError, load_settings

FLAGS: dict[str, str] = {
    "host": "--host",
    "port": "--port",
    "board": "--board",
    "serial_port": "--serial-port",
    "serial_baud": "--baud",
    "rate_hz": "--rate-hz",
    "data_dir": "--data-dir",
    "token": "--token",
    "config": "--config",
    "viser_port": "--viser-port",
    "viser": "--no-viser",
    "rotctld_port": "--rotctld-port",
    "rotctld": "--no-rotctld",
    "geometry_file": "--geometry",
    "controller": "--controller",
    "log_level": "--log-level",
    "log_json": "--log-json",
}
"""Settings that have a flag here (others engineers add theirs: one entry and one argument)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="start the console service (default http://127.0.0.1:8000)")
    add_setting_arguments(p)
    p.set_defaults(func=_serve)


def add_setting_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of :data:`FLAGS` (``pedestal serve`` and ``pedestal config show|check``)."""
    p.add_argument("--host", metavar="ADDR", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, metavar="N", help="HTTP port (default 8000; 0: any)")
    p.add_argument("--board", choices=("sim", "serial"), help="motor board (default sim)")
    p.add_argument("--serial-port", metavar="PATH", help="serial board's device path")
    p.add_argument(
        "--baud", dest="serial_baud", type=int, metavar="N", help="serial line rate (115200)"
    )
    p.add_argument("--rate-hz", type=float, metavar="HZ", help="control loop rate (200)")
    p.add_argument("--data-dir", metavar="DIR", help="data directory (default ./data)")
    p.add_argument("--token", metavar="TOKEN", help="bearer token the API requires")
    p.add_argument("--config", metavar="FILE", help="settings TOML file")
    p.add_argument(
        "--viser-port", type=int, metavar="N", help="3D view port (default 8080; 0: any free)"
    )
    p.add_argument("--no-viser", dest="viser", action="store_const", const=False, help="no 3D view")
    p.add_argument("--rotctld-port", type=int, metavar="N", help="rotctld port (default 4533)")
    p.add_argument(
        "--no-rotctld", dest="rotctld", action="store_const", const=False, help="no rotctld"
    )
    p.add_argument(
        "--rotctld", dest="rotctld", action="store_const", const=True,
        help="rotctld on loopback even with a token (it has no authentication; off by default "
        "when a token is set)",
    )
    p.add_argument(
        "--geometry",
        dest="geometry_file",
        metavar="FILE",
        help="geometry TOML replacing paper Table IV",
    )
    p.add_argument(
        "--controller",
        metavar="NAME|FILE",
        help="start-up controller: preset (table-iii) or a pedestal tune file",
    )
    p.add_argument("--log-level", choices=("debug", "info", "warning", "error"))
    p.add_argument(
        "--log-json", action="store_const", const=True, help="logs as one JSON object per line"
    )


def flag_values(args: argparse.Namespace) -> dict[str, object]:
    """The settings the user gave on the command line (unset flags are None)."""
    return {name: getattr(args, name, None) for name in FLAGS}


def _serve(args: argparse.Namespace) -> int:
    from backend.app import check_settings

    try:
        settings = load_settings(flag_values(args))
        check_settings(settings)
    except SettingsError as exc:
        raise CliError(str(exc)) from exc
    configure_logging(settings.log_level, json_lines=settings.log_json)
    from backend.server import serve

    def announce(url: str) -> None:
        print(
            f"pedestal console on {url}  (board {settings.board}, {settings.rate_hz:g} Hz; "
            f"API {url}/api/v1, docs {url}/docs)",
            flush=True,
        )

    return serve(settings, on_started=announce)
