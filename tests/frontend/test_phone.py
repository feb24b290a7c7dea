"""The dashboard on a phone (390x844, touch), where a new operator found it barely usable:
the part that stays on screen must leave room for the rest, the page must
not scroll sideways, and a touch on a pad button must land on the button."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from tests.backend.conftest import RunningConsole, run_console
from tests.frontend.test_dashboard import SERVER_SETTINGS, WAIT_MS

PHONE = {"width": 390, "height": 844}
STICKY_MAX_PX = 844 * 0.2
"""The part of the page that stays on screen may take a fifth of the height (it took 627)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("phone"), **SERVER_SETTINGS) as running:
        yield running


@pytest.fixture(scope="module")
def phone(browser: Browser, server: RunningConsole) -> Iterator[Page]:
    context = browser.new_context(
        viewport=PHONE, has_touch=True, is_mobile=True, device_scale_factor=2
    )
    page = context.new_page()
    page.set_default_timeout(WAIT_MS)
    page.goto(server.base_url + "/")
    expect(page.locator("#conn-text")).to_have_text("connected")
    expect(page.locator("#ro-pitch")).to_have_text(re.compile(r"^-?\d+\.\d\d$"))
    yield page
    context.close()


def sticky_height(page: Page) -> float:
    """How much of the viewport stays covered once the page is scrolled well down."""
    page.evaluate("window.scrollTo(0, document.body.scrollHeight / 2)")
    return page.evaluate(
        """() => Math.max(0, ...[...document.querySelectorAll('body *')]
              .filter((el) => ['sticky', 'fixed'].includes(getComputedStyle(el).position))
              .map((el) => el.getBoundingClientRect())
              .filter((r) => r.top <= 0 + 1 && r.height > 0)
              .map((r) => r.bottom))"""
    )


def test_on_a_phone_the_sticky_bar_is_small_and_keeps_estop_and_the_pose(phone: Page) -> None:
    height = sticky_height(phone)
    print(f"phone: {height:.0f} of {PHONE['height']} px stay on screen")
    assert 0 < height <= STICKY_MAX_PX, height
    estop = phone.locator("#estop-btn")
    expect(estop).to_be_in_viewport()
    expect(phone.locator("#mini-pitch")).to_be_in_viewport()
    expect(phone.locator("#mini-pitch")).to_have_text(re.compile(r"^-?\d+\.\d\d$"))
    estop_box = estop.bounding_box()
    assert estop_box is not None and estop_box["height"] >= 36  # a thumb's target


def test_on_a_phone_the_page_does_not_scroll_sideways(phone: Page) -> None:
    widths = phone.evaluate(
        "() => [document.documentElement.scrollWidth, document.body.scrollWidth]"
    )
    assert max(widths) <= PHONE["width"], widths


def test_on_a_phone_a_touch_on_a_pad_button_lands_on_the_button(
    phone: Page, server: RunningConsole
) -> None:
    for button_id in ("jog-az-ccw", "jog-az-cw", "jog-pitch-up", "goto-btn"):
        button = phone.locator(f"#{button_id}")
        # As a link, a focus or a scroll by the operator puts it: at the top of the view.
        button.evaluate("el => el.scrollIntoView({ block: 'start' })")
        hit = button.evaluate(
            """(el) => {
                const r = el.getBoundingClientRect();
                const under = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
                return under === el || el.contains(under);
            }"""
        )
        assert hit, f"#{button_id} is under the sticky bar"
    # and a real tap on it jogs (press) then stops (release)
    phone.locator("#jog-az-cw").tap()
    expect(phone.locator("#mode-text")).to_have_text(re.compile("^(jog|hold)$"))
    with server.client() as client:
        client.post("/stop")


def test_phone_screenshot(phone: Page, artifacts_dir: Path) -> None:
    phone.evaluate("window.scrollTo(0, 0)")
    phone.screenshot(path=str(artifacts_dir / "dashboard-390x844.png"))
    phone.screenshot(path=str(artifacts_dir / "dashboard-390x844-full.png"), full_page=True)
