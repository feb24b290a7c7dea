"""The status codes the routes answer besides their success, for the OpenAPI schema: every
route lists each code it can give (``responses(404, 409)``), and the door policy's 401 and
403 are on every route (:data:`DOOR_RESPONSES`, backend/api/security.py)."""

from __future__ import annotations

from typing import Any

_DETAIL = {"application/json": {"schema": {
    "type": "object", "properties": {"detail": {"type": "string"}}, "required": ["detail"],
}}}  # fmt: skip

DESCRIPTIONS: dict[int, str] = {
    401: "a token is configured and the request does not carry it (Authorization: Bearer)",
    403: "a browser request from another origin, or a Host this console does not serve",
    404: "no such resource",
    409: "the mode or the state forbids it now (the detail says why and what to do)",
    503: "the data directory cannot be used (the detail says why)",
}


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    return {code: {"description": DESCRIPTIONS[code], "content": _DETAIL} for code in codes}


DOOR_RESPONSES = responses(401, 403)
