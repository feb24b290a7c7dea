"""GET/PUT /controller: the outer attitude loop (none | pi | fpi, gains, fuzzy systems)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body
from fastapi.exceptions import RequestValidationError

from backend.api.deps import CommandsDep
from backend.services.controller import (
    ControllerConfig,
    ControllerDocumentError,
    parse_controller_document,
)

router = APIRouter(tags=["controller"])


@router.get("/controller")
async def read_controller(commands: CommandsDep) -> ControllerConfig:
    return commands.get_controller()


def _parse(body: dict[str, Any]) -> tuple[ControllerConfig, str | None]:
    try:
        return parse_controller_document(body)
    except ControllerDocumentError as exc:
        raise RequestValidationError(
            [{**e, "loc": ("body", *e["loc"])} for e in exc.errors]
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
