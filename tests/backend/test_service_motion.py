"""The motion commands against a real server on the simulated pedestal: goto, jog with its
dead-man, stop, estop and reset, and the 409/422 answers (backend/services/commands.py)."""

from __future__ import annotations

import asyncio
import json
import math
import time

from websockets.sync.client import connect

from backend.app import build_console
from backend.services.commands import JOG_COALESCE_S, CommandService
from backend.services.controller import ControllerService
from backend.services.limits import motion_limits
from backend.settings import load_settings
from pedestal_core.modes import Mode
from tests.backend.conftest import RunningConsole, wait_for

START_PITCH_DEG = 45.0  # settings.sim_start_pitch_deg
SETTLE_TOLERANCE_DEG = 0.2


def _state(c: RunningConsole) -> dict:
    with c.client() as http:
        return http.get("/state").json()


def test_state_starts_idle_at_the_simulated_rest_pose_with_the_contract_fields(shared_console):
    state = _state(shared_console)
    assert state["mode"] == "idle"
    assert math.isclose(state["pitch_deg"], START_PITCH_DEG, abs_tol=0.05)
    for key in ("t_s", "azimuth_deg", "theta1_deg", "theta2_deg", "target", "error", "motors",
                "faults", "controller", "loop", "link", "trajectory", "recording"):
        assert key in state
    assert state["link"] == state["link"] | {"board": "sim", "connected": True}
    assert state["controller"]["mode"] == "fpi"
    assert state["loop"]["rate_hz"] == 200


def test_goto_settles_within_tolerance_and_then_holds(console):
    with console.client() as http:
        reply = http.post("/goto", json={"pitch_deg": 52.0, "azimuth_deg": 8.0})
        assert reply.status_code == 202
        assert reply.json() == {"command": "goto", "mode": "goto"}
        state = wait_for(lambda: (s := http.get("/state").json())["mode"] == "hold" and s)
        assert state["goal"] is None
        final = wait_for(
            lambda: (s := http.get("/state").json())
            and abs(s["pitch_deg"] - 52.0) < SETTLE_TOLERANCE_DEG
            and abs(s["azimuth_deg"] - 8.0) < SETTLE_TOLERANCE_DEG
            and s
        )
        assert final["target"] == {"pitch_deg": 52.0, "azimuth_deg": 8.0}
        assert final["faults"] == []


def test_goto_preempts_a_goto_in_progress(console):
    with console.client() as http:
        http.post("/goto", json={"pitch_deg": 80.0, "azimuth_deg": 0.0, "max_rate_deg_s": 2.0})
        wait_for(lambda: http.get("/state").json()["pitch_deg"] > START_PITCH_DEG + 0.5)
        http.post("/goto", json={"pitch_deg": 40.0, "azimuth_deg": -5.0})
        assert http.get("/state").json()["goal"] == {"pitch_deg": 40.0, "azimuth_deg": -5.0}
        wait_for(
            lambda: (s := http.get("/state").json())["mode"] == "hold"
            and abs(s["pitch_deg"] - 40.0) < SETTLE_TOLERANCE_DEG
        )


def test_jog_moves_and_stops_by_itself_after_the_dead_man_timeout(console):
    with console.client() as http:
        assert http.post("/jog", json={"pitch_rate_deg_s": 4.0, "azimuth_rate_deg_s": 0.0}
                         ).json()["mode"] == "jog"
        # no refresh: the dead-man (0.5 s) turns it into a stop and a hold, no command needed
        held = wait_for(lambda: (s := http.get("/state").json())["mode"] == "hold" and s)
        assert held["pitch_deg"] > START_PITCH_DEG + 0.2
        wait_for(lambda: abs(http.get("/state").json()["motors"]["speed1_ref_deg_s"]) < 0.5)


def test_a_refreshed_jog_keeps_moving(console):
    with console.client() as http:
        for _ in range(15):  # refreshed every 0.1 s, well inside the 0.5 s dead-man
            assert http.post(
                "/jog", json={"pitch_rate_deg_s": 0.0, "azimuth_rate_deg_s": 5.0}
            ).json()["mode"] == "jog"
            time.sleep(0.1)
        assert http.get("/state").json()["azimuth_deg"] > 2.0
        http.post("/stop")
        assert http.get("/state").json()["mode"] == "hold"


