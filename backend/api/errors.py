"""HTTP errors of the service: CommandInvalid -> 422 in pydantic's shape, CommandRejected -> 409.

A 422 looks like FastAPI's own validation errors,
``{"detail": [{"type": "value_error", "loc": ["body", "pitch_deg"], "msg": "...",
"input": 900}]}``, so a client handles both the same way; the limit is in ``msg``.
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.services.commands import CommandInvalid, CommandRejected, MotionDown
from backend.services.excerpt import EXCERPT_CHARS, excerpt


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


def _short_input(value: Any) -> Any:
    """The refused input as is when it is short, else an excerpt (a 4 MB body is not echoed)."""
    if isinstance(value, bool | float | None) or (isinstance(value, int) and abs(value) < 2**53):
        return _json_safe(value)
    if isinstance(value, str):
        return value if len(value) <= EXCERPT_CHARS else value[: EXCERPT_CHARS - 3] + "..."
    return excerpt(value)


def _safe_errors(errors: Any) -> list[dict[str, Any]]:
    out = []
    for e in errors:
        item = {k: v for k, v in e.items() if k not in ("input", "ctx", "url")}
        if "input" in e:
            item["input"] = _short_input(e["input"])
        if "ctx" in e:
            item["ctx"] = {k: _short_input(v) for k, v in e["ctx"].items()}
        out.append(item)
    return out


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        """FastAPI's 422, but NaN/inf inputs are echoed as strings (JSON has no NaN) and long
        inputs as a short excerpt."""
        return JSONResponse(status_code=422, content={"detail": _safe_errors(exc.errors())})

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        """FastAPI answers a JSON body it cannot parse (nested too deep, a number of 5000
        digits) with 400; it is bad input like any other: 422 naming the body."""
        if exc.status_code == 400 and request.url.path.startswith("/api/"):
            detail = [{"type": "json_invalid", "loc": ["body"], "input": None,
                       "msg": "the body is not usable JSON (nested too deep or a number "
                       "too long)"}]  # fmt: skip
            return JSONResponse(status_code=422, content={"detail": detail})
        return await http_exception_handler(request, exc)

    @app.exception_handler(CommandInvalid)
    async def _invalid(request: Request, exc: CommandInvalid) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": invalid_detail(exc)})

    @app.exception_handler(MotionDown)
    async def _down(request: Request, exc: MotionDown) -> JSONResponse:
        return JSONResponse(status_code=503, content={"detail": exc.detail})

    @app.exception_handler(CommandRejected)
    async def _rejected(request: Request, exc: CommandRejected) -> JSONResponse:
        return JSONResponse(status_code=409, content={"detail": exc.detail})
