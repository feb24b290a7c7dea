"""`pedestal simulate --track FILE.tle --observer LAT,LON,H --pass N --json`: a real
subprocess of the installed command, on the ISS TLE shipped in tests/data."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

TLE = str(Path(__file__).resolve().parent.parent / "data" / "iss.tle")
LONDON = "51.5074,-0.1278,35"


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
    err = data["pointing_error_deg"]
    assert 0.0 < err["rms"] <= err["max"] < 0.3  # the backlash bound (tests/core/test_tracksim)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--track", TLE, "--observer", "91,0,0"], "observer.latitude_deg = 91"),
        (["--track", TLE, "--observer", "north,0"], "argument --observer: 'north,0'"),
        (["--track", TLE, "--observer", LONDON, "--pass", "99"], "argument --pass: 99"),
    ],
)
def test_bad_track_arguments_exit_2_with_one_line_naming_the_argument(args, message) -> None:
    out = run(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