def test_estop_latches_and_cuts_the_motors_in_the_next_tick(console):
    with console.client() as http, connect(console.ws_url + "?rate_hz=200") as ws:
        http.post("/jog", json={"pitch_rate_deg_s": 5.0, "azimuth_rate_deg_s": 5.0})
        wait_for(lambda: abs(http.get("/state").json()["motors"]["voltage1_v"]) > 0.1)
        ws.send(json.dumps({"type": "estop"}))
        frames = []
        while len(frames) < 40:
            message = json.loads(ws.recv(timeout=10))
            if message["type"] == "state":
                frames.append(message)
            else:
                assert message == {"type": "ack", "command": "estop"}
        # A frame's mode is the newest the service knows (the estop's reply can be ahead of
        # the tick samples by one), its figures are one tick's. The estop is applied at the
        # start of the tick after the first estop frame at the latest: that tick sends the
        # board motors off (zero references); the board's feedback of it still shows the
        # volts of the period before, and from the tick after on the volts are zero.
        estopped = [f for f in frames if f["mode"] == "estop"]
        first_tick = estopped[0]["loop"]["ticks"]
        applied = [f for f in estopped if f["loop"]["ticks"] > first_tick]
        cut = [f for f in applied if f["loop"]["ticks"] > first_tick + 1]
        assert cut, "no frame from the ticks after the estop"
        for f in applied:
            assert f["motors"]["speed1_ref_deg_s"] == 0.0
            assert f["motors"]["speed2_ref_deg_s"] == 0.0
        for f in cut:
            assert f["motors"]["voltage1_v"] == 0.0 and f["motors"]["voltage2_v"] == 0.0
        # latched: a goto is refused with 409 and says how to clear it
        refused = http.post("/goto", json={"pitch_deg": 50.0, "azimuth_deg": 0.0})
        assert refused.status_code == 409
        assert "estop is latched" in refused.json()["detail"]
        assert http.post("/stop").json()["mode"] == "estop"
        assert http.post("/reset").json()["mode"] == "idle"
        assert http.post("/goto", json={"pitch_deg": 50.0, "azimuth_deg": 0.0}).status_code == 202


def test_goto_during_estop_is_refused_with_409(console):
    with console.client() as http:
        http.post("/estop")
        reply = http.post("/goto", json={"pitch_deg": 50.0, "azimuth_deg": 0.0})
        assert reply.status_code == 409
        assert reply.json()["detail"] == "goto refused: estop is latched; POST /api/v1/reset"
        jog = http.post("/jog", json={"pitch_rate_deg_s": 1.0, "azimuth_rate_deg_s": 0.0})
        assert jog.status_code == 409


def test_pitch_outside_the_envelope_is_refused_with_422_naming_field_value_and_limit(
    shared_console,
):
    with shared_console.client() as http:
        reply = http.post("/goto", json={"pitch_deg": 95, "azimuth_deg": 0})
        assert reply.status_code == 422
        (error,) = reply.json()["detail"]
        assert error["loc"] == ["body", "pitch_deg"]
        assert error["input"] == 95
        assert "[0, 90]" in error["msg"]
        far = http.post("/goto", json={"pitch_deg": 900, "azimuth_deg": 0})  # the schema's bound
        assert far.status_code == 422 and "360" in far.json()["detail"][0]["msg"]
        assert http.get("/state").json()["mode"] == "idle"


def test_nan_is_refused_with_422(shared_console):
    with shared_console.client() as http:
        reply = http.post(
            "/goto",
            content=b'{"pitch_deg": NaN, "azimuth_deg": 0}',
            headers={"content-type": "application/json"},
        )
        assert reply.status_code == 422
        (error,) = reply.json()["detail"]
        assert error["loc"] == ["body", "pitch_deg"]
        assert "finite" in error["msg"]


def test_rates_beyond_what_the_sliders_allow_are_refused_with_422(shared_console):
    with shared_console.client() as http:
        limit = http.get("/config").json()["limits"]["max_rate_deg_s"]
        reply = http.post("/jog", json={"pitch_rate_deg_s": limit + 1, "azimuth_rate_deg_s": 0})
        assert reply.status_code == 422
        assert reply.json()["detail"][0]["loc"] == ["body", "pitch_rate_deg_s"]
        reply = http.post(
            "/goto", json={"pitch_deg": 50, "azimuth_deg": 0, "max_rate_deg_s": limit * 2}
        )
        assert reply.status_code == 422
        assert f"{limit:g}" in reply.json()["detail"][0]["msg"]


def test_unknown_fields_are_refused_rather_than_ignored(shared_console):
    with shared_console.client() as http:
        reply = http.post("/goto", json={"pitch_deg": 50, "azimuth_deg": 0, "pitch": 3})
        assert reply.status_code == 422
        assert reply.json()["detail"][0]["loc"] == ["body", "pitch"]


def test_stop_during_a_goto_decelerates_and_holds_short_of_the_goal(console):
    with console.client() as http:

        def target_at_rest():
            first = http.get("/state").json()["target"]
            time.sleep(0.1)
            second = http.get("/state").json()["target"]
            return first == second and second

        http.post("/goto", json={"pitch_deg": 85.0, "azimuth_deg": 0.0, "max_rate_deg_s": 10})
        moving = wait_for(
            lambda: (s := http.get("/state").json())["pitch_deg"] > START_PITCH_DEG + 5 and s
        )
        assert http.post("/stop").json()["mode"] == "hold"
        target = wait_for(target_at_rest)
        state = http.get("/state").json()
        assert state["mode"] == "hold" and state["goal"] is None
        # it slowed down (10 deg/s at 40 deg/s^2 takes 1.25 deg), neither instantly nor to the goal
        assert moving["pitch_deg"] < target["pitch_deg"] < 85.0 - 5
        wait_for(lambda: abs(http.get("/state").json()["pitch_deg"] - target["pitch_deg"]) < 0.2)


