"""The console's door policy (:mod:`backend.api.security`) on viser's WebSocket handshake.

viser has no hook before a client's messages are handled, but its websocket server awaits
the connect callbacks of its infra layer before it starts reading a client's messages. The
guard registers first among them, reads the handshake's ``Host`` and ``Origin`` headers from
the raw connection and closes it (code 1008) when the policy refuses them: a page on another
origin (or a DNS-rebound name) never gets a message through to the panel. viser's infra
attributes used here (``_websock_server``, ``_client_connect_cb``, ``_live_connections``) are
private; ``tests/backend/test_viewer_guard.py`` fails if a viser release moves them.
"""

from __future__ import annotations

import logging
from typing import Any

import viser

from backend.api.security import DoorPolicy

log = logging.getLogger(__name__)


def guard_viser(
    server: viser.ViserServer, policy: DoorPolicy, page_origins: set[str] | None = None
) -> None:
    """Refuse viser clients whose handshake the policy refuses (see the module docstring).

    ``page_origins`` are the console's own page origins that served viser's client
    (``/view3d/``, :mod:`backend.viewer.client`): the dashboard embeds the view from there, one
    port away from viser's, and its handshake is let through the Origin check (the Host check
    still applies)."""
    infra: Any = server._websock_server
    own_pages = page_origins if page_origins is not None else set()

    async def check(client: Any) -> None:
        connection = infra._live_connections.get(client.client_id)
        if connection is None:
            return
        headers = {k.lower(): v for k, v in connection.request.headers.raw_items()}
        if headers.get("origin") in own_pages:
            headers.pop("origin")
        refusal = policy.refuse_browser("GET", headers, websocket=True)
        if refusal is not None:
            log.warning("3D view: a connection refused: %s", refusal.detail)
            await connection.close(1008, refusal.detail[:100])

    infra._client_connect_cb.insert(0, check)
