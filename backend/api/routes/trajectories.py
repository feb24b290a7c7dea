"""POST /trajectories (JSON spec, CSV upload or text/csv body), POST /trajectories/{id}/start,
GET /trajectories/{id} with progress.

JSON bodies are the specs of :func:`pedestal_core.trajectory.trajectory_from_spec`, e.g.
``{"kind": "paper-exp"}`` or ``{"kind": "waypoints", "points": [[0, 45, 0], [10, 60, 20]]}``.
A CSV of ``t_s,pitch_deg,azimuth_deg`` rows comes as a multipart upload (field ``file``) or
as a ``text/csv`` body. 422 names the time, axis, value and limit (or the CSV line).
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request, status
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError

from backend.api.deps import CommandsDep
from backend.api.openapi import inline_refs
from backend.api.responses import responses
from backend.api.schemas import CommandsAccepted, TrajectoryInfo
from backend.api.schemas.trajectories import SPEC_ADAPTER, spec_errors, validate_spec
from backend.services.commands import TrajectoryNotFound

router = APIRouter(prefix="/trajectories", tags=["trajectories"])

MAX_UPLOAD_BYTES = 8 * 1024 * 1024


def _invalid(field: str, value: Any, msg: str) -> RequestValidationError:
    return RequestValidationError(
        [{"type": "value_error", "loc": ("body", field), "msg": msg, "input": value}]
    )


async def _spec_from_request(request: Request) -> dict[str, Any]:
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype == "multipart/form-data":
        form = await request.form()
        upload = form.get("file")
        if upload is None or isinstance(upload, str):
            raise _invalid("file", None, "a multipart upload needs a CSV file in field 'file'")
        raw = await upload.read()
        return {"kind": "csv", "text": _decode(raw)}
    raw = await request.body()
    if len(raw) > MAX_UPLOAD_BYTES:
        raise _invalid("body", len(raw), f"is larger than {MAX_UPLOAD_BYTES} bytes")
    if ctype in ("text/csv", "text/plain"):
        return {"kind": "csv", "text": _decode(raw)}
    try:
        spec = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _invalid("body", None, f"is not JSON: {exc}") from None
    except (RecursionError, ValueError) as exc:  # nesting too deep, a 5000-digit integer
        raise _invalid("body", None, f"is not usable JSON ({type(exc).__name__})") from None
    try:
        return validate_spec(spec)
    except ValidationError as exc:
        raise RequestValidationError(spec_errors(exc)) from None


def _decode(raw: bytes) -> str:
    if len(raw) > MAX_UPLOAD_BYTES:
        raise _invalid("file", len(raw), f"is larger than {MAX_UPLOAD_BYTES} bytes")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _invalid("file", None, f"is not UTF-8 text: {exc}") from None


_CSV_EXAMPLE = "t_s,pitch_deg,azimuth_deg\n0,45,0\n10,60,20\n"
_BODY_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "description": "a JSON spec (one of the kinds), a CSV of t_s,pitch_deg,azimuth_deg rows "
        f"as text/csv or text/plain, or a multipart upload with the CSV in field 'file'; at most "
        f"{MAX_UPLOAD_BYTES} bytes",
        "content": {
            "application/json": {"schema": inline_refs(SPEC_ADAPTER.json_schema())},
            "text/csv": {"schema": {"type": "string", "maxLength": MAX_UPLOAD_BYTES},
                         "example": _CSV_EXAMPLE},
            "text/plain": {"schema": {"type": "string", "maxLength": MAX_UPLOAD_BYTES},
                           "example": _CSV_EXAMPLE},
            "multipart/form-data": {
                "schema": {"type": "object", "required": ["file"],
                           "properties": {"file": {"type": "string", "format": "binary"}}}
            },
        },
    }
}


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    openapi_extra=_BODY_DOC,
    responses={422: {"description": "the spec or CSV is refused: field, time, axis, value, "
                     "limit", "content": {"application/json": {"schema": {
                         "$ref": "#/components/schemas/HTTPValidationError"}}}}},
)
async def create_trajectory(request: Request, commands: CommandsDep) -> TrajectoryInfo:
    """Check a trajectory and keep it; returns its id, duration and a preview of the path."""
    return await commands.create_trajectory(await _spec_from_request(request))


TrajectoryId = Annotated[str, Path(max_length=64, description="as POST /trajectories gave it")]


@router.get("/{trajectory_id}", responses=responses(404))
async def read_trajectory(trajectory_id: TrajectoryId, commands: CommandsDep) -> TrajectoryInfo:
    """The trajectory with its status (ready, approach, running, completed, stopped)."""
    try:
        return commands.trajectory_info(trajectory_id)
    except TrajectoryNotFound:
        raise HTTPException(404, f"no trajectory {trajectory_id!r}") from None


@router.post(
    "/{trajectory_id}/start",
    status_code=status.HTTP_202_ACCEPTED,
    responses=responses(404, 409),
)
async def start_trajectory(trajectory_id: TrajectoryId, commands: CommandsDep) -> CommandsAccepted:
    """Approach the first pose, then run; preempts a jog or goto; 409 in estop or fault."""
    try:
        mode = await commands.start_trajectory(trajectory_id, source="rest")
    except TrajectoryNotFound:
        raise HTTPException(404, f"no trajectory {trajectory_id!r}") from None
    return CommandsAccepted(command="start_trajectory", mode=mode)