def test_the_reported_pose_is_eq10_forward_kinematics_of_the_reported_sliders(console):
    from pedestal_core.kinematics import forward

    with console.client() as http:
        http.post("/goto", json={"pitch_deg": 71.0, "azimuth_deg": -12.0})
        wait_for(lambda: http.get("/state").json()["mode"] == "hold")
        state = http.get("/state").json()
    pitch, azimuth = forward(math.radians(state["theta1_deg"]), math.radians(state["theta2_deg"]))
    assert abs(math.degrees(pitch) - state["pitch_deg"]) < 1e-6
    assert abs(math.degrees(azimuth) - state["azimuth_deg"]) < 1e-9


def test_health_gives_the_tick_that_sent_the_last_estop_to_the_board(console):
    with console.client() as http:
        assert http.get("/health").json()["motion"]["last_estop"] is None
        http.post("/jog", json={"pitch_rate_deg_s": 2.0, "azimuth_rate_deg_s": 0.0})
        before = time.perf_counter()
        assert http.post("/estop").json()["mode"] == "estop"
        last = wait_for(lambda: http.get("/health").json()["motion"]["last_estop"])
        after = time.perf_counter()
        # applied by the tick running when the service wrote it or one of the two after it;
        # timed on the clock this process shares with the motion process (CLOCK_MONOTONIC)
        assert 0 <= last["applied_tick"] - last["written_tick"] <= 2
        assert before < last["applied_at_s"] < after
        assert http.post("/reset").status_code == 202


def test_an_estop_reaches_the_board_before_the_next_tick(console_factory):
    """At 20 Hz (50 ms between ticks) the estop command takes the estop to the board in an
    exchange of its own, in the tick interval the service wrote it in (``applied_tick ==
    written_tick``), not at the next tick (``+ 1``, how it went before). A tick that begins
    while the command travels sends it itself (lag 1): of three estops at least two go
    between ticks (the travel takes well under a millisecond of the 50)."""
    c = console_factory(rate_hz=20.0)
    lags: list[int] = []
    previous = None
    with c.client() as http:
        for k in range(3):
            http.post("/jog", json={"pitch_rate_deg_s": 2.0 if k % 2 else -2.0,
                                    "azimuth_rate_deg_s": 0.0})  # fmt: skip
            assert http.post("/estop").json()["mode"] == "estop"
            last = wait_for(lambda before=previous: (
                e := http.get("/health").json()["motion"]["last_estop"]) and e != before and e)
            previous = last
            lags.append(last["applied_tick"] - last["written_tick"])
            state = wait_for(lambda: (s := http.get("/state").json())["mode"] == "estop" and s)
            assert state["mode"] == "estop"
            assert http.post("/reset").status_code == 202
    assert all(lag in (0, 1) for lag in lags), lags
    assert lags.count(0) >= 2, lags



def test_identical_jogs_within_the_coalescing_window_stay_in_the_service_others_go_through():
    """In-process: the command service around a real motion process, on a clock the test sets."""

    async def main() -> list[int]:
        settings = load_settings({"rate_hz": 200}, env={})
        console = build_console(settings)
        loop = console.control_loop
        now = [100.0]
        commands = CommandService(
            loop, controller=ControllerService(geometry=console.geometry, rate_hz=200),
            goto_rate_deg_s=settings.goto_rate_deg_s,
            limits=motion_limits(settings, console.geometry), clock=lambda: now[0],
        )  # fmt: skip
        await loop.start()
        try:
            sent = [loop.commands_sent]
            assert await commands.jog(1.0, 0.0, source="rest") == Mode.JOG  # starts: sent
            sent.append(loop.commands_sent)
            for _ in range(20):  # refreshes 2 ms apart, inside the window: kept here
                now[0] += 0.002
                assert await commands.jog(1.0, 0.0, source="rest") == Mode.JOG
            sent.append(loop.commands_sent)
            now[0] += 0.002
            await commands.jog(1.5, 0.0, source="rest")  # other rates: sent at once
            sent.append(loop.commands_sent)
            now[0] += JOG_COALESCE_S + 0.001  # past the window: the refresh is sent
            await commands.jog(1.5, 0.0, source="rest")
            sent.append(loop.commands_sent)
            await commands.stop(source="rest")
            now[0] += 0.001  # not in jog any more: a jog with the old rates starts one again
            assert await commands.jog(1.5, 0.0, source="rest") == Mode.JOG
            sent.append(loop.commands_sent)
            return sent
        finally:
            await loop.close()

    sent = asyncio.run(main())
    assert [b - a for a, b in zip(sent, sent[1:], strict=False)] == [1, 0, 1, 1, 2]
