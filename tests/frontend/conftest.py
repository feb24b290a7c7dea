"""Fixtures for the dashboard's browser tests: Debian's chromium driven by Playwright.

Playwright never downloads a browser here: it launches ``/usr/bin/chromium`` (or
``$PEDESTAL_CHROMIUM``). Without that browser the tests are skipped on a developer's machine
and fail under CI (``CI=true``), where ``.ci/run`` installs ``chromium``.
"""

from __future__ import annotations

import atexit
import functools
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, ConsoleMessage, Page, expect, sync_playwright

CHROMIUM = os.environ.get("PEDESTAL_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WEBGL_ARGS = [arg for arg in CHROMIUM_ARGS if arg != "--disable-gpu"] + [
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
"""For viser's own page: software WebGL (SwiftShader), there is no GPU."""
WEBGL_DASHBOARD_ARGS = [*WEBGL_ARGS, "--disable-gpu-compositing"]
"""For the dashboard with its 3D view: the page composited in software, as with
``--disable-gpu``, its view still drawn by SwiftShader. Composited through SwiftShader, the
dashboard alone (its view off screen, drawing nothing) kept the GPU process at 1.4 cores, in
software at 8 % (its renderer at 28 % either way). Not for viser's page alone, which is all
canvas: there the software compositor's read-back of each frame cost more (test_view3d.py and
test_viewer_browser.py side by side: 359 s of CPU against 301 s)."""
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
EXPECT_TIMEOUT_MS = 15_000
"""How long an ``expect`` waits for the page before failing: a bound against hanging on a
loaded machine (2 cores shared with other test runs), not a timing requirement."""
PLAYWRIGHT_EXPECT_DEFAULT_MS = 5_000


@pytest.fixture(autouse=True)
def _patient_expect() -> Iterator[None]:
    """Only for the tests in this folder (the setting is global to Playwright)."""
    expect.set_options(timeout=EXPECT_TIMEOUT_MS)
    yield
    expect.set_options(timeout=PLAYWRIGHT_EXPECT_DEFAULT_MS)


@functools.cache
def _without_priority(executable: str) -> str:
    """``executable`` started without the capability to raise its own priority. As root,
    chromium puts its browser and GPU processes at nice -8 (about six times the CPU share of a
    nice-0 process), and its software WebGL there kept the tests and the command-line
    subprocesses beside it waiting (a 9 s ``pedestal paper`` took 168 s in a suite run). An
    operator's browser runs as a user without that capability; so does this one.
    ``setpriv`` is util-linux's (Essential in Debian). Unchanged when not root."""
    setpriv = shutil.which("setpriv")
    if os.geteuid() != 0 or setpriv is None:
        return executable
    drop = [setpriv, "--inh-caps=-sys_nice", "--bounding-set=-sys_nice"]
    if subprocess.run([*drop, "true"], capture_output=True).returncode != 0:
        return executable  # a container without CAP_SETPCAP: the browser as it comes
    folder = Path(tempfile.mkdtemp(prefix="pedestal-chromium-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    launcher = folder / "chromium"
    launcher.write_text(
        f'#!/bin/sh\nexec {shlex.join(drop)} {shlex.quote(executable)} "$@"\n'
    )
    launcher.chmod(0o755)
    return str(launcher)


def _chromium_or_skip() -> str:
    path = shutil.which(CHROMIUM) or (CHROMIUM if os.access(CHROMIUM, os.X_OK) else None)
    if path:
        return _without_priority(path)
    message = f"chromium not found at {CHROMIUM} (apt-get install chromium)"
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"{message}; under CI the browser tests must run", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """One chromium per module: while Playwright's sync API runs it marks an asyncio loop as
    running in the main thread, so a session-wide browser broke the asyncio tests that the
    same xdist worker ran after this folder."""
    executable = _chromium_or_skip()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


class ConsoleLog:
    """Every console error and uncaught exception of a page, for the no-error assertion."""

    def __init__(self, page: Page) -> None:
        self.errors: list[str] = []
        page.on("console", self._on_console)
        page.on("pageerror", lambda exc: self.errors.append(f"uncaught: {exc}"))

    def _on_console(self, message: ConsoleMessage) -> None:
        if message.type == "error":
            self.errors.append(f"console.error: {message.text} at {message.location}")


@pytest.fixture
def artifacts_dir() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


VIEW_MS = 120_000
"""Bound for the embedded 3D view (viser's client under software WebGL) to come up, and for
the dashboard to follow while it does: the view is served from the dashboard's own origin,
so its rendering shares the page's main thread, and on a loaded 2-core machine swiftshader's
first draws (shader compilation, waited for synchronously) hold that thread for seconds."""
STEADY_FRAMES = 10
STEADY_GAP_MS = 250


def look_at_view(page: Page) -> None:
    """Bring the 3D view's frame on screen, as an operator who reads it would: chromium
    throttles the rendering of a frame off screen, so on a slow machine its panel can lag the
    dashboard by seconds. By script, retried until the frame is there: while the page loads,
    the dashboard can replace the frame element, and a locator's scroll then found it
    detached or moving (failed under load, and under CI)."""
    page.wait_for_function("""() => {
        const frame = document.getElementById("view3d-frame");
        if (!frame || !frame.isConnected) return false;
        frame.scrollIntoView({block: "nearest"});
        return true;
    }""", timeout=VIEW_MS)


def wait_until_steady(page: Page) -> None:
    """Wait (at most :data:`VIEW_MS`) until the page draws :data:`STEADY_FRAMES` animation
    frames in a row, each within :data:`STEADY_GAP_MS` of the one before: the embedded view's
    first renders are over and the page's main thread answers again. A wait for a condition,
    never a statement about how fast anything is: on a machine that stays this busy the
    tests after it are given :data:`VIEW_MS` too."""
    page.wait_for_function("""([frames, gapMs]) => new Promise((resolve) => {
        let last = performance.now();
        let n = 0;
        const step = (t) => {
            if (t - last > gapMs) return resolve(false);
            last = t;
            if (++n >= frames) return resolve(true);
            requestAnimationFrame(step);
        };
        requestAnimationFrame(step);
    })""", arg=[STEADY_FRAMES, STEADY_GAP_MS], timeout=VIEW_MS)
