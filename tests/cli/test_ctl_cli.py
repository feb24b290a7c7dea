"""`pedestal ctl ...` against a real console: the shell client takes the REST road."""

import json
import subprocess
import sys

import pytest

from tests.backend.conftest import run_console


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    with run_console(tmp_path_factory.mktemp("ctl") / "data") as running:
        yield running


def ctl(console, *args: str, token: str | None = None) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "backend.cli", "ctl", "--url", console.base_url]
    if token:
        cmd += ["--token", token]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=120)


def test_goto_wait_then_state_shows_the_target(console):
    out = ctl(console, "goto", "--pitch", "50", "--azimuth", "5", "--wait")
    assert out.returncode == 0, out.stderr
    state = json.loads(ctl(console, "state", "--json").stdout)
    assert state["pitch_deg"] == pytest.approx(50.0, abs=0.2)
    assert state["azimuth_deg"] == pytest.approx(5.0, abs=0.2)


def test_jog_prints_how_far_each_slider_moved(console):
    out = ctl(console, "jog", "--azimuth-rate", "5", "--seconds", "1")
    assert out.returncode == 0, out.stderr
    lines = {line.split()[0]: line for line in out.stdout.splitlines()}
    # equal slider motion turns azimuth: both theta1 and theta2 rise
    for key in ("theta1_deg", "theta2_deg", "azimuth_deg"):
        delta = float(lines[key].rsplit("(", 1)[1].rstrip(")"))
        assert delta > 1.0, out.stdout


def test_bad_goto_exits_2_naming_the_field(console):
    out = ctl(console, "goto", "--pitch", "900", "--azimuth", "0")
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert "pitch_deg" in out.stderr and "900" in out.stderr


def test_goto_during_estop_is_refused_with_exit_1_until_reset(console):
    assert ctl(console, "estop").returncode == 0
    refused = ctl(console, "goto", "--pitch", "40", "--azimuth", "0")
    assert refused.returncode == 1
    assert "estop" in refused.stderr
    assert ctl(console, "reset").returncode == 0
    assert ctl(console, "goto", "--pitch", "40", "--azimuth", "0", "--wait").returncode == 0


def test_unreachable_console_exits_1():
    out = subprocess.run(
        [sys.executable, "-m", "backend.cli", "ctl", "--url", "http://127.0.0.1:9", "state"],
        capture_output=True, text=True, timeout=60,
    )
    assert out.returncode == 1
    assert "cannot reach" in out.stderr


def test_zero_is_refused_while_the_motors_hold_a_pose(console):
    ctl(console, "goto", "--pitch", "45", "--azimuth", "0", "--wait")
    out = ctl(console, "zero", "--pitch", "45", "--azimuth", "0")
    assert out.returncode == 1
    assert "motors must be off" in out.stderr


def test_zero_sets_the_encoders_to_the_known_pose(console):
    ctl(console, "goto", "--pitch", "45", "--azimuth", "0", "--wait")
    assert ctl(console, "estop").returncode == 0
    assert ctl(console, "reset").returncode == 0
    # the operator declares that the pedestal stands at pitch 45, azimuth 20 (it does not:
    # the encoders are simply redefined, as when zeroing a real board against a jig)
    out = ctl(console, "zero", "--pitch", "45", "--azimuth", "20")
    assert out.returncode == 0, out.stderr
    state = json.loads(ctl(console, "state", "--json").stdout)
    assert state["pitch_deg"] == pytest.approx(45.0, abs=0.05)
    assert state["azimuth_deg"] == pytest.approx(20.0, abs=0.05)
    assert state["mode"] == "idle"
    bad = ctl(console, "zero", "--pitch", "95", "--azimuth", "0")
    assert bad.returncode == 2 and "pitch_deg" in bad.stderr
    ctl(console, "zero", "--pitch", "45", "--azimuth", "0")
