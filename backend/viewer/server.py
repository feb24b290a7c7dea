"""The live 3D view as a component of the service: a viser server, its scene and panel, and a
30 Hz refresher.

The refresher is a thread of its own that wakes on absolute deadlines, reads the latest
snapshot with :meth:`CommandService.state` (which never waits) and moves the scene in one
``server.atomic()`` block. It never runs on the control loop's event loop and the loop never
waits for it, so the view cannot delay a tick; when the refresher falls behind it drops frames
instead of catching up. A snapshot that has not changed since the last frame is skipped.

The ghost shows where the dish is asked to go: the goto's goal when there is one, else the
reference being tracked (``target``, e.g. along a trajectory).

viser has no authentication, so the view always binds to loopback (beyond it, reach it
through an SSH tunnel), its handshake passes the console's Host/Origin policy
(:mod:`backend.viewer.guard`), and the panel's commands are enabled only without a token
(with one, the panel is read-only: viser cannot check it).
"""

from __future__ import annotations

import asyncio
import logging
import secrets
import threading
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import TYPE_CHECKING

import viser

from backend.api.security import DoorPolicy, policy_for
from backend.services.commands import CommandService
from backend.services.state import StatePublic
from backend.settings import is_loopback
from backend.viewer.guard import guard_viser
from backend.viewer.panel import ViewerPanel
from backend.viewer.scene import MechanismScene, ViewStyle
from pedestal_core.geometry import Geometry
from pedestal_core.kinematics import KinematicsError

if TYPE_CHECKING:
    from backend.console import Console

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 30.0
PANEL_EVERY_FRAMES = 3
"""The panel's numbers refresh at 10 Hz: readable, and a third of the markdown traffic."""


def desired_attitude(state: StatePublic) -> tuple[float, float] | None:
    """Where the ghost goes: the goto's goal, else the tracked reference, else nothing."""
    desired = state.goal if state.goal is not None else state.target
    return None if desired is None else (desired.pitch_deg, desired.azimuth_deg)


class Viewer:
    """A running viser server showing the pedestal; :meth:`close` stops it."""

    def __init__(
        self,
        *,
        commands: CommandService,
        geometry: Geometry,
        service_loop: asyncio.AbstractEventLoop,
        host: str = "127.0.0.1",
        port: int = 8080,
        rate_hz: float = FRAME_RATE_HZ,
        style: ViewStyle | None = None,
        policy: DoorPolicy | None = None,
        allow_commands: bool = True,
    ) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"viewer rate_hz = {rate_hz} must be > 0")
        self.requested_port = port
        self.rate_hz = rate_hz
        self._commands = commands
        if not is_loopback(host):
            raise ValueError(f"the 3D view binds to loopback only (asked: {host!r})")
        self.server = viser.ViserServer(host=host, port=port, label="pedestal", verbose=False)
        self.page_origins: set[str] = set()
        """Origins of the console's pages that served viser's client (``/view3d/``)."""
        if policy is not None:
            guard_viser(self.server, policy, self.page_origins)
        self.host = host
        self.port = self.server.get_port()
        self.instance = secrets.token_hex(8)
        """Names this viser server among all that ran on :attr:`port`: a page that saw another
        one must load the view again (a restarted service), one that sees the same need not."""
        if port and self.port != port:
            log.warning("viser port %d is taken; the 3D view is on port %d", port, self.port)
        # Dark, as the console around it: a white view stood out of the dashboard.
        self.server.gui.configure_theme(
            control_width="small", show_share_button=False, dark_mode=True
        )
        self.scene = MechanismScene(self.server, geometry, style or ViewStyle())
        self.panel = ViewerPanel(
            self.server,
            commands=commands,
            geometry=geometry,
            service_loop=service_loop,
            allow_commands=allow_commands,
        )
        self.frames = 0
        self.dropped_frames = 0
        self._last_state: StatePublic | None = None
        self._last_error = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viser-refresh", daemon=True)
        self._thread.start()
        log.info("3D view on http://%s:%d", host, self.port)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def refresh(self) -> bool:
        """Show the latest snapshot; False when it had not changed since the last frame."""
        state = self._commands.state()
        if state is self._last_state:
            return False
        self._last_state = state
        try:
            self.scene.show(state.pitch_deg, state.azimuth_deg, desired_attitude(state))
        except KinematicsError as exc:
            if str(exc) != self._last_error:
                log.warning("3D view cannot draw this attitude: %s", exc)
                self._last_error = str(exc)
        if self.frames % PANEL_EVERY_FRAMES == 0:
            self.panel.show(state)
        self.frames += 1
        return True

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        deadline = time.monotonic()
        while True:
            deadline += period
            delay = deadline - time.monotonic()
            if delay < 0.0:
                missed = int(-delay / period) + 1
                self.dropped_frames += missed
                deadline += missed * period
                delay += missed * period
            if self._stop.wait(delay):
                return
            try:
                self.refresh()
            except Exception:  # the view must never take the service down
                log.exception("3D view refresh failed")

    def close(self) -> None:
        """Stop the refresher, then the viser server (its port is free afterwards)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()


@asynccontextmanager
async def run_viewer(console: Console) -> AsyncIterator[Viewer | None]:
    """Lifespan component: the 3D view, or ``None`` when the settings turn it off."""
    settings = console.settings
    if not settings.viser:
        log.info("3D view off (--no-viser)")
        yield None
        return
    viewer = await asyncio.to_thread(
        Viewer,
        commands=console.commands,
        geometry=console.geometry,
        service_loop=asyncio.get_running_loop(),
        host=settings.host if is_loopback(settings.host) else "127.0.0.1",
        port=settings.viser_port,
        policy=policy_for(settings),
        allow_commands=settings.token is None,
    )
    try:
        yield viewer
    finally:
        await asyncio.to_thread(viewer.close)
