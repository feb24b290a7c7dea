"""Recording survives the server being killed, and a data directory that cannot be written
never stops the console: real ``pedestal serve`` subprocesses on real directories."""

from __future__ import annotations

import csv
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

from tests.backend.conftest import wait_for

START_TIMEOUT_S = 90.0
URL = re.compile(r"pedestal console on (http://127\.0\.0\.1:\d+)")


@contextmanager
def serve(data_dir: Path, *, prefix: list[str] | None = None) -> Iterator[tuple]:
    """``pedestal serve`` on a free port in its own process; yields (process, api URL)."""
    env = {**os.environ, "PEDESTAL_ROTCTLD_PORT": "0", "PEDESTAL_VISER_PORT": "0"}
    env.pop("PEDESTAL_CONFIG", None)
    cmd = [
        *(prefix or []),
        sys.executable,
        "-m",
        "backend.cli",
        "serve",
        "--port",
        "0",
        "--data-dir",
        str(data_dir),
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    found: list[str] = []
    output: list[str] = []

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            output.append(line)
            if not found and (m := URL.search(line)):
                found.append(m.group(1))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        wait_for(lambda: found or proc.poll() is not None, timeout_s=START_TIMEOUT_S)
        if not found:
            pytest.fail("server did not start:\n" + "".join(output))
        yield proc, found[0] + "/api/v1"
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        reader.join(5)


def test_kill_9_mid_recording_leaves_an_interrupted_session_with_every_committed_sample(
    tmp_path,
):
    data_dir = tmp_path / "data"
    with serve(data_dir) as (proc, api), httpx.Client(base_url=api, timeout=10) as http:
        sid = http.post("/sessions", json={"name": "cut short"}).json()["id"]
        assert http.post("/goto", json={"pitch_deg": 55, "azimuth_deg": 10}).status_code == 202
        wait_for(lambda: http.get(f"/sessions/{sid}").json()["sample_count"] >= 400)
        committed = http.get(f"/sessions/{sid}").json()["sample_count"]
        last_shown_t_s = http.get("/state").json()["t_s"]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL

    with serve(data_dir) as (_, api), httpx.Client(base_url=api, timeout=30) as http:
        record = http.get(f"/sessions/{sid}").json()
        assert record["state"] == "interrupted"
        assert "found open at the next start" in record["end_reason"]
        assert record["sample_count"] >= committed
        text = http.get(f"/sessions/{sid}/download", params={"format": "csv"}).text
        doc = http.get(f"/sessions/{sid}/download", params={"format": "json"}).json()
        health = http.get("/health").json()
        listed = http.get("/sessions").json()["items"]
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == record["sample_count"] == len(doc["samples"])
    assert float(rows[-1]["loop_t_s"]) >= last_shown_t_s - 0.5  # at most the last half second lost
    assert record["summary"]["samples"] == len(rows)
    assert record["summary"]["duration_s"] == pytest.approx(
        float(rows[-1]["t_s"]) - float(rows[0]["t_s"])
    )
    assert record["end_unix_s"] == pytest.approx(
        record["start_unix_s"] + record["summary"]["duration_s"]
    )
    assert sid in health["recording"]["recovered_sessions"]
    assert [s["state"] for s in listed if s["id"] == sid] == ["interrupted"]


def _in_mount_namespace(script: str) -> list[str] | None:
    """A command prefix that runs ``script`` (mounts) in a private mount namespace, then the
    command; None where this process may not create one (not root, no unshare)."""
    unshare = shutil.which("unshare")
    if os.geteuid() != 0 or unshare is None:
        return None
    if subprocess.run([unshare, "-m", "true"], capture_output=True).returncode != 0:
        return None
    return [unshare, "-m", "sh", "-c", script + ' && exec "$@"', "sh"]


def _read_only_prefix(data_dir: Path) -> list[str] | None:
    """A command prefix under which ``data_dir`` cannot be written, or None."""
    if os.geteuid() != 0:
        data_dir.chmod(0o555)
        return []
    d = str(data_dir)
    return _in_mount_namespace(f'mount --bind "{d}" "{d}" && mount -o remount,bind,ro "{d}"')


def test_a_read_only_data_dir_is_reported_and_the_control_loop_runs_on(tmp_path):
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    prefix = _read_only_prefix(data_dir)
    if prefix is None:
        pytest.skip("cannot make a read-only directory here (root without mount namespaces)")
    with serve(data_dir, prefix=prefix) as (_, api), httpx.Client(base_url=api, timeout=10) as http:
        health = http.get("/health").json()
        assert health["status"] == "degraded" and health["control_loop_running"] is True
        assert health["recording"]["ok"] is False
        assert str(data_dir) in health["recording"]["error"]
        assert any("recording unavailable" in p for p in health["problems"])
        state = http.get("/state").json()
        assert any("recording unavailable" in f for f in state["faults"])
        assert state["mode"] == "idle"

        refused = http.post("/sessions", json={"name": "nowhere to write"})
        assert refused.status_code == 503 and str(data_dir) in refused.json()["detail"]
        assert http.get("/sessions").status_code == 503

        # the loop is not in fault: it moves, and a trajectory runs (unrecorded) to its end
        assert http.post("/goto", json={"pitch_deg": 50, "azimuth_deg": 5}).status_code == 202
        wait_for(
            lambda: (
                (s := http.get("/state").json())["mode"] == "hold"
                and abs(s["pitch_deg"] - 50) < 0.3
            )
        )
        spec = {"kind": "waypoints", "points": [[0, 50, 5], [1.0, 52, 6]]}
        tid = http.post("/trajectories", json=spec).json()["id"]
        assert http.post(f"/trajectories/{tid}/start").status_code == 202
        wait_for(lambda: http.get(f"/trajectories/{tid}").json()["status"] == "completed")
        assert http.get("/state").json()["mode"] == "hold"
    assert list(data_dir.iterdir()) == []


def test_a_full_disk_is_reported_and_the_control_loop_runs_on(tmp_path):
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    # a real file system of 400 kB: a 200 Hz recording fills it within seconds
    prefix = _in_mount_namespace(f'mount -t tmpfs -o size=400k tmpfs "{data_dir}"')
    if prefix is None:
        pytest.skip("cannot mount a small file system here (needs root and mount namespaces)")
    with serve(data_dir, prefix=prefix) as (_, api), httpx.Client(base_url=api, timeout=10) as http:
        assert http.get("/health").json()["recording"]["ok"] is True
        sid = http.post("/sessions", json={"name": "until the disk is full"}).json()["id"]
        health = wait_for(
            lambda: (h := http.get("/health").json())["recording"]["error"] and h,
            timeout_s=120,
        )
        assert "full" in health["recording"]["error"]
        assert health["status"] == "degraded" and health["control_loop_running"] is True
        state = http.get("/state").json()
        assert health["recording"]["error"] in state["faults"]
        assert state["recording"] == {"session_id": sid}
        assert http.post("/goto", json={"pitch_deg": 52, "azimuth_deg": -4}).status_code == 202
        wait_for(
            lambda: (
                (s := http.get("/state").json())["mode"] == "hold"
                and abs(s["pitch_deg"] - 52) < 0.3
            )
        )
        kept = http.get(f"/sessions/{sid}").json()
        assert kept["state"] == "recording" and kept["sample_count"] > 0
