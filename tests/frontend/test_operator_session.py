"""What tripped a new operator in a whole session at 1366x768, each in Debian's
chromium against a real console (simulated board): the latched estop and its reset, the
readouts under the big digits, arrow keys in focused controls, chart axes and scales, the
approach of a trajectory, an estopped run in the list and its CSV, delete without a modal,
and the smaller items. The phone items are in ``test_phone.py``, the 3D view's in
``test_view3d.py``.

Waits are for conditions on the page with a generous bound against hanging, never
assertions about how long something took.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from playwright.sync_api import Browser, Page, expect

from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.frontend.test_dashboard import (
    SERVER_SETTINGS,
    WAIT_MS,
    goto_via_form,
    wait_for_readout,
)

DESKTOP = {"width": 1366, "height": 768}
CONFIRM_MS = 6000
"""How long a row asks "Confirm delete" (frontend_static/js/sessions.js)."""
GRID_RGB = np.array([0x2C, 0x35, 0x42])
"""The charts' grid and tick colour (charts.js, AXIS)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("operator"), **SERVER_SETTINGS) as running:
        yield running


def _open(browser: Browser, server: RunningConsole, *, held_clock: bool = False) -> Page:
    """The dashboard in a context of its own, connected; ``held_clock`` installs Playwright's
    clock first, for a test that holds the page's time."""
    context = browser.new_context(viewport=DESKTOP, accept_downloads=True)
    page = context.new_page()
    page.set_default_timeout(WAIT_MS)
    if held_clock:
        page.clock.install()
    page.goto(server.base_url + "/")
    expect(page.locator("#conn-text")).to_have_text("connected")
    return page


@pytest.fixture(scope="module")
def module_page(browser: Browser, server: RunningConsole) -> Iterator[Page]:
    page = _open(browser, server)
    yield page
    page.context.close()


@pytest.fixture
def page(module_page: Page, server: RunningConsole) -> Page:
    """The page on a machine at rest: any estop cleared, no motion, pitch and azimuth near
    (45, 0) so every test has room to move."""
    with server.client() as client:
        client.post("/reset").raise_for_status()
        client.post("/stop").raise_for_status()
        wait_for(lambda: client.get("/state").json()["mode"] in ("idle", "hold"))
    expect(module_page.locator("#mode-text")).to_have_text(re.compile("^(idle|hold)$"))
    module_page.locator("body").click(position={"x": 5, "y": 700})  # focus on nothing special
    return module_page


def state(server: RunningConsole) -> dict:
    return httpx.get(server.api + "/state", timeout=5).json()


def _run_start(row: np.ndarray, inside: int) -> int:
    """First column of the run of True that ``row`` holds around column ``inside`` (a grid
    line crossed by a trace is continued across a gap of up to 4 px, less than the 5 px
    between a label and its tick mark)."""
    x = inside
    while x > 0 and row[max(0, x - 4):x].any():
        x -= 1
    while x < inside and not row[x]:
        x += 1
    return x


def settle_at(page: Page, pitch_deg: float, azimuth_deg: float) -> None:
    goto_via_form(page, pitch_deg, azimuth_deg, 19)
    wait_for_readout(page, "ro-pitch", pitch_deg, 0.05)
    wait_for_readout(page, "ro-azimuth", azimuth_deg, 0.05)


# -- 6 and 12 (messages): a latched estop is stated, Reset confirms and clears old refusals ---


def test_a_latched_estop_has_a_banner_and_reset_confirms_and_clears_its_refusals(
    page: Page, server: RunningConsole
) -> None:
    expect(page.locator("#estop-banner")).to_be_hidden()
    page.click("#estop-btn")
    banner = page.locator("#estop-banner")
    expect(banner).to_be_visible()
    expect(banner).to_contain_text("ESTOP latched: both motors are off.")
    expect(banner).to_contain_text("press Reset")
    goto_via_form(page, 30, 10, 10)
    # The server's advice in the operator's words, and said once (no "refused (409): ... refused")
    expect(page.locator("#goto-msg")).to_have_text(
        "goto refused: estop is latched; press Reset (409)"
    )
    page.click("#estop-banner-reset")
    expect(banner).to_be_hidden()
    expect(page.locator("#notice")).to_contain_text("estop cleared: mode idle, motors off")
    expect(page.locator("#goto-msg")).to_have_text("")
    assert state(server)["mode"] == "idle"


