"""What the service's components share: :class:`Console` (the wired parts) and
:class:`Component` (a part the app's lifespan starts and stops; see ``backend/app.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from typing import Any

from backend.motion import MotionClient
from backend.services.commands import CommandService
from backend.settings import Settings
from pedestal_core.geometry import Geometry


@dataclass(frozen=True)
class Console:
    """What a component gets to attach itself to the running console."""

    settings: Settings
    geometry: Geometry
    control_loop: MotionClient
    """The control loop, in the motion process: its mirror and the path commands take."""
    commands: CommandService
    clock: Callable[[], float] = time.time
    """UTC wall clock (POSIX seconds) for what happens at a time of day: satellite passes.
    Tests set it (``backend.clock.ClockFrom``) so that no outcome depends on the date."""


@dataclass(frozen=True)
class Component:
    """A part of the service started by the lifespan; ``factory`` yields what routes use."""

    name: str
    factory: Callable[[Console], AbstractAsyncContextManager[Any]]
