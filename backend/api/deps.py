"""FastAPI dependencies: the services the routes use, as ``Annotated`` aliases.

Routes take e.g. ``commands: CommandsDep``; the objects come from ``app.state`` where the
app factory and the lifespan's components put them (``backend/app.py``). A component that
exposes something to routes adds one getter and one alias here. ``HTTPConnection`` (not
``Request``) so the same dependencies work in WebSocket routes. ``async def``, so that FastAPI
calls them on the event loop: a plain ``def`` dependency runs in a worker thread, which costs a
thread hop per request and GIL time the control loop needs.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from backend.console import Console
from backend.recording.recorder import Recorder
from backend.services.commands import CommandService
from backend.settings import Settings
from backend.sky import Sky
from backend.viewer.server import Viewer


async def get_console(conn: HTTPConnection) -> Console:
    return conn.app.state.console


async def get_commands(conn: HTTPConnection) -> CommandService:
    return conn.app.state.console.commands


async def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


async def get_viewer(conn: HTTPConnection) -> Viewer | None:
    """The running 3D view, or None when it is off (``--no-viser``) or not started yet."""
    return getattr(conn.app.state, "viewer", None)


ConsoleDep = Annotated[Console, Depends(get_console)]
CommandsDep = Annotated[CommandService, Depends(get_commands)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ViewerDep = Annotated[Viewer | None, Depends(get_viewer)]


async def get_sky(conn: HTTPConnection) -> Sky:
    """Sync offset, satellite tracker and rotctld server (``backend/sky/``)."""
    return conn.app.state.sky


SkyDep = Annotated[Sky, Depends(get_sky)]


async def get_recorder(conn: HTTPConnection) -> Recorder:
    """The session recorder (``backend/recording/``), started by the lifespan."""
    return conn.app.state.recorder


RecorderDep = Annotated[Recorder, Depends(get_recorder)]