# -- 7 and 12 (arrival): the goal, how far to go and the tracking error apart ----------------


def test_the_digits_show_goal_and_distance_to_go_apart_from_the_tracking_error(
    page: Page, server: RunningConsole
) -> None:
    settle_at(page, 45, 0)
    goto_via_form(page, 60, 0, 2)  # 15 degrees at 2 deg/s: seconds of travel to look at
    page.wait_for_function(
        "parseFloat(document.getElementById('ro-pitch').textContent) > 47"
    )
    shown = page.evaluate(
        """() => ['ro-pitch', 'ro-pitch-target', 'ro-pitch-togo', 'ro-pitch-error']
               .map((id) => parseFloat(document.getElementById(id).textContent))"""
    )
    pitch, goal, to_go, error = shown
    assert goal == 60.0
    assert to_go == pytest.approx(goal - pitch, abs=0.011)
    assert to_go > 1.0 and abs(error) < 1.0  # far from the goal, close to the ramp
    big = page.locator("#readouts .big").first
    expect(big).to_contain_text("to go")
    expect(big).to_contain_text("tracking error")
    expect(page.locator("#goto-msg")).to_contain_text(
        re.compile(r"^arrived at pitch (59\.9\d|60\.0\d)°, azimuth -?0\.0\d° \(mode hold\)$"),
        timeout=60_000,
    )


# -- 5: arrow keys jog even when a slider, a select or a radio has the focus -----------------


@pytest.mark.parametrize(
    "control, read",
    [
        ("#jog-rate", "el => el.value"),
        ("#chart-window", "el => el.value"),
        ('#ctl-form input[name="mode"]:checked', "el => el.value"),
    ],
)
def test_an_arrow_key_in_a_focused_slider_select_or_radio_jogs_and_leaves_it_alone(
    page: Page, server: RunningConsole, control: str, read: str
) -> None:
    settle_at(page, 45, 0)
    target = page.locator(control)
    target.focus()
    before = target.evaluate(read)
    page.keyboard.down("ArrowRight")
    expect(page.locator("#mode-text")).to_have_text("jog")
    expect(page.locator("#jog-az-cw")).to_have_class(re.compile(r"\bheld\b"))  # 12: lit
    page.keyboard.up("ArrowRight")
    expect(page.locator("#mode-text")).to_have_text("hold")
    page.keyboard.press("ArrowDown")
    assert target.evaluate(read) == before


# -- 12: Space on a focused pad button, and jogging into the envelope's edge -----------------


def test_space_on_a_focused_pad_button_jogs_and_the_envelope_edge_is_announced(
    page: Page, server: RunningConsole
) -> None:
    settle_at(page, 86, 0)
    page.fill("#jog-rate", "10")
    page.focus("#jog-pitch-up")
    page.keyboard.down(" ")
    expect(page.locator("#mode-text")).to_have_text("jog")
    expect(page.locator("#jog-msg")).to_have_text(
        "pitch stopped at its upper limit 90°: jog the other way"
    )
    page.keyboard.up(" ")
    expect(page.locator("#mode-text")).to_have_text("hold")
    # the reference stops at 90; the pose behind it settles within the speed loop's overshoot
    # (90.021 seen on a quiet machine), far inside the 3 deg fault margin
    assert state(server)["pitch_deg"] <= 90.1
    # Enter held on a focused pad button jogs too, and lights it
    page.focus("#jog-pitch-down")
    page.keyboard.down("Enter")
    expect(page.locator("#mode-text")).to_have_text("jog")
    expect(page.locator("#jog-pitch-down")).to_have_class(re.compile(r"\bheld\b"))
    page.keyboard.up("Enter")
    expect(page.locator("#mode-text")).to_have_text("hold")


