"""The token: off by default on 127.0.0.1; when set, every API request and the WebSocket must
carry it (401 otherwise); binding beyond loopback without one is refused at start-up."""

from __future__ import annotations

import json
import subprocess
import sys

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from backend.api.security import ws_token_subprotocol
from backend.app import create_app
from backend.settings import SettingsError, load_settings

TOKEN = "correct-horse-battery"


def test_without_a_token_the_api_is_open_on_loopback(console):
    assert console.settings.host == "127.0.0.1"
    assert httpx.get(console.api + "/state").status_code == 200


def test_with_a_token_requests_without_it_or_with_a_wrong_one_get_401(console_factory):
    c = console_factory(token=TOKEN)
    assert httpx.get(c.api + "/state").status_code == 401
    assert httpx.post(c.api + "/estop").status_code == 401
    wrong = httpx.get(c.api + "/state", headers={"Authorization": "Bearer nope-nope-nope"})
    assert wrong.status_code == 401
    assert httpx.get(c.base_url + "/openapi.json").status_code == 401
    ok = httpx.get(c.api + "/state", headers={"Authorization": f"Bearer {TOKEN}"})
    assert ok.status_code == 200 and ok.json()["mode"] == "idle"
    # a refused command did nothing
    assert ok.json()["mode"] != "estop"


def test_with_a_token_the_websocket_needs_it_in_a_header_or_a_subprotocol(console_factory):
    c = console_factory(token=TOKEN)
    for url in (c.ws_url, c.ws_url + f"?token={TOKEN}"):  # never in the address
        with pytest.raises(InvalidStatus) as refused:
            connect(url)
        assert refused.value.response.status_code == 401
    with connect(c.ws_url, additional_headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "state"
    protocols = [Subprotocol("pedestal"), Subprotocol(ws_token_subprotocol(TOKEN))]
    with connect(c.ws_url, subprotocols=protocols) as ws:
        assert ws.subprotocol == "pedestal"  # the token is never echoed
        assert json.loads(ws.recv(timeout=10))["type"] == "state"


def test_the_token_in_the_query_string_opens_no_http_route(console_factory):
    c = console_factory(token=TOKEN)
    assert httpx.get(c.api + f"/state?token={TOKEN}").status_code == 401
    assert httpx.post(c.api + f"/estop?token={TOKEN}").status_code == 401


def test_the_dashboard_files_are_served_without_the_token(console_factory):
    c = console_factory(token=TOKEN)
    page = httpx.get(c.base_url + "/")
    assert page.status_code == 200 and "<html" in page.text.lower()


def test_binding_beyond_loopback_without_a_token_is_refused_saying_how_to_set_one(tmp_path):
    settings = load_settings({"host": "0.0.0.0", "data_dir": tmp_path}, env={})
    with pytest.raises(SettingsError) as refused:
        create_app(settings)
    message = str(refused.value)
    assert "--token" in message and "PEDESTAL_TOKEN" in message and "0.0.0.0" in message


def test_pedestal_serve_refuses_a_public_bind_without_a_token_with_status_2(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--host", "0.0.0.0", "--port", "0",
         "--data-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": "."},
    )
    assert result.returncode == 2
    assert "refusing to bind" in result.stderr and "--token" in result.stderr
