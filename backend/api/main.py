"""The /api/v1 router: every resource's router, included once. Adding a resource is one line."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.responses import DOOR_RESPONSES
from backend.api.routes import (
    config,
    controller,
    health,
    motion,
    sessions,
    state,
    track,
    trajectories,
    ws,
)

api_router = APIRouter(responses=DOOR_RESPONSES)
api_router.include_router(state.router)
api_router.include_router(motion.router)
api_router.include_router(trajectories.router)
api_router.include_router(controller.router)
api_router.include_router(config.router)
api_router.include_router(health.router)
api_router.include_router(ws.router)
api_router.include_router(track.router)
api_router.include_router(sessions.router)
