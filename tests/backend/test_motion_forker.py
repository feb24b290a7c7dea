"""Motion processes forked from the zygote (backend/motion/forker.py, zygote.py): real
consoles, real processes, real signals."""

from __future__ import annotations

import os
import signal
import socket

import pytest

from backend.motion.forker import FORKER, ForkerUnavailable
from tests.backend.conftest import wait_for


def _parent(pid: int) -> int:
    with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
        return int(stat.read().rsplit(")", 1)[1].split()[1])


def _name(pid: int) -> str:
    with open(f"/proc/{pid}/comm", encoding="ascii") as comm:
        return comm.read().strip()


def _motion(http) -> dict:
    return wait_for(lambda: (m := http.get("/health").json()["motion"])["running"] and m)


def test_two_consoles_fork_their_motion_processes_from_one_zygote(console_factory):
    first, second = console_factory(), console_factory()
    with first.client() as a, second.client() as b:
        pids = _motion(a)["pid"], _motion(b)["pid"]
        zygotes = {_parent(pid) for pid in pids}
        assert len(zygotes) == 1 and os.getpid() not in zygotes
        zygote = zygotes.pop()
        assert _parent(zygote) == os.getpid()
        assert _name(zygote) == "pedestal-zygote"
        assert [_name(pid) for pid in pids] == ["pedestal-motion"] * 2
        # each is a motion process like any other: it moves, and a kill is reported as one
        assert a.post("/goto", json={"pitch_deg": 40, "azimuth_deg": 3}).status_code == 202
        wait_for(lambda: abs(a.get("/state").json()["azimuth_deg"] - 3.0) < 0.5)
        os.kill(pids[0], signal.SIGKILL)
        motion = wait_for(lambda: (m := a.get("/health").json()["motion"])["restarts"] == 1
                          and m["running"] and m)
        assert motion["last_exit"] == "killed by SIGKILL" and motion["pid"] != pids[0]
        assert _parent(motion["pid"]) == zygote
        assert b.get("/state").json()["mode"] == "idle"  # the other console's is untouched


def test_a_zygote_killed_with_its_motion_process_is_replaced_and_the_motion_restarts(
    console_factory,
):
    console = console_factory()
    with console.client() as http:
        pid = _motion(http)["pid"]
        zygote = _parent(pid)
        os.kill(zygote, signal.SIGKILL)  # first: nobody is left to report the child's end
        os.kill(pid, signal.SIGKILL)
        motion = wait_for(lambda: (m := http.get("/health").json()["motion"])["restarts"] == 1
                          and m["running"] and m)
        assert motion["last_exit"] == "exit status unknown: its zygote died too"
        assert _parent(motion["pid"]) not in (zygote, os.getpid())
        assert _name(_parent(motion["pid"])) == "pedestal-zygote"
        state = wait_for(lambda: (s := http.get("/state").json())["loop"]["ticks"] > 10 and s)
        assert state["mode"] == "idle"  # motors off, the death listed until the reset
        assert any("exit status unknown" in f for f in state["faults"])
        assert http.post("/reset").status_code == 202
        assert http.post("/goto", json={"pitch_deg": 40, "azimuth_deg": -2}).status_code == 202
        wait_for(lambda: abs(http.get("/state").json()["azimuth_deg"] + 2.0) < 0.5)


def test_a_malformed_request_is_refused_and_the_zygote_forks_on():
    a, b = socket.socketpair()
    try:
        with pytest.raises(ForkerUnavailable, match="refused"):
            FORKER.fork(a.fileno(), b.fileno(), priority=-1)  # not a priority
    finally:
        a.close()
        b.close()
    assert FORKER.zygote_pid is not None and _name(FORKER.zygote_pid) == "pedestal-zygote"


def test_without_the_zygote_the_motion_process_is_started_on_its_own(console_factory):
    """What a console does when the zygote cannot be used (``MotionClient.fork`` False):
    ``python -m backend.motion``, the service's own child, supervised the same way."""
    console = console_factory()
    client = console.app.state.console.control_loop
    with console.client() as http:
        pid = _motion(http)["pid"]
        client.fork = False
        os.kill(pid, signal.SIGKILL)
        motion = wait_for(lambda: (m := http.get("/health").json()["motion"])["restarts"] == 1
                          and m["running"] and m)
        assert motion["last_exit"] == "killed by SIGKILL"
        assert _parent(motion["pid"]) == os.getpid()
        with open(f"/proc/{motion['pid']}/cmdline", "rb") as cmdline:
            assert b"backend.motion\0" in cmdline.read()
        assert http.post("/reset").status_code == 202
        assert http.post("/goto", json={"pitch_deg": 40, "azimuth_deg": 2}).status_code == 202
        wait_for(lambda: abs(http.get("/state").json()["azimuth_deg"] - 2.0) < 0.5)


def test_a_killed_zygote_leaves_the_running_motion_process_alone(console_factory):
    console = console_factory()
    with console.client() as http:
        pid = _motion(http)["pid"]
        os.kill(_parent(pid), signal.SIGKILL)
        assert http.post("/goto", json={"pitch_deg": 40, "azimuth_deg": 4}).status_code == 202
        wait_for(lambda: abs(http.get("/state").json()["azimuth_deg"] - 4.0) < 0.5)
        motion = http.get("/health").json()["motion"]
        assert motion["pid"] == pid and motion["running"] and motion["restarts"] == 0
        assert http.get("/state").json()["faults"] == []
