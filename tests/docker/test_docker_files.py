"""docker/Dockerfile and docker/compose.yaml, checked without building (no base images here).

What can be checked: both files parse, every path the Dockerfile copies exists, the command it
runs is the `pedestal serve` the README documents and our parser accepts, and the health
check's command answers on a running server (and fails without the token).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from backend.cli import build_parser
from tests.backend.conftest import run_console

ROOT = Path(__file__).resolve().parents[2]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
COMPOSE = ROOT / "docker" / "compose.yaml"
INSTRUCTIONS = {
    "FROM", "RUN", "CMD", "LABEL", "EXPOSE", "ENV", "ADD", "COPY", "ENTRYPOINT", "VOLUME",
    "USER", "WORKDIR", "ARG", "ONBUILD", "STOPSIGNAL", "HEALTHCHECK", "SHELL",
}


def dockerfile_instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with continuation lines joined and comments dropped."""
    out: list[tuple[str, str]] = []
    pending = ""
    for raw in DOCKERFILE.read_text().splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line = pending + line
        pending = ""
        keyword, _, rest = line.partition(" ")
        out.append((keyword.upper(), rest.strip()))
    assert not pending, "Dockerfile ends inside a continued line"
    return out


def exec_form(text: str) -> list[str]:
    return json.loads(text)


def test_dockerfile_parses_into_known_instructions():
    instructions = dockerfile_instructions()
    assert instructions[0][0] == "FROM"
    assert "slim" in instructions[0][1]
    for keyword, _ in instructions:
        assert keyword in INSTRUCTIONS, keyword


def test_dockerfile_runs_as_a_non_root_user():
    users = [arg for kw, arg in dockerfile_instructions() if kw == "USER"]
    assert users and users[-1] not in ("root", "0")


def test_every_path_the_dockerfile_copies_exists():
    copies = [arg for kw, arg in dockerfile_instructions() if kw in ("COPY", "ADD")]
    assert copies
    for arg in copies:
        parts = [p for p in shlex.split(arg) if not p.startswith("--")]
        for source in parts[:-1]:
            assert (ROOT / source).exists(), f"COPY {source}: no such path in the repository"


def test_the_command_is_the_documented_pedestal_serve():
    instructions = dict(dockerfile_instructions())
    argv = exec_form(instructions["ENTRYPOINT"]) + exec_form(instructions["CMD"])
    assert argv[:2] == ["pedestal", "serve"]
    args = build_parser().parse_args(argv[1:])  # our own parser accepts exactly these flags
    assert args.command == "serve"
    readme = (ROOT / "README.md").read_text()
    assert " ".join(argv) in readme, "README does not document the container's command"


def test_compose_parses_and_wires_the_console():
    compose = yaml.safe_load(COMPOSE.read_text())
    console = compose["services"]["console"]
    assert console["build"]["dockerfile"] == "docker/Dockerfile"
    assert (COMPOSE.parent / console["build"]["context"] / console["build"]["dockerfile"]).exists()
    assert "8000:8000" in console["ports"]
    assert any(v.endswith(":/data") for v in console["volumes"])
    assert console["restart"] in ("unless-stopped", "always")
    assert "PEDESTAL_TOKEN" in console["environment"]
    assert "devices" in COMPOSE.read_text()  # the serial pass-through is documented


def health_commands() -> list[list[str]]:
    """The health check of the Dockerfile and the one of compose.yaml, as argv lists."""
    docker_hc = dict(dockerfile_instructions())["HEALTHCHECK"]
    cmd = exec_form(re.search(r"CMD\s+(\[.*\])\s*$", docker_hc).group(1))
    compose_cmd = yaml.safe_load(COMPOSE.read_text())["services"]["console"]["healthcheck"]
    return [cmd, compose_cmd["test"][1:]]


@pytest.fixture(scope="module")
def console_with_token(tmp_path_factory):
    with run_console(tmp_path_factory.mktemp("docker") / "data", token="health-token-1") as c:
        yield c


@pytest.mark.parametrize("which", [0, 1], ids=["Dockerfile", "compose"])
def test_health_check_answers_on_a_running_server(console_with_token, which):
    argv = health_commands()[which]
    assert argv[0] == "python"
    port = console_with_token.base_url.rsplit(":", 1)[1]
    script = argv[2].replace("127.0.0.1:8000", f"127.0.0.1:{port}")
    assert "/api/v1/health" in script
    env = {**os.environ, "PEDESTAL_TOKEN": "health-token-1"}
    ok = subprocess.run([sys.executable, "-c", script], env=env, timeout=30)
    assert ok.returncode == 0
    env["PEDESTAL_TOKEN"] = "wrong-token"
    refused = subprocess.run([sys.executable, "-c", script], env=env, timeout=30,
                             capture_output=True)
    assert refused.returncode != 0
