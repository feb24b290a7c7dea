"""Gpredict-like and SatNOGS-like clients (tests/backend/hamlib_clients.py: real sockets, their
documented timing and thresholds) replaying 20 s of an ISS pass against a real console's
rotctld: one pass crossing due north, one due south, under the default -180..180 envelope and
an overlapping -270..270 one. The replay's satellite time is the client's own clock, set to
the pass, so the run is the same whatever the day.

What the client sees is asserted: every P answered RPRT 0 and every reply in one recv,
positions in -180..180 and 0..90, and an error to the satellite within the client's own
tolerance plus what the pedestal needs to follow a step (the pedestal slews at 10 deg/s;
3 deg of margin). Only the south crossing under -180..180 forces an unwind: it is the one
event logged, the pedestal turns the long way at the rate limit, and once it has ended the
client is back within that bound (the replay goes on until then: on a loaded machine the
loop runs late and the unwind takes longer)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend.clock import ClockFrom
from pedestal_core.orbits import Observer, Satellite, parse_tle, predict_passes
from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.backend.hamlib_clients import (
    CLIENTS,
    crossing_unix_s,
    preposition,
    satellite_sky,
    wrap_deg,
)

TLE = (Path(__file__).resolve().parent.parent / "data" / "iss.tle").read_text()
PASSES = {
    # ISS pass 1 after the epoch from London: 41 deg, crosses due south at 38 deg, -0.74 deg/s
    "south": (Observer(51.5074, -0.1278, 35.0), 1, 180.0),
    # ISS pass 1 from 42.45 N, 0.14 W: 39 deg, crosses due north at 36 deg, +0.68 deg/s
    "north": (Observer(42.45, -0.14, 0.0), 1, 0.0),
}
BEFORE_S, AFTER_S = 5.0, 15.0
"""The replay: from 5 s before the crossing to 15 s after it (the eight replays are real time:
35 s each made this file alone 7 minutes of the suite; the benchmark,
benchmarks/bench_rotctld_clients.py, replays the longer window)."""
MARGIN_DEG = 3.0
TOLERANCE_DEG = {"gpredict": 5.0, "satnogs": 4.0}
ENVELOPES = {"-180..180": None, "-270..270": {"azimuth_min_deg": -270.0,
                                              "azimuth_max_deg": 270.0}}


def open_pedestal(
    envelope: str, crossing: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[str, RunningConsole, int]]:
    """A console under ``envelope`` (a key of ENVELOPES) and its rotctld port, its simulated
    pedestal resting where the replay of ``crossing`` starts (no approach to wait for)."""
    limits = ENVELOPES[envelope]
    sat, t_cross = _window(crossing)
    el, az = (round(v, 3) for v in reversed(satellite_sky(sat)(t_cross - BEFORE_S)))
    with run_console(tmp_path_factory.mktemp("clients"), viser=False,
                     sim_start_pitch_deg=el, sim_start_azimuth_deg=wrap_deg(az),
                     **({} if limits is None else {"limits": limits})) as running:
        with running.client() as http:
            port = int(http.get("/rotctld").json()["port"])
        yield envelope, running, port


def replay_tests(envelope: str, crossing_name: str, clients: tuple[str, ...] = tuple(CLIENTS)
                 ) -> tuple[Any, Any, Any]:
    """The ``pedestal`` and ``crossing`` fixtures and the test of one file. Each (envelope,
    crossing) pair is a file of its own (this one: -180..180, south, the forced unwind, for
    Gpredict; test_rotctld_clients_satnogs.py the same for SatNOGS;
    test_rotctld_clients_{north,wide,wide_north}.py the others, both clients), so that the
    suite's workers replay them at the same time. Each client replays on a pedestal of its
    own, started where the replay starts: pre-positioning back after the first client's
    replay (a turn the long way after the forced unwind) took longer than the replay."""

    @pytest.fixture(scope="module")
    def pedestal(tmp_path_factory, client) -> Iterator[tuple[str, RunningConsole, int]]:
        yield from open_pedestal(envelope, crossing_name, tmp_path_factory)

    @pytest.fixture(scope="module")
    def crossing() -> str:
        return crossing_name

    @pytest.mark.parametrize("client", clients, scope="module")
    def test_a_client_follows_a_pass_across_north_and_south(pedestal, crossing, client,
                                                            caplog) -> None:
        follow_a_pass(pedestal, crossing, client, caplog)

    return pedestal, crossing, test_a_client_follows_a_pass_across_north_and_south


def _window(name: str) -> tuple[Satellite, float]:
    observer, index, bearing = PASSES[name]
    sat = Satellite(parse_tle(TLE), observer)
    p = predict_passes(sat, sat.epoch_unix_s, 86400.0)[index]
    return sat, crossing_unix_s(satellite_sky(sat), p.aos_unix_s, p.los_unix_s, bearing)


def follow_a_pass(pedestal: tuple[str, RunningConsole, int], crossing: str, client: str,
                  caplog: pytest.LogCaptureFixture) -> None:
    envelope, console, port = pedestal
    sat, t_cross = _window(crossing)
    sky = satellite_sky(sat)
    start = t_cross - BEFORE_S

    preposition(console.api, sky(start))
    caplog.set_level(logging.INFO, logger="backend.sky.rotctld")
    before = len(caplog.records)  # pre-positioning may have unwound too
    clock = ClockFrom(start)
    run = CLIENTS[client](port, sky, clock, BEFORE_S + AFTER_S)

    assert run.set_replies and all(r == b"RPRT 0\n" for r in run.set_replies)
    assert all(n == 1 for n in run.recvs_per_reply)  # Gpredict reads a reply with one recv
    assert all(-180.0 <= az <= 180.0 and 0.0 <= el <= 90.0 for az, el in run.reported)
    unwinds = [r for r in caplog.records[before:]
               if getattr(r, "pedestal_event", {}).get("event") == "unwind"]
    err = run.errors_deg()
    bound = TOLERANCE_DEG[client] + MARGIN_DEG
    forced = crossing == "south" and envelope == "-180..180"
    print(f"{client} {crossing} {envelope}: {run.summary()}")
    if forced:
        assert len(unwinds) == 1  # the client's next steps continue it, no second unwind
        assert unwinds[0].pedestal_event["expected_duration_s"] < 25.0  # rate limit, not 10
        # on a loaded machine the unwind may outlast the window: replay on until it has ended
        with console.client() as http:
            wait_for(lambda: http.get("/state").json()["unwind"] is None, timeout_s=120)
        # (nobody commanded while the test waited: the client's first step catches up)
        after = CLIENTS[client](port, sky, clock, 15.0)
        assert all(r == b"RPRT 0\n" for r in after.set_replies)
        settled = [e for t, e in zip(after.t_unix_s, after.errors_deg(), strict=True)
                   if t > after.t_unix_s[0] + 8.0]
        assert settled and max(settled) <= bound
    else:
        assert unwinds == []
        assert float(err.max()) <= bound


pedestal, crossing, test_a_client_follows_a_pass_across_north_and_south = replay_tests(
    "-180..180", "south", ("gpredict",))
