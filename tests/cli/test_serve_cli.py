"""``pedestal serve`` as ``make run`` starts it: a real process that prints its address, serves
the API, and on SIGINT stops the loop with the motors off and exits 0."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[2]


def test_serve_prints_its_address_serves_and_stops_cleanly_on_sigint(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO), "PEDESTAL_VISER": "false",
           "PEDESTAL_ROTCTLD_PORT": "0"}
    log = (tmp_path / "stderr.log").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "serve", "--port", "0", "--data-dir",
         str(tmp_path / "data"), "--rate-hz", "100"],
        stdout=subprocess.PIPE, stderr=log, text=True, env=env, cwd=REPO,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        match = re.search(r"pedestal console on (http://127\.0\.0\.1:\d+)", line)
        assert match, line
        assert "board sim, 100 Hz" in line
        api = match.group(1) + "/api/v1"
        assert httpx.get(api + "/health", timeout=10).json()["status"] == "ok"
        assert httpx.get(api + "/config", timeout=10).json()["rates"]["loop_rate_hz"] == 100
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 0, (tmp_path / "stderr.log").read_text()  # clean stop
        assert "stopping" in (tmp_path / "stderr.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()


def test_a_bad_setting_exits_2_naming_it(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--rate-hz", "-5"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert result.returncode == 2
    assert "rate_hz = -5.0 (command line)" in result.stderr
