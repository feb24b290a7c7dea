"""The firmware runs on MicroPython: every file compiles with mpy-cross for the RP2040
(armv6m), imports only what MicroPython has, and the portable core imports only what both
MicroPython and CPython have (so the same files run in ``pedestal board-emulator``)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
FILES = sorted(FIRMWARE.rglob("*.py"))
CORE = sorted((FIRMWARE / "core").glob("*.py"))

MICROPYTHON_MODULES = {
    # MicroPython's built-in modules on the rp2 port (docs.micropython.org, "MicroPython
    # libraries" and "rp2"); the u-prefixed aliases are the same modules
    "array", "binascii", "builtins", "cmath", "collections", "errno", "gc", "hashlib",
    "heapq", "io", "json", "math", "os", "platform", "random", "re", "select", "socket",
    "struct", "sys", "time", "asyncio", "deflate", "micropython", "machine", "rp2", "framebuf",
    "uctypes", "bluetooth", "network", "cryptolib", "vfs",
}  # fmt: skip
CORE_MODULES = {"array", "struct"}
"""The portable core may use only these (present, and alike, in both interpreters)."""
MISSING_ON_MICROPYTHON = {
    ("binascii", "crc_hqx"),  # the trap: CPython's CRC-16 is not in MicroPython's binascii
}


def _imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) of every import in a file (name None for ``import module``)."""
    found: list[tuple[str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            found += [(node.module or "", alias.name) for alias in node.names]
    return found


def _rel(path: Path) -> str:
    return str(path.relative_to(FIRMWARE.parent))


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_every_firmware_file_compiles_with_mpy_cross_for_the_rp2040(path: Path, tmp_path):
    out = tmp_path / (path.stem + ".mpy")
    proc = subprocess.run(
        [sys.executable, "-m", "mpy_cross", "-march=armv6m", "-o", str(out), str(path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0
    assert out.read_bytes()[:1] == b"M"  # the .mpy header


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_firmware_imports_only_what_micropython_has(path: Path) -> None:
    for module, name in _imports(path):
        top = module.split(".")[0]
        assert top in MICROPYTHON_MODULES or top == "firmware", f"{_rel(path)}: {module}"
        assert (module, name) not in MISSING_ON_MICROPYTHON, f"{_rel(path)}: {module}.{name}"
    tree = ast.parse(path.read_text())
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert "crc_hqx" not in used, f"{_rel(path)}: binascii.crc_hqx is not in MicroPython"


@pytest.mark.parametrize("path", CORE, ids=_rel)
def test_the_portable_core_imports_only_array_struct_and_itself(path: Path) -> None:
    for module, _ in _imports(path):
        assert module in CORE_MODULES or module.startswith("firmware.core"), (
            f"{_rel(path)} imports {module}: the core must run unchanged on MicroPython and "
            "CPython (no dataclasses, typing, enum, machine, rp2, numpy)"
        )


def test_the_allow_list_catches_what_micropython_lacks(tmp_path: Path) -> None:
    """The check itself can fail: a file importing dataclasses or binascii.crc_hqx is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("from dataclasses import dataclass\nfrom binascii import crc_hqx\n")
    found = _imports(bad)
    assert ("dataclasses", "dataclass") in found
    assert found[0][0].split(".")[0] not in MICROPYTHON_MODULES
    assert found[1] in MISSING_ON_MICROPYTHON


def test_the_pio_program_fills_the_instruction_memory_so_its_jump_table_sits_at_zero() -> None:
    """``mov(pc, isr)`` jumps to the 4-bit state: the program must load at offset 0, which
    the allocator does only for a program of all 32 instructions; the table has 16 entries
    (14 jumps, the decrement and the update) in front of the rest."""
    tree = ast.parse((FIRMWARE / "hal_pico.py").read_text())
    (program,) = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                  and n.name == "quadrature"]  # fmt: skip
    directives = {"label", "wrap_target", "wrap"}
    calls = [s.value.func.id for s in program.body
             if isinstance(s, ast.Expr) and isinstance(s.value, ast.Call)]  # fmt: skip
    instructions = [c for c in calls if c not in directives]
    assert len(instructions) == 32
    labels = {}
    index = 0
    for s in program.body:
        if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Call)):
            continue
        name = s.value.func.id
        if name == "label":
            labels[s.value.args[0].value] = index
        elif name not in directives:
            index += 1
    assert labels["decrement"] == 14 and labels["update"] == 15
