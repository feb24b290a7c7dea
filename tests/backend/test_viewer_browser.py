"""The 3D view in Debian's headless chromium (software WebGL): the panel's go-to drives the
real service through CommandService, and a screenshot of the moving scene is saved as
``test-artifacts/viewer.png`` and checked for the parts' colours."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from tests.backend.conftest import run_console, wait_for
from tests.frontend.conftest import WEBGL_ARGS, _chromium_or_skip, look_at_view

VIEWPORT = {"width": 1100, "height": 750}
SCENE_WIDTH_PX = 800
"""Columns of the screenshot left of viser's floating control panel."""
SCENE_WAIT_S = 60.0
"""Bound for the scene to show every part in a screenshot (a bound against hanging)."""
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium as the dashboard's tests start it (skipped without it, failing
    under CI), with software WebGL for viser."""
    from playwright.sync_api import sync_playwright

    executable = _chromium_or_skip()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, args=WEBGL_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def console(tmp_path):
    with run_console(tmp_path / "data", viser=True, viser_port=0) as running:
        yield running


def _open_view(browser, console):
    with console.client() as http:
        port = http.get("/config").json()["viser"]["port"]
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(f"http://127.0.0.1:{port}/", wait_until="load")
    page.wait_for_selector("canvas", timeout=60_000)
    # The numbers arrive from the refresher: the page is in sync with the server from here on.
    page.get_by_text("theta1 (D)").wait_for(timeout=60_000)
    return page


def _press(page, name: str) -> None:
    """Click a viser panel button. A DOM click event on the button itself: under software
    WebGL on a loaded machine the panel's layout may not hold still for two frames, which
    Playwright's pointer click waits for."""
    page.get_by_role("button", name=name).dispatch_event("click")


def _state(console) -> dict:
    with console.client() as http:
        return http.get("/state").json()


def _colour_counts(img: np.ndarray) -> dict[str, int]:
    """Pixels of the scene's three signal colours, by hue (lighting shades them)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return {
        "boresight (orange)": int(((r > 190) & (r - g > 40) & (g - b > 40)).sum()),
        "slider and rod D (red)": int(((r > 120) & (r - g > 70) & (abs(g - b) < 40)).sum()),
        "slider and rod A (blue)": int(((b > 120) & (b - r > 70)).sum()),
    }


def test_panel_goto_refused_in_estop_then_moves_the_pedestal_and_the_screenshot_shows_it(
    browser, console
):
    with console.client() as http:
        assert http.post("/estop").status_code == 202
    page = _open_view(browser, console)
    try:
        _press(page, "Go to")
        page.get_by_text("refused (409): goto refused: estop is latched").wait_for(timeout=60_000)
        assert _state(console)["mode"] == "estop"
        with console.client() as http:
            assert http.post("/reset").status_code == 202
        page.get_by_label("pitch (deg)").fill("30")
        page.get_by_label("azimuth (deg)").fill("60")
        # the browser sends each field's new value as its own message: press Go to only once
        # the server's panel holds both (else the click can overtake the azimuth's update)
        panel = console.app.state.viewer.panel
        wait_for(lambda: (panel.pitch.value, panel.azimuth.value) == (30.0, 60.0), timeout_s=60)
        _press(page, "Go to")
        goal = wait_for(lambda: _state(console)["goal"], timeout_s=60)
        assert goal == {"pitch_deg": 30.0, "azimuth_deg": 60.0}
        page.get_by_text("goto 30.00 / 60.00 deg accepted").wait_for(timeout=60_000)
        wait_for(lambda: _state(console)["azimuth_deg"] > 20.0, timeout_s=60)
        # viser's own toast about software WebGL would cover part of the picture.
        page.add_style_tag(content=".mantine-Notification-root { display: none; }")
        ARTIFACTS.mkdir(exist_ok=True)
        shot = ARTIFACTS / "viewer.png"
        # Screenshots until the scene shows every part (bounded): under load the software
        # renderer lags the pose updates, and one shot caught the boresight half drawn.
        deadline = time.monotonic() + SCENE_WAIT_S
        while True:
            page.wait_for_timeout(1500)
            page.screenshot(path=str(shot), timeout=120_000)
            img = np.round(mpimg.imread(shot) * 255).astype(np.uint8)
            # The scene only: viser's control panel (blue and red buttons) floats on the right.
            counts = _colour_counts(img[:, :SCENE_WIDTH_PX])
            if all(n > 100 for n in counts.values()) or time.monotonic() > deadline:
                break
    finally:
        page.close()
    assert all(n > 100 for n in counts.values()), counts


def test_the_panels_go_to_starts_at_the_current_pose_in_a_dark_view(browser, tmp_path):
    # the simulated pedestal starts at (30, 60), away from the fields' old fixed 45 / 0
    with run_console(tmp_path / "data", viser=True, viser_port=0, sim_start_pitch_deg=30.0,
                     sim_start_azimuth_deg=60.0) as console:
        assert (_state(console)["pitch_deg"], _state(console)["azimuth_deg"]) == (
            pytest.approx(30.0, abs=0.05), pytest.approx(60.0, abs=0.05))
        img = _pose_fields_and_screenshot(browser, console)
    # dark like the console around it: the scene's background, away from the model
    corner = img[:60, :200, :3]
    assert corner.mean() < 80, corner.mean()


def _pose_fields_and_screenshot(browser, console) -> np.ndarray:
    page = _open_view(browser, console)
    try:
        # Pressing Go to without typing must not move the dish: the fields hold the pose.
        pitch = page.get_by_label("pitch (deg)")
        azimuth = page.get_by_label("azimuth (deg)")
        page.wait_for_function(
            "([p, a]) => p.value === '30' && a.value === '60'",
            arg=[pitch.element_handle(), azimuth.element_handle()],
            timeout=60_000,
        )
        page.get_by_role("button", name="ESTOP").wait_for(timeout=60_000)
        page.add_style_tag(content=".mantine-Notification-root { display: none; }")
        shot = io.BytesIO(page.screenshot(timeout=120_000))
        return np.round(mpimg.imread(shot, format="png") * 255)
    finally:
        page.close()


def test_the_dashboard_embeds_the_view_from_the_configured_port(browser, console):
    with console.client() as http:
        port = http.get("/config").json()["viser"]["port"]
    page = browser.new_page()
    try:
        page.goto(console.base_url + "/", wait_until="load")
        frame = page.locator("#view3d iframe")
        frame.wait_for(timeout=30_000)
        # viser's client served by the console (same origin: the dashboard hears its keys),
        # pointed at the viser server's own port
        assert frame.get_attribute("src") == f"/view3d/?websocket=ws://127.0.0.1:{port}&darkMode"
        look_at_view(page)
        viser_page = page.frame_locator("#view3d iframe")
        # The viser client inside the frame built its panel from the service's messages.
        viser_page.get_by_role("button", name="Go to").wait_for(state="attached", timeout=120_000)
    finally:
        page.close()


def test_the_dashboard_says_when_the_view_is_off(browser, tmp_path):
    with run_console(tmp_path / "data", viser=False) as console:
        page = browser.new_page()
        try:
            page.goto(console.base_url + "/", wait_until="load")
            page.locator("#view3d").get_by_text("The 3D view is off").wait_for(timeout=30_000)
            assert page.locator("#view3d iframe").count() == 0
        finally:
            page.close()
