"""The dashboard's unwind note (frontend_static/js/unwind.js) in Debian's chromium: a rotctld
client's P across the -180..180 seam forces a turn the long way round, and the status bar says
so until the turn ends."""

from __future__ import annotations

import re
import socket

import httpx
from playwright.sync_api import Browser, expect

from tests.backend.conftest import run_console, wait_for
from tests.frontend.test_dashboard import open_dashboard


def _ask(sock: socket.socket, line: bytes) -> bytes:
    sock.sendall(line)
    return sock.recv(100)


def test_a_forced_unwind_is_shown_until_it_ends(browser: Browser, tmp_path) -> None:
    # the simulated pedestal rests beside the seam already (no 179 deg approach to wait for)
    with run_console(tmp_path / "data", viser=False, sim_start_pitch_deg=40.0,
                     sim_start_azimuth_deg=179.0) as server:
        port = httpx.get(server.api + "/rotctld", timeout=5).json()["port"]

        def state() -> dict:
            return httpx.get(server.api + "/state", timeout=5).json()

        page, log = open_dashboard(browser, server)
        note = page.locator("#unwind-note")
        expect(note).to_be_hidden()
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            assert _ask(sock, b"P 179 40\n") == b"RPRT 0\n"
            wait_for(lambda: state()["mode"] == "hold", timeout_s=180)
            assert _ask(sock, b"P 181 40\n") == b"RPRT 0\n"
            expect(note).to_be_visible()
            expect(note).to_have_text(re.compile(r"unwinding 358° counter-clockwise .* s left"))
            wait_for(lambda: state()["mode"] == "hold", timeout_s=180)
        expect(note).to_be_hidden()
        assert not log.errors
        page.context.close()
