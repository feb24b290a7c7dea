"""Cross-origin requests in a real browser: a web page on another origin (or one that rebinds
its DNS name to 127.0.0.1) can neither create nor start a trajectory, nor stop, estop, reset,
goto or jog the pedestal, with the default settings (no token) and the trajectory's real id in
hand.

The attacker's page comes from a second HTTP server on 127.0.0.1 (another port, so another
origin); its script sends what a hostile page can send without a CORS preflight (``no-cors``
POSTs with ``text/plain`` bodies) and opens the telemetry WebSocket to jog. The outcome is read
from the console itself, not from the page (a ``no-cors`` answer is opaque to it)."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import httpx
import pytest
from playwright.sync_api import Browser, sync_playwright

from tests.backend.conftest import RunningConsole, run_console, wait_for
from tests.frontend.conftest import CHROMIUM_ARGS, _chromium_or_skip

ATTACK_JS = """
async ([base, trajectoryId]) => {
  const out = {};
  const post = async (name, path, body) => {
    try {
      await fetch(base + path, {method: "POST", mode: "no-cors", body,
                                headers: body ? {"Content-Type": "text/plain"} : {}});
      out[name] = "sent";
    } catch (err) { out[name] = "network error"; }
  };
  await post("create", "/api/v1/trajectories", "t_s,pitch_deg,azimuth_deg\\n0,45,0\\n5,50,0\\n");
  await post("start", `/api/v1/trajectories/${trajectoryId}/start`);
  await post("goto", "/api/v1/goto", JSON.stringify({pitch_deg: 20, azimuth_deg: 0}));
  await post("stop", "/api/v1/stop");
  await post("estop", "/api/v1/estop");
  await post("reset", "/api/v1/reset");
  out.ws = await new Promise((resolve) => {
    const ws = new WebSocket(base.replace("http", "ws") + "/api/v1/ws");
    ws.onopen = () => {
      ws.send(JSON.stringify({type: "jog", pitch_rate_deg_s: 5, azimuth_rate_deg_s: 0}));
      ws.send(JSON.stringify({type: "estop"}));
      resolve("opened");
    };
    ws.onclose = () => resolve("refused");
  });
  return out;
}
"""


class _AttackerPage(BaseHTTPRequestHandler):
    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        body = b"<!doctype html><title>cat pictures</title><p>nothing to see"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture
def attacker() -> Iterator[str]:
    server = ThreadingHTTPServer(("127.0.0.1", 0), _AttackerPage)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture
def console(tmp_path) -> Iterator[RunningConsole]:
    with run_console(tmp_path / "data") as running:
        yield running


def _state(http: httpx.Client) -> dict:
    return http.get("/state").json()


def _stored(console: RunningConsole) -> int:
    return len(console.app.state.console.commands.trajectories._items)


def _attack_from(browser: Browser, page_url: str, target: str, trajectory_id: str) -> dict:
    page = browser.new_page()
    try:
        page.goto(page_url)
        return page.evaluate(ATTACK_JS, [target, trajectory_id])
    finally:
        page.close()


def _check_nothing_happened(console: RunningConsole, http: httpx.Client, browser: Browser,
                            page_url: str, target: str) -> None:
    trajectory = http.post("/trajectories", json={"kind": "point-to-point",
                                                  "start": {"pitch_deg": 45, "azimuth_deg": 0},
                                                  "end": {"pitch_deg": 50, "azimuth_deg": 0}})
    tid = trajectory.json()["id"]
    assert http.post("/goto", json={"pitch_deg": 60, "azimuth_deg": 0,
                                    "max_rate_deg_s": 0.5}).status_code == 202
    stored = _stored(console)
    result = _attack_from(browser, page_url, target, tid)
    assert result["ws"] == "refused", result
    state = _state(http)
    assert state["mode"] == "goto" and state["goal"]["pitch_deg"] == 60  # not stopped/estopped
    assert http.get(f"/trajectories/{tid}").json()["status"] == "ready"  # not started
    assert _stored(console) == stored  # nothing created
    # reset cannot clear the operator's estop either
    http.post("/estop")
    _attack_from(browser, page_url, target, tid)
    assert _state(http)["mode"] == "estop"
    http.post("/reset")
    wait_for(lambda: _state(http)["mode"] == "idle")


def test_a_page_on_another_origin_cannot_start_stop_reset_or_jog(console, attacker) -> None:
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=_chromium_or_skip(), args=CHROMIUM_ARGS)
        try:
            with console.client() as http:
                _check_nothing_happened(console, http, browser, attacker + "/cats.html",
                                        console.base_url)
        finally:
            browser.close()


def test_a_page_that_rebinds_its_name_to_loopback_cannot_either(console) -> None:
    """DNS rebinding: the page is on evil.test:PORT, whose name then resolves to 127.0.0.1, so
    its requests are same-origin for the browser; the console refuses the Host."""
    port = console.base_url.rsplit(":", 1)[1]
    rebound = f"http://evil.test:{port}"
    args = [*CHROMIUM_ARGS, "--host-resolver-rules=MAP evil.test 127.0.0.1"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=_chromium_or_skip(), args=args)
        context = browser.new_context()
        # the attacker's first answer for evil.test (before the rebinding) is its own page
        context.route(f"{rebound}/cats.html", lambda route: route.fulfill(
            status=200, content_type="text/html", body="<!doctype html><p>cats"))
        try:
            with console.client() as http:
                assert httpx.get(console.api + "/state", headers={
                    "Host": f"evil.test:{port}"}).status_code == 403
                _check_nothing_happened(console, http, context, rebound + "/cats.html", rebound)
        finally:
            context.close()
            browser.close()
