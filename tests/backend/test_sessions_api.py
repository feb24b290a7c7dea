"""/api/v1/sessions on a real server with real files: trajectory runs are recorded by
themselves and download as the telemetry showed them; hand-started sessions; paging; delete."""

from __future__ import annotations

import csv
import io
import json
import re
import threading
from datetime import UTC, datetime

import pytest
from websockets.sync.client import connect

from backend.recording.columns import COLUMN_NAMES
from tests.backend.conftest import wait_for

# starts where the simulated pedestal rests (45, 0), so the approach is short
WAYPOINTS = {"kind": "waypoints", "points": [[0, 45, 0], [1.0, 48, 3], [2.0, 46, 5]]}


def _csv_rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def _num(text: str) -> float | None:
    return None if text == "" else float(text)


def _newest(http, kind: str | None = None) -> dict | None:
    items = http.get("/sessions", params={"limit": 5}).json()["items"]
    items = [s for s in items if kind is None or s["kind"] == kind]
    return items[0] if items else None


def test_a_trajectory_run_is_recorded_and_its_csv_matches_the_websocket_telemetry(console):
    frames: list[dict] = []
    done = threading.Event()

    def listen() -> None:
        with connect(console.ws_url + "?rate_hz=200") as ws:
            while not done.is_set():
                frame = json.loads(ws.recv(timeout=10))
                if frame["type"] == "state":
                    frames.append(frame)

    listener = threading.Thread(target=listen, daemon=True)
    with console.client() as http:
        tid = http.post("/trajectories", json=WAYPOINTS).json()["id"]
        listener.start()
        wait_for(lambda: frames)
        assert http.post(f"/trajectories/{tid}/start").status_code == 202
        session = wait_for(lambda: _newest(http, "trajectory"))
        assert session["state"] == "recording" and session["name"] == "waypoints"
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "completed")
        done_session = wait_for(
            lambda: (
                (s := http.get(f"/sessions/{session['id']}").json())["state"] == "completed" and s
            )
        )
        done.set()
        listener.join(15)
        resp = http.get(f"/sessions/{session['id']}/download", params={"format": "csv"})

    assert resp.status_code == 200 and resp.headers["content-type"].startswith("text/csv")
    rows = _csv_rows(resp.text)
    assert list(rows[0]) == list(COLUMN_NAMES)
    assert len(rows) == done_session["sample_count"] > 100  # one row per tick of the run
    # ... and the tick that ended it (here the hold after the last pose) as the last row
    assert {r["mode"] for r in rows[:-1]} == {"trajectory"} and rows[-1]["mode"] == "hold"
    assert float(rows[0]["t_s"]) == 0.0  # from the run's start; loop_t_s is the loop clock
    phases = [r["phase"] for r in rows]
    assert set(phases) <= {"approach", "running", "hold"} and phases[-1] == "hold"
    order = ["approach", "running", "hold"]
    assert "running" in phases and phases == sorted(phases, key=order.index)
    by_t = {float(r["loop_t_s"]): r for r in rows}
    first_t = min(by_t)
    # A command rebuilds the snapshot at once: frames right after the start show the new mode
    # with the last tick before it (one t_s, not part of the run); every later one is a tick.
    early = {f["t_s"] for f in frames if f["mode"] == "trajectory" and f["t_s"] < first_t}
    assert len(early) <= 1
    shown = [f for f in frames if f["mode"] == "trajectory" and f["t_s"] >= first_t]
    # a 2 s run at 200 Hz; the hub drops frames for a reader that falls behind (this thread,
    # on a loaded machine: 61 of about 400 once), so how many arrive is not the point, only
    # that each one that did is in the file
    assert shown
    for frame in shown:
        r = by_t[frame["t_s"]]  # every tick the WebSocket showed is in the file
        assert float(r["pitch_deg"]) == frame["pitch_deg"]
        assert float(r["azimuth_deg"]) == frame["azimuth_deg"]
        assert float(r["theta1_deg"]) == frame["theta1_deg"]
        assert float(r["theta2_deg"]) == frame["theta2_deg"]
        assert _num(r["pitch_ref_deg"]) == frame["target"]["pitch_deg"]
        assert _num(r["azimuth_ref_deg"]) == frame["target"]["azimuth_deg"]
        assert _num(r["pitch_error_deg"]) == frame["error"]["pitch_deg"]
        assert _num(r["azimuth_error_deg"]) == frame["error"]["azimuth_deg"]
        for key in (
            "speed1_deg_s",
            "speed2_deg_s",
            "speed1_ref_deg_s",
            "voltage1_v",
            "voltage2_v",
            "current1_a",
        ):
            assert float(r[key]) == frame["motors"][key], key
    # the file holds nothing the run did not do: its first and last ticks bracket what was shown
    ticks = sorted(by_t)
    assert ticks[0] <= shown[0]["t_s"] and shown[-1]["t_s"] <= ticks[-1]
    summary = done_session["summary"]
    assert summary["samples"] == len(rows)
    assert summary["axes"]["pitch"]["itae"] > 0
    low, high = summary["axes"]["pitch"]["error_band_deg"]
    assert low == min(_num(r["pitch_error_deg"]) for r in rows)
    assert high == max(_num(r["pitch_error_deg"]) for r in rows)
    assert done_session["trajectory"]["name"] == "waypoints"
    assert done_session["controller"]["mode"] in ("none", "pi", "fpi")
    assert done_session["geometry"]["R_mm"] == 124.24
    assert done_session["end_reason"].startswith("trajectory finished")


