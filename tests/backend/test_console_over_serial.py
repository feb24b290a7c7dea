"""The whole console (`pedestal serve --board serial`) against the board emulator over a real
pty: goto and trajectories behave as on the simulated board, corrupted and dropped frames are
survived and counted, a killed board faults the loop and reconnects without moving until the
operator resets, and a killed console leaves the board's watchdog to stop the motors.

Tolerance against the simulated board: the serial path adds feedback delay (the pipelined
host returns the reply to the previous cycle's request: one 5 ms period plus about 4 ms of
round trip at 115200 baud, under 10 ms) and re-quantises positions to the board's integer
counts (half a count, 0.002 deg). At the goto rate of 10 deg/s, 10 ms of extra delay is up to
0.1 deg more tracking error during the move: the mean error of the serial run may exceed the
simulated one's by ``MEAN_TOLERANCE_DEG = 0.1``. On a loaded machine a reply can be cycles
late (the link's ``max_age_cycles``); a sample may then lag by that many periods more, so the
peak error may exceed the simulated peak by 10 deg/s x (max_age_cycles + 2) x 5 ms plus
``PEAK_MARGIN_DEG = 0.05`` (how much the simulated run's own peak varies between runs). Once
settled, both hold the goal within ``SETTLE_TOLERANCE_DEG = 0.2`` as in
tests/backend/test_service_motion.py. The two consoles run one after the other, each alone in
the test process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import connect

from backend.boards.protocol import Feedback, Query, StatusBit
from backend.motion.process import REST_SPEED_DEG_S
from tests.backend.conftest import RunningConsole, process_alive, run_console, wait_for
from tests.backend.serial_fixtures import REPO, Client, Emulator

SETTLE_TOLERANCE_DEG = 0.2
MEAN_TOLERANCE_DEG = 0.1
PEAK_MARGIN_DEG = 0.05
GOTO_RATE_DEG_S = 10.0  # settings.goto_rate_deg_s, the default rate of a goto
GOAL = {"pitch_deg": 52.0, "azimuth_deg": 8.0}


@pytest.fixture
def board_link(tmp_path: Path):
    link = tmp_path / "board"
    emu = Emulator(link=link)
    yield link, emu
    emu.terminate()


def _state(http: httpx.Client) -> dict:
    return http.get("/state").json()


def _goto_run(console: RunningConsole) -> tuple[list[float], dict]:
    """Goto GOAL, sample the state stream until hold and settled; (|errors| while the goto
    moves, final state)."""
    errors: list[float] = []
    with console.client() as http, connect(console.ws_url + "?rate_hz=50") as ws:
        assert http.post("/goto", json=GOAL).status_code == 202
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            s = json.loads(ws.recv(timeout=10))
            if s.get("type") != "state":
                continue
            if s["mode"] == "idle" and not errors:
                continue  # a frame from before the goto reached the loop
            assert s["mode"] in ("goto", "hold"), s["faults"]
            if s["mode"] == "goto" and s["error"] and s["error"]["pitch_deg"] is not None:
                errors.append(max(abs(s["error"]["pitch_deg"]), abs(s["error"]["azimuth_deg"])))
            if (
                s["mode"] == "hold"
                and abs(s["pitch_deg"] - GOAL["pitch_deg"]) < SETTLE_TOLERANCE_DEG
                and abs(s["azimuth_deg"] - GOAL["azimuth_deg"]) < SETTLE_TOLERANCE_DEG
            ):
                return errors, s
    pytest.fail("goto did not settle within 30 s")


def test_goto_settles_over_serial_as_on_the_simulated_board(board_link, tmp_path):
    link, _ = board_link
    with run_console(tmp_path / "serial", board="serial", serial_port=str(link)) as console:
        serial_errors, serial_final = _goto_run(console)
    with run_console(tmp_path / "sim", board="sim") as console:
        sim_errors, sim_final = _goto_run(console)
    assert serial_final["link"]["board"] == "serial" and sim_final["link"]["board"] == "sim"
    assert serial_final["faults"] == [] and serial_final["link"]["connected"]
    assert serial_errors and sim_errors
    serial_mean = sum(serial_errors) / len(serial_errors)
    sim_mean = sum(sim_errors) / len(sim_errors)
    assert serial_mean <= sim_mean + MEAN_TOLERANCE_DEG, (serial_mean, sim_mean)
    age = serial_final["link"]["details"]["max_age_cycles"]
    lag_deg = GOTO_RATE_DEG_S * (age + 2) / serial_final["loop"]["rate_hz"]
    assert max(serial_errors) <= max(sim_errors) + lag_deg + PEAK_MARGIN_DEG, age
    for axis in ("pitch_deg", "azimuth_deg"):
        assert abs(serial_final[axis] - sim_final[axis]) < SETTLE_TOLERANCE_DEG


def test_a_trajectory_runs_to_completion_over_serial(board_link, console_factory):
    link, _ = board_link
    console = console_factory(board="serial", serial_port=str(link))
    waypoints = {"kind": "waypoints", "points": [[0, 45, 0], [1.5, 50, 4], [3, 47, 8]]}
    with console.client() as http:
        tid = http.post("/trajectories", json=waypoints).json()["id"]
        assert http.post(f"/trajectories/{tid}/start").status_code == 202
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "completed")
        state = _state(http)
        assert state["mode"] == "hold" and state["faults"] == []
        assert abs(state["pitch_deg"] - 47.0) < 0.3 and abs(state["azimuth_deg"] - 8.0) < 0.3
        link_state = state["link"]
        # one request and one reply per tick (a reply may still be on the wire)
        assert link_state["connected"] and link_state["rtt_ms"] > 0.0
        assert link_state["frames"] >= 0.9 * state["loop"]["ticks"]


def test_corrupted_and_dropped_frames_are_survived_and_counted(tmp_path, console_factory):
    link = tmp_path / "board"
    emu = Emulator("--drop", "0.02", "--corrupt", "0.02", "--seed", "11", link=link)
    try:
        console = console_factory(board="serial", serial_port=str(link))
        _, final = _goto_run(console)
        assert final["faults"] == []
        assert final["link"]["errors"] > 0 and final["link"]["connected"]
    finally:
        emu.terminate()


def test_a_board_killed_mid_move_faults_reconnects_and_stays_still_until_reset(
    board_link, console_factory
):
    link, first = board_link
    console = console_factory(board="serial", serial_port=str(link))
    with console.client() as http:
        http.post("/goto", json={"pitch_deg": 70.0, "azimuth_deg": 0.0, "max_rate_deg_s": 3.0})
        moving = wait_for(lambda: (s := _state(http))["pitch_deg"] > 46.0 and s)
        first.kill()
        faulted = wait_for(lambda: (s := _state(http))["mode"] == "fault" and s)
        assert any("board link lost" in f for f in faulted["faults"])
        assert faulted["motors"]["speed1_ref_deg_s"] == 0.0
        assert not faulted["link"]["connected"]
        # the board comes back (power-cycled, zeroed where the sliders stand)
        pitch = moving["pitch_deg"]
        second = Emulator("--start-pitch", f"{pitch:.3f}", link=link)
        try:
            back = wait_for(lambda: (s := _state(http))["link"]["connected"] and s)
            assert back["mode"] == "fault"
            refused = http.post("/goto", json={"pitch_deg": 50.0, "azimuth_deg": 0.0})
            assert refused.status_code == 409
            time.sleep(0.5)  # half a second of a connected link in fault: nothing moves
            still = _state(http)
            assert abs(still["pitch_deg"] - back["pitch_deg"]) < 0.01
            assert still["motors"]["voltage1_v"] == 0.0 and still["motors"]["voltage2_v"] == 0.0
            assert http.post("/reset").json()["mode"] == "idle"
            assert http.post("/goto", json={"pitch_deg": pitch + 3.0, "azimuth_deg": 0.0}
                             ).status_code == 202  # fmt: skip
            wait_for(
                lambda: (s := _state(http))["mode"] == "hold"
                and abs(s["pitch_deg"] - (pitch + 3.0)) < SETTLE_TOLERANCE_DEG
            )
        finally:
            second.terminate()


def test_the_boards_estop_switch_cuts_a_move_and_blocks_motion_until_it_is_closed(
    board_link, console_factory
):
    """The hardware switch of hardware.md's first moves: opened during a move the firmware
    cuts both motors in its next period and latches ESTOP; the console faults. While it stays
    open a new motion faults again at once (the board refuses CLEAR), nothing moves; closed,
    reset and a goto move again."""
    link, emu = board_link
    console = console_factory(board="serial", serial_port=str(link))
    with console.client() as http:
        http.post("/goto", json={"pitch_deg": 70.0, "azimuth_deg": 0.0, "max_rate_deg_s": 3.0})
        wait_for(lambda: abs(_state(http)["motors"]["voltage1_v"]) > 0.1)
        emu.proc.send_signal(signal.SIGUSR1)  # the switch opens
        faulted = wait_for(lambda: (s := _state(http))["mode"] == "fault" and s)
        assert any("ESTOP" in f.upper() for f in faulted["faults"]), faulted["faults"]
        stopped = wait_for(lambda: (s := _state(http))["motors"]["voltage1_v"] == 0.0 and s)
        assert stopped["motors"]["voltage2_v"] == 0.0
        assert http.post("/reset").json()["mode"] == "idle"
        http.post("/goto", json={"pitch_deg": 50.0, "azimuth_deg": 0.0})
        again = wait_for(lambda: (s := _state(http))["mode"] == "fault" and s)
        assert any("CLEAR" in f for f in again["faults"]), again["faults"]
        assert abs(_state(http)["pitch_deg"] - again["pitch_deg"]) < 0.05
        emu.proc.send_signal(signal.SIGUSR2)  # closed again
        assert http.post("/reset").json()["mode"] == "idle"
        start = _state(http)["pitch_deg"]
        assert http.post("/goto", json={"pitch_deg": start - 2.0, "azimuth_deg": 0.0}
                         ).status_code == 202  # fmt: skip
        wait_for(
            lambda: (s := _state(http))["mode"] == "hold"
            and abs(s["pitch_deg"] - (start - 2.0)) < SETTLE_TOLERANCE_DEG
        )
    log = emu.terminate()
    assert "estop switch open (signal)" in log and "ESTOP latched" in log


def _serve_over_serial(tmp_path: Path, link: Path) -> tuple[subprocess.Popen[str], str]:
    """``pedestal serve`` on the serial board as its own process; (process, API URL)."""
    console = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "serve", "--board", "serial", "--serial-port",
         str(link), "--port", "0", "--data-dir", str(tmp_path / "data"), *_quiet_flags()],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    line = ""
    while "pedestal console on " not in line:
        line = console.stdout.readline()
        assert line, "the console exited before it served"
    return console, line.split("pedestal console on ", 1)[1].split()[0] + "/api/v1"


def _at_rest(fb: Feedback) -> bool:
    return abs(fb.speed1_deg_s) < REST_SPEED_DEG_S and abs(fb.speed2_deg_s) < REST_SPEED_DEG_S


def _board_now(link: Path) -> Feedback:
    client = Client(str(link))
    try:
        fb = client.request(Query())  # QUERY reads without feeding the watchdog
    finally:
        client.close()
    assert isinstance(fb, Feedback)
    return fb


def test_a_killed_service_leaves_the_motion_process_to_stop_and_switch_off_the_motors(
    tmp_path: Path,
):
    link = tmp_path / "board"
    emu = Emulator(link=link)
    console, api = _serve_over_serial(tmp_path, link)
    try:
        with httpx.Client(base_url=api, timeout=10.0) as http:
            motion_pid = http.get("/health").json()["motion"]["pid"]
            http.post("/goto", json={"pitch_deg": 80.0, "azimuth_deg": 0.0, "max_rate_deg_s": 3})
            wait_for(lambda: abs(_state(http)["motors"]["voltage1_v"]) > 0.1)
        os.kill(console.pid, signal.SIGKILL)
        console.wait(10)
        # the orphaned motion process decelerates, switches the motors off, then exits
        wait_for(lambda: not process_alive(motion_pid))
        fb = _board_now(link)
        assert not fb.status & StatusBit.ENABLED
        assert fb.voltage1_v == 0.0 and fb.voltage2_v == 0.0
        # at rest soon after: the stop waits a bounded time for the sliders (SETTLE_S), so on
        # a loaded machine they may still coast a count or two per speed window at motors off
        wait_for(lambda: _at_rest(_board_now(link)))
    finally:
        if console.poll() is None:
            console.kill()
            console.wait(10)
        log = emu.terminate()
    # the host stopped them before its link went quiet: the board's watchdog never had to
    assert "watchdog: no SPEED/ENABLE" not in log


def test_a_killed_motion_process_leaves_the_boards_watchdog_to_stop_the_motors(tmp_path: Path):
    link = tmp_path / "board"
    emu = Emulator(link=link)
    console, api = _serve_over_serial(tmp_path, link)
    try:
        with httpx.Client(base_url=api, timeout=10.0) as http:
            motion_pid = http.get("/health").json()["motion"]["pid"]
            http.post("/goto", json={"pitch_deg": 80.0, "azimuth_deg": 0.0, "max_rate_deg_s": 3})
            wait_for(lambda: abs(_state(http)["motors"]["voltage1_v"]) > 0.1)
            os.kill(motion_pid, signal.SIGKILL)
            wait_for(lambda: "killed by SIGKILL" in " ".join(http.get("/health").json()[
                "problems"]))  # fmt: skip
            # a new motion process (after at least RESTART_DELAY_S, past the 200 ms watchdog)
            # reopens the port: idle, motors off
            health = wait_for(lambda: (h := http.get("/health").json())["motion"]["restarts"]
                              == 1 and h["control_loop_running"] and h)  # fmt: skip
            assert health["motion"]["pid"] != motion_pid
            wait_for(lambda: _state(http)["link"]["connected"])
            # the first reads may come before the new process's first tick: the dead one's
            # last readings are unknown then (shown 0), never its last volts
            for _ in range(10):
                state = _state(http)
                assert state["mode"] == "idle"
                assert state["motors"]["voltage1_v"] == 0.0
                assert state["motors"]["voltage2_v"] == 0.0
    finally:
        if console.poll() is None:
            console.kill()
            console.wait(10)
        log = emu.terminate()
    assert "watchdog: no SPEED/ENABLE for 200 ms; motors stopped" in log


def _quiet_flags() -> list[str]:
    """Switch off the console's other listeners where `pedestal serve` has the flags."""
    from backend.cli.serve_cmd import FLAGS

    return [flag for flag in ("--no-viser", "--no-rotctld") if flag in FLAGS.values()]
