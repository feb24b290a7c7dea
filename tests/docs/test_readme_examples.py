"""Every README block marked `<!-- example: NAME -->` runs against a real console.

Python blocks run with this interpreter, shell blocks with bash (`set -euo pipefail`) and the
virtual environment's `bin` first on PATH, each in a fresh working directory. The documented
address http://127.0.0.1:8000 is replaced by the test server's.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.backend.conftest import run_console

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOC_URL = "http://127.0.0.1:8000"
_BLOCK = re.compile(r"<!-- example: ([\w-]+) -->\s*\n```(\w+)\n(.*?)\n```", re.S)


def examples() -> dict[str, tuple[str, str]]:
    return {name: (lang, body) for name, lang, body in _BLOCK.findall(README.read_text())}


def test_the_readme_has_an_example_for_each_kind_of_user():
    assert {"operator", "scripter-python", "scripter-curl", "control-engineer"} <= set(examples())


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    with run_console(tmp_path_factory.mktemp("readme") / "data") as running:
        yield running


@pytest.mark.parametrize("name", sorted(examples()))
def test_readme_example_runs(name, console, tmp_path):
    lang, body = examples()[name]
    body = body.replace(DOC_URL, console.base_url)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PEDESTAL_")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["PEDESTAL_URL"] = console.base_url
    if lang == "python":
        cmd = [sys.executable, "-c", body]
    elif lang == "sh":
        cmd = ["bash", "-c", "set -euo pipefail\n" + body]
    else:
        pytest.fail(f"example {name}: no runner for ```{lang}")
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, f"example {name} failed:\n{out.stdout}\n{out.stderr}"
