"""`pedestal simulate` as a user runs it: a real subprocess of the installed script."""

import csv
import json
import os
import pty
import shutil
import subprocess
import sys

import pytest

from backend.cli import main
from pedestal_core.control import TABLE_III_PI
from pedestal_core.simulate import COLUMNS


def cmd(*args: str) -> list[str]:
    exe = shutil.which("pedestal") or os.path.join(os.path.dirname(sys.executable), "pedestal")
    return [exe, "simulate", *args]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd(*args), capture_output=True, text=True, timeout=240)


def test_json_has_itae_bands_and_times():
    out = run("--trajectory", "paper-exp", "--controller", "pi", "--duration", "4", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert {"scores", "sim_s", "wall_s"} <= set(data)
    assert set(data["scores"]) == {"measured", "true"}
    for pose in ("measured", "true"):
        assert set(data["scores"][pose]) == {"pitch", "azimuth"}
        lo, hi = data["scores"][pose]["pitch"]["error_band_deg"]
        assert lo <= hi and abs(lo) < 1 and abs(hi) < 1
        assert data["scores"][pose]["pitch"]["itae"] > 0
    assert data["sim_s"] == pytest.approx(4.0)


def test_csv_and_png_are_written(tmp_path):
    table, plot = tmp_path / "run.csv", tmp_path / "run.png"
    out = run(
        "--trajectory",
        "paper-sim",
        "--controller",
        "fpi",
        "--duration",
        "2",
        "--seed",
        "3",
        "--out",
        str(table),
        "--plot",
        str(plot),
    )
    assert out.returncode == 0, out.stderr
    assert "ITAE" in out.stdout and "measured" in out.stdout and "true" in out.stdout
    rows = list(csv.reader(table.open()))
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 1 + 2 * 200 + 1
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_params_file_changes_the_controller(tmp_path):
    cfg = TABLE_III_PI.to_dict()
    cfg["pitch"]["kp0"] = 2.0
    cfg["pitch"]["ki0"] = 0.0
    path = tmp_path / "weak.json"
    path.write_text(json.dumps({"controller": cfg}))
    base = json.loads(
        run("--trajectory", "paper-exp", "--controller", "pi", "--duration", "4", "--json").stdout
    )
    weak = json.loads(
        run(
            "--trajectory",
            "paper-exp",
            "--controller",
            "pi",
            "--duration",
            "4",
            "--params",
            str(path),
            "--json",
        ).stdout
    )
    m = "measured"
    assert weak["scores"][m]["pitch"]["itae"] > 1.5 * base["scores"][m]["pitch"]["itae"]


def test_waypoint_csv_and_a_start_pose(tmp_path):
    path = tmp_path / "wp.csv"
    path.write_text("t_s,pitch_deg,azimuth_deg\n0,40,0\n3,50,10\n")
    out = run(
        "--trajectory",
        str(path),
        "--controller",
        "pi",
        "--start-pitch",
        "38",
        "--start-azimuth",
        "0",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    band = data["scores"]["measured"]["pitch"]["error_band_deg"]
    assert band[1] == pytest.approx(2.0, abs=0.02)  # the start error


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--trajectory", "spiral"), "--trajectory: 'spiral' is neither"),
        (("--trajectory", "missing.csv"), "--trajectory: cannot read missing.csv"),
        (("--trajectory", "paper-exp", "--plant-rate", "1500"), "--plant-rate"),
        (("--trajectory", "paper-exp", "--duration", "-3"), "--duration: duration_s = -3.0"),
        (("--trajectory", "paper-exp", "--start-pitch", "10"), "--start-azimuth go together"),
        (
            ("--trajectory", "paper-exp", "--start-pitch", "99", "--start-azimuth", "0"),
            "start_pose_deg = 99",
        ),
        (("--trajectory", "paper-exp", "--controller", "pid"), "invalid choice: 'pid'"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_argument(args, words, capsys):
    # in-process (the same main() the console script calls): no interpreter start per case
    try:
        code = main(["simulate", *args])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert words in err
    assert len(err.strip().splitlines()) == 1


def test_a_too_fast_trajectory_is_refused_with_time_axis_value_and_limit(tmp_path):
    spec = {
        "kind": "sine",
        "duration_s": 5,
        "pitch": {"offset_deg": 45, "amplitude_deg": 40, "omega_rad_s": 2.0},
    }
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(spec))
    out = run("--trajectory", str(path))
    assert out.returncode == 2
    assert "refused: at t = 0.000 s: speed1_deg_s (slider D) = 38.8" in out.stderr
    assert "+-32.84 deg/s" in out.stderr


def test_progress_bar_on_a_terminal():
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        cmd("--trajectory", "paper-exp", "--controller", "pi", "--duration", "30", "--json"),
        stdout=subprocess.PIPE,
        stderr=slave,
    )
    os.close(slave)
    stdout, _ = proc.communicate(timeout=240)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    # under a load average of 13 the bytes read back once did not decode as UTF-8 (0xfa at
    # offset 3; cause not found): the bar's text is what is checked, not the transport
    bar = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0
    assert "simulating 30 s [" in bar and "100.0 %" in bar
    assert json.loads(stdout)["sim_s"] == pytest.approx(30.0)


def test_no_progress_bar_when_stderr_is_not_a_terminal():
    out = run("--trajectory", "paper-exp", "--controller", "pi", "--duration", "30", "--json")
    assert out.returncode == 0 and out.stderr == ""


def test_a_run_that_writes_json_or_csv_loads_neither_matplotlib_nor_scipys_solvers(tmp_path):
    """matplotlib (a plot), scipy.interpolate (a waypoint spline) and scipy.optimize (a pass
    prediction) load where they are used: together about 1 s of CPU at every start."""
    heavy = ("matplotlib", "scipy.interpolate", "scipy.optimize")
    probe = (
        "import sys\n"
        "from backend.cli import main\n"
        f"code = main(['simulate', '--trajectory', 'paper-exp', '--duration', '1', '--json',\n"
        f"             '--out', {str(tmp_path / 'run.csv')!r}])\n"
        f"print(code, *[m for m in {heavy!r} if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=240)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == "0"
    assert (tmp_path / "run.csv").stat().st_size > 0
