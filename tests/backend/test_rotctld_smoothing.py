"""The rotctld server's smoothing mode (backend/sky/rotctld.py, off by default) and the seam rule
(backend/sky/pointing.py): properties of the pure parts, then a real console with
``rotctld_smoothing`` on, driven over a socket."""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.sky.pointing import SEAM_TOLERANCE_DEG, envelope_azimuth_deg, wrap_azimuth_deg
from backend.sky.rotctld import (
    SMOOTH_AHEAD_MAX_DEG,
    PCommand,
    estimated_rate_deg_s,
    smoothed_reference,
)
from pedestal_core.geometry import Envelope
from tests.backend.conftest import wait_for

# --- smoothing mode: the reference between two P (backend/sky/rotctld.py) -------------------

_angle = st.floats(-400.0, 400.0, allow_nan=False)
_rate = st.floats(-30.0, 30.0, allow_nan=False)


@given(_angle, _angle, _rate, _rate, st.floats(0.0, 1e4, allow_nan=False))
def test_smoothing_never_goes_beyond_the_last_command_by_more_than_the_bound(
        pitch, azimuth, pitch_rate, azimuth_rate, ahead_s) -> None:
    last = PCommand(100.0, pitch, azimuth)
    (p, a), held = smoothed_reference(last, (pitch_rate, azimuth_rate), 100.0 + ahead_s)
    assert abs(p - pitch) <= SMOOTH_AHEAD_MAX_DEG + 1e-9
    assert abs(a - azimuth) <= SMOOTH_AHEAD_MAX_DEG + 1e-9
    # until the bound holds it, the reference is the last command moved on at the rate
    if not held[1]:
        assert a == pytest.approx(azimuth + azimuth_rate * ahead_s, abs=1e-9)


@given(_angle, _angle, st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(0.05, 15.0))
def test_the_rate_comes_from_two_successive_commands(p0, a0, dp, da, dt) -> None:
    rate = estimated_rate_deg_s(PCommand(0.0, p0, a0), PCommand(dt, p0 + dp, a0 + da))
    assert rate == pytest.approx((dp / dt, da / dt), rel=1e-6, abs=1e-9)


def test_no_rate_from_a_first_command_or_one_far_away_in_time_or_angle() -> None:
    last = PCommand(20.0, 40.0, 10.0)
    assert estimated_rate_deg_s(None, last) == (0.0, 0.0)
    assert estimated_rate_deg_s(PCommand(0.0, 40.0, 0.0), last) == (0.0, 0.0)  # 20 s apart
    assert estimated_rate_deg_s(PCommand(19.0, 40.0, 100.0), last) == (0.0, 0.0)  # 90 deg



_envelopes = st.sampled_from([Envelope(), Envelope(azimuth_min_deg=-270.0, azimuth_max_deg=270.0),
                              Envelope(azimuth_min_deg=-90.0, azimuth_max_deg=300.0)])


@given(st.floats(-720.0, 720.0), st.floats(-180.0, 180.0), _envelopes)
def test_the_seam_rule_points_the_same_way_and_takes_the_short_way_when_it_can(
        azimuth, near, envelope) -> None:
    near = min(max(near, envelope.azimuth_min_deg), envelope.azimuth_max_deg)
    chosen = envelope_azimuth_deg(azimuth, envelope, near)
    low, high = envelope.azimuth_min_deg, envelope.azimuth_max_deg
    assert low <= chosen <= high
    # the same direction, or the envelope's edge at most SEAM_TOLERANCE_DEG short of it
    assert abs(wrap_azimuth_deg(chosen - azimuth)) <= SEAM_TOLERANCE_DEG + 1e-9
    short = near + wrap_azimuth_deg(azimuth - near)
    if low <= short <= high:
        assert chosen == pytest.approx(short, abs=1e-9)
    if abs(chosen - near) > 180.0 + 1e-9:  # the long way only when the short one is shut
        assert not low - SEAM_TOLERANCE_DEG <= short <= high + SEAM_TOLERANCE_DEG


