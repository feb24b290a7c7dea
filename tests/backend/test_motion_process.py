"""The motion process and the service survive each other (backend/motion/): real processes,
real signals, outcomes counted by the loop's own ticks and log events, never by a stopwatch.

- ``kill -9`` of the motion process: the service reports the fault at once, starts a new one,
  which comes back in idle with the motors off, the pedestal where it stood;
- ``kill -9`` of the service (``pedestal serve`` in its own process): the orphaned motion
  process stops the motion within its bound, switches the motors off and exits;
- a service that stops answering (``SIGSTOP``): the motion process stops the motion and
  latches a fault the service reports once it runs again;
- the estop beats any queue of commands on the channel.
"""

from __future__ import annotations

import asyncio
import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Awaitable, Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import httpx
import pytest

from backend.app import build_console
from backend.motion.channel import Channel, SharedBlock, socket_pair
from backend.motion.messages import Command, Hello, MotionConfig, Reply, Tick
from backend.motion.process import MotionProcess
from backend.server import new_event_loop
from backend.services.limits import motion_limits
from backend.settings import load_settings
from pedestal_core.control import PRESETS, DualLoopController
from pedestal_core.geometry import TABLE_IV
from tests.backend.conftest import RunningConsole, process_alive, wait_for

T = TypeVar("T")

REPO = Path(__file__).resolve().parents[2]


def _health(c: RunningConsole) -> dict[str, Any]:
    with c.client() as http:
        return http.get("/health").json()


def test_kill_9_of_the_motion_process_is_a_fault_at_once_then_a_restart_in_idle(console):
    with console.client() as http:
        motion_pid = _health(console)["motion"]["pid"]
        assert http.post("/goto", json={"pitch_deg": 70, "azimuth_deg": 20,
                                        "max_rate_deg_s": 5}).status_code == 202
        before = wait_for(lambda: (s := http.get("/state").json())["pitch_deg"] > 48.0 and s)
        os.kill(motion_pid, signal.SIGKILL)
        # at once: the fault, from the pidfd, before any restart
        health = wait_for(lambda: (h := _health(console))["status"] == "degraded"
                          and "killed by SIGKILL" in " ".join(h["problems"]) and h)
        assert not health["control_loop_running"] or health["motion"]["pid"] != motion_pid
        # the new process: idle, motors off, the death listed until the operator's reset
        health = wait_for(lambda: (h := _health(console))["motion"]["restarts"] == 1
                          and h["control_loop_running"] and h)
        assert health["motion"]["pid"] != motion_pid and not process_alive(motion_pid)
        state = wait_for(lambda: (s := http.get("/state").json())["loop"]["ticks"] > 10 and s)
        assert state["mode"] == "idle"
        assert state["motors"]["voltage1_v"] == 0 and state["motors"]["voltage2_v"] == 0
        assert any("killed by SIGKILL" in f for f in state["faults"])
        # the simulated pedestal stands where the dead process left it, not at its start pose
        assert state["pitch_deg"] > before["pitch_deg"] - 0.01
        assert state["pitch_deg"] - before["pitch_deg"] < 5 * 0.5  # at most 0.5 s more at 5 deg/s
        assert http.post("/reset").status_code == 202
        assert http.get("/state").json()["faults"] == []
        assert _health(console)["status"] == "ok"
        assert http.post("/goto", json={"pitch_deg": 50, "azimuth_deg": 0}).status_code == 202


def _on_a_new_loop(main: Awaitable[T]) -> T:
    """Run ``main`` to its end on a new event loop of the console's kind (closed after)."""
    loop = new_event_loop()
    try:
        return loop.run_until_complete(main)
    finally:
        loop.close()


def _with_control_loop(body: Callable[[Any], Awaitable[T]]) -> T:
    """Run ``body(control_loop)`` on a started 100 Hz console's motion client, closed after."""
    control = build_console(load_settings({"rate_hz": 100}, env={})).control_loop

    async def main() -> T:
        await control.start()
        try:
            return await body(control)
        finally:
            await control.close()

    return _on_a_new_loop(main())


def test_the_estop_beats_a_queue_of_commands_on_the_channel():
    """2,000 jogs sent into the channel without waiting, then the estop: the tick that sends
    the estop to the board is at most 2 after the one running when it was written (the same
    one when the estop command, behind the jogs, still arrived before the next tick)."""

    async def body(control: Any) -> tuple[int, int, str]:
        await control.jog(1.0, 0.0)
        jogs = [asyncio.ensure_future(control.jog(1.0, 0.5)) for _ in range(2000)]
        await asyncio.sleep(0)  # the jogs are written to the channel
        written_at = control.ticks
        await control.estop()
        estop_tick = control._shared.get(SharedBlock.ESTOP_TICK)
        await asyncio.gather(*jogs, return_exceptions=True)
        return written_at, estop_tick, control.mode.value

    written_at, estop_tick, mode = _with_control_loop(body)
    assert mode == "estop"
    assert 0 <= estop_tick - written_at <= 2  # 0: the estop command came before the next tick


