"""``pedestal firmware build``: every board module compiled for the RP2040 into the tree the
one-line mpremote command of docs/hardware.md copies, main.py as source, sizes printed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from backend.cli.firmware_cmd import FIRMWARE, device_sources

REPO = Path(__file__).resolve().parents[2]


def test_build_writes_one_mpy_per_board_module_and_main_py(tmp_path: Path) -> None:
    out = tmp_path / "pico"
    proc = subprocess.run(
        [sys.executable, "-m", "backend.cli", "firmware", "build", "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    built = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    expected = sorted(
        [p.relative_to(FIRMWARE.parent).with_suffix(".mpy").as_posix() for p in device_sources()]
        + ["main.py"]
    )
    assert built == expected
    assert "firmware/core/speed.mpy" in built and "firmware/hal_pico.mpy" in built
    assert not any("bench" in name or "__pycache__" in name for name in built)
    assert (out / "main.py").read_text() == (FIRMWARE / "main.py").read_text()
    for name in built:
        if name.endswith(".mpy"):
            data = (out / name).read_bytes()
            assert data[:1] == b"M" and data[1] == 6  # .mpy version 6
    for name in ("firmware/core/board.py", "firmware/hal_pico.py", "total"):
        assert name in proc.stdout
    assert f"mpremote cp -r {out / 'firmware'} {out / 'main.py'} : + reset" in proc.stdout


def test_build_refuses_an_output_that_is_a_file(tmp_path: Path) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    proc = subprocess.run(
        [sys.executable, "-m", "backend.cli", "firmware", "build", "--out", str(target)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "--out" in proc.stderr and "not a directory" in proc.stderr
