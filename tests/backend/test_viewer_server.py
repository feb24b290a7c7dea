"""The 3D view as part of the real service: started and stopped by the lifespan, its port in
GET /api/v1/config, its page served over HTTP, and its scene following a goto."""

from __future__ import annotations

import asyncio
import math
import re
import socket

import httpx
import numpy as np
import pytest
import viser
from viser.transforms import SO3

from backend.app import build_console
from backend.cli import build_parser
from backend.cli.serve_cmd import flag_values
from backend.settings import SettingsError, load_settings
from backend.viewer.panel import ViewerPanel
from backend.viewer.poses import MM_PER_UNIT
from pedestal_core.geometry import TABLE_IV
from tests.backend.conftest import run_console, wait_for

VIEW_ON = {"viser": True, "viser_port": 0}


def _viewer(console):
    """The running Viewer of a console started in this process (the lifespan's component)."""
    return console.app.state.viewer


def _to_world(*chain, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    p = np.asarray(point, dtype=np.float64)
    for handle in reversed(chain):
        p = SO3(np.asarray(handle.wxyz)).apply(p) + np.asarray(handle.position)
    return p


def _scene_attitude_deg(nodes) -> tuple[float, float]:
    """(elevation, bearing) of the boresight ray, composed from the scene's handles."""
    start, end = np.asarray(nodes.boresight.points[0], dtype=np.float64)
    chain = (nodes.root, nodes.column, nodes.platform, nodes.boresight)
    v = _to_world(*chain, point=end) - _to_world(*chain, point=start)
    return (
        math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))),
        math.degrees(math.atan2(v[0], v[1])),
    )


@pytest.fixture
def console(tmp_path):
    with run_console(tmp_path / "data", **VIEW_ON) as running:
        yield running


def test_config_reports_the_viser_port_actually_bound_and_the_page_is_served(console):
    with console.client() as http:
        viser_config = http.get("/config").json()["viser"]
    assert viser_config["enabled"] is True
    port = viser_config["port"]
    assert isinstance(port, int) and port > 0
    # names this run of the viser server: a page that showed another one reloads the view
    assert re.fullmatch(r"[0-9a-f]{16}", viser_config["instance"])
    assert viser_config["pixel_ratio"] is None  # unset: the screen's own
    page = httpx.get(f"http://127.0.0.1:{port}/", timeout=10.0)
    assert page.status_code == 200
    assert "text/html" in page.headers["content-type"]
    assert '<div id="root"></div>' in page.text or "viser" in page.text.lower()


def test_the_scene_follows_a_goto_with_the_ghost_at_the_goal_until_it_arrives(console):
    viewer = _viewer(console)
    with console.client() as http:
        assert http.post("/goto", json={"pitch_deg": 25.0, "azimuth_deg": 70.0}).status_code == 202
        ghost = wait_for(lambda: viewer.scene.ghost.root.visible and viewer.scene.ghost)
        elevation, bearing = _scene_attitude_deg(ghost)
        assert elevation == pytest.approx(25.0, abs=1e-6)
        assert bearing == pytest.approx(70.0, abs=1e-6)
        state = wait_for(lambda: (s := http.get("/state").json())["mode"] == "hold" and s)

    def shown() -> bool:
        shown_pitch = viewer.scene.state.pitch_deg
        return shown_pitch is not None and abs(shown_pitch - state["pitch_deg"]) < 0.01

    wait_for(shown)
    elevation, bearing = _scene_attitude_deg(viewer.scene.actual)
    # viser keeps a pose update only beyond numpy.allclose of the last one (rtol 1e-5):
    # the last creeping ticks of the approach may sit below that, hence 0.01 deg here.
    assert elevation == pytest.approx(state["pitch_deg"], abs=0.01)
    assert bearing == pytest.approx(state["azimuth_deg"], abs=0.01)
    assert viewer.scene.ghost.root.visible is False
    nodes = viewer.scene.actual

    def rod_mm() -> float:
        ball = _to_world(nodes.root, nodes.slider_d, nodes.ball_d)
        hinge = _to_world(nodes.root, nodes.column, nodes.platform, nodes.hinge_p2)
        return float(np.linalg.norm(hinge - ball) * MM_PER_UNIT)

    # the view assigns the platform's and the sliders' poses one after the other, letting go
    # of the GIL between them (set_poses): a read in between, while the last ticks still
    # creep, mixes two ticks (once 147.736 mm). Consistent reads come within a few polls;
    # a wrong rod never comes
    wait_for(lambda: rod_mm() == pytest.approx(TABLE_IV.L_mm, abs=1e-2))


def test_the_panel_numbers_show_the_state(console):
    viewer = _viewer(console)
    wait_for(lambda: "mode" in viewer.panel.numbers.content)
    assert "theta1 (D)" in viewer.panel.numbers.content


def test_the_configured_pixel_ratio_is_in_the_config_and_out_of_range_is_refused(tmp_path):
    with run_console(tmp_path / "data", viser_pixel_ratio=0.5, **VIEW_ON) as console:
        with console.client() as http:
            assert http.get("/config").json()["viser"]["pixel_ratio"] == 0.5
    for bad, limit in (("0", "greater than 0"), ("4.5", "less than or equal to 4")):
        with pytest.raises(SettingsError, match=rf"viser_pixel_ratio = '{bad}' .*{limit}"):
            load_settings(env={"PEDESTAL_VISER_PIXEL_RATIO": bad})


def test_with_no_viser_config_says_the_view_is_off(tmp_path):
    with run_console(tmp_path / "data", viser=False) as console:
        with console.client() as http:
            viser_config = http.get("/config").json()["viser"]
        assert viser_config == {
            "enabled": False, "port": None, "instance": None, "pixel_ratio": None
        }
        assert console.app.state.viewer is None


def test_the_view_stops_with_the_service_and_frees_its_port(tmp_path):
    with run_console(tmp_path / "data", **VIEW_ON) as console:
        port = _viewer(console).port
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # raises OSError if the view still held it


def test_serve_flags_reach_the_settings():
    args = build_parser().parse_args(["serve", "--viser-port", "0", "--no-viser"])
    settings = load_settings(flag_values(args), env={})
    assert (settings.viser, settings.viser_port) == (False, 0)
    args = build_parser().parse_args(["serve"])
    settings = load_settings(flag_values(args), env={})
    assert (settings.viser, settings.viser_port) == (True, 8080)


def test_a_viser_port_out_of_range_is_refused_naming_the_setting():
    args = build_parser().parse_args(["serve", "--viser-port", "70000"])
    with pytest.raises(ValueError, match="viser_port = 70000"):
        load_settings(flag_values(args), env={})


def test_beyond_loopback_the_panel_cannot_command(tmp_path):
    """viser has no login: a view served beyond loopback gets disabled inputs and buttons."""
    console = build_console(load_settings({"data_dir": tmp_path}, env={}))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    loop = asyncio.new_event_loop()
    try:
        panel = ViewerPanel(
            server,
            commands=console.commands,
            geometry=console.geometry,
            service_loop=loop,
            allow_commands=False,
        )
        handles = (panel.estop_button, panel.goto_button, panel.stop_button, panel.pitch,
                   panel.azimuth)
        for handle in handles:
            assert handle.disabled is True
        assert "Commands are off" in panel.status.content
    finally:
        server.stop()
        loop.close()