def test_a_reset_right_after_an_estop_stays_in_force():
    """The estop command, its reply and the operator's reset within one period: the shared
    counter the estop wrote is not applied again at the next tick (which undid the reset:
    idle -> estop)."""

    async def body(control: Any) -> list[str]:
        modes = []
        for _ in range(5):
            await control.estop()
            await control.reset()
            await asyncio.sleep(0.1)  # ten ticks
            modes.append(control.mode.value)
        return modes

    assert _with_control_loop(body) == ["idle"] * 5


def test_a_command_cancelled_as_its_reply_arrives_is_cancelled():
    """A caller that cancels a command (rotctld's smoothing task, when the next P comes) gets
    the cancellation even when the reply lands in the same turn of the event loop. On Python
    3.11 ``asyncio.wait_for`` swallowed it there and returned the reply: the cancelled task ran
    on, and the P that cancelled it waited for it without end (no reply to the client)."""

    async def body(control: Any) -> list[str]:
        outcomes = []
        for _ in range(5):
            task = asyncio.ensure_future(control.jog(1.0, 0.0))
            while not control._replies:  # the command is on the channel, its reply owed
                await asyncio.sleep(0)
            (reply,) = control._replies.values()
            reply.add_done_callback(lambda _reply, task=task: task.cancel())
            try:
                await task
                outcomes.append("returned")
            except asyncio.CancelledError:
                outcomes.append("cancelled")
        await control.stop()
        return outcomes

    assert _with_control_loop(body) == ["cancelled"] * 5


@contextmanager
def _service(*flags: str, env: dict[str, str] | None = None) -> Iterator[tuple[
        subprocess.Popen[str], str, queue.Queue[dict[str, Any]]]]:  # fmt: skip
    """``pedestal serve`` as its own process (JSON logs); yields (process, API URL, a queue
    of its log events and its motion process's, read by a thread)."""
    with tempfile.TemporaryDirectory() as data_dir:
        proc = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "serve", "--port", "0", "--no-viser",
             "--no-rotctld", "--data-dir", data_dir, "--log-json", *flags],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
            env={**os.environ, **(env or {})},
        )  # fmt: skip
        events: queue.Queue[dict[str, Any]] = queue.Queue()

        def read() -> None:
            assert proc.stderr is not None
            for line in proc.stderr:  # open until the service and the motion process are gone
                try:
                    events.put(json.loads(line))
                except ValueError:
                    events.put({"message": line})

        threading.Thread(target=read, daemon=True).start()
        try:
            assert proc.stdout is not None
            url = ""
            for line in proc.stdout:
                if "pedestal console on " in line:
                    url = line.split("pedestal console on ")[1].split()[0]
                    break
            assert url, "pedestal serve did not start"
            yield proc, url + "/api/v1", events
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)
                proc.terminate()
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _next_event(events: queue.Queue[dict[str, Any]], name: str, timeout_s: float = 30.0
                ) -> dict[str, Any]:  # fmt: skip
    """The next log event of this name (a bound against hanging, not a timing assertion)."""
    while True:
        try:
            item = events.get(timeout=timeout_s)
        except queue.Empty:
            pytest.fail(f"no {name!r} event within {timeout_s} s")
        if item.get("event") == name:
            return item


def test_kill_9_of_the_service_stops_the_motion_switches_the_motors_off_and_exits():
    with _service() as (proc, api, events):
        with httpx.Client(base_url=api, timeout=10) as http:
            health = http.get("/health").json()
            motion_pid = health["motion"]["pid"]
            assert http.post("/goto", json={"pitch_deg": 80, "azimuth_deg": 90,
                                            "max_rate_deg_s": 15}).status_code == 202
            wait_for(lambda: http.get("/state").json()["loop"]["ticks"] > 0 and
                     http.get("/state").json()["mode"] == "goto")
        proc.kill()
        proc.wait(10)
        stop = _next_event(events, "motion_stop")
        assert stop["reason"] == "service process gone" and stop["mode"] == "goto"
        off = _next_event(events, "motors_off")
        assert off["reason"] == "service process gone"
        # the bound the motion process states: a stop from the fastest attitude rate at the
        # acceleration limit, plus two periods; then the fault (motors off), then it exits
        limits = motion_limits(load_settings({}, env={}), TABLE_IV)
        assert off["after_s"] <= limits.max_rate_deg_s / limits.accel_deg_s2 + 2 / 200.0
        assert off["mode"] == "fault"
        assert _next_event(events, "motion_exit")["orphaned"] is True
        wait_for(lambda: not process_alive(motion_pid))


def test_a_service_that_stops_answering_gets_its_motion_stopped_and_a_fault_reported():
    with _service() as (proc, api, events):
        with httpx.Client(base_url=api, timeout=10) as http:
            assert http.post("/goto", json={"pitch_deg": 80, "azimuth_deg": -90,
                                            "max_rate_deg_s": 10}).status_code == 202
            wait_for(lambda: http.get("/state").json()["mode"] == "goto")
            proc.send_signal(signal.SIGSTOP)
            stop = _next_event(events, "motion_stop")
            assert stop["reason"].startswith("service silent for")
            off = _next_event(events, "motors_off")
            assert off["mode"] == "fault"
            proc.send_signal(signal.SIGCONT)
            state = wait_for(lambda: (s := http.get("/state").json())["mode"] == "fault" and s)
            assert any(f.startswith("service silent for") for f in state["faults"])
            assert http.get("/health").json()["control_loop_running"] is True
            assert http.post("/reset").status_code == 202
            assert http.get("/state").json()["mode"] == "idle"


