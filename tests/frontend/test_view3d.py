"""The dashboard with its embedded 3D view, in Debian's chromium
with software WebGL against a real console with its viser server: Esc and the arrow keys act
while the focus is inside the view; the view is marked stale while the console is away and
reloads itself once it is back as another server (a restart), not after a drop of the page's
link alone; the rest of the page (charts, Go, Start, old errors) follows
the link the same way.

Waits are for conditions on the page with generous bounds against hanging (software WebGL on a
loaded 2-core machine is slow), never assertions about how long something took.
"""

from __future__ import annotations

import re
import socket
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Browser, FrameLocator, Page, WebSocketRoute, expect

from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.frontend.conftest import (
    EXPECT_TIMEOUT_MS,
    VIEW_MS,
    WEBGL_DASHBOARD_ARGS,
    _chromium_or_skip,
    look_at_view,
    wait_until_steady,
)
from tests.frontend.test_dashboard import goto_via_form

DESKTOP = {"width": 1366, "height": 768}
PIXEL_RATIO = 0.5
SETTINGS = {"rotctld": False, "viser_pixel_ratio": PIXEL_RATIO}
"""At half the pixels a side, as the setting offers a console PC without a GPU: software
WebGL at the screen's own ratio kept 1.5 cores busy beside the other tests."""


@pytest.fixture(scope="module")
def webgl_browser(browser: Browser) -> Iterator[Browser]:
    """A second chromium from the session's Playwright, with software WebGL for viser and the
    page composited in software."""
    webgl = browser.browser_type.launch(
        executable_path=_chromium_or_skip(), args=WEBGL_DASHBOARD_ARGS
    )
    yield webgl
    webgl.close()


@pytest.fixture(autouse=True)
def _expect_for_the_view() -> Iterator[None]:
    """Every ``expect`` here waits as long as the view may take (:data:`VIEW_MS`): the
    dashboard's readouts share the page's main thread with the view's rendering."""
    expect.set_options(timeout=VIEW_MS)
    yield
    expect.set_options(timeout=EXPECT_TIMEOUT_MS)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def open_with_view(
    browser: Browser, console: RunningConsole, links: list[WebSocketRoute] | None = None
) -> tuple[Page, FrameLocator]:
    """The dashboard with its view up; ``links`` collects the page's telemetry sockets, passed
    through to the console, for a test that drops one."""
    page = browser.new_page(viewport=DESKTOP)
    page.set_default_timeout(VIEW_MS)
    if links is not None:

        def through(route: WebSocketRoute) -> None:
            route.connect_to_server()
            links.append(route)

        page.route_web_socket(re.compile(r"/api/v1/ws"), through)
    page.goto(console.base_url + "/")
    expect(page.locator("#conn-text")).to_have_text("connected")
    look_at_view(page)
    view = page.frame_locator("#view3d-frame")
    # the viser client inside built its panel from the service's messages
    expect(view.get_by_role("button", name="ESTOP")).to_be_visible(timeout=VIEW_MS)
    expect(view.get_by_text("theta1 (D)")).to_be_visible(timeout=VIEW_MS)
    wait_until_steady(page)
    # the setting reached viser: its canvas draws PIXEL_RATIO device pixels per CSS pixel
    assert f"fixedDpr={PIXEL_RATIO}" in page.locator("#view3d-frame").get_attribute("src")
    canvas = view.locator("canvas[data-engine]")
    drawn, shown = canvas.evaluate("el => [el.width, el.getBoundingClientRect().width]")
    assert drawn == pytest.approx(shown * PIXEL_RATIO, abs=1)
    return page, view


def mode(console: RunningConsole) -> str:
    return httpx.get(console.api + "/state", timeout=5).json()["mode"]


def test_esc_and_the_arrow_keys_act_while_the_focus_is_inside_the_3d_view(
    webgl_browser: Browser, tmp_path: Path
) -> None:
    with run_console(tmp_path / "data", viser=True, viser_port=0, **SETTINGS) as console:
        page, view = open_with_view(webgl_browser, console)
        try:
            # One click in the scene to turn the camera: the focus is in the frame now.
            view.locator("canvas[data-engine]").click(position={"x": 200, "y": 200})
            assert page.evaluate("document.activeElement.id") == "view3d-frame"
            page.keyboard.down("ArrowUp")
            expect(page.locator("#mode-text")).to_have_text("jog")
            expect(page.locator("#jog-pitch-up")).to_have_class(re.compile(r"\bheld\b"))
            page.keyboard.up("ArrowUp")
            expect(page.locator("#mode-text")).to_have_text("hold")
            goto_via_form(page, 80, 90, 2)  # a long, slow move
            expect(page.locator("#goto-msg")).to_contain_text("going to pitch 80.00°")
            expect(page.locator("#mode-text")).to_have_text("goto")
            view.locator("canvas[data-engine]").click(position={"x": 200, "y": 200})
            page.keyboard.press("Escape")
            expect(page.locator("#mode-text")).to_have_text("estop")
            assert mode(console) == "estop"
            # It works because the console serves the view (same origin), pointed at viser.
            src = page.locator("#view3d-frame").get_attribute("src") or ""
            port = httpx.get(console.api + "/config", timeout=5).json()["viser"]["port"]
            assert src == f"/view3d/?websocket=ws://127.0.0.1:{port}&darkMode&fixedDpr={PIXEL_RATIO}"
        finally:
            page.close()


