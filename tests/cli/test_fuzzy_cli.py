"""`pedestal fuzzy ...` as a user runs it: a real subprocess of the installed script."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pedestal_core.control import TABLE_III
from pedestal_core.fuzzy import feature_system, system_from_fis, table_ii_system


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("pedestal") or sys.executable
    cmd = [exe, *args] if exe.endswith("pedestal") else [exe, "-m", "backend.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_eval_json_gives_the_crisp_outputs_of_table_ii() -> None:
    out = run("fuzzy", "eval", "--e", "-1.3", "--ec", "0.7", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    dkp, dki = table_ii_system().evaluate(-1.3, 0.7)
    assert data["dkp"] == pytest.approx(dkp, abs=1e-12)
    assert data["dki"] == pytest.approx(dki, abs=1e-12)
    assert data["clipped"] == {"e": False, "ec": False}


def test_eval_clips_out_of_universe_input_and_says_so() -> None:
    data = json.loads(run("fuzzy", "eval", "--e", "7", "--ec", "-0.5", "--json").stdout)
    assert data["e"] == 3.0 and data["clipped"] == {"e": True, "ec": False}
    assert data["dkp"] == pytest.approx(table_ii_system().evaluate(3.0, -0.5)[0], abs=1e-12)


def test_eval_nan_exits_2_naming_the_argument() -> None:
    out = run("fuzzy", "eval", "--e", "0", "--ec", "nan")
    assert out.returncode == 2
    assert "--ec" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_describe_prints_sets_and_both_rule_tables() -> None:
    out = run("fuzzy", "describe", "--json")
    data = json.loads(out.stdout)
    assert data["sets"] == ["NB", "NM", "NS", "Z", "PS", "PM", "PB"]
    assert data["rules"]["dkp"][0] == ["PB", "PB", "PM", "PM", "PS", "Z", "Z"]
    assert len(data["inputs"]["ec"]) == 7 and data["outputs"]["dki"][0]["type"] == "trimf"


def test_export_fis_then_eval_from_it_round_trips(tmp_path: Path) -> None:
    fis = tmp_path / "fpi.fis"
    assert run("fuzzy", "export", "--format", "fis", "--out", str(fis)).returncode == 0
    system_from_fis(fis.read_text())  # parses as MATLAB .fis
    a = json.loads(run("fuzzy", "eval", "--e", "0.4", "--ec", "-2", "--json").stdout)
    b = json.loads(
        run("fuzzy", "eval", "--params", str(fis), "--e", "0.4", "--ec", "-2", "--json").stdout
    )
    assert a["dkp"] == b["dkp"] and a["dki"] == b["dki"]


def test_params_json_of_a_coded_system_is_used(tmp_path: Path) -> None:
    fs = feature_system(((0.5, -1), (0.5, -1)), (0.3, 1), ((70.0, 1), (20.0, -1)))
    from pedestal_core.fuzzy import system_to_dict

    path = tmp_path / "sys.json"
    path.write_text(json.dumps(system_to_dict(fs)))
    data = json.loads(
        run("fuzzy", "eval", "--params", str(path), "--e", "1", "--ec", "1", "--json").stdout
    )
    assert data["dkp"] == pytest.approx(fs.evaluate(1.0, 1.0)[0], abs=1e-12)


def test_params_may_be_a_controller_json_with_an_axis(tmp_path: Path) -> None:
    path = tmp_path / "ctrl.json"
    path.write_text(json.dumps({"controller": TABLE_III.to_dict()}))
    out = run("fuzzy", "describe", "--params", str(path), "--axis", "azimuth", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["rules"]["dki"][6][6] == "PB"


def test_broken_params_file_exits_2_naming_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"sets": ["NB"], "inputs": {}}))
    out = run("fuzzy", "describe", "--params", str(path), "--json")
    assert out.returncode == 2
    assert "--params" in out.stderr and "bad.json" in out.stderr and "'e'" in out.stderr