def _motion_in_this_process() -> tuple[Channel, MotionProcess, SharedBlock]:
    """A motion process object on this event loop, at 100 Hz on the simulated board, with the
    service's end of a real channel (no heartbeat needed for 30 s)."""
    settings = load_settings({"rate_hz": 100, "motion_service_timeout_s": 30}, env={})
    limits = motion_limits(settings, TABLE_IV)
    config = MotionConfig(settings=settings, geometry=TABLE_IV,
                          controller=DualLoopController(PRESETS["table-iii"]),
                          max_slider_speed_deg_s=limits.max_slider_speed_deg_s,
                          max_rate_deg_s=limits.max_rate_deg_s, service_timeout_s=30.0)
    service_end, motion_end = socket_pair()
    shared = SharedBlock.create()
    return Channel(service_end), MotionProcess(config, Channel(motion_end), shared), shared


async def _read_until(service: Channel, done: Callable[[list[Any]], bool]) -> list[Any]:
    """What the service's end received, read every 5 ms, until ``done`` of it (once at least)."""
    seen: list[Any] = []
    while True:
        await asyncio.sleep(0.005)
        seen += service.receive(64)
        if done(seen):
            return seen


def _run_beside(process: MotionProcess, body: Callable[[], Awaitable[T]]) -> T:
    """``body()`` on the event loop that runs ``process`` (until its Hello), then stop it."""

    async def main() -> T:
        task = asyncio.create_task(process.run())
        try:
            return await body()
        finally:
            process.request_exit()
            await asyncio.wait_for(task, 30)

    return _on_a_new_loop(main())


def test_commands_wait_out_the_guard_before_a_tick_and_are_read_one_at_a_time():
    """With the time to the next tick set by the test: while a tick is always due within the
    guard, three commands sent stay unread for ten ticks; then, with room for one command
    after each tick, they are applied in three different ticks, in order."""
    service, process, _shared = _motion_in_this_process()
    room = {"held": True, "after_tick": 0}

    def time_to_next_tick_s() -> float:  # the clock the test sets
        if room["held"] or room["after_tick"] == 0:
            return 0.0  # within any guard
        room["after_tick"] -= 1
        return 1.0

    process.loop.time_to_next_tick_s = time_to_next_tick_s
    process.loop.add_tick_listener(lambda sample: room.__setitem__("after_tick", 1))

    async def body() -> tuple[list[Any], list[Any]]:
        await asyncio.wait_for(
            _read_until(service, lambda m: any(isinstance(x, Hello) for x in m)), 30)
        for request_id in (1, 2, 3):
            assert service.send(Command(request_id, "reset_stats"))
        held = await _read_until(service, lambda m: sum(isinstance(x, Tick) for x in m) >= 10)
        room["held"] = False
        later = await asyncio.wait_for(_read_until(
            service, lambda m: sum(isinstance(x, Reply) for x in held + m) >= 3), 30)
        return held, later

    held, later = _run_beside(process, body)
    assert not [m for m in held if isinstance(m, Reply)]
    replies = [m for m in later if isinstance(m, Reply)]
    assert [r.request_id for r in replies] == [1, 2, 3]
    assert all(r.error is None for r in replies)
    ticks = [r.status.ticks for r in replies]
    assert ticks[0] < ticks[1] < ticks[2]


def test_an_estop_within_the_guard_still_goes_to_the_board_before_the_next_tick():
    """Commands always held by the guard; three times, at the end of a tick, the service's
    estop (the shared counter, then the command): the exchange that sends it is stamped with
    that tick (lag 0), not the next, in at least two of three (a loop running late may start
    the next tick before it reads the channel)."""
    service, process, shared = _motion_in_this_process()
    process.loop.time_to_next_tick_s = lambda: 0.0  # within any guard, always
    written: list[tuple[int, int]] = []  # (counter value, tick it was written in)

    def estop_after(sample: Any) -> None:
        if sample.tick in (20, 40, 60):
            seq = shared.get(SharedBlock.ESTOP_SEQ) + 1
            shared.put(SharedBlock.ESTOP_SEQ, seq)
            assert service.send(Command(1000 + seq, "estop"))
            written.append((seq, sample.tick))

    process.loop.add_tick_listener(estop_after)
    lags: list[int] = []

    async def body() -> None:
        for k in range(3):
            while len(written) <= k:
                await _read_until(service, lambda m: True)
            seq, tick = written[k]
            while shared.get(SharedBlock.ESTOP_SEEN) != seq:
                await _read_until(service, lambda m: True)
            lags.append(shared.get(SharedBlock.ESTOP_TICK) - tick)

    _run_beside(process, lambda: asyncio.wait_for(body(), 60))
    assert all(lag in (0, 1) for lag in lags), lags
    assert lags.count(0) >= 2, lags
