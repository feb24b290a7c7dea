"""GET/PUT /controller: the outer attitude loop (none | pi | fpi, gains, fuzzy systems)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError

from backend.api.deps import CommandsDep
from backend.services.controller import PRESETS, ControllerConfig, preset_config

router = APIRouter(tags=["controller"])


@router.get("/controller")
async def read_controller(commands: CommandsDep) -> ControllerConfig:
    return commands.get_controller()


def _parse(body: dict[str, Any]) -> tuple[ControllerConfig, str | None]:
    if set(body) == {"preset"}:
        name = body["preset"]
        if name not in PRESETS:
            raise HTTPException(
                422,
                [{"type": "value_error", "loc": ["body", "preset"], "input": name,
                  "msg": f"preset = {name!r} is unknown; known: {', '.join(sorted(PRESETS))}"}],
            )
        return preset_config(name), name
    if "controller" in body and isinstance(body["controller"], dict):
        body = body["controller"]  # a Step 4 tuning file, accepted as is
    try:
        return ControllerConfig.model_validate(body), None
    except ValidationError as exc:
        raise RequestValidationError(
            [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_context=False)]
        ) from None


@router.put("/controller")
async def replace_controller(
    commands: CommandsDep, body: Annotated[dict[str, Any], Body()]
) -> ControllerConfig:
    """Body: a configuration (as GET returns), ``{"preset": NAME}``, or a ``pedestal tune``
    output file. 409 while the pedestal moves."""
    config, preset = _parse(body)
    await commands.set_controller(config, source="rest", preset=preset)
    return commands.get_controller()
