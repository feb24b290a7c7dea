"""viser's browser client served by the console itself, at ``/view3d/``.

The dashboard embeds the 3D view in an iframe. Loaded from viser's own port the frame is
another origin, and a keydown inside it (Esc after a click to turn the camera) never reaches
the dashboard: the estop key and the arrow-key jog would be dead while the view has the focus.
Served from the console's origin instead, the frame is same-origin and the dashboard listens
to its keys (``frontend_static/js/view3d.js``). The client is viser's own single-file build,
unchanged; ``?websocket=ws://HOST:PORT`` (a parameter of viser's client) points it at the
viser server, which still runs on its own port.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import viser
from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

CLIENT_PATH = "/view3d/"
CLIENT_BUILD = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"

router = APIRouter()


@cache
def _client_html() -> str:
    return CLIENT_BUILD.read_text(encoding="utf-8")


@router.get(CLIENT_PATH, response_class=HTMLResponse, include_in_schema=False)
def viewer_client(request: Request) -> HTMLResponse:
    """viser's client page (no data in it: the scene comes over viser's WebSocket). The origin
    it was served at (a Host the door policy let in) is the one whose handshake viser's guard
    lets through (:func:`backend.viewer.guard.guard_viser`)."""
    viewer = getattr(request.app.state, "viewer", None)
    host = request.headers.get("host")
    if viewer is not None and host:
        viewer.page_origins.add(f"{request.url.scheme}://{host.lower()}")
    return HTMLResponse(_client_html())
