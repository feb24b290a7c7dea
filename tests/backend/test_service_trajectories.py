"""POST /trajectories, start, progress and completion on a real server (simulated board)."""

from __future__ import annotations

import asyncio
import json
import os
import signal

from websockets.sync.client import connect

from backend.services.trajectories import TrajectoryStore
from pedestal_core.geometry import Geometry
from tests.backend.conftest import wait_for

# starts where the simulated pedestal rests (45, 0), so the approach is short
WAYPOINTS = {"kind": "waypoints", "points": [[0, 45, 0], [1.5, 50, 4], [3, 47, 8]]}


def test_a_trajectory_runs_to_completion_with_progress(console):
    with console.client() as http:
        created = http.post("/trajectories", json=WAYPOINTS)
        assert created.status_code == 201
        info = created.json()
        assert info["id"] and info["duration_s"] == 3.0 and info["status"] == "ready"
        assert info["start"] == {"pitch_deg": 45.0, "azimuth_deg": 0.0}
        assert len(info["preview"]["t_s"]) == 200
        assert info["preview"]["pitch_deg"][-1] == 47.0
        tid = info["id"]
        started = http.post(f"/trajectories/{tid}/start")
        assert started.status_code == 202 and started.json()["mode"] == "trajectory"
        running = wait_for(
            lambda: (t := http.get(f"/trajectories/{tid}").json())["status"] == "running"
            and 0 < t["progress"] < 1
            and t
        )
        assert running["elapsed_s"] > 0
        state = http.get("/state").json()
        assert state["trajectory"]["id"] == tid and state["trajectory"]["name"] == "waypoints"
        done = wait_for(
            lambda: (t := http.get(f"/trajectories/{tid}").json())["status"] == "completed" and t
        )
        assert done["progress"] == 1.0
        state = http.get("/state").json()
        assert state["mode"] == "hold"
        assert abs(state["pitch_deg"] - 47.0) < 0.3 and abs(state["azimuth_deg"] - 8.0) < 0.3


def test_a_goto_preempts_a_trajectory_which_is_then_reported_stopped(console):
    with console.client() as http:
        tid = http.post("/trajectories", json={"kind": "paper-exp", "duration_s": 30}).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        assert http.post("/goto", json={"pitch_deg": 45, "azimuth_deg": 0}).status_code == 202
        assert http.get(f"/trajectories/{tid}").json()["status"] == "stopped"
        assert http.get("/state").json()["trajectory"] is None


def test_a_trajectory_cannot_start_while_another_runs_or_estop_is_latched(console):
    with console.client() as http:
        tid = http.post("/trajectories", json=WAYPOINTS).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        again = http.post(f"/trajectories/{tid}/start")
        assert again.status_code == 409 and "POST /api/v1/stop" in again.json()["detail"]
        http.post("/estop")
        assert http.post(f"/trajectories/{tid}/start").status_code == 409
        assert http.post("/trajectories/t999/start").status_code == 404
        assert http.get("/trajectories/t999").status_code == 404


def test_a_client_that_closes_mid_trajectory_changes_nothing(console):
    with console.client() as http:
        tid = http.post("/trajectories", json=WAYPOINTS).json()["id"]
        with connect(console.ws_url) as ws:
            http.post(f"/trajectories/{tid}/start")
            assert json.loads(ws.recv(timeout=10))["type"] == "state"
        # the WebSocket closed mid-run; the trajectory goes on to its end
        assert http.get("/state").json()["mode"] == "trajectory"
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "completed")
        assert http.get("/state").json()["faults"] == []


def test_a_trajectory_too_fast_for_the_motors_is_refused_with_422(shared_console):
    spec = {
        "kind": "sine",
        "duration_s": 10,
        "pitch": {"offset_deg": 45, "amplitude_deg": 30, "omega_rad_s": 3.0},
        "azimuth": {"offset_deg": 0, "amplitude_deg": 0, "omega_rad_s": 0},
    }
    with shared_console.client() as http:
        reply = http.post("/trajectories", json=spec)
    assert reply.status_code == 422
    (error,) = reply.json()["detail"]
    assert error["loc"][0] == "body" and "slider" in error["loc"][1]
    assert "at t = " in error["msg"] and "slider speed limit" in error["msg"]


def test_a_trajectory_outside_the_envelope_is_refused_with_422(shared_console):
    with shared_console.client() as http:
        reply = http.post(
            "/trajectories", json={"kind": "waypoints", "points": [[0, 45, 0], [5, 95, 0]]}
        )
    assert reply.status_code == 422
    assert reply.json()["detail"][0]["loc"] == ["body", "pitch_deg"]
    assert "outside the envelope [0, 90]" in reply.json()["detail"][0]["msg"]


