"""The 3D view's doors: viser's WebSocket handshake passes the console's Host and
Origin policy, the view binds loopback, and with a token its panel cannot command."""

from __future__ import annotations

import pytest
import viser
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from tests.backend.conftest import run_console

VIEW_ON = {"viser": True, "viser_port": 0}
PROTOCOL = [Subprotocol(f"viser-v{viser.__version__}")]


def _open(port: int, **headers: str):
    return connect(f"ws://127.0.0.1:{port}/", subprotocols=PROTOCOL,
                   additional_headers=headers, open_timeout=20)


def _closed_by_server(ws) -> int:
    with pytest.raises(ConnectionClosed) as closed:
        while True:
            ws.recv(timeout=20)
    return closed.value.rcvd.code if closed.value.rcvd else -1


def test_a_page_on_another_origin_or_a_rebound_host_is_closed_before_any_message(tmp_path):
    with run_console(tmp_path / "d", **VIEW_ON) as console:
        viewer = console.app.state.viewer
        with _open(viewer.port, Origin="http://evil.example") as ws:
            assert _closed_by_server(ws) == 1008
        with _open(viewer.port, Host="evil.example", Origin="http://evil.example") as ws:
            assert _closed_by_server(ws) == 1008
        with _open(viewer.port, Origin=f"http://127.0.0.1:{viewer.port}") as ws:
            assert ws.recv(timeout=20)  # the view's own page: scene messages arrive
        with _open(viewer.port) as ws:  # no Origin: not a browser (a script on this host)
            assert ws.recv(timeout=20)


def test_with_a_token_the_view_binds_loopback_and_its_panel_cannot_command(tmp_path):
    with run_console(tmp_path / "d", token="correct-horse-battery", **VIEW_ON) as console:
        viewer = console.app.state.viewer
        assert viewer.host == "127.0.0.1"
        for handle in (viewer.panel.goto_button, viewer.panel.stop_button):
            assert handle.disabled is True
