"""The operator's dashboard (frontend_static/) in Debian's chromium against a real console
server on 127.0.0.1 (simulated board): readouts, go-to, jog, estop, field errors, trajectories,
session downloads and surviving a server restart.

Waits are for conditions on the page (a readout reaching a value, a banner appearing) with a
generous bound against hanging, never assertions about how long something took.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect

from backend.settings import Settings
from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.frontend.conftest import ConsoleLog

SERVER_SETTINGS = {
    name: value
    for name, value in {"viser": False, "rotctld": False}.items()
    if name in Settings.model_fields
}
"""The dashboard's tests need the API only: the 3D view and rotctld (where this build has
them) stay off here; they have their own tests."""
VIEWPORT = {"width": 1400, "height": 1000}
WAIT_MS = 20_000


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("dashboard"), **SERVER_SETTINGS) as running:
        yield running


@dataclass
class Dashboard:
    page: Page
    console_log: ConsoleLog
    server: RunningConsole

    def state(self) -> dict:
        return httpx.get(self.server.api + "/state", timeout=5).json()

    def wait_for_readout(self, element_id: str, value: float, tolerance: float) -> None:
        wait_for_readout(self.page, element_id, value, tolerance)


def wait_for_readout(page: Page, element_id: str, value: float, tolerance: float) -> None:
    """Wait until the readout shows ``value`` within ``tolerance``."""
    page.wait_for_function(
        """([id, value, tol]) => {
            const v = parseFloat(document.getElementById(id).textContent);
            return Number.isFinite(v) && Math.abs(v - value) <= tol;
        }""",
        arg=[element_id, value, tolerance],
        timeout=WAIT_MS,
    )


def open_dashboard(browser: Browser, server: RunningConsole) -> tuple[Page, ConsoleLog]:
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
    page = context.new_page()
    page.set_default_timeout(WAIT_MS)
    log = ConsoleLog(page)
    page.goto(server.base_url + "/")
    expect(page.locator("#conn-text")).to_have_text("connected")
    expect(page.locator("#ro-pitch")).to_have_text(re.compile(r"^-?\d+\.\d\d$"))
    return page, log


@pytest.fixture(scope="module")
def open_page(browser: Browser, server: RunningConsole) -> Iterator[tuple[Page, ConsoleLog]]:
    """One page for the module's tests, as an operator keeps one open (loading it costs more
    than most tests); each test fills in every field it relies on."""
    page, log = open_dashboard(browser, server)
    yield page, log
    page.context.close()


@pytest.fixture
def dashboard(open_page: tuple[Page, ConsoleLog], server: RunningConsole) -> Iterator[Dashboard]:
    """The page on a machine at rest (any estop cleared, no motion), errors counted afresh."""
    with server.client() as client:
        client.post("/reset").raise_for_status()
        client.post("/stop").raise_for_status()
    page, log = open_page
    expect(page.locator("#conn-text")).to_have_text("connected")
    expect(page.locator("#mode-text")).not_to_have_text(re.compile("estop|jog|goto|trajectory"))
    log.errors.clear()
    yield Dashboard(page, log, server)


def goto_via_form(page: Page, pitch_deg: float, azimuth_deg: float, rate_deg_s: float) -> None:
    page.fill("#goto-pitch", str(pitch_deg))
    page.fill("#goto-azimuth", str(azimuth_deg))
    page.fill("#goto-rate", str(rate_deg_s))
    page.click("#goto-btn")


def fill_sine(
    page: Page, *, pitch_amplitude_deg: float, pitch_omega_rad_s: float, duration_s: float
) -> None:
    """A sine about (45, 0): the pitch as given, azimuth 20 deg at 0.5 rad/s."""
    page.select_option("#traj-kind", "sine")
    values = {
        "pitch-offset_deg": 45, "pitch-amplitude_deg": pitch_amplitude_deg,
        "pitch-omega_rad_s": pitch_omega_rad_s, "pitch-phase_deg": 0,
        "azimuth-offset_deg": 0, "azimuth-amplitude_deg": 20, "azimuth-omega_rad_s": 0.5,
        "azimuth-phase_deg": 0, "duration_s": duration_s,
    }
    for name, value in values.items():
        page.fill(f"#traj-{name}", str(value))


def test_page_loads_with_live_readouts_and_no_console_errors(
    browser: Browser, server: RunningConsole
) -> None:
    page, log = open_dashboard(browser, server)
    dashboard = Dashboard(page, log, server)
    truth = dashboard.state()
    # waited for, not read at once: on a loaded machine the link may be re-established (the
    # readouts blanked meanwhile) between the page's first number and this read
    dashboard.wait_for_readout("ro-pitch", truth["pitch_deg"], 0.5)
    dashboard.wait_for_readout("ro-azimuth", truth["azimuth_deg"], 0.5)
    expect(page.locator("#link-text")).to_contain_text("board sim: linked")
    expect(page.locator("#mode-text")).to_have_text(truth["mode"])
    expect(page.locator("#hl-p99")).to_have_text(re.compile(r"^\d+\.\d\d ms$"))
    expect(page.locator("#hl-controller")).to_have_text(truth["controller"]["mode"])
    expect(page.locator("#ro-theta1")).to_have_text(re.compile(r"^-?\d+\.\d\d°$"))
    expect(page.locator("#goto-limits")).to_contain_text("pitch 0…90°")
    expect(page.locator("#chart-pitch canvas")).to_have_count(1)
    expect(page.locator("#banner")).to_be_hidden()
    expect(page.locator("#sessions-body")).not_to_contain_text("—")
    assert log.errors == []
    page.context.close()


def test_goto_moves_the_readouts_to_the_target(dashboard: Dashboard) -> None:
    page = dashboard.page
    goto_via_form(page, 33.5, 12.0, 19)
    expect(page.locator("#goto-msg")).to_contain_text("going to pitch 33.50°, azimuth 12.00°")
    expect(page.locator("#ro-pitch-target")).to_have_text("33.50°")
    dashboard.wait_for_readout("ro-pitch", 33.5, 0.1)
    dashboard.wait_for_readout("ro-azimuth", 12.0, 0.1)
    assert dashboard.console_log.errors == []


def test_holding_the_jog_button_moves_pitch_and_releasing_stops(dashboard: Dashboard) -> None:
    page = dashboard.page
    start = dashboard.state()["pitch_deg"]
    if start > 55:  # leave room below the 90 deg limit
        goto_via_form(page, 45, 0, 19)
        dashboard.wait_for_readout("ro-pitch", 45, 0.1)
        start = dashboard.state()["pitch_deg"]
    page.fill("#jog-rate", "15")
    page.hover("#jog-pitch-up")
    page.mouse.down()
    expect(page.locator("#mode-text")).to_have_text("jog")
    # 15 degrees at 15 deg/s outlasts the 0.5 s dead-man twice over: the page keeps resending.
    page.wait_for_function(
        "p0 => parseFloat(document.getElementById('ro-pitch').textContent) > p0 + 15", arg=start
    )
    assert dashboard.state()["mode"] == "jog"
    page.mouse.up()
    expect(page.locator("#mode-text")).to_have_text("hold")
    wait_for(lambda: abs(dashboard.state()["motors"]["speed1_deg_s"]) < 0.5
             and abs(dashboard.state()["motors"]["speed2_deg_s"]) < 0.5)
    stopped_at = dashboard.state()["pitch_deg"]
    assert start + 15 < stopped_at < 85  # it stopped, well before the 90 deg limit
    page.wait_for_timeout(500)  # the dead-man's time: nothing is still jogging
    assert abs(dashboard.state()["pitch_deg"] - stopped_at) < 0.1
    assert dashboard.state()["mode"] == "hold"
    assert dashboard.console_log.errors == []


def test_pause_freezes_the_live_charts_and_resume_brings_them_back(dashboard: Dashboard) -> None:
    page = dashboard.page
    chart = page.locator("#chart-pitch")
    page.click("#chart-pause")
    expect(page.locator("#chart-pause")).to_have_attribute("aria-pressed", "true")
    frozen = chart.screenshot()
    page.wait_for_timeout(500)  # 25 frames arrive meanwhile
    assert chart.screenshot() == frozen
    page.click("#chart-pause")
    expect(page.locator("#chart-pause")).to_have_text("Pause")
    wait_for(lambda: chart.screenshot() != frozen)  # the time axis scrolls on


def test_an_arrow_key_jogs_azimuth_and_losing_focus_stops_it(dashboard: Dashboard) -> None:
    page = dashboard.page
    start = dashboard.state()["azimuth_deg"]
    page.locator("body").click(position={"x": 5, "y": 600})
    page.keyboard.down("ArrowRight")
    page.wait_for_function(
        "a0 => parseFloat(document.getElementById('ro-azimuth').textContent) > a0 + 4", arg=start
    )
    assert dashboard.state()["mode"] == "jog"
    # The operator switches windows with the key still down: the hold ends, the page stops.
    page.evaluate("window.dispatchEvent(new Event('blur'))")
    expect(page.locator("#mode-text")).to_have_text("hold")
    page.keyboard.up("ArrowRight")
    page.keyboard.down("ArrowLeft")
    expect(page.locator("#mode-text")).to_have_text("jog")
    page.keyboard.up("ArrowLeft")
    expect(page.locator("#mode-text")).to_have_text("hold")
    assert dashboard.console_log.errors == []


def test_the_readouts_follow_a_jog_at_most_ten_times_a_second(dashboard: Dashboard) -> None:
    """State frames come 50 a second; the digits are redrawn from the newest at most every
    100 ms (frontend_static/js/telemetry.js VIEW_MS). An upper bound only: a slow machine
    draws fewer."""
    page = dashboard.page
    page.fill("#jog-rate", "5")
    page.evaluate("""() => {
        window.azimuthDraws = 0;
        new MutationObserver(() => { window.azimuthDraws += 1; }).observe(
            document.getElementById("ro-azimuth"),
            {childList: true, characterData: true, subtree: true});
    }""")
    page.locator("body").click(position={"x": 5, "y": 600})
    page.keyboard.down("ArrowLeft")
    expect(page.locator("#mode-text")).to_have_text("jog")
    start = page.evaluate("[window.azimuthDraws, performance.now()]")
    page.wait_for_timeout(2000)
    end = page.evaluate("[window.azimuthDraws, performance.now()]")
    page.keyboard.up("ArrowLeft")
    expect(page.locator("#mode-text")).to_have_text("hold")
    draws, elapsed_ms = end[0] - start[0], end[1] - start[1]
    assert 0 < draws <= elapsed_ms / 100 + 1
    wait_for(lambda: abs(dashboard.state()["motors"]["speed1_deg_s"]) < 0.5)
    state = dashboard.state()
    dashboard.wait_for_readout("ro-azimuth", state["azimuth_deg"], 0.011)  # the newest, at rest


def test_a_page_that_stalls_itself_keeps_its_link_and_the_held_key(dashboard: Dashboard) -> None:
    """The page's own main thread blocked for 6 s (as software WebGL's first draws do on a
    slow machine) is not a lost link: the frames that came meanwhile are still queued, so the
    link's watchdog must not reconnect, which would end the operator's hold."""
    page = dashboard.page
    page.fill("#jog-rate", "2")
    page.locator("body").click(position={"x": 5, "y": 600})
    page.evaluate("""() => {
        const text = document.getElementById("conn-text");
        window.linkTexts = [];
        new MutationObserver(() => window.linkTexts.push(text.textContent))
            .observe(text, {childList: true, characterData: true, subtree: true});
    }""")
    page.keyboard.down("ArrowRight")
    expect(page.locator("#mode-text")).to_have_text("jog")
    page.evaluate("ms => { const end = performance.now() + ms; while (performance.now() < end); }",
                  6000)  # fmt: skip
    page.wait_for_timeout(1500)  # three more of the watchdog's checks
    expect(page.locator("#jog-az-cw")).to_have_class(re.compile(r"\bheld\b"))
    expect(page.locator("#mode-text")).to_have_text("jog")
    assert page.evaluate("window.linkTexts") == []
    page.keyboard.up("ArrowRight")
    expect(page.locator("#mode-text")).to_have_text("hold")
    assert dashboard.console_log.errors == []


def test_estop_latches_refuses_motion_and_reset_clears_it(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.click("#estop-btn")
    expect(page.locator("#mode-text")).to_have_text("estop")
    expect(page.locator("#mode")).to_have_attribute("data-mode", "estop")
    goto_via_form(page, 30, 10, 10)
    expect(page.locator("#goto-msg")).to_contain_text("409")
    expect(page.locator("#goto-msg")).to_contain_text("estop is latched")
    assert dashboard.state()["mode"] == "estop"
    page.click("#reset-btn")
    expect(page.locator("#mode-text")).to_have_text("idle")
    # The Escape key is the same estop, wherever the focus is (here: a form field).
    page.focus("#goto-pitch")
    page.keyboard.press("Escape")
    expect(page.locator("#mode-text")).to_have_text("estop")
    page.click("#reset-btn")
    expect(page.locator("#mode-text")).to_have_text("idle")


def test_a_goto_beyond_the_envelope_shows_the_fields_error_as_typed(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.fill("#goto-pitch", "900")
    expect(page.locator("#goto-pitch-error")).to_have_text("pitch 900° is above the limit 90°")
    expect(page.locator("#goto-pitch")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#goto-btn")).to_be_disabled()
    page.fill("#goto-azimuth", "-200")
    expect(page.locator("#goto-azimuth-error")).to_have_text(
        "azimuth -200° is below the limit -180°"
    )
    page.fill("#goto-rate", "25")
    expect(page.locator("#goto-rate-error")).to_contain_text("is above the limit 19.91 °/s")
    page.fill("#goto-pitch", "45")
    page.fill("#goto-azimuth", "0")
    page.fill("#goto-rate", "")
    expect(page.locator("#goto-pitch-error")).to_be_hidden()
    expect(page.locator("#goto-btn")).to_be_enabled()


def test_the_servers_422_for_a_trajectory_appears_beside_its_field(dashboard: Dashboard) -> None:
    page = dashboard.page
    fill_sine(page, pitch_amplitude_deg=60, pitch_omega_rad_s=0.1, duration_s=10)
    page.click("#traj-check")
    error = page.locator("#traj-pitch-amplitude_deg + .field-error")
    expect(error).to_contain_text("pitch_deg = 90.0")
    expect(error).to_contain_text("outside the envelope [0, 90] deg")
    expect(page.locator("#traj-check-result")).to_contain_text("check failed (422)")
    expect(page.locator("#traj-start")).to_be_disabled()


def test_a_csv_with_a_bad_row_is_refused_naming_the_line_and_a_good_one_passes(
    dashboard: Dashboard, tmp_path: Path
) -> None:
    page = dashboard.page
    bad = tmp_path / "waypoints.csv"
    bad.write_text("t_s,pitch_deg,azimuth_deg\n0,45,0\n5,50,x\n")
    page.select_option("#traj-kind", "csv")
    page.set_input_files("#traj-file", str(bad))
    page.click("#traj-check")
    expect(page.locator("#traj-file + .field-error")).to_contain_text("csv line 3")
    expect(page.locator("#traj-start")).to_be_disabled()
    good = tmp_path / "good.csv"
    good.write_text("t_s,pitch_deg,azimuth_deg\n0,45,0\n4,50,5\n8,45,10\n")
    page.set_input_files("#traj-file", str(good))
    page.click("#traj-check")
    expect(page.locator("#traj-check-result")).to_contain_text("check passed")
    expect(page.locator("#traj-check-result")).to_contain_text("duration 0:08")
    expect(page.locator("#traj-file + .field-error")).to_be_hidden()
    expect(page.locator("#traj-start")).to_be_enabled()


def test_a_trajectory_is_previewed_runs_with_progress_and_can_be_stopped(
    dashboard: Dashboard, artifacts_dir: Path
) -> None:
    page = dashboard.page
    fill_sine(page, pitch_amplitude_deg=10, pitch_omega_rad_s=1.0, duration_s=5)
    page.click("#traj-check")
    expect(page.locator("#traj-check-result")).to_contain_text("check passed: sine, duration 0:05")
    expect(page.locator("#traj-preview canvas")).to_have_count(1)
    expect(page.locator("#traj-start")).to_be_enabled()
    page.click("#traj-start")
    expect(page.locator("#traj-check-result")).to_have_text("started sine")
    expect(page.locator("#mode-text")).to_have_text("trajectory")
    # A trajectory run is recorded: its session shows while it runs (looked for first, while
    # most of the 5 s run is still ahead) and after it ends.
    expect(page.locator("#sessions-body tr").first).to_contain_text("recording (trajectory)")
    progress_text = re.compile(r"sine: \d+ %, 0:\d\d left")
    expect(page.locator("#traj-progress-text")).to_contain_text(progress_text)
    page.wait_for_function("document.getElementById('traj-progress').value > 0.4")
    page.screenshot(path=str(artifacts_dir / "dashboard-mid-trajectory.png"), full_page=True)
    page.wait_for_function("document.getElementById('traj-progress').value >= 0.999")
    expect(page.locator("#traj-progress-text")).to_contain_text("sine: finished after 0:05")
    finished = page.locator("#sessions-body tr").first
    expect(finished).to_contain_text("completed (trajectory)")
    itae_cell = finished.locator("td").nth(5)  # ITAE measured pitch / azimuth (Eq. 23)
    expect(itae_cell).to_have_text(re.compile(r"^\d+\.\d{3} / \d+\.\d{3}$"))
    true_cell = finished.locator("td").nth(6)  # ITAE true: the simulated board knows the pose
    expect(true_cell).to_have_text(re.compile(r"^\d+\.\d{3} / \d+\.\d{3}$"))
    # Run it again and stop it part way: the pedestal holds, the bar says where it ended.
    page.click("#traj-start")
    expect(page.locator("#traj-progress-text")).to_contain_text(progress_text)
    page.click("#traj-stop")
    expect(page.locator("#mode-text")).to_have_text("hold")
    expect(page.locator("#traj-progress-text")).to_contain_text(
        re.compile(r"sine ended at \d+ % \(mode hold\)")
    )
    assert dashboard.console_log.errors == []


def test_the_controller_mode_gains_and_a_tuned_file_become_the_active_values(
    dashboard: Dashboard, tmp_path: Path
) -> None:
    page = dashboard.page
    expect(page.locator("#ctl-active")).to_have_text("fpi")
    page.check('#ctl-form input[name="mode"][value="pi"]')
    page.fill('#ctl-gains input[data-field="pitch.kp0"]', "4.5")
    page.click("#ctl-apply")
    expect(page.locator("#ctl-active")).to_have_text("pi")
    expect(page.locator("#hl-controller")).to_have_text("pi")
    active = httpx.get(dashboard.server.api + "/controller", timeout=5).json()
    assert active["mode"] == "pi"
    assert active["pitch"]["kp0"] == 4.5
    # A file as `pedestal tune` writes it: the console takes its "controller" entry as is.
    tuned = {**active, "mode": "fpi"}
    tuned["azimuth"] = {**active["azimuth"], "ki0": 50.25}
    tuned_file = tmp_path / "tuned.json"
    tuned_file.write_text(json.dumps({"coding": "feature", "controller": tuned}))
    page.set_input_files("#ctl-file", str(tuned_file))
    expect(page.locator("#ctl-msg")).to_contain_text("loaded tuned.json: active mode fpi")
    expect(page.locator('#ctl-gains input[data-field="azimuth.ki0"]')).to_have_value("50.25")
    expect(page.locator("#ctl-values")).to_contain_text('"ki0": 50.25')
    page.click("#ctl-preset")
    expect(page.locator("#ctl-msg")).to_contain_text("preset Table III: active mode fpi")
    assert dashboard.console_log.errors == []


def test_a_recorded_session_downloads_as_csv_and_can_be_deleted(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.fill("#record-name", "dashboard download")
    page.click("#record-btn")
    expect(page.locator("#record-btn")).to_have_text(re.compile(r"Stop recording #\d+"))
    goto_via_form(page, 50, -5, 19)
    dashboard.wait_for_readout("ro-pitch", 50, 0.2)
    page.click("#record-btn")
    expect(page.locator("#record-btn")).to_have_text("Record")
    row = page.locator("#sessions-body tr", has_text="dashboard download")
    expect(row).to_contain_text("completed (manual)")
    with page.expect_download() as download_info:
        row.locator("a[data-format=csv]").click()
    download = download_info.value
    assert download.suggested_filename.endswith(".csv")
    text = Path(download.path()).read_text()
    rows = list(csv.reader(io.StringIO(text)))
    header = rows[0]
    assert any("pitch" in name for name in header)
    samples = [r for r in rows[1:] if r and not r[0].startswith("#")]
    assert len(samples) > 50
    # Delete asks first (in the row); once confirmed the session is gone from the list and the
    # server.
    session_id = row.get_attribute("data-session-id")
    row.get_by_role("button", name="Delete").click()
    row.get_by_role("button", name="Confirm delete").click()
    expect(page.locator("#sessions-msg")).to_have_text(f"deleted session {session_id}")
    expect(row).to_have_count(0)
    gone = httpx.get(f"{dashboard.server.api}/sessions/{session_id}", timeout=5)
    assert gone.status_code == 404
    assert dashboard.console_log.errors == []


def test_the_banner_shows_while_the_server_restarts_then_the_true_state(
    browser: Browser, tmp_path: Path
) -> None:
    with run_console(tmp_path / "first", **SERVER_SETTINGS) as first:
        port = int(first.base_url.rsplit(":", 1)[1])
        page, _ = open_dashboard(browser, first)
        page.select_option("#traj-kind", "paper-exp")
        page.click("#traj-check")
        expect(page.locator("#traj-check-result")).to_contain_text("check passed: paper-exp")
        expect(page.locator("#traj-start")).to_be_enabled()
        goto_via_form(page, 30, 20, 19)
        wait_for_readout(page, "ro-pitch", 30, 0.2)
    # The server is gone: the banner says so and no number is left on show.
    expect(page.locator("#banner")).to_be_visible()
    expect(page.locator("#conn-text")).to_have_text("disconnected")
    expect(page.locator("#ro-pitch")).to_have_text("—")
    expect(page.locator("#traj-start")).to_be_disabled()  # checked, but nobody to start it
    with run_console(tmp_path / "second", port=port, **SERVER_SETTINGS) as second:
        expect(page.locator("#banner")).to_be_hidden()
        expect(page.locator("#conn-text")).to_have_text("connected")
        # The restarted simulator rests at its start pose (45, 0), not at the 30 seen before.
        truth = httpx.get(second.api + "/state", timeout=5).json()
        assert abs(truth["pitch_deg"] - 30) > 5
        wait_for_readout(page, "ro-pitch", truth["pitch_deg"], 0.05)
        # The new server does not know the trajectory checked on the old one.
        expect(page.locator("#traj-check-result")).to_have_text(
            "the server restarted: check the trajectory again"
        )
        expect(page.locator("#traj-start")).to_be_disabled()
    page.context.close()


def test_with_a_token_the_page_needs_it_in_its_address(browser: Browser, tmp_path: Path) -> None:
    token = "dashboard-secret-1"
    with run_console(tmp_path / "data", token=token, **SERVER_SETTINGS) as secured:
        context = browser.new_context(viewport=VIEWPORT)
        page = context.new_page()
        page.goto(secured.base_url + "/")
        expect(page.locator("#banner")).to_be_visible(timeout=WAIT_MS)
        expect(page.locator("#banner-text")).to_contain_text("the server wants a token")
        page.goto(f"{secured.base_url}/?token={token}")
        expect(page.locator("#conn-text")).to_have_text("connected", timeout=WAIT_MS)
        goto_via_form(page, 50, 5, 19)
        expect(page.locator("#goto-msg")).to_contain_text("going to pitch 50.00°")
        wait_for_readout(page, "ro-pitch", 50, 0.2)
        context.close()
