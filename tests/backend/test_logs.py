"""Structured logs: one line per event, JSON with --log-json, commands with their source."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time

import httpx

from backend.logs import JsonFormatter, TextFormatter, event


def record(message: str, **extra) -> logging.LogRecord:
    rec = logging.LogRecord("pedestal.test", logging.INFO, __file__, 1, message, (), None)
    for key, value in extra.items():
        setattr(rec, key, value)
    return rec


def test_json_formatter_puts_event_fields_at_the_top_level():
    rec = record(
        "goto from rest", **event("command", command="goto", source="rest", pitch_deg=float("nan"))
    )
    line = JsonFormatter().format(rec)
    data = json.loads(line)
    assert "\n" not in line
    assert data["event"] == "command" and data["source"] == "rest"
    assert data["pitch_deg"] == "nan"  # JSON has no NaN
    assert data["level"] == "info" and data["ts"].endswith("Z")


def test_text_formatter_appends_key_values():
    text = TextFormatter().format(record("mode", **event("mode", mode="hold")))
    assert text.endswith("event=mode mode=hold")


def test_serve_with_log_json_logs_start_commands_and_mode_changes(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PEDESTAL_")}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "serve",
            "--port",
            "0",
            "--no-viser",
            "--no-rotctld",
            "--data-dir",
            str(tmp_path),
            "--log-json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        url = None
        deadline = time.monotonic() + 90
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if "pedestal console on" in line:
                url = line.split()[3]
        assert url, "server did not start"
        with httpx.Client(base_url=url + "/api/v1", timeout=10) as http:
            assert (
                http.post("/goto", json={"pitch_deg": 46.0, "azimuth_deg": 0.0}).status_code == 202
            )
            http.post("/estop")
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    events = [json.loads(line) for line in err.splitlines() if line.startswith("{")]
    assert events, err
    assert all(isinstance(e, dict) and "ts" in e for e in events)
    kinds = [e.get("event") for e in events]
    assert "start" in kinds
    commands = [e for e in events if e.get("event") == "command"]
    assert {"goto", "estop"} <= {c["command"] for c in commands}
    assert all(c["source"] == "rest" for c in commands)
    modes = [e["mode"] for e in events if e.get("event") == "mode"]
    assert "goto" in modes and "estop" in modes


def test_event_fields_may_be_called_name_or_event_name():
    fields = event("command", name="calibration", event_name="x")["pedestal_event"]
    assert fields == {"event": "command", "name": "calibration", "event_name": "x"}
