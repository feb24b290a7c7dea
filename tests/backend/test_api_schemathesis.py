"""The whole API under schemathesis: every operation of the served OpenAPI schema,
all four phases (examples, coverage, fuzzing, stateful links between operations), every check
schemathesis has (no 5xx, status codes, content types, headers and response bodies as
documented, schema-violating requests refused, schema-valid requests accepted, Allow headers,
405 for undeclared methods, ...) against a real console on 127.0.0.1. The only exceptions,
with the reasons, are in tests/backend/schemathesis.toml (four operations whose refusals
depend on content no JSON schema can state). A bounded number of examples keeps it near half
a minute; the seed makes a failure reproducible (the output prints ``st replay`` lines)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.backend.conftest import run_console

CONFIG = Path(__file__).with_name("schemathesis.toml")
MAX_EXAMPLES = 15
SEED = 17


def _st() -> str:
    found = shutil.which("st", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.fail("schemathesis is not installed: pip install -e '.[dev]'")
    return found


@pytest.mark.timeout(600)
def test_the_whole_api_passes_every_schemathesis_check_in_every_phase(tmp_path) -> None:
    with run_console(tmp_path / "data") as console:
        result = subprocess.run(
            [_st(), "--config-file", str(CONFIG), "run", console.base_url + "/openapi.json",
             "--max-examples", str(MAX_EXAMPLES), "--seed", str(SEED), "--workers", "1",
             "--phases", "examples,coverage,fuzzing,stateful",
             "--generation-database", "none", "--no-color"],
            capture_output=True, text=True, timeout=540, cwd=tmp_path,
        )
    out = result.stdout
    generated = re.search(r"(\d+) generated", out)
    print(out[-3000:])  # the summary, in the test's report when it fails
    assert result.returncode == 0, out[-6000:] + result.stderr[-2000:]
    assert generated is not None and int(generated.group(1)) > 500
    for phase in ("Examples", "Coverage", "Fuzzing", "Stateful"):
        assert re.search(rf"✅ {phase}", out), f"phase {phase} did not pass:\n{out[-3000:]}"
    assert "5xx" not in out.split("SUMMARY")[-1] and "Server error" not in out