def test_a_hand_started_session_is_named_recorded_until_stopped_and_shown_in_the_state(console):
    with console.client() as http:
        created = http.post("/sessions", json={"name": "calibration run", "decimation": 2})
        assert created.status_code == 201, created.text
        session = created.json()
        assert (session["name"], session["kind"], session["state"]) == (
            "calibration run",
            "manual",
            "recording",
        )
        sid = session["id"]
        assert wait_for(lambda: http.get("/state").json()["recording"]) == {"session_id": sid}
        assert http.post("/goto", json={"pitch_deg": 50, "azimuth_deg": 5}).status_code == 202
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] >= 200)

        second = http.post("/sessions", json={"name": "another"})
        assert second.status_code == 409 and f"session {sid}" in second.json()["detail"]
        assert http.delete(f"/sessions/{sid}").status_code == 409

        stopped = http.post(f"/sessions/{sid}/stop")
        assert stopped.status_code == 200, stopped.text
        record = stopped.json()
        assert record["state"] == "completed" and record["end_reason"] == "stopped by operator"
        assert record["summary"]["samples"] == record["sample_count"] >= 200
        assert "goto" in record["summary"]["modes"]
        assert http.get("/state").json()["recording"] is None
        again = http.post(f"/sessions/{sid}/stop")
        assert again.status_code == 409 and "not recording" in again.json()["detail"]
        assert http.post("/sessions/9999/stop").status_code == 404

        rows = _csv_rows(http.get(f"/sessions/{sid}/download").text)
    assert len(rows) == record["sample_count"]
    ticks = [int(r["tick"]) for r in rows]
    assert {b - a for a, b in zip(ticks, ticks[1:], strict=False)} == {2}  # every other tick


def test_sessions_are_listed_newest_first_in_pages(console):
    with console.client() as http:
        ids = []
        for name in ("first", "second", "third"):
            sid = http.post("/sessions", json={"name": name}).json()["id"]
            http.post(f"/sessions/{sid}/stop")
            ids.append(sid)
        page1 = http.get("/sessions", params={"limit": 2}).json()
        page2 = http.get("/sessions", params={"limit": 2, "offset": 2}).json()
    assert page1["total"] == 3 and (page1["offset"], page1["limit"]) == (0, 2)
    assert [s["id"] for s in page1["items"]] == ids[::-1][:2]
    assert [s["name"] for s in page2["items"]] == ["first"]


def test_a_deleted_session_is_gone_with_its_download(console):
    with console.client() as http:
        sid = http.post("/sessions", json={"name": "scratch"}).json()["id"]
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] > 0)
        http.post(f"/sessions/{sid}/stop")
        assert http.delete(f"/sessions/{sid}").status_code == 204
        assert http.get(f"/sessions/{sid}").status_code == 404
        assert http.get(f"/sessions/{sid}/download").status_code == 404
        assert http.delete(f"/sessions/{sid}").status_code == 404
        assert sid not in [s["id"] for s in http.get("/sessions").json()["items"]]


