"""POST /trajectories (JSON spec, CSV upload or text/csv body), POST /trajectories/{id}/start,
GET /trajectories/{id} with progress.

JSON bodies are the specs of :func:`pedestal_core.trajectory.trajectory_from_spec`, e.g.
``{"kind": "paper-exp"}`` or ``{"kind": "waypoints", "points": [[0, 45, 0], [10, 60, 20]]}``.
A CSV of ``t_s,pitch_deg,azimuth_deg`` rows comes as a multipart upload (field ``file``) or
as a ``text/csv`` body. 422 names the time, axis, value and limit (or the CSV line).
"""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, HTTPException, Request, status
from fastapi.exceptions import RequestValidationError

from backend.api.deps import CommandsDep
from backend.services.commands import CommandsAccepted, TrajectoryNotFound
from backend.services.trajectories import TrajectoryInfo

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
    if not isinstance(spec, dict):
        raise _invalid("body", None, "must be a JSON object with a 'kind'")
    return spec


def _decode(raw: bytes) -> str:
    if len(raw) > MAX_UPLOAD_BYTES:
        raise _invalid("file", len(raw), f"is larger than {MAX_UPLOAD_BYTES} bytes")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _invalid("file", None, f"is not UTF-8 text: {exc}") from None


@router.post("", status_code=status.HTTP_201_CREATED)
async def create_trajectory(request: Request, commands: CommandsDep) -> TrajectoryInfo:
    """Check a trajectory and keep it; returns its id, duration and a preview of the path."""
    return await commands.create_trajectory(await _spec_from_request(request))


@router.get("/{trajectory_id}")
async def read_trajectory(trajectory_id: str, commands: CommandsDep) -> TrajectoryInfo:
    """The trajectory with its status (ready, approach, running, completed, stopped)."""
    try:
        return commands.trajectory_info(trajectory_id)
    except TrajectoryNotFound:
        raise HTTPException(404, f"no trajectory {trajectory_id!r}") from None


@router.post("/{trajectory_id}/start", status_code=status.HTTP_202_ACCEPTED)
async def start_trajectory(trajectory_id: str, commands: CommandsDep) -> CommandsAccepted:
    """Approach the first pose, then run; preempts a jog or goto; 409 in estop or fault."""
    try:
        await commands.start_trajectory(trajectory_id, source="rest")
    except TrajectoryNotFound:
        raise HTTPException(404, f"no trajectory {trajectory_id!r}") from None
    return CommandsAccepted(command="start_trajectory", mode=commands.control_loop.mode)
