"""The dashboard's satellite-pass panel (frontend_static/js/passes.js) in Debian's chromium
against a real console whose clock is set an hour after the shipped ISS TLE's epoch (so the
passes do not depend on the day the suite runs): predict, the pass table, the polar plot and
the countdown on the server's clock, the element set's age (fresh, stale, refused, accepted),
and the server's 422 shown for a bad TLE."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from backend.clock import ClockFrom
from pedestal_core.orbits import Observer, Satellite, parse_tle
from tests.backend.conftest import RunningConsole, run_console
from tests.frontend.test_dashboard import SERVER_SETTINGS, open_dashboard

TLE = (Path(__file__).resolve().parents[1] / "data" / "iss.tle").read_text()
EPOCH_UNIX_S = Satellite(parse_tle(TLE), Observer(0.0, 0.0)).epoch_unix_s
PREDICT_MS = 60_000
"""Bound for a prediction to be listed: a console's first one starts its predictor's process
(about 1 s of CPU, longer on a loaded machine); a bound against hanging, not a timing."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("passes"), clock=ClockFrom(EPOCH_UNIX_S + 3600.0),
                     **SERVER_SETTINGS) as running:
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
    expect(page.locator("#passes-msg")).to_contain_text("pass(es) of ISS (ZARYA)",
                                                            timeout=PREDICT_MS)
    rows = page.locator("#passes-rows tr")
    assert rows.count() >= 2
    expect(rows.nth(0)).to_have_class("selected")
    expect(page.locator("#passes-countdown")).to_contain_text("in ")
    expect(page.locator("#passes-epoch")).to_contain_text(
        "element set epoch 2026-12-11T12:00:00Z, 0.")
    expect(page.locator("#passes-epoch")).to_contain_text("(fresh")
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


def test_a_stale_element_set_is_flagged_and_one_past_its_limit_needs_consent(
    browser: Browser, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """On a server whose clock is 30 days past the epoch: refused, then accepted when ticked;
    on one 5 days past: served, flagged stale."""
    for days, refused in ((30.0, True), (5.0, False)):
        with run_console(tmp_path_factory.mktemp(f"stale{days:g}"),
                         clock=ClockFrom(EPOCH_UNIX_S + days * 86400.0),
                         **SERVER_SETTINGS) as running:
            page, log = open_dashboard(browser, running)
            page.fill("#passes-tle", TLE)
            page.fill("#passes-lat", "51.5074")
            page.fill("#passes-lon", "-0.1278")
            page.click("#passes-predict")
            if refused:
                expect(page.locator("#passes-msg")).to_contain_text("11.3-day limit")
                expect(page.locator("#passes-msg")).to_have_class("msg bad")
                page.check("#passes-accept-stale")
                page.click("#passes-predict")
                expect(page.locator("#passes-msg")).to_contain_text("pass(es) of ISS (ZARYA)",
                                                            timeout=PREDICT_MS)
                expect(page.locator("#passes-epoch")).to_contain_text("too_stale")
            else:
                expect(page.locator("#passes-msg")).to_contain_text("pass(es) of ISS (ZARYA)",
                                                            timeout=PREDICT_MS)
                expect(page.locator("#passes-epoch")).to_contain_text("stale; warn > 2.0 d")
                expect(page.locator("#passes-epoch")).to_have_class("msg bad")
            page.context.close()
