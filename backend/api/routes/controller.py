"""GET/PUT /controller: the outer attitude loop (none | pi | fpi, gains, fuzzy systems)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body
from fastapi.exceptions import RequestValidationError

from backend.api.deps import CommandsDep
from backend.api.openapi import inline_refs
from backend.api.responses import responses
from backend.api.schemas import ControllerConfig
from backend.services.controller import PRESETS, ControllerDocumentError, parse_controller_document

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


def _body_doc() -> dict[str, Any]:
    """The configuration form as the body's schema; the preset and tuning-file forms are
    described beside it (schemathesis cannot generate from an anyOf of the two)."""
    config = inline_refs(ControllerConfig.model_json_schema())
    for name in ("fis_pitch", "fis_azimuth"):
        config["properties"][name] = {
            "type": ["object", "null"],
            "description": "fuzzy system (pedestal fuzzy describe --json); null: Table II",
        }
    presets = ", ".join(sorted(PRESETS))
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": config}}, "description": "a configuration (as GET returns); also taken: "
        f'{{"preset": NAME}} with NAME one of {presets}, or a pedestal tune output file (its '
        "controller entry is used; no configuration field beside it)"}}  # fmt: skip


@router.put("/controller", responses=responses(409), openapi_extra=_body_doc())
async def replace_controller(
    commands: CommandsDep,
    body: Annotated[dict[str, Any], Body(description="see the request body's schema")],
) -> ControllerConfig:
    """Body: a configuration (as GET returns), ``{"preset": NAME}``, or a ``pedestal tune``
    output file. 409 while the pedestal moves."""
    config, preset = _parse(body)
    await commands.set_controller(config, source="rest", preset=preset)
    return commands.get_controller()
