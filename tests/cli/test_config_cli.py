"""`pedestal config show|check`: effective settings with their sources, and file validation."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

from backend.cli import main

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def config(monkeypatch, capsys):
    """Run `pedestal config ...` in-process with only the given PEDESTAL_* variables."""

    def run(*args: str, env: dict[str, str] | None = None) -> Result:
        for key in [k for k in os.environ if k.startswith("PEDESTAL_")]:
            monkeypatch.delenv(key)
        for key, value in (env or {}).items():
            monkeypatch.setenv(key, value)
        capsys.readouterr()
        try:
            code = main(["config", *args])
        except SystemExit as exc:
            code = int(exc.code or 0)
        out = capsys.readouterr()
        return Result(code, out.out, out.err)

    return run


def test_show_names_the_source_of_every_value(config, tmp_path):
    file = tmp_path / "c.toml"
    file.write_text("port = 8100\nrate_hz = 100.0\n")
    out = config(
        "show",
        "--json",
        "--config",
        str(file),
        "--rate-hz",
        "150",
        env={"PEDESTAL_BOARD": "sim", "PEDESTAL_PORT": "8200"},
    )
    assert out.returncode == 0, out.stderr
    shown = json.loads(out.stdout)
    assert shown["port"] == {"value": 8200, "source": "env"}  # env beats the file
    assert shown["rate_hz"] == {"value": 150.0, "source": "flag"}  # flags beat everything
    assert shown["board"]["source"] == "env"
    assert shown["host"] == {"value": "127.0.0.1", "source": "default"}


def test_show_hides_the_token_in_the_table(config):
    out = config("show", env={"PEDESTAL_TOKEN": "secret-token-1"})
    assert out.returncode == 0, out.stderr
    assert "secret-token-1" not in out.stdout
    assert any(line.startswith("token") and "env" in line for line in out.stdout.splitlines())


def test_the_documented_example_file_is_what_show_prints_and_checks_ok(config):
    example = ROOT / "docs" / "pedestal.example.toml"
    out = config("show", "--toml")
    assert out.returncode == 0, out.stderr
    assert out.stdout == example.read_text(), "regenerate: pedestal config show --toml"
    checked = config("check", str(example))
    assert checked.returncode == 0, checked.stderr
    assert "ok" in checked.stdout


def test_check_refuses_a_bad_value_naming_setting_value_and_limit(config, tmp_path):
    file = tmp_path / "bad.toml"
    file.write_text("rate_hz = 5000\n")
    out = config("check", str(file))
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert "rate_hz" in out.stderr and "5000" in out.stderr and "1000" in out.stderr


def test_check_refuses_an_unknown_key_by_name(config, tmp_path):
    file = tmp_path / "typo.toml"
    file.write_text("prot = 8000\n")
    out = config("check", str(file))
    assert out.returncode == 2 and "prot" in out.stderr


def test_check_refuses_a_geometry_that_cannot_reach_its_pitch_range(config, tmp_path):
    file = tmp_path / "geo.toml"
    file.write_text("[geometry]\nL_mm = 120.0\n")
    out = config("check", str(file))
    assert out.returncode == 2
    assert "unreachable" in out.stderr and "[geometry]" in out.stderr


def test_check_accepts_inline_limits(config, tmp_path):
    file = tmp_path / "lim.toml"
    file.write_text("[limits]\npitch_max_deg = 80.0\n")
    out = config("check", str(file))
    assert out.returncode == 0, out.stderr
    assert "limits" in out.stdout


def test_check_refuses_a_controller_that_is_neither_preset_nor_file(config, tmp_path):
    file = tmp_path / "ctl.toml"
    file.write_text('controller = "no-such-preset"\n')
    out = config("check", str(file))
    assert out.returncode == 2
    assert "controller" in out.stderr and "table-iii" in out.stderr


def test_check_refuses_binding_everywhere_without_a_token(config, tmp_path):
    file = tmp_path / "open.toml"
    file.write_text('host = "0.0.0.0"\n')
    out = config("check", str(file))
    assert out.returncode == 2 and "token" in out.stderr


def test_check_refuses_rotctld_beyond_loopback(config, tmp_path):
    file = tmp_path / "rot.toml"
    file.write_text('rotctld_host = "0.0.0.0"\n')
    out = config("check", str(file))
    assert out.returncode == 2 and "rotctld_host" in out.stderr
