"""Two rotctld clients as ground stations run them, over real sockets with their own timing,
replaying a satellite pass against a console's rotctld server (tests and benchmarks/).

* Gpredict (``src/gtk-rot-ctrl.c``, docs/rotctld.md): each cycle (1 s, at least
  0.7 s of sleep) it compares the target with the position it last read (azimuth reduced
  modulo 360) and sends ``P %.2f %.2f`` when either axis is more than its tolerance (5 deg)
  off, then reads ``p`` about 100 ms later. Rotator type -180..+180: it sends -180..180.
* SatNOGS client (``satnogsclient/radio/worker.py``): reads ``p`` every 0.25 s and sends
  ``P`` when ``abs(az - position_az % 360)`` or the elevation difference exceeds its threshold
  (``SATNOGS_ROT_THRESHOLD``, 4 deg); its azimuth is always 0..360, so near due north
  (359 against a reported -0.5, taken as 359.5, and 0.5 against it) it sends a ``P`` every
  cycle.

The satellite time is the client's own clock (``ClockFrom`` a chosen instant), so a replay is
the same pass whatever the day it runs. What the client sees is recorded: every reply, and
each position read with the satellite's direction at that instant.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import httpx
import numpy as np

from pedestal_core.orbits import Satellite
from pedestal_core.trackplan import angular_separation_deg

Sky = Callable[[float], tuple[float, float]]
"""UTC POSIX seconds -> (compass azimuth 0..360, elevation) of the satellite."""


def satellite_sky(satellite: Satellite) -> Sky:
    def at(unix_s: float) -> tuple[float, float]:
        look = satellite.look_angles(unix_s)
        return float(look.azimuth_deg[0]), float(look.elevation_deg[0])
    return at


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


@dataclass
class ClientRun:
    """What one client saw: replies to its P, and each position it read."""

    name: str
    set_replies: list[bytes] = field(default_factory=list)
    t_unix_s: list[float] = field(default_factory=list)
    reported: list[tuple[float, float]] = field(default_factory=list)
    satellite: list[tuple[float, float]] = field(default_factory=list)
    recvs_per_reply: list[int] = field(default_factory=list)

    def errors_deg(self) -> np.ndarray:
        rep = np.array(self.reported)
        sat = np.array(self.satellite)
        return angular_separation_deg(rep[:, 1], rep[:, 0], sat[:, 1], sat[:, 0])

    def summary(self) -> dict[str, float | int]:
        err = self.errors_deg()
        return {"reads": int(err.size), "sets": len(self.set_replies),
                "max_error_deg": float(err.max()),
                "rms_error_deg": float(np.sqrt(np.mean(err**2))),
                "s_above_6_deg": float(np.sum(err > 6.0) * self._read_period_s())}

    def _read_period_s(self) -> float:
        t = np.array(self.t_unix_s)
        return float(np.median(np.diff(t))) if t.size > 1 else 0.0


class _Line:
    """One TCP connection; a command is one send, its reply read until complete."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)

    def ask(self, line: str, lines: int = 1) -> tuple[bytes, int]:
        self.sock.sendall(line.encode())
        data, recvs = b"", 0
        while data.count(b"\n") < lines:
            chunk = self.sock.recv(4096)
            recvs += 1
            if not chunk:
                raise ConnectionError(f"server closed the connection after {line!r}")
            data += chunk
        return data, recvs

    def close(self) -> None:
        try:
            self.sock.sendall(b"q\n")
        finally:
            self.sock.close()


def _read_pos(conn: _Line, run: ClientRun, sky: Sky, clock: Callable[[], float]
              ) -> tuple[float, float]:
    reply, recvs = conn.ask("p\n", lines=2)
    t = clock()
    az, el = (float(x) for x in reply.split())
    run.t_unix_s.append(t)
    run.reported.append((az, el))
    run.satellite.append(sky(t))
    run.recvs_per_reply.append(recvs)
    return az, el


def gpredict(port: int, sky: Sky, clock: Callable[[], float], duration_s: float, *,
             tolerance_deg: float = 5.0, cycle_s: float = 1.0) -> ClientRun:
    run = ClientRun("gpredict")
    conn = _Line(port)
    try:
        end = clock() + duration_s
        pos: tuple[float, float] | None = None
        while clock() < end:
            start = time.monotonic()
            az, el = sky(clock())
            if pos is None or (abs(_wrap(az - pos[0])) > tolerance_deg
                               or abs(el - pos[1]) > tolerance_deg):
                reply, _ = conn.ask(f"P {_wrap(az):.2f} {el:.2f}\n")
                run.set_replies.append(reply)
            time.sleep(0.1)
            pos = _read_pos(conn, run, sky, clock)
            time.sleep(max(cycle_s - (time.monotonic() - start), 0.7))
    finally:
        conn.close()
    return run


def satnogs(port: int, sky: Sky, clock: Callable[[], float], duration_s: float, *,
            threshold_deg: float = 4.0, poll_s: float = 0.25) -> ClientRun:
    run = ClientRun("satnogs")
    conn = _Line(port)
    try:
        end = clock() + duration_s
        while clock() < end:
            start = time.monotonic()
            pos = _read_pos(conn, run, sky, clock)
            az, el = sky(clock())
            if abs(az % 360.0 - pos[0] % 360.0) > threshold_deg or abs(el - pos[1]) > threshold_deg:
                reply, _ = conn.ask(f"P {az % 360.0:.6f} {el:.6f}\n")
                run.set_replies.append(reply)
            time.sleep(max(poll_s - (time.monotonic() - start), 0.0))
    finally:
        conn.close()
    return run


CLIENTS = {"gpredict": gpredict, "satnogs": satnogs}


def preposition(api: str, sky_at_start: tuple[float, float], timeout_s: float = 90.0) -> None:
    """Point the pedestal where the replay starts (a REST goto, then wait until it holds)."""
    az, el = sky_at_start
    with httpx.Client(base_url=api, timeout=10.0) as http:
        http.post("/stop")
        reply = http.post("/goto", json={"pitch_deg": el, "azimuth_deg": _wrap(az)})
        if reply.status_code != 202:
            raise RuntimeError(f"pre-positioning refused: {reply.text}")
        deadline = time.monotonic() + timeout_s
        while True:
            state = http.get("/state").json()
            if (state["mode"] == "hold" and abs(state["pitch_deg"] - el) < 0.2
                    and abs(_wrap(state["azimuth_deg"] - az)) < 0.2):
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"the pedestal did not reach {sky_at_start} in {timeout_s} s")
            time.sleep(0.1)


def crossing_unix_s(sky: Sky, start_unix_s: float, end_unix_s: float, bearing_deg: float
                    ) -> float:
    """The first instant the satellite's azimuth crosses ``bearing_deg`` (to 0.1 s)."""
    t = np.arange(start_unix_s, end_unix_s, 0.1)
    az = np.unwrap([sky(x)[0] for x in t], period=360.0)
    turns = np.floor((az - bearing_deg) / 360.0)
    hits = np.flatnonzero(np.diff(turns) != 0)
    if hits.size == 0:
        raise ValueError(f"the satellite does not cross {bearing_deg} deg in that interval")
    return float(t[hits[0]])


def wrap_deg(deg: float) -> float:
    """Into [-180, 180)."""
    return _wrap(deg)