def _jogging_again(state: Callable[[], dict[str, Any]]) -> None:
    """The smoothing is still following the client: jogging, or back to it within a few
    smoothing periods after a refresh came later than the jog's dead-man (which holds the
    pedestal; seen in a quiet run of the whole suite on 2 cores and on loaded machines)."""
    wait_for(lambda: state()["mode"] == "jog", timeout_s=5)


def test_smoothing_moves_on_between_commands_within_its_bound_and_stops_on_s(
        console_factory) -> None:
    console = console_factory(rotctld_smoothing=True, viser=False)
    with console.client() as http:
        port = int(http.get("/rotctld").json()["port"])
        state = lambda: http.get("/state").json()  # noqa: E731
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            def ask(line: bytes) -> bytes:
                sock.sendall(line)
                return sock.recv(100)

            assert ask(b"P 10.00 30.00\n") == b"RPRT 0\n"
            wait_for(lambda: abs(state()["azimuth_deg"] - 10.0) < 0.1, timeout_s=30)
            assert ask(b"P 11.00 30.25\n") == b"RPRT 0\n"
            time.sleep(1.0)  # the next step about a second later: the rate comes from both
            assert ask(b"P 12.00 30.50\n") == b"RPRT 0\n"  # the target moves on, + and up
            assert ask(b"P 12.00 30.50\n") == b"RPRT 0\n"  # repeated: nothing changes
            # the pedestal goes on past the last command instead of stopping at it ...
            wait_for(lambda: state()["azimuth_deg"] > 13.0, timeout_s=60)
            # ... and holds at the bound beyond it (the reference, and the pose, never further)
            # (plus what a refresh late by up to the 0.5 s dead-man adds at <= 1 deg/s: the
            # rate came from two steps of 1 deg at least 1 s apart)
            late = 0.5 * 1.0 + 0.05
            bound = 12.0 + SMOOTH_AHEAD_MAX_DEG
            wait_for(lambda: state()["target"]["azimuth_deg"] > bound - 0.05, timeout_s=90)
            for _ in range(10):
                s = state()
                if s["mode"] != "jog":
                    assert s["mode"] == "hold"
                    _jogging_again(state)
                assert s["target"]["azimuth_deg"] <= bound + late
                assert s["target"]["pitch_deg"] <= 30.5 + SMOOTH_AHEAD_MAX_DEG + late
                time.sleep(0.1)
            assert ask(b"S\n") == b"RPRT 0\n"
            wait_for(lambda: state()["mode"] == "hold", timeout_s=30)


def test_smoothing_goes_on_after_its_jogs_dead_man_lapsed_while_the_service_was_held_up(
        console_factory, caplog) -> None:
    """The service's event loop held up for 0.8 s (longer than the 0.5 s dead-man): the motion
    process turns the unrefreshed jog into a hold, and as nobody else commanded anything, the
    smoothing takes up the client's command again instead of stopping short of it."""
    console = console_factory(rotctld_smoothing=True, viser=False)
    motion = console.app.state.console.control_loop
    stalled = threading.Event()

    def stall_once(sample) -> None:  # runs on the service's event loop
        if not stalled.is_set():
            stalled.set()
            time.sleep(0.8)

    with console.client() as http:
        port = int(http.get("/rotctld").json()["port"])
        state = lambda: http.get("/state").json()  # noqa: E731
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(b"P 20.00 30.00\n")
            assert sock.recv(100) == b"RPRT 0\n"
            wait_for(lambda: state()["mode"] == "jog", timeout_s=30)
            with caplog.at_level(logging.WARNING, logger="backend.sky.rotctld"):
                remove = motion.add_tick_listener(stall_once)
                wait_for(stalled.is_set, timeout_s=30)
                remove()
                wait_for(lambda: abs(state()["azimuth_deg"] - 20.0) < 0.1, timeout_s=60)
            _jogging_again(state)
            assert "dead-man lapsed" in caplog.text
            sock.sendall(b"S\n")
            assert sock.recv(100) == b"RPRT 0\n"
