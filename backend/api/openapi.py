"""The OpenAPI schema tells the limits of *this* console: the request models carry outer
bounds (+-360 deg, 100 deg/s) that hold for any configuration; the schema served at
/openapi.json narrows them to the envelope and the rate limits the console runs with (its
geometry file, ``max_rate_deg_s``), so that a schema-valid request is one the console takes
(unless the mode forbids it now: 409).

The WebSocket's messages have no route to hang on: they are added to the components as
``WsClientMessage`` and ``WsServerMessage`` (each a union chosen by ``type``, with its members
beside it), narrowed like the REST bodies."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import FastAPI
from pydantic import TypeAdapter

from backend.api.schemas.websocket import CLIENT_MESSAGES, MIN_RATE_HZ, SERVER_MESSAGES
from backend.console import Console
from backend.services.commands import MIN_GOTO_RATE_DEG_S

REF_TEMPLATE = "#/components/schemas/{model}"
WS_COMPONENTS: dict[str, tuple[TypeAdapter[Any], Literal["validation", "serialization"]]] = {
    "WsClientMessage": (CLIENT_MESSAGES, "validation"),
    "WsServerMessage": (SERVER_MESSAGES, "serialization"),
}
"""The WebSocket's unions by component name, each with the side it is read from."""


def _bound(schema: dict[str, Any], model: str, field: str, low: float, high: float) -> None:
    props = schema.get("components", {}).get("schemas", {}).get(model, {}).get("properties", {})
    prop = props.get(field)
    if prop is None:
        return
    for target in (prop, *prop.get("anyOf", ())):
        if target.get("type") in ("number", "integer"):
            target["minimum"], target["maximum"] = low, high


def _narrow(schema: dict[str, Any], console: Console) -> None:
    env = console.geometry.envelope
    rate = console.commands.limits.max_rate_deg_s
    for model in ("GotoRequest", "ZeroRequest"):
        _bound(schema, model, "pitch_deg", env.pitch_min_deg, env.pitch_max_deg)
        _bound(schema, model, "azimuth_deg", env.azimuth_min_deg, env.azimuth_max_deg)
    _bound(schema, "GotoRequest", "max_rate_deg_s", MIN_GOTO_RATE_DEG_S, rate)
    for field in ("pitch_rate_deg_s", "azimuth_rate_deg_s"):
        _bound(schema, "JogRequest", field, -rate, rate)
        _bound(schema, "WsJog", field, -rate, rate)
    _bound(schema, "WsSetRate", "rate_hz", MIN_RATE_HZ, console.commands.rate_hz)
    settings = console.settings
    if settings.observer_latitude_deg is None or settings.observer_longitude_deg is None:
        track = schema.get("components", {}).get("schemas", {}).get("TrackRequest", {})
        observer = track.get("properties", {}).get("observer")
        if observer is not None:  # no configured observer: the request must name one
            track["properties"]["observer"] = {"$ref": "#/components/schemas/ObserverIn",
                                               "description": "required: none is configured"}
            track.setdefault("required", []).append("observer")


def inline_refs(schema: dict[str, Any]) -> dict[str, Any]:
    """The JSON schema with its ``$defs`` references written in place (for a schema the OpenAPI
    document holds inline, where it has no ``$defs``; these models are not recursive)."""
    defs = schema.get("$defs", {})

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/"):
                return walk(defs[ref.removeprefix("#/$defs/")])
            return {k: walk(v) for k, v in node.items() if k != "$defs"}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    return walk(schema)


def _add_websocket_messages(schema: dict[str, Any]) -> None:
    """The WebSocket's unions and their members as components; a member FastAPI has put
    there already (``StatePublic``'s parts, from GET /state) is kept as it is."""
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    for name, (adapter, mode) in WS_COMPONENTS.items():
        union = adapter.json_schema(mode=mode, ref_template=REF_TEMPLATE)
        for member, member_schema in union.pop("$defs", {}).items():
            components.setdefault(member, member_schema)
        components[name] = union


def install_openapi(app: FastAPI, console: Console) -> None:
    """Serve the schema with this console's limits (built once, on first request)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = build()
            _add_websocket_messages(schema)
            _narrow(schema, console)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
