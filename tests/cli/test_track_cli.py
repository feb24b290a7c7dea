"""`pedestal simulate --track FILE.tle --observer LAT,LON,H --pass N --json`: a real
subprocess of the installed command, on the ISS TLE shipped in tests/data."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

TLE = str(Path(__file__).resolve().parent.parent / "data" / "iss.tle")
LONDON = "51.5074,-0.1278,35"
EPOCH_UNIX_S = 1796990400.0  # 2026-12-11T12:00:00Z, the epoch of tests/data/iss.tle


def run(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "backend.cli", "simulate", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_track_json_reports_the_pass_and_its_pointing_error() -> None:
    # pass 5 after the epoch: a 3.8 deg pass in the west, no keyhole, no unwind
    out = run("--track", TLE, "--observer", LONDON, "--pass", "5", "--controller", "pi",
              "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["satellite"] == "ISS (ZARYA)"
    assert data["pass"]["max_elevation_deg"] == pytest.approx(3.8, abs=0.1)
    assert data["plan"]["followable"] is True and data["plan"]["deviations"] == []
    assert data["element_set"]["epoch_unix_s"] == EPOCH_UNIX_S
    assert data["element_set"]["status"] == "fresh"
    assert 0.0 < data["element_set"]["age_days"] < 1.0
    err = data["pointing_error_deg"]
    assert 0.0 < err["rms"] <= err["max"] < 0.3  # the backlash bound (tests/core/test_tracksim)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--track", TLE, "--observer", "91,0,0"], "observer.latitude_deg = 91"),
        (["--track", TLE, "--observer", "north,0"], "argument --observer: 'north,0'"),
        (["--track", TLE, "--observer", LONDON, "--pass", "99"], "argument --pass: 99"),
        (["--track", TLE, "--observer", LONDON, "--from", str(EPOCH_UNIX_S + 20 * 86400)],
         "element set epoch 2026-12-11T12:00:00Z is 20."),
        (["--track", TLE, "--observer", LONDON, "--beamwidth", "0"], "argument --beamwidth"),
    ],
)
def test_bad_track_arguments_exit_2_with_one_line_naming_the_argument(args, message) -> None:
    out = run(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_a_stale_element_set_warns_and_one_past_its_limit_runs_only_when_accepted() -> None:
    stale = run("--track", TLE, "--observer", LONDON, "--from", str(EPOCH_UNIX_S + 5 * 86400),
                "--controller", "pi", "--json")
    assert stale.returncode == 0, stale.stderr
    assert "warning: element set epoch 2026-12-11T12:00:00Z is 5." in stale.stderr
    assert json.loads(stale.stdout)["element_set"]["status"] == "stale"
    late = ["--track", TLE, "--observer", LONDON, "--from", str(EPOCH_UNIX_S + 20 * 86400),
            "--hours", "48", "--controller", "pi", "--json"]
    refused = run(*late)
    assert refused.returncode == 2 and "11.3-day limit" in refused.stderr
    assert "--accept-stale" in refused.stderr
    accepted = run(*late, "--accept-stale")
    assert accepted.returncode == 0, accepted.stderr
    assert json.loads(accepted.stdout)["element_set"]["status"] == "too_stale"


def test_track_reports_what_the_envelope_costs_and_what_a_wider_one_changes() -> None:
    out = run("--track", TLE, "--observer", LONDON, "--pass", "5", "--controller", "pi",
              "--compare-envelope=-270,270")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    configured = next(line for line in lines if "(configured)" in line)
    compared = next(line for line in lines if "(compared)" in line)
    assert "azimuth -180..180" in configured and "need a 360 deg unwind" in configured
    assert "azimuth -270..270" in compared and "0 of " in compared
    data = json.loads(run("--track", TLE, "--observer", LONDON, "--pass", "5",
                          "--controller", "pi", "--compare-envelope=-270,270",
                          "--json").stdout)
    cost = data["envelope_cost"]
    assert cost["configured"]["passes_with_unwind"] >= 1
    assert cost["configured"]["unwind_s"] > 10.0
    assert cost["compared"]["passes_with_unwind"] == 0
    assert 0.0 <= data["dish_lag_s"] < 1.0  # measured: the tooth gap behind the encoders
    bad = run("--track", TLE, "--observer", LONDON, "--compare-envelope=90,-90")
    assert bad.returncode == 2 and "argument --compare-envelope" in bad.stderr
