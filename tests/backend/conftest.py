"""A real console server for the backend tests: uvicorn on a free 127.0.0.1 port, in a thread
with its own event loop (the same loop the service runs on), a temporary data directory.

Use the ``console`` fixture for a server with the defaults (simulated board, 200 Hz),
``shared_console`` for one server shared by a module's read-only and refused requests, or
``console_factory(**settings)`` for other settings (``token="..."``, ``rate_hz=100``, ...).
Each yields a :class:`RunningConsole` with ``base_url``, ``api`` (``.../api/v1``) and
``ws_url``; the server is shut down (motors off) when the test ends.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi import FastAPI

from backend.server import ConsoleServer, make_server, new_event_loop
from backend.settings import Settings, load_settings

TEST_DEFAULTS: dict[str, Any] = {
    "host": "127.0.0.1",
    "port": 0,
    "rotctld_port": 0,
    "viser": False,  # the 3D view's tests turn it on (viser=True, viser_port=0)
    "viser_port": 0,
    # the motion process's watchdog on a hung service (2 s by default) has its own tests
    # (test_motion_process.py, on real processes); elsewhere a loaded machine must not trip it
    # (the 1,100-connection attack once held a test server's event loop 10 s at load 25)
    "motion_service_timeout_s": 30.0,
    # the motion loop's wake lead (0.5 ms by default) waits out the end of every period on the
    # CPU: about 9 % of a core per running console at 200 Hz, and the suite is CPU-bound (95 %
    # of both cores busy over a quiet run). No test asserts real-time figures (the doors
    # benchmark does, with the default); the lead has its own tests (test_control_loop.py) and
    # the consoles started as `pedestal serve` subprocesses keep the default
    "motion_wake_lead_ms": 0.0,
}
"""Settings every test server starts with (add a line to switch a component off in tests)."""

AS_SHIPPED: dict[str, Any] = {
    "motion_wake_lead_ms": Settings.model_fields["motion_wake_lead_ms"].default,
}
"""The lines of :data:`TEST_DEFAULTS` that change how the motion loop keeps time, at their
shipped values: a benchmark that measures a test server's timing passes these on."""

START_TIMEOUT_S = 180.0
"""Long enough for a first start on a fresh clone, when numba compiles the kernels."""


CLIENT_TIMEOUT_S = 60.0
"""How long a test's request may take before it fails: the first pass prediction of a console
starts its predictor's process (pedestal_core's imports, about 1 s of CPU), which on a loaded
2-core machine took longer than the 10 s this was."""


@dataclass(frozen=True)
class RunningConsole:
    base_url: str
    settings: Settings
    app: FastAPI
    """The app in this process: ``app.state.<component>`` for tests that look inside."""
    clock: Callable[[], float] = time.time
    """The service's UTC clock (what a test pinned, or the wall clock)."""
    server: ConsoleServer | None = None
    """The uvicorn server (its doors' statistics: ``server.http_door``)."""

    @property
    def api(self) -> str:
        return self.base_url + "/api/v1"

    @property
    def ws_url(self) -> str:
        return "ws" + self.base_url.removeprefix("http") + "/api/v1/ws"

    def client(self, **kwargs: Any) -> httpx.Client:
        """An HTTP client of the API; its timeout (:data:`CLIENT_TIMEOUT_S`) is a bound against
        hanging, not a timing requirement."""
        return httpx.Client(base_url=self.api, timeout=CLIENT_TIMEOUT_S, **kwargs)


@contextmanager
def run_console(
    data_dir: Path, *, clock: Callable[[], float] | None = None, **settings: Any
) -> Iterator[RunningConsole]:
    """Start a console server in a thread; stop it (and wait) on exit. ``clock`` is the
    service's UTC clock (``backend.clock.ClockFrom(t)`` pins the date; default: the wall)."""
    values = {**TEST_DEFAULTS, "data_dir": data_dir, **settings}
    config = load_settings(values, env={})
    started = threading.Event()
    server: ConsoleServer = make_server(config, on_started=lambda url: started.set(),
                                        log_level="warning",
                                        **({} if clock is None else {"clock": clock}))
    errors: list[BaseException] = []

    def run() -> None:
        loop = new_event_loop()
        try:
            loop.run_until_complete(server.serve())
        except BaseException as exc:  # reported to the test below
            errors.append(exc)
        finally:
            loop.close()
            started.set()

    thread = threading.Thread(target=run, name="console-server", daemon=True)
    thread.start()
    if not started.wait(START_TIMEOUT_S) or errors or not server.base_url:
        server.should_exit = True
        thread.join(10)
        raise RuntimeError(f"console server did not start: {errors or 'timeout'}")
    app = server.config.app  # uvicorn types it as any ASGI app; make_server gives ours
    assert isinstance(app, FastAPI), app
    try:
        yield RunningConsole(base_url=server.base_url, settings=config, app=app,
                             clock=app.state.console.clock, server=server)
    finally:
        server.should_exit = True
        thread.join(30)


@pytest.fixture
def console(tmp_path: Path) -> Iterator[RunningConsole]:
    with run_console(tmp_path / "data") as running:
        yield running


@pytest.fixture(scope="module")
def shared_console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    """One server with the defaults for all of a module's tests that only read, or whose
    requests are refused: starting a server per test cost most of the suite's time. A test
    that moves the pedestal or changes a setting takes ``console`` (its own server)."""
    with run_console(tmp_path_factory.mktemp("shared")) as running:
        yield running


@pytest.fixture
def console_factory(tmp_path: Path) -> Iterator[Callable[..., RunningConsole]]:
    """``console_factory(token="...")`` starts a server with those settings."""
    stack: list[Any] = []

    def start(**settings: Any) -> RunningConsole:
        cm = run_console(tmp_path / f"data{len(stack)}", **settings)  # clock= passes through
        running = cm.__enter__()
        stack.append(cm)
        return running

    yield start
    for cm in reversed(stack):
        cm.__exit__(None, None, None)


def process_alive(pid: int) -> bool:
    """Running: not gone and not a zombie waiting to be reaped by its parent (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_for(
    predicate: Callable[[], Any], timeout_s: float = 20.0, interval_s: float = 0.05
) -> Any:
    """Poll until ``predicate()`` is truthy and return it; fail the test after ``timeout_s``
    (a bound against hanging, not a timing assertion)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"condition not met within {timeout_s} s: {predicate}")
        time.sleep(interval_s)