# -- 2 and 11: y axis labels whole, no zoom onto the dither at rest --------------------------


def test_chart_axis_labels_keep_their_sign_and_the_scale_at_rest_spans_a_degree(
    page: Page, server: RunningConsole
) -> None:
    settle_at(page, 44.998, -123.37)  # labels as long as "-123.37", off the grid lines
    page.select_option("#chart-window", "10")
    page.wait_for_timeout(11_000)  # the 10 s window holds only the pedestal at rest
    canvas = page.locator("#chart-azimuth canvas")
    from matplotlib import image as mpimg

    img = np.round(np.asarray(mpimg.imread(io.BytesIO(canvas.screenshot()), format="png")) * 255)
    # Where the horizontal grid lines (and their tick marks) start is where the y axis ends:
    # the labels are drawn right-aligned, a gap of 5 px short of it.
    grid = np.all(np.abs(img[..., :3] - GRID_RGB) <= 8, axis=2)
    rows = grid.sum(axis=1) > 0.3 * grid.shape[1]
    assert rows.any(), "no grid line found in the azimuth chart"
    axis_px = min(_run_start(row, int(0.4 * grid.shape[1])) for row in grid[rows])
    label_px = page.evaluate(
        """() => { const c = document.createElement('canvas').getContext('2d');
                   c.font = '12px system-ui, -apple-system, sans-serif';
                   return c.measureText('-123.4').width; }"""
    )
    assert axis_px >= label_px + 5, f"a {label_px:.0f} px label in a {axis_px} px axis: cut"
    spans = page.evaluate(
        """() => Object.fromEntries(Object.entries(window.pedestal.charts)
              .map(([k, u]) => [k, u.scales.y.max - u.scales.y.min]))"""
    )
    assert spans["pitch"] >= 1.0 and spans["azimuth"] >= 1.0 and spans["error"] >= 0.1, spans


# -- 12: Pause says so, Resume does not look disabled ----------------------------------------


def test_paused_charts_say_so_and_resume_looks_like_a_button_to_press(page: Page) -> None:
    expect(page.locator("#charts-paused")).to_be_hidden()
    page.click("#chart-pause")
    expect(page.locator("#charts-paused")).to_be_visible()
    expect(page.locator("#charts-paused")).to_contain_text("press Resume")
    button = page.locator("#chart-pause")
    expect(button).to_have_text("Resume ▶")
    assert button.evaluate("el => getComputedStyle(el).opacity") == "1"
    page.click("#chart-pause")
    expect(page.locator("#charts-paused")).to_be_hidden()


# -- 9: the approach is announced; the preview's colours are its own -------------------------


def test_the_check_announces_the_approach_to_the_envelope_edge_in_the_previews_own_colours(
    page: Page,
) -> None:
    settle_at(page, 45, 0)
    page.select_option("#traj-kind", "paper-exp")
    page.click("#traj-check")
    result = page.locator("#traj-check-result")
    expect(result).to_contain_text("check passed: paper-exp")
    expect(result).to_contain_text(re.compile(
        r"Start first drives from pitch 4[45]\.\d\d°, azimuth -?0\.\d\d° to the first pose, "
        r"pitch 90\.00°, azimuth -?\d+\.\d\d° \(pitch at the envelope's edge\), then runs"
    ))
    expect(page.locator("#traj-preview canvas")).to_have_count(1)
    colours = page.evaluate(
        """() => ['#traj-preview', '#chart-pitch'].map((id) =>
              [...document.querySelectorAll(`${id} .u-series`)]
                .filter((row) => row.querySelector('.u-label')?.textContent !== 't')
                .map((row) => getComputedStyle(row.querySelector('.u-marker')).borderColor))"""
    )
    preview, live = colours
    assert len(preview) == 2 and len(live) == 2
    assert not set(preview) & set(live), colours


