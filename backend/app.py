"""The FastAPI app factory: settings in, app out (``create_app(settings)``).

The app's lifespan starts the :data:`COMPONENTS` in order and stops them in reverse. A
component is a name and a factory ``factory(console) -> async context manager``; the object
it yields is stored as ``app.state.<name>`` (and read by routes through
``backend/api/deps.py``). Adding a part of the service (the session recorder, the viser view,
the rotctld server) is one entry in :data:`COMPONENTS` and one dependency in deps.py.

:class:`~backend.console.Console` holds only what every component needs to attach itself:
the settings, the geometry, the control loop (the mirror of the motion process, see
:mod:`backend.motion`, for ``add_tick_listener``) and the command service (the one path to
the motors).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path

# scipy's interpolate (waypoint splines) and optimize (pass prediction) are imported where
# pedestal_core uses them, which spares the command line 0.6 s at each start; the service
# loads them here, at its start, so that no request pays for the import on its way
import scipy.interpolate  # noqa: F401
import scipy.optimize  # noqa: F401
from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from backend.api.errors import install_error_handlers
from backend.api.main import api_router
from backend.api.openapi import install_openapi
from backend.api.security import DoorGuard, policy_for
from backend.console import Component, Console
from backend.doors import BodyLimit
from backend.logs import event
from backend.motion import MotionClient
from backend.recording.component import run_recorder
from backend.services.commands import CommandService
from backend.services.controller import (
    DEFAULT_PRESET,
    ControllerConfig,
    ControllerService,
    load_controller_setting,
)
from backend.services.limits import motion_limits
from backend.settings import Settings, SettingsError, check_exposure, is_loopback
from backend.sky import run_sky
from backend.viewer.client import router as viewer_client_router
from backend.viewer.server import run_viewer
from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError
from pedestal_core.geometry_loader import geometry_from_mapping, load_geometry

log = logging.getLogger(__name__)

API_PREFIX = "/api/v1"
__version__ = "0.1.0"


@asynccontextmanager
async def _run_control_loop(console: Console) -> AsyncIterator[MotionClient]:
    await console.control_loop.start()
    try:
        yield console.control_loop
    finally:
        await console.control_loop.close()


COMPONENTS: list[Component] = [
    Component("control_loop", _run_control_loop),
    Component("recorder", run_recorder),
    Component("viewer", run_viewer),
    Component("sky", run_sky),
]
"""Started in this order, stopped in reverse; add one line per part of the service."""


def load_console_geometry(settings: Settings) -> Geometry:
    """Table IV, a geometry file (``geometry_file``), or the config file's [geometry] and
    [limits] tables; each is checked against the paper's branch (pedestal_core.geometry)."""
    inline = settings.geometry is not None or settings.limits is not None
    if settings.geometry_file and inline:
        raise SettingsError(
            "geometry_file and the [geometry]/[limits] tables both give a geometry; keep one"
        )
    if settings.geometry_file:
        return load_geometry(settings.geometry_file)
    if inline:
        return geometry_from_mapping(
            {"geometry": settings.geometry or {}, "limits": settings.limits or {}}
        )
    return TABLE_IV


def startup_controller(settings: Settings) -> tuple[ControllerConfig, str | None]:
    """The ``controller`` setting read; :class:`SettingsError` names what is wrong with it."""
    try:
        return load_controller_setting(settings.controller)
    except ValueError as exc:
        raise SettingsError(str(exc)) from None


def check_settings(settings: Settings) -> None:
    """Everything about the settings that can be checked before start-up (``pedestal serve``
    and ``pedestal config check``): exposure, the geometry file, the controller file."""
    check_exposure(settings)
    if settings.rotctld and not is_loopback(settings.rotctld_host):
        raise SettingsError(
            f"rotctld_host = {settings.rotctld_host!r}: the rotctld protocol has no "
            "authentication, so it binds to loopback only (reach it through an SSH tunnel)"
        )
    try:
        load_console_geometry(settings)
    except (OSError, GeometryError) as exc:
        where = (
            f"geometry_file = {str(settings.geometry_file)!r}"
            if settings.geometry_file
            else ("[geometry]/[limits]")
        )
        raise SettingsError(f"{where}: {exc}") from None
    startup_controller(settings)


def build_console(settings: Settings, *, clock: Callable[[], float] = time.time) -> Console:
    """Everything the service runs, wired but not started (the lifespan starts it)."""
    geometry = load_console_geometry(settings)
    controller = ControllerService(geometry=geometry, rate_hz=settings.rate_hz)
    if settings.controller != DEFAULT_PRESET:
        controller.replace(*startup_controller(settings))
    limits = motion_limits(settings, geometry)
    loop = MotionClient(
        settings,
        geometry,
        controller.build(),
        max_slider_speed_deg_s=limits.max_slider_speed_deg_s,
        max_rate_deg_s=limits.max_rate_deg_s,
    )
    commands = CommandService(
        loop,
        controller=controller,
        goto_rate_deg_s=settings.goto_rate_deg_s,
        limits=limits,
    )
    return Console(settings=settings, geometry=geometry, control_loop=loop, commands=commands,
                   clock=clock)


def create_app(
    settings: Settings,
    *,
    components: list[Component] | None = None,
    clock: Callable[[], float] = time.time,
) -> FastAPI:
    """Build the app. Refuses (``SettingsError``) to serve beyond loopback without a token.
    ``clock`` is the UTC wall clock of passes and tracking (tests set it)."""
    check_exposure(settings)
    console = build_console(settings, clock=clock)
    parts = COMPONENTS if components is None else components

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        async with contextlib.AsyncExitStack() as stack:
            for part in parts:
                exposed = await stack.enter_async_context(part.factory(console))
                setattr(app.state, part.name, exposed)
                log.info("started %s", part.name)
            log.info("console started", extra=event(
                "start", board=settings.board, rate_hz=settings.rate_hz,
                components=[p.name for p in parts]))  # fmt: skip
            yield
            log.info("stopping %s", ", ".join(p.name for p in reversed(parts)),
                     extra=event("stop"))  # fmt: skip

    app = FastAPI(
        title="pedestal console",
        version=__version__,
        description="Console for the 2-DOF parallel antenna pedestal (He, Duan et al.).",
        lifespan=lifespan,
        # FastAPI's built-in OpenTelemetry looks up its providers on every request even when
        # nothing exports; that cost the event loop (and so the control loop) ~10 % under load
        telemetry={"tracing": False, "metrics": False, "logs": False},
    )
    app.state.console = console
    app.state.settings = settings
    install_error_handlers(app)
    install_openapi(app, console)
    app.include_router(api_router, prefix=API_PREFIX)
    app.include_router(viewer_client_router)
    _mount_frontend(app, settings.static_dir)
    app.add_middleware(BodyLimit)  # every route's body bounded before it is read
    app.add_middleware(DoorGuard, policy=policy_for(settings))
    return app


def _mount_frontend(app: FastAPI, static_dir: Path) -> None:
    """Serve the dashboard at / (index.html when present); mounted after the API routes."""
    app.mount("/", StaticFiles(directory=static_dir, html=True, check_dir=False), name="frontend")
