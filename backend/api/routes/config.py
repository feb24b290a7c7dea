"""GET /config: geometry, limits, rates and versions the console runs with."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any

from fastapi import APIRouter

from backend.api.deps import ConsoleDep, ViewerDep
from backend.api.schemas import (
    ConfigPublic,
    GeometryPublic,
    LimitsPublic,
    RatesPublic,
    ViserPublic,
)
from backend.api.schemas.websocket import DEFAULT_RATE_HZ

router = APIRouter(tags=["config"])


def _version(package: str) -> str:
    try:
        return version(package)
    except PackageNotFoundError:
        return "unknown"


@router.get("/config")
async def read_config(console: ConsoleDep, viewer: ViewerDep) -> ConfigPublic:
    g: dict[str, Any] = console.geometry.as_dict()
    limits = console.commands.limits
    s = console.settings
    return ConfigPublic(
        geometry=GeometryPublic(**g["geometry"]),
        limits=LimitsPublic(
            **g["limits"],
            max_rate_deg_s=limits.max_rate_deg_s,
            max_slider_speed_deg_s=limits.max_slider_speed_deg_s,
            accel_deg_s2=limits.accel_deg_s2,
        ),
        alpha_deg=g["alpha_deg"],
        rates=RatesPublic(
            loop_rate_hz=s.rate_hz,
            goto_rate_deg_s=s.goto_rate_deg_s,
            jog_deadman_s=s.jog_deadman_s,
            ws_default_rate_hz=min(DEFAULT_RATE_HZ, s.rate_hz),
        ),
        board=s.board,
        versions={
            name: _version(name)
            for name in ("pedestal", "fastapi", "numba", "numpy", "uvicorn", "viser")
        },
        viser=ViserPublic(
            enabled=viewer is not None,
            port=None if viewer is None else viewer.port,
            instance=None if viewer is None else viewer.instance,
            pixel_ratio=None if viewer is None else s.viser_pixel_ratio,
        ),
    )
