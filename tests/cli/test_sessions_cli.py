"""`pedestal sessions list|show|export` as a user runs it: a real subprocess on a real store."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys

import pytest

from backend.recording.columns import COLUMN_NAMES
from backend.recording.store import SessionMeta, SessionStore
from backend.recording.summary import SummaryAccumulator
from tests.backend.test_recording_store import row


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("pedestal") or sys.executable
    cmd = [exe, *args] if exe.endswith("pedestal") else [exe, "-m", "backend.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


@pytest.fixture
def data_dir(tmp_path):
    store = SessionStore.open(tmp_path)
    rows = [row(i / 200, 0.02) for i in range(2001)]
    first = store.create_session(SessionMeta(name="morning", kind="manual", start_unix_s=1e9))
    store.append_samples(first, 0, rows)
    summary = SummaryAccumulator().add_all([rows]).result()
    store.finish_session(
        first, state="completed", end_unix_s=1e9 + 10, end_reason="stopped", summary=summary
    )
    store.create_session(SessionMeta(name="paper-exp", kind="trajectory", start_unix_s=2e9))
    store.close()
    return tmp_path


def test_list_json_is_newest_first(data_dir):
    out = run("sessions", "--data-dir", str(data_dir), "list", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["total"] == 2
    assert [s["name"] for s in data["items"]] == ["paper-exp", "morning"]


def test_list_table_names_every_session(data_dir):
    out = run("sessions", "--data-dir", str(data_dir), "list")
    assert out.returncode == 0, out.stderr
    assert "morning" in out.stdout and "paper-exp" in out.stdout
    assert "(2 of 2 sessions" in out.stdout


def test_show_prints_the_summary(data_dir):
    out = run("sessions", "--data-dir", str(data_dir), "show", "1")
    assert out.returncode == 0, out.stderr
    # ITAE of a constant 0.02 deg error over 10 s at 200 Hz: 0.02 * 10 * 10.005 / 2 = 1.0005
    assert re.search(r"^pitch itae +1\.001 +error band \[0\.02, 0\.02\] deg", out.stdout, re.M)
    data = json.loads(run("sessions", "--data-dir", str(data_dir), "show", "1", "--json").stdout)
    assert data["summary"]["axes"]["pitch"]["itae"] == pytest.approx(0.02 * 10 * 10.005 / 2)
    assert data["state"] == "completed"


def test_export_csv_and_json_write_every_sample(data_dir, tmp_path):
    files = {fmt: tmp_path / f"out.{fmt}" for fmt in ("csv", "json")}
    for fmt, path in files.items():
        out = run(
            "sessions",
            "--data-dir",
            str(data_dir),
            "export",
            "1",
            "--format",
            fmt,
            "--out",
            str(path),
        )
        assert out.returncode == 0, out.stderr
    with files["csv"].open() as fh:
        lines = list(csv.reader(fh))
    assert lines[0] == list(COLUMN_NAMES) and len(lines) == 1 + 2001
    assert len(json.loads(files["json"].read_text())["samples"]) == 2001


def test_an_unknown_session_exits_2_with_one_line_naming_it(data_dir):
    out = run("sessions", "--data-dir", str(data_dir), "show", "99")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "pedestal sessions: error: argument ID: session 99 does not exist"
    ]


def test_a_data_dir_without_sessions_is_refused_by_name(tmp_path):
    out = run("sessions", "--data-dir", str(tmp_path / "nothing"), "list")
    assert out.returncode == 2
    assert "--data-dir" in out.stderr and "nothing" in out.stderr


def test_a_bad_format_is_refused(data_dir, tmp_path):
    out = run(
        "sessions",
        "--data-dir",
        str(data_dir),
        "export",
        "1",
        "--format",
        "xml",
        "--out",
        str(tmp_path / "x"),
    )
    assert out.returncode == 2 and "--format" in out.stderr


def test_an_estopped_run_is_listed_as_estopped_with_its_end_reason(tmp_path):
    store = SessionStore.open(tmp_path)
    rows = [row(i / 200, 0.02) for i in range(201)]
    summary = SummaryAccumulator().add_all([rows]).result()
    for name, reason in (("sine", "trajectory ended: mode estop"),
                         ("paper-exp", "trajectory ended: mode fault"),
                         ("scan", "trajectory finished or stopped; holding")):
        sid = store.create_session(SessionMeta(name=name, kind="trajectory", start_unix_s=1e9))
        store.append_samples(sid, 0, rows)
        store.finish_session(sid, state="completed", end_unix_s=1e9 + 1, end_reason=reason,
                             summary=summary)
    store.close()
    out = run("sessions", "--data-dir", str(tmp_path), "list")
    assert out.returncode == 0, out.stderr
    lines = {line.split()[0]: line for line in out.stdout.splitlines()[1:-1]}
    assert re.match(r" *1  estopped +trajectory .* sine  \(trajectory ended: mode estop\)$",
                    lines["1"]), out.stdout
    assert re.match(r" *2  fault +trajectory .* paper-exp  \(trajectory ended: mode fault\)$",
                    lines["2"]), out.stdout
    assert re.match(r" *3  completed +trajectory .* scan  \(trajectory finished", lines["3"])
    data = json.loads(run("sessions", "--data-dir", str(tmp_path), "list", "--json").stdout)
    assert [s["outcome"] for s in data["items"]] == ["completed", "fault", "estopped"]
    assert all(s["state"] == "completed" for s in data["items"])
    shown = run("sessions", "--data-dir", str(tmp_path), "show", "1")
    assert re.search(r"^outcome +estopped$", shown.stdout, re.M), shown.stdout
    assert re.search(r"^end_reason +trajectory ended: mode estop$", shown.stdout, re.M)
