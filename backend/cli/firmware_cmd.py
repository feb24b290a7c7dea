"""``pedestal firmware build``: the reference firmware as the Pico's file system wants it.

Compiles every module of ``firmware/`` that runs on the board with ``mpy-cross`` for the
RP2040 (``-march=armv6m``) into ``OUT/firmware/...`` (precompiled bytecode: no compiler
run and less RAM on the board) and copies ``main.py`` (the boot entry point, which MicroPython
runs only as source) to ``OUT/main.py``. ``bench.py`` stays source: ``mpremote run`` sends it.
Then one line flashes it (docs/hardware.md):

    pedestal firmware build && mpremote cp -r build/pico/firmware build/pico/main.py : + reset
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from backend.cli import CliError

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
SOURCE_ONLY = {"main.py", "bench.py"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("firmware", help="the reference motor-board firmware for a Pico")
    fsub = p.add_subparsers(dest="firmware_command", required=True)
    b = fsub.add_parser("build", help="compile firmware/ with mpy-cross for the RP2040")
    b.add_argument("--out", type=Path, default=Path("build/pico"), metavar="DIR",
                   help="output directory (default build/pico)")  # fmt: skip
    b.set_defaults(func=_build)


def device_sources() -> list[Path]:
    """The files that go onto the board, compiled (all of ``firmware/`` but the two sources)."""
    return sorted(p for p in FIRMWARE.rglob("*.py") if p.name not in SOURCE_ONLY)


def _build(args: argparse.Namespace) -> int:
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise CliError(f"argument --out: {out} exists and is not a directory")
    target = out / "firmware"
    if target.exists():
        shutil.rmtree(target)
    rows = []
    for src in device_sources():
        rel = src.relative_to(FIRMWARE.parent)
        dst = out / rel.with_suffix(".mpy")
        dst.parent.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run(
            [sys.executable, "-m", "mpy_cross", "-march=armv6m", "-o", str(dst), str(src)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if proc.returncode != 0:
            if "No module named mpy_cross" in proc.stderr:
                raise CliError("mpy-cross is not installed: pip install -e '.[pico]'")
            raise CliError(f"mpy-cross failed on {rel}: {proc.stderr.strip()}")
        rows.append((str(rel), src.stat().st_size, dst.stat().st_size))
    shutil.copyfile(FIRMWARE / "main.py", out / "main.py")
    rows.append(("firmware/main.py -> main.py", (FIRMWARE / "main.py").stat().st_size,
                 (out / "main.py").stat().st_size))  # fmt: skip
    width = max(len(r[0]) for r in rows)
    print(f"{'file':<{width}}  {'source B':>9}  {'on board B':>10}")
    for name, source, board in rows:
        print(f"{name:<{width}}  {source:>9}  {board:>10}")
    total = sum(r[2] for r in rows)
    print(f"{'total':<{width}}  {sum(r[1] for r in rows):>9}  {total:>10}")
    print(f"flash with: mpremote cp -r {target} {out / 'main.py'} : + reset")
    return 0
