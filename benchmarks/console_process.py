"""``pedestal serve`` in a process of its own, for the benchmarks that measure the service."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

START_TIMEOUT_S = 90.0
_ANNOUNCE = re.compile(r"pedestal console on (http://[0-9.:]+)")


@contextmanager
def console_process(
    *flags: str, prefix: Sequence[str] = (), env: dict[str, str] | None = None
) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """Start ``pedestal serve --port 0`` with ``flags`` on a temporary data directory; yield
    (process, API base URL ``.../api/v1``); terminate it on exit (killed after 20 s)."""
    with tempfile.TemporaryDirectory() as data_dir:
        cmd = [*prefix, sys.executable, "-m", "backend.cli", "serve", "--port", "0",
               "--data-dir", data_dir, *flags]  # fmt: skip
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            env={**os.environ, **(env or {})},
        )  # fmt: skip
        try:
            yield proc, _wait_for_address(proc, " ".join(flags)) + "/api/v1"
        finally:
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()


def _wait_for_address(proc: subprocess.Popen[str], what: str) -> str:
    deadline = time.monotonic() + START_TIMEOUT_S
    assert proc.stdout is not None
    while time.monotonic() < deadline and (line := proc.stdout.readline()):
        if match := _ANNOUNCE.search(line):
            return match.group(1)
    raise RuntimeError(f"pedestal serve {what} did not start")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds a process has used so far (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