def _grid_lines(mask: np.ndarray) -> int:
    """Runs of consecutive True in ``mask`` (a grid line drawn 1-2 px wide is one line)."""
    return int(np.count_nonzero(np.diff(mask.astype(np.int8), prepend=0) == 1))


def test_the_previews_axes_have_more_than_two_ticks(page: Page) -> None:
    """The preview of a sine is read off its axes: at least three ticks (grid lines) on each,
    counted in the pixels chromium drew, not in uPlot's own bookkeeping."""
    page.select_option("#traj-kind", "sine")
    page.fill("#traj-duration_s", "20")
    page.click("#traj-check")
    expect(page.locator("#traj-check-result")).to_contain_text("check passed: sine")
    canvas = page.locator("#traj-preview canvas")
    expect(canvas).to_have_count(1)
    from matplotlib import image as mpimg

    img = np.round(np.asarray(mpimg.imread(io.BytesIO(canvas.screenshot()), format="png")) * 255)
    grid = np.all(np.abs(img[..., :3] - GRID_RGB) <= 8, axis=2)
    rows = grid.sum(axis=1) > 0.3 * grid.shape[1]  # a horizontal line: a tick of the y axis
    cols = grid.sum(axis=0) > 0.3 * grid.shape[0]  # a vertical one: a tick of t
    y_ticks, t_ticks = _grid_lines(rows), _grid_lines(cols)
    assert y_ticks >= 3 and t_ticks >= 3, f"{y_ticks} ticks on the y axis, {t_ticks} on t"


# -- 8 and 12 (CSV): an estopped run says so; its CSV counts from its start, with a phase ----


def test_an_estopped_run_is_listed_as_estopped_and_its_csv_holds_the_stop(
    page: Page, server: RunningConsole
) -> None:
    page.select_option("#traj-kind", "sine")
    page.fill("#traj-duration_s", "20")
    page.click("#traj-check")
    expect(page.locator("#traj-check-result")).to_contain_text("check passed: sine")
    page.click("#traj-start")
    page.wait_for_function("document.getElementById('traj-progress').value > 0.05")
    page.keyboard.press("Escape")
    expect(page.locator("#mode-text")).to_have_text("estop")
    row = page.locator("#sessions-body tr").first
    expect(row).to_contain_text("estopped (trajectory)")
    expect(row).to_contain_text("trajectory ended: mode estop")
    expect(row).not_to_contain_text("completed")
    expect(page.locator("table.sessions thead")).to_contain_text("ITAE measured pitch / az (°·s²)")
    expect(page.locator("table.sessions thead")).to_contain_text("ITAE true pitch / az")
    with page.expect_download() as info:
        row.locator("a[data-format=csv]").click()
    rows = list(csv.DictReader(io.StringIO(Path(info.value.path()).read_text())))
    assert float(rows[0]["t_s"]) == 0.0
    assert float(rows[1]["t_s"]) > 0.0 and float(rows[0]["loop_t_s"]) > 0.0
    phases = [r["phase"] for r in rows]
    assert phases[0] in ("approach", "running") and "running" in phases
    assert phases[-1] == "estop"
    last = rows[-1]
    assert float(last["voltage1_v"]) == 0.0 and float(last["voltage2_v"]) == 0.0


# -- 10: delete asks in the row, not with a modal that blocks the estop ----------------------


