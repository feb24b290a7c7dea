"""``pedestal ctl ...``: drive a running console over its public REST API from a shell.

A thin client for scripts and for commissioning a real board (docs/hardware.md): it sends the
same requests the dashboard sends, so every command takes the one path to the motors
(route -> CommandService -> control loop -> board). The console's address comes from
``--url`` or ``PEDESTAL_URL`` (default http://127.0.0.1:8000), the token from ``--token`` or
``PEDESTAL_TOKEN``.

Exit status: 0 done, 1 the console refused (409) or cannot be reached, 2 bad input (422 or a
bad argument), with one line on stderr saying why.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import httpx

from backend.cli import CliError
from pedestal_core.modes import Mode

_JOG_REFRESH_S = 0.2
"""How often a held jog is repeated: well inside the console's 0.5 s dead-man."""


class ConsoleRefused(Exception):
    """The console answered 409 or could not be reached (exit status 1)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ctl", help="drive a running console over its REST API")
    p.add_argument("--url", default=os.environ.get("PEDESTAL_URL", "http://127.0.0.1:8000"))
    p.add_argument("--token", default=os.environ.get("PEDESTAL_TOKEN"))
    csub = p.add_subparsers(dest="ctl_command", required=True)

    st = csub.add_parser("state", help="print the console's state")
    st.add_argument("--json", action="store_true", help="the whole state as JSON")
    st.set_defaults(func=_run(_state))

    go = csub.add_parser("goto", help="move to a pose")
    go.add_argument("--pitch", type=float, required=True, metavar="DEG")
    go.add_argument("--azimuth", type=float, required=True, metavar="DEG")
    go.add_argument("--max-rate", type=float, metavar="DEG_S")
    go.add_argument("--wait", action="store_true", help="return once the move has settled")
    go.add_argument("--timeout", type=float, default=120.0, metavar="S")
    go.set_defaults(func=_run(_goto))

    jog = csub.add_parser("jog", help="jog at given rates for some seconds, then stop")
    jog.add_argument("--pitch-rate", type=float, default=0.0, metavar="DEG_S")
    jog.add_argument("--azimuth-rate", type=float, default=0.0, metavar="DEG_S")
    jog.add_argument("--seconds", type=float, default=1.0, metavar="S")
    jog.set_defaults(func=_run(_jog))

    zero = csub.add_parser("zero", help="set the encoders: the pedestal stands at this pose")
    zero.add_argument("--pitch", type=float, required=True, metavar="DEG")
    zero.add_argument("--azimuth", type=float, required=True, metavar="DEG")
    zero.set_defaults(func=_run(_zero))

    for name, text in (
        ("stop", "decelerate and hold"),
        ("estop", "cut the motors now (latched)"),
        ("reset", "clear a latched estop or fault"),
    ):
        c = csub.add_parser(name, help=text)
        c.set_defaults(func=_run(_simple), endpoint=name)


def _run(action: Any) -> Any:
    """Wrap an action: one client per call, API refusals mapped to exit statuses."""

    def run(args: argparse.Namespace) -> int:
        headers = {"Authorization": f"Bearer {args.token}"} if args.token else {}
        try:
            with httpx.Client(base_url=args.url, headers=headers, timeout=10.0) as client:
                return int(action(client, args) or 0)
        except httpx.TransportError as exc:
            print(
                f"pedestal ctl: error: cannot reach the console at {args.url}: {exc}",
                file=sys.stderr,
            )
            return 1
        except ConsoleRefused as exc:
            print(f"pedestal ctl: error: {exc}", file=sys.stderr)
            return 1

    return run


def _call(client: httpx.Client, method: str, path: str, body: Any = None) -> Any:
    response = client.request(method, f"/api/v1{path}", json=body)
    if response.status_code == 422:
        raise CliError(_describe_422(response.json()))
    if response.status_code in (401, 403):
        raise ConsoleRefused(
            f"{response.status_code}: the console wants a token (--token or PEDESTAL_TOKEN)"
        )
    if response.status_code >= 400:
        raise ConsoleRefused(f"{response.status_code}: {response.json().get('detail')}")
    return response.json()


def _describe_422(payload: dict[str, Any]) -> str:
    detail = payload.get("detail")
    if isinstance(detail, list) and detail:
        first = detail[0]
        field = ".".join(str(x) for x in first.get("loc", [])[1:]) or "request"
        return f"{field} = {first.get('input')!r}: {first.get('msg')}"
    return str(detail)


def _state(client: httpx.Client, args: argparse.Namespace) -> int:
    state = _call(client, "GET", "/state")
    if args.json:
        print(json.dumps(state))
        return 0
    print(
        f"mode {state['mode']}  pitch {state['pitch_deg']:.3f} deg  "
        f"azimuth {state['azimuth_deg']:.3f} deg"
    )
    print(
        f"theta1 {state['theta1_deg']:.3f} deg  theta2 {state['theta2_deg']:.3f} deg  "
        f"speeds {state['motors']['speed1_deg_s']:.2f} / {state['motors']['speed2_deg_s']:.2f}"
        " deg/s"
    )
    link = state.get("link") or {}
    print(
        f"board {link.get('board')}  connected {link.get('connected')}  "
        f"faults {', '.join(state.get('faults') or []) or 'none'}"
    )
    return 0


def _goto(client: httpx.Client, args: argparse.Namespace) -> int:
    body: dict[str, Any] = {"pitch_deg": args.pitch, "azimuth_deg": args.azimuth}
    if args.max_rate is not None:
        body["max_rate_deg_s"] = args.max_rate
    _call(client, "POST", "/goto", body)
    if not args.wait:
        return 0
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        state = _call(client, "GET", "/state")
        if state["mode"] != Mode.GOTO:
            print(
                f"{state['mode']}: pitch {state['pitch_deg']:.3f} deg, "
                f"azimuth {state['azimuth_deg']:.3f} deg"
            )
            return 0 if state["mode"] in (Mode.HOLD, Mode.IDLE) else 1
        time.sleep(0.1)
    raise ConsoleRefused(f"the move did not settle within --timeout {args.timeout} s")


def _jog(client: httpx.Client, args: argparse.Namespace) -> int:
    if not 0.0 < args.seconds <= 60.0:
        raise CliError(f"argument --seconds: {args.seconds} must be within (0, 60] s")
    before = _call(client, "GET", "/state")
    body = {"pitch_rate_deg_s": args.pitch_rate, "azimuth_rate_deg_s": args.azimuth_rate}
    end = time.monotonic() + args.seconds
    try:
        while time.monotonic() < end:
            _call(client, "POST", "/jog", body)
            time.sleep(min(_JOG_REFRESH_S, max(0.0, end - time.monotonic())))
    finally:
        _call(client, "POST", "/stop")
    time.sleep(0.3)
    after = _call(client, "GET", "/state")
    for key in ("theta1_deg", "theta2_deg", "pitch_deg", "azimuth_deg"):
        print(
            f"{key:<12} {before[key]:10.3f} -> {after[key]:10.3f}  "
            f"({after[key] - before[key]:+.3f})"
        )
    return 0


def _simple(client: httpx.Client, args: argparse.Namespace) -> int:
    result = _call(client, "POST", f"/{args.endpoint}")
    print(f"{args.endpoint}: mode {result.get('mode')}")
    return 0


def _zero(client: httpx.Client, args: argparse.Namespace) -> int:
    _call(client, "POST", "/board/zero", {"pitch_deg": args.pitch, "azimuth_deg": args.azimuth})
    time.sleep(0.2)
    state = _call(client, "GET", "/state")
    print(
        f"zeroed: theta1 {state['theta1_deg']:.3f} deg, theta2 {state['theta2_deg']:.3f} deg; "
        f"pitch {state['pitch_deg']:.3f} deg, azimuth {state['azimuth_deg']:.3f} deg"
    )
    return 0