def test_a_csv_upload_is_accepted_and_a_bad_row_is_refused_naming_its_line(console):
    good = "t_s,pitch_deg,azimuth_deg\n0,45,0\n2,50,3\n"
    bad = "t_s,pitch_deg,azimuth_deg\n0,45,0\n2,fifty,3\n"
    with console.client() as http:
        ok = http.post("/trajectories", files={"file": ("path.csv", good, "text/csv")})
        assert ok.status_code == 201 and ok.json()["kind"] == "csv"
        assert ok.json()["duration_s"] == 2.0
        raw = http.post("/trajectories", content=good, headers={"content-type": "text/csv"})
        assert raw.status_code == 201
        refused = http.post("/trajectories", files={"file": ("path.csv", bad, "text/csv")})
        assert refused.status_code == 422
        (error,) = refused.json()["detail"]
        assert error["loc"] == ["body", "csv line 3"]
        assert "2,fifty,3" in error["msg"]


def test_an_unknown_kind_or_a_non_json_body_is_refused_with_422(shared_console):
    with shared_console.client() as http:
        unknown = http.post("/trajectories", json={"kind": "spiral"})
        assert unknown.status_code == 422 and unknown.json()["detail"][0]["loc"] == ["body", "kind"]
        garbage = http.post(
            "/trajectories", content=b"{not json", headers={"content-type": "application/json"}
        )
        assert garbage.status_code == 422


def test_a_trajectory_running_when_the_motion_process_dies_is_reported_stopped(console):
    with console.client() as http:
        motion_pid = http.get("/health").json()["motion"]["pid"]
        tid = http.post("/trajectories", json={"kind": "paper-exp", "duration_s": 30}).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "running",
                 timeout_s=60)  # fmt: skip
        os.kill(motion_pid, signal.SIGKILL)
        info = wait_for(lambda: (t := http.get(f"/trajectories/{tid}").json())["status"]
                        == "stopped" and t)  # fmt: skip
        assert 0.0 < info["elapsed_s"] < 30.0
        # the restarted loop runs no trajectory, and the store keeps saying stopped
        wait_for(lambda: http.get("/health").json()["motion"]["restarts"] == 1)
        assert http.get(f"/trajectories/{tid}").json()["status"] == "stopped"
        assert http.post("/reset").status_code == 202


# -- the store's run status, from the loop's statuses alone ------------------------------------


def _store_with(*ids: str) -> tuple[TrajectoryStore, list[str]]:
    store = TrajectoryStore(Geometry(), slider_speed_max_deg_s=32.8)
    made = [asyncio.run(store.create(WAYPOINTS)).id for _ in ids]
    return store, made


def test_the_store_follows_a_run_from_approach_to_completion():
    store, (tid,) = _store_with("a")
    store.observe((tid, "approach", 0.0, 3.0), None)
    assert store.info(tid).status == "approach"
    store.observe((tid, "running", 1.5, 3.0), None)
    info = store.info(tid)
    assert info.status == "running" and info.elapsed_s == 1.5 and info.progress == 0.5
    store.observe((tid, "done", 3.0, 3.0), (tid, "completed", 3.0))
    assert store.info(tid).status == "completed"
    store.observe(None, (tid, "completed", 3.0))  # a later command cleared it: still completed
    assert store.info(tid).status == "completed" and store.info(tid).progress == 1.0


def test_a_run_whose_end_was_lost_is_stopped_when_another_starts_or_none_is_reported():
    store, (first, second) = _store_with("a", "b")
    store.observe((first, "running", 1.0, 3.0), None)
    # the ticks that carried the first's end were lost; the next status shows the second
    store.observe((second, "approach", 0.0, 3.0), None)
    assert store.info(first).status == "stopped" and store.info(first).elapsed_s == 1.0
    assert store.info(second).status == "approach"
    store.observe(None, None)  # e.g. the motion process died
    assert store.info(second).status == "stopped"


def test_the_same_trajectory_started_again_is_live_again_despite_its_earlier_end():
    store, (tid,) = _store_with("a")
    store.observe(None, (tid, "stopped", 0.7))
    assert store.info(tid).status == "stopped"
    store.observe((tid, "approach", 0.0, 3.0), (tid, "stopped", 0.7))
    assert store.info(tid).status == "approach"
    assert store.info("t-unknown") is None