def test_the_view_panels_estop_button_stops_through_the_command_service(
    webgl_browser: Browser, tmp_path: Path
) -> None:
    links: list[WebSocketRoute] = []
    with run_console(tmp_path / "data", viser=True, viser_port=0, **SETTINGS) as console:
        page, view = open_with_view(webgl_browser, console, links)
        try:
            goto_via_form(page, 80, 90, 2)
            expect(page.locator("#mode-text")).to_have_text("goto")
            view.get_by_role("button", name="ESTOP").dispatch_event("click")
            expect(page.locator("#mode-text")).to_have_text("estop")
            look_at_view(page)
            expect(view.get_by_text("ESTOP accepted: motors off, latched")).to_be_visible(
                timeout=VIEW_MS
            )
            expect(page.locator("#estop-banner")).to_be_visible()
            # The page's own link drops, the service and its viser server stay: the view is
            # stale while the link is down, then the same frame again, not loaded anew (a
            # reload took the focus from the frame and ended a held jog).
            frame = page.locator("#view3d-frame").element_handle()
            loads = page.locator("#view3d-frame").get_attribute("data-loads")
            page.evaluate("""() => {
                const card = document.getElementById("view3d");
                window.sawStale = false;
                new MutationObserver(() => {
                    if (card.dataset.stale === "true") window.sawStale = true;
                }).observe(card, {attributes: true});
            }""")
            links[-1].close()
            page.wait_for_function("() => window.sawStale")
            expect(page.locator("#conn-text")).to_have_text("connected")
            expect(page.locator("#view3d")).to_have_attribute("data-stale", "false")
            assert len(links) >= 2  # it did reconnect
            assert frame.evaluate("el => el.isConnected")
            assert page.locator("#view3d-frame").get_attribute("data-loads") == loads
            expect(view.get_by_text("ESTOP accepted: motors off, latched")).to_be_visible()
        finally:
            page.close()


def test_after_a_restart_the_view_is_stale_then_reloads_and_the_page_follows_the_link(
    webgl_browser: Browser, tmp_path: Path
) -> None:
    ports = {"port": free_port(), "viser_port": free_port()}
    with run_console(tmp_path / "first", viser=True, **ports, **SETTINGS) as first:
        page, view = open_with_view(webgl_browser, first)
        goto_via_form(page, 60, 120, 2)  # still moving when the server goes
        expect(page.locator("#mode-text")).to_have_text("goto")
        look_at_view(page)
        expect(view.get_by_text("goto", exact=True)).to_be_visible(timeout=VIEW_MS)
    try:
        # The console is gone: the view is marked stale as the readouts are blanked.
        expect(page.locator("#view3d")).to_have_attribute("data-stale", "true")
        expect(page.locator("#view3d-stale")).to_be_visible()
        expect(page.locator("#charts-stale")).to_be_visible()
        expect(page.locator("#goto-btn")).to_be_disabled()
        page.fill("#goto-pitch", "50")
        page.fill("#goto-azimuth", "5")
        expect(page.locator("#goto-btn")).to_be_disabled()  # not while disconnected
        page.click("#sessions-refresh")
        expect(page.locator("#sessions-msg")).to_contain_text(
            "no answer from the console service"
        )
        loads = int(page.locator("#view3d-frame").get_attribute("data-loads") or "0")
        with run_console(tmp_path / "second", viser=True, **ports, **SETTINGS) as second:
            expect(page.locator("#conn-text")).to_have_text("connected")
            # reloaded by itself, showing the new server's state (idle at its start pose)
            page.wait_for_function(
                "n => Number(document.getElementById('view3d-frame').dataset.loads) > n",
                arg=loads,
                timeout=VIEW_MS,
            )
            expect(page.locator("#view3d")).to_have_attribute("data-stale", "false")
            expect(page.locator("#view3d-stale")).to_be_hidden()
            view = page.frame_locator("#view3d-frame")
            look_at_view(page)
            expect(view.get_by_text("idle", exact=True)).to_be_visible(timeout=VIEW_MS)
            assert wait_for(lambda: mode(second) == "idle")
            expect(page.locator("#charts-stale")).to_be_hidden()
            expect(page.locator("#goto-btn")).to_be_enabled()
            # an error from while it was away does not outlive the outage
            expect(page.locator("#sessions-msg")).not_to_contain_text("no answer")
    finally:
        page.close()
