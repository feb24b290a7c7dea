"""HTTP errors of the service: CommandInvalid -> 422 in pydantic's shape, CommandRejected -> 409.

A 422 looks like FastAPI's own validation errors,
``{"detail": [{"type": "value_error", "loc": ["body", "pitch_deg"], "msg": "...",
"input": 900}]}``, so a client handles both the same way; the limit is in ``msg``.
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from backend.services.commands import CommandInvalid, CommandRejected


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def invalid_detail(exc: CommandInvalid, location: str = "body") -> list[dict[str, Any]]:
    return [
        {
            "type": "value_error",
            "loc": [location, *exc.field.split(".")],
            "msg": exc.msg,
            "input": _json_safe(exc.value),
        }
    ]


def _safe_tree(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _safe_tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_safe_tree(v) for v in value]
    return _json_safe(value)


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        """FastAPI's 422, but NaN/inf inputs are echoed as strings (JSON has no NaN)."""
        detail = _safe_tree(jsonable_encoder(exc.errors()))
        return JSONResponse(status_code=422, content={"detail": detail})

    @app.exception_handler(CommandInvalid)
    async def _invalid(request: Request, exc: CommandInvalid) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": invalid_detail(exc)})

    @app.exception_handler(CommandRejected)
    async def _rejected(request: Request, exc: CommandRejected) -> JSONResponse:
        return JSONResponse(status_code=409, content={"detail": exc.detail})
