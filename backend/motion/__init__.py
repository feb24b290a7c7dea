"""The motion process and its channel to the service.

The control loop, the board and the mode machine run in a process of their own
(:mod:`backend.motion.process`), so that nothing the service does (HTTP, WebSocket fan-out,
rotctld, pass prediction, viser, the recorder) can delay a tick. The service starts,
supervises and talks to it through :class:`backend.motion.client.MotionClient` (which forks
it from a zygote that has its imports and kernels loaded: :mod:`backend.motion.forker`), over one
narrow channel (:mod:`backend.motion.channel`): commands in, tick samples out, and the estop
as a shared counter that no queue can delay.

Public surface: :class:`~backend.motion.client.MotionClient`,
:class:`~backend.motion.client.MotionHealth`,
:class:`~backend.motion.client.MotionUnavailable`,
:class:`~backend.motion.client.MotionRefused` (imported on first use, so that the motion
process, ``python -m backend.motion``, can take its real-time priority before the heavy
imports).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from backend.motion.client import (
        MotionClient,
        MotionHealth,
        MotionRefused,
        MotionUnavailable,
    )

__all__ = ["MotionClient", "MotionHealth", "MotionRefused", "MotionUnavailable"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from backend.motion import client

        return getattr(client, name)
    raise AttributeError(f"module 'backend.motion' has no attribute {name!r}")