def test_delete_asks_in_the_row_and_the_estop_still_works_meanwhile(
    browser: Browser, server: RunningConsole
) -> None:
    """On its own page, whose clock the test holds still while the row asks: the question
    lapses after a few seconds of the page's time, and the steps between the two presses
    took longer than that on a loaded machine (under CI). Held, it lapses only when the test
    lets the page's time run."""
    page = _open(browser, server, held_clock=True)
    dialogs: list[str] = []

    def on_dialog(dialog) -> None:  # a modal would block the page: note it, then dismiss
        dialogs.append(dialog.message)
        dialog.dismiss()

    page.on("dialog", on_dialog)
    try:
        page.fill("#record-name", "to be deleted")
        page.click("#record-btn")
        expect(page.locator("#record-btn")).to_have_text(re.compile(r"Stop recording #\d+"))
        page.click("#record-btn")
        row = page.locator("#sessions-body tr", has_text="to be deleted")
        expect(row).to_contain_text("completed (manual)")
        session_id = row.get_attribute("data-session-id")
        page.clock.pause_at(page.evaluate("Date.now()") + 1000)  # the page's time stands
        row.get_by_role("button", name="Delete").click()
        expect(row.get_by_role("button", name="Confirm delete")).to_be_visible()
        page.click("#estop-btn")  # the page is not blocked: the estop acts at once
        assert wait_for(lambda: state(server)["mode"] == "estop")
        # the list re-rendered meanwhile (a reload, as a recording's end or a reconnection
        # does) still asks in the row
        before = row.element_handle()
        page.click("#sessions-refresh")
        page.wait_for_function("el => !el.isConnected", arg=before)
        expect(row.get_by_role("button", name="Confirm delete")).to_be_visible()
        # the question lapses with the page's time, in the row drawn since
        page.clock.run_for(CONFIRM_MS + 500)
        expect(row.get_by_role("button", name="Delete")).to_be_visible()
        row.get_by_role("button", name="Delete").click()
        row.get_by_role("button", name="Confirm delete").click()
        expect(page.locator("#sessions-msg")).to_have_text(f"deleted session {session_id}")
        assert dialogs == []
    finally:
        page.context.close()


# -- 12: "1e" is not a number, not a missing value -------------------------------------------


def test_an_unfinished_number_is_called_not_a_number(page: Page) -> None:
    page.fill("#goto-azimuth", "")
    page.locator("#goto-azimuth").press_sequentially("1e")
    expect(page.locator("#goto-azimuth-error")).to_have_text("azimuth is not a number")
    expect(page.locator("#goto-btn")).to_be_disabled()
    page.fill("#goto-azimuth", "10")
    expect(page.locator("#goto-azimuth-error")).to_be_hidden()


# -- 12: loop health: the achieved rate, and p99 coloured against the period -----------------


def test_loop_health_shows_the_achieved_rate_and_colours_a_slow_p99(
    page: Page, server: RunningConsole
) -> None:
    expect(page.locator("#hl-rate")).to_have_text(re.compile(r"^200 Hz set · \d+\.\d achieved$"))
    levels = page.evaluate(
        """() => import('/js/status.js').then((m) => [5.4, 10, 29].map((p99) =>
              m.loopHealth({ rate_hz: 200, period_p99_ms: p99 })))"""
    )
    assert levels == ["ok", "warn", "bad"]
    expect(page.locator("#hl-p99")).to_have_attribute("data-level", re.compile("^(ok|warn|bad)$"))
    # The cell's colour is the level's: a "bad" p99 is not left in the muted text colour.
    colours = page.locator("#hl-p99").evaluate(
        """(el) => ['ok', 'warn', 'bad'].map((level) => {
              el.dataset.level = level;  // one task: no state frame can redo it meanwhile
              return getComputedStyle(el).backgroundColor;
           })"""
    )
    assert colours == ["rgba(0, 0, 0, 0)", "rgb(210, 153, 34)", "rgb(248, 81, 73)"]


# -- 12: scrolled into view below the sticky part, and the passes card styled ----------------


def test_content_scrolled_into_view_lands_below_the_sticky_readouts(page: Page) -> None:
    for card in ("#sessions", "#controller", "#passes"):
        page.locator(card).evaluate("el => el.scrollIntoView()")
        top_bottom = page.locator("#top").evaluate("el => el.getBoundingClientRect().bottom")
        card_top = page.locator(card).evaluate("el => el.getBoundingClientRect().top")
        assert card_top >= top_bottom, (card, card_top, top_bottom)
    page.evaluate("window.scrollTo(0, 0)")


