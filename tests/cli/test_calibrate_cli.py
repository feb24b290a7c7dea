"""`pedestal calibrate` and `--plant prototype`, as a user runs them (real subprocesses)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("pedestal") or os.path.join(os.path.dirname(sys.executable), "pedestal")
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=400)


def test_calibrate_writes_a_plant_file_that_simulate_runs(tmp_path: Path) -> None:
    out = tmp_path / "proto.toml"
    r = run("calibrate", "--generations", "1", "--popsize", "5", "--seeds", "1",
            "--duration", "5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "residuals" in r.stdout and str(out) in r.stdout
    data = tomllib.loads(out.read_text())
    assert data["calibration"]["generations"] == 1
    sim = run("simulate", "--plant", str(out), "--trajectory", "paper-exp", "--duration", "2",
              "--controller", "pi", "--json")
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["sim_s"] == 2.0


def test_the_prototype_preset_runs_at_its_board_rate(tmp_path: Path) -> None:
    table = tmp_path / "run.csv"
    r = run("simulate", "--plant", "prototype", "--trajectory", "paper-exp", "--duration", "4",
            "--controller", "pi", "--out", str(table), "--json")
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(table.open()))
    assert len(rows) == 1 + 4 * 50 + 1  # the prototype's fitted 50 Hz outer loop
    default = run("simulate", "--plant", "default", "--trajectory", "paper-exp", "--duration",
                  "4", "--controller", "pi", "--json")
    m = "measured"
    band = json.loads(r.stdout)["scores"][m]["pitch"]["error_band_deg"]
    band_default = json.loads(default.stdout)["scores"][m]["pitch"]["error_band_deg"]
    assert band[1] - band[0] > 10 * (band_default[1] - band_default[0])


def test_bad_plant_and_calibrate_arguments_exit_2_naming_them(tmp_path: Path) -> None:
    r = run("simulate", "--plant", "nowhere", "--trajectory", "paper-exp")
    assert r.returncode == 2 and "--plant: 'nowhere' is neither default nor prototype" in r.stderr
    r = run("calibrate", "--seeds", "0", "--out", str(tmp_path / "x.toml"))
    assert r.returncode == 2 and "--seeds: 0 must be within [1, 16]" in r.stderr
    r = run("calibrate", "--popsize", "2", "--out", str(tmp_path / "x.toml"))
    assert r.returncode == 2 and "popsize = 2" in r.stderr
