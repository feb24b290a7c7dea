"""Motor board backends behind one interface (:class:`backend.boards.base.Board`).

Backends are chosen by name from :data:`BOARDS` (like python-can's interface registry); each
entry is ``"module:Class"`` imported on first use, so a backend's dependencies (pyserial) are
only loaded when that backend is chosen. A backend's constructor takes the settings.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from backend.boards.base import (
    DISABLED,
    Board,
    BoardCommand,
    BoardFeedback,
    BoardLinkError,
    LinkStatus,
)

if TYPE_CHECKING:
    from backend.settings import Settings
    from pedestal_core.geometry import Geometry

BOARDS: dict[str, str] = {
    "sim": "backend.boards.sim_board:SimulatedBoard",
    "serial": "backend.boards.serial:SerialBoard",
}

__all__ = [
    "BOARDS",
    "DISABLED",
    "Board",
    "BoardCommand",
    "BoardFeedback",
    "BoardLinkError",
    "LinkStatus",
    "make_board",
]


def make_board(settings: Settings, geometry: Geometry) -> Board:
    """The backend named by ``settings.board``, constructed as ``cls(settings, geometry)``."""
    try:
        target = BOARDS[settings.board]
    except KeyError:
        raise ValueError(
            f"board = {settings.board!r} is not available; known: {', '.join(sorted(BOARDS))}"
        ) from None
    module_name, _, class_name = target.partition(":")
    cls = getattr(importlib.import_module(module_name), class_name)
    return cls(settings, geometry)