def test_the_passes_card_is_styled_with_all_four_compass_points(page: Page) -> None:
    header = page.locator("table.passes th").first
    assert float(header.evaluate("el => parseFloat(getComputedStyle(el).paddingRight)")) >= 6
    assert page.locator("#passes-form").evaluate("el => getComputedStyle(el).display") == "flex"
    # N, E, S, W drawn in the console's light text colour near the plot's four edges.
    lit = page.evaluate(
        """() => {
            const c = document.getElementById('passes-polar');
            const ctx = c.getContext('2d');
            const s = c.width;
            const bright = (x, y) => {
              const d = ctx.getImageData(x - 5, y - 6, 11, 12).data;
              for (let i = 0; i < d.length; i += 4) if (d[i] > 180 && d[i + 3] > 200) return true;
              return false;
            };
            return { N: bright(s / 2, 6), E: bright(s - 6, s / 2), S: bright(s / 2, s - 6),
                     W: bright(6, s / 2) };
        }"""
    )
    assert lit == {"N": True, "E": True, "S": True, "W": True}


def test_desktop_screenshot(page: Page, artifacts_dir: Path) -> None:
    page.evaluate("window.scrollTo(0, 0)")
    page.screenshot(path=str(artifacts_dir / "dashboard-1366x768.png"))
    page.screenshot(path=str(artifacts_dir / "dashboard-1366x768-full.png"), full_page=True)


# -- what an operator is shown besides: an activity log and a sky plot of the pointing -------


def test_the_activity_log_holds_the_estop_the_refusal_and_the_reset_in_order(
    page: Page, server: RunningConsole
) -> None:
    page.click("#activity-clear")
    page.click("#estop-btn")
    goto_via_form(page, 30, 10, 10)
    expect(page.locator("#goto-msg")).to_contain_text("estop is latched")
    page.click("#reset-btn")
    expect(page.locator("#notice")).to_contain_text("estop cleared")
    lines = page.locator("#activity-list li")
    expect(lines.first).to_contain_text("estop cleared: mode idle, motors off")
    texts = [t.split(maxsplit=1)[1] for t in lines.all_inner_texts()][::-1]  # oldest first
    assert re.fullmatch(r"mode\s+(idle|hold) → estop", texts[0]), texts
    assert any(re.search(r"go to\s+goto refused: estop is latched; press Reset", t) for t in texts)
    assert re.fullmatch(r"mode\s+estop → idle", texts[-2]), texts
    with page.expect_download() as info:
        page.click("#activity-save")
    saved = Path(info.value.path()).read_text().splitlines()
    assert len(saved) == len(texts)
    _, kind, text = saved[-1].split("\t")
    assert kind == "status" and text.startswith("estop cleared: mode idle")


def test_the_sky_plot_puts_the_dish_where_it_points(page: Page) -> None:
    settle_at(page, 10, 90)  # low in the east
    # polarXY: the horizon 12 px inside the rim, the zenith at the centre; east to the right
    size = 120
    r = (size / 2 - 12) * (90 - 10) / 90
    blue = page.evaluate(
        """([x, y]) => {
            const d = document.getElementById('sky').getContext('2d')
              .getImageData(Math.round(x) - 1, Math.round(y) - 1, 3, 3).data;
            return [d[0], d[1], d[2]];
        }""",
        [size / 2 + r, size / 2],
    )
    assert blue[2] > 200 and blue[0] < 120, blue  # the dish's blue (#4aa3ff)
    centre = page.evaluate(
        "() => [...document.getElementById('sky').getContext('2d').getImageData(59, 59, 3, 3).data]"
    )
    assert max(centre[2::4]) < 100  # nothing at the zenith
