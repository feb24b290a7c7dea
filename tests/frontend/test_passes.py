"""The dashboard's satellite-pass panel (frontend_static/js/passes.js) in Debian's chromium
against a real console: predict from the shipped ISS TLE, the pass table, the polar plot and
the countdown, and the server's 422 shown for a bad TLE."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.backend.conftest import RunningConsole, run_console
from tests.frontend.test_dashboard import SERVER_SETTINGS, open_dashboard

TLE = (Path(__file__).resolve().parents[1] / "data" / "iss.tle").read_text()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("passes"), **SERVER_SETTINGS) as running:
        yield running


def _painted_pixels(page) -> int:
    return page.evaluate(
        """() => {
            const c = document.getElementById('passes-polar');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0;
            for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n += 1;
            return n;
        }"""
    )


def test_predicted_passes_are_listed_and_the_selected_one_is_plotted(
    browser: Browser, server: RunningConsole
) -> None:
    page, log = open_dashboard(browser, server)
    empty = _painted_pixels(page)
    page.fill("#passes-tle", TLE)
    page.fill("#passes-lat", "51.5074")
    page.fill("#passes-lon", "-0.1278")
    page.click("#passes-predict")
    expect(page.locator("#passes-msg")).to_contain_text("pass(es) of ISS (ZARYA)")
    rows = page.locator("#passes-rows tr")
    assert rows.count() >= 2
    expect(rows.nth(0)).to_have_class("selected")
    expect(page.locator("#passes-countdown")).to_contain_text("in ")
    rows.nth(1).click()
    expect(rows.nth(1)).to_have_class("selected")
    assert _painted_pixels(page) > empty  # the pass's path is drawn over the grid
    expect(page.locator("#passes-track")).to_be_enabled()
    assert log.errors == []
    page.context.close()


def test_a_bad_tle_shows_the_servers_message(browser: Browser, server: RunningConsole) -> None:
    page, log = open_dashboard(browser, server)
    page.fill("#passes-tle", TLE.replace("45673", "45674"))
    page.fill("#passes-lat", "51.5")
    page.fill("#passes-lon", "0")
    page.click("#passes-predict")
    expect(page.locator("#passes-msg")).to_contain_text("checksum")
    expect(page.locator("#passes-msg")).to_have_class("msg bad")
    page.context.close()