def test_the_json_download_and_file_names_carry_the_session_name_and_date(console):
    with console.client() as http:
        sid = http.post("/sessions", json={"name": "night pass #3"}).json()["id"]
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] > 10)
        record = http.post(f"/sessions/{sid}/stop").json()
        resp = http.get(f"/sessions/{sid}/download", params={"format": "json"})
        csv_resp = http.get(f"/sessions/{sid}/download", params={"format": "csv"})
    day = datetime.fromtimestamp(record["start_unix_s"], UTC).strftime("%Y-%m-%d")
    assert resp.headers["content-disposition"] == (
        f'attachment; filename="night-pass-3_{day}_session-{sid}.json"'
    )
    assert re.search(
        rf'filename="night-pass-3_{day}_session-{sid}\.csv"',
        csv_resp.headers["content-disposition"],
    )
    doc = resp.json()
    assert doc["session"]["name"] == "night pass #3"
    assert doc["columns"] == list(COLUMN_NAMES) and doc["units"]["t_s"] == "s"
    assert len(doc["samples"]) == record["sample_count"]


@pytest.mark.parametrize(
    ("method", "path", "kwargs", "field"),
    [
        ("post", "/sessions", {"json": {"name": ""}}, "name"),
        ("post", "/sessions", {"json": {"name": "x" * 101}}, "name"),
        ("post", "/sessions", {"json": {"name": "x", "decimation": 0}}, "decimation"),
        ("get", "/sessions", {"params": {"limit": 0}}, "limit"),
        ("get", "/sessions", {"params": {"offset": -1}}, "offset"),
        ("get", "/sessions/1/download", {"params": {"format": "xml"}}, "format"),
    ],
)
def test_bad_input_is_refused_with_422_naming_the_field(
    shared_console, method, path, kwargs, field
):
    with shared_console.client() as http:
        resp = getattr(http, method)(path, **kwargs)
    assert resp.status_code == 422
    assert field in [str(part) for part in resp.json()["detail"][0]["loc"]]


def test_health_reports_the_recorder(shared_console):
    with shared_console.client() as http:
        health = http.get("/health").json()
    assert health["recording"]["ok"] is True and health["recording"]["error"] is None
    assert health["recording"]["data_dir"] == str(shared_console.settings.data_dir)


def test_a_goto_that_preempts_a_trajectory_ends_its_session(console):
    spec = {"kind": "waypoints", "points": [[0, 45, 0], [20, 50, 10]]}
    with console.client() as http:
        tid = http.post("/trajectories", json=spec).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        sid = wait_for(lambda: (s := _newest(http, "trajectory")) and s["id"])
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] > 20)
        assert http.post("/goto", json={"pitch_deg": 45, "azimuth_deg": 0}).status_code == 202
        record = wait_for(
            lambda: (s := http.get(f"/sessions/{sid}").json())["state"] == "completed" and s
        )
    assert record["end_reason"] == "trajectory ended: mode goto"
    # the run's rows, then the tick that ended it (the goto's first)
    assert record["summary"]["modes"] == ["trajectory", "goto"]


def test_an_estopped_run_ends_with_the_estop_tick_in_its_data(console):
    spec = {"kind": "waypoints", "points": [[0, 45, 0], [20, 60, 20]]}
    with console.client() as http:
        tid = http.post("/trajectories", json=spec).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        sid = wait_for(lambda: (s := _newest(http, "trajectory")) and s["id"])
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] > 20)
        assert http.post("/estop").status_code == 202
        record = wait_for(
            lambda: (s := http.get(f"/sessions/{sid}").json())["state"] == "completed" and s
        )
        rows = _csv_rows(http.get(f"/sessions/{sid}/download", params={"format": "csv"}).text)
        http.post("/reset")
    assert record["end_reason"] == "trajectory ended: mode estop"
    assert record["summary"]["modes"] == ["trajectory", "estop"]
    last = rows[-1]
    assert last["mode"] == "estop" and last["phase"] == "estop"
    assert float(last["voltage1_v"]) == 0.0 and float(last["voltage2_v"]) == 0.0
    modes = [r["mode"] for r in rows]
    stop = modes.index("estop")  # the run, then the estop ticks until the motors are off
    assert set(modes[:stop]) == {"trajectory"} and set(modes[stop:]) == {"estop"}
    assert all(float(r["voltage1_v"]) or float(r["voltage2_v"]) for r in rows[stop:-1])
    assert len(rows) == record["sample_count"]


def test_a_trajectory_run_during_a_hand_started_session_is_part_of_it(console):
    with console.client() as http:
        sid = http.post("/sessions", json={"name": "whole shift"}).json()["id"]
        tid = http.post("/trajectories", json=WAYPOINTS).json()["id"]
        http.post(f"/trajectories/{tid}/start")
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "completed")
        record = http.post(f"/sessions/{sid}/stop").json()
        total = http.get("/sessions").json()["total"]
    assert total == 1
    assert {"idle", "trajectory", "hold"} <= set(record["summary"]["modes"])
