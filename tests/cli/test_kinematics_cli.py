"""`pedestal kinematics ...` as a user runs it: a real subprocess of the installed script."""

import json
import shutil
import subprocess
import sys

import pytest


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("pedestal") or sys.executable
    cmd = [exe, *args] if exe.endswith("pedestal") else [exe, "-m", "backend.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def test_inverse_json_has_exactly_the_documented_keys():
    out = run("kinematics", "inverse", "--pitch", "45", "--azimuth", "10", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) == {"theta1_deg", "theta2_deg", "theta_deg", "dtheta_dpitch"}
    assert data["theta_deg"] == pytest.approx(123.306018, abs=1e-6)
    assert data["theta1_deg"] == pytest.approx(133.306018, abs=1e-6)
    assert data["theta2_deg"] == pytest.approx(-113.306018, abs=1e-6)
    assert data["dtheta_dpitch"] == pytest.approx(0.4850557, abs=1e-7)


def test_forward_json_inverts_inverse():
    inv = json.loads(
        run("kinematics", "inverse", "--pitch", "30", "--azimuth", "-20", "--json").stdout
    )
    out = run(
        "kinematics",
        "forward",
        "--theta1",
        repr(inv["theta1_deg"]),
        "--theta2",
        repr(inv["theta2_deg"]),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) == {"pitch_deg", "azimuth_deg"}
    assert data["pitch_deg"] == pytest.approx(30.0, abs=1e-9)
    assert data["azimuth_deg"] == pytest.approx(-20.0, abs=1e-9)


def test_table_lists_the_pitch_range():
    out = run("kinematics", "table", "--step", "45")
    assert out.returncode == 0
    assert "99.415981" in out.stdout and "143.673952" in out.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("inverse", "--pitch", "900", "--azimuth", "0"), ["--pitch", "900", "[0, 90]"]),
        (("inverse", "--pitch", "nan", "--azimuth", "0"), ["--pitch", "finite"]),
        (("inverse", "--pitch", "10", "--azimuth", "400"), ["--azimuth", "[-180, 180]"]),
        (("inverse", "--pitch", "abc", "--azimuth", "0"), ["--pitch", "abc"]),
        (("forward", "--theta1", "0", "--theta2", "0"), ["--theta1", "no pose"]),
        (("table", "--step", "0"), ["--step", "0.01"]),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_argument_and_limit(args, words):
    out = run("kinematics", *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for word in words:
        assert word in lines[0]
    assert out.stdout == ""
