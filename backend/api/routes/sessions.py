"""``/api/v1/sessions``: recorded sessions: list (paged, newest first), show, start and stop by
hand, download (streamed CSV or JSON), delete. The recording itself is
:mod:`backend.recording`; these routes only translate HTTP to it.

Errors: 404 for an unknown id; 409 when a session is already recording (start), is not the
one recording (stop) or is still recording (delete); 422 for a bad name, decimation, page or
format; 503 when the data directory cannot be used (read-only, full, missing), with the reason.
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response
from fastapi.responses import StreamingResponse

from backend.api.deps import RecorderDep
from backend.api.responses import responses
from backend.api.schemas import SessionCreate, SessionPage, SessionPublic
from backend.recording.export import MEDIA_TYPES, file_name, iter_export
from backend.recording.recorder import RecordingConflict
from backend.recording.store import SessionRecord, SessionStore, StoreUnavailable
from backend.services.fields import SQLITE_MAX_INT

router = APIRouter(prefix="/sessions", tags=["sessions"])

SessionId = Annotated[int, Path(ge=1, le=SQLITE_MAX_INT, description="session id")]


def _store(recorder: RecorderDep) -> SessionStore:
    try:
        return recorder.store
    except StoreUnavailable as exc:
        raise HTTPException(503, detail=str(exc)) from exc


def _get(store: SessionStore, session_id: int) -> SessionRecord:
    record = store.get_session(session_id)
    if record is None:
        raise HTTPException(404, detail=f"session {session_id} does not exist")
    return record


@router.get("", response_model=SessionPage, responses=responses(503))
def list_sessions(
    recorder: RecorderDep,
    offset: Annotated[int, Query(ge=0, le=SQLITE_MAX_INT)] = 0,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> SessionPage:
    total, records = _store(recorder).list_sessions(offset=offset, limit=limit)
    return SessionPage(
        total=total, offset=offset, limit=limit, items=[SessionPublic.of(r) for r in records]
    )


@router.post("", response_model=SessionPublic, status_code=201, responses=responses(409, 503))
async def start_session(body: SessionCreate, recorder: RecorderDep) -> SessionPublic:
    try:
        session_id = await recorder.start_manual(body.name, body.decimation)
    except RecordingConflict as exc:
        raise HTTPException(409, detail=exc.detail) from exc
    except StoreUnavailable as exc:
        raise HTTPException(503, detail=str(exc)) from exc
    return SessionPublic.of(_get(_store(recorder), session_id))


@router.get("/{session_id}", response_model=SessionPublic, responses=responses(404, 503))
def get_session(session_id: SessionId, recorder: RecorderDep) -> SessionPublic:
    return SessionPublic.of(_get(_store(recorder), session_id))


@router.post(
    "/{session_id}/stop", response_model=SessionPublic, responses=responses(404, 409, 503)
)
async def stop_session(session_id: SessionId, recorder: RecorderDep) -> SessionPublic:
    store = _store(recorder)
    _get(store, session_id)
    try:
        record = await recorder.stop_manual(session_id)
    except RecordingConflict as exc:
        raise HTTPException(409, detail=exc.detail) from exc
    if record is None:
        raise HTTPException(503, detail=recorder.status.error or "session could not be closed")
    return SessionPublic.of(record)


@router.get(
    "/{session_id}/download",
    response_class=StreamingResponse,
    responses={
        200: {"description": "the session as a file (Content-Disposition: attachment)",
              "content": {"text/csv": {"schema": {"type": "string"}},
                          "application/json": {"schema": {"type": "object"}}}},
        **responses(404, 503),
    },
)
def download_session(
    session_id: SessionId,
    recorder: RecorderDep,
    format: Annotated[Literal["csv", "json"], Query(description="csv or json")] = "csv",
) -> StreamingResponse:
    store = _store(recorder)
    record = _get(store, session_id)
    return StreamingResponse(
        iter_export(store, record, format),
        media_type=MEDIA_TYPES[format],
        headers={"Content-Disposition": f'attachment; filename="{file_name(record, format)}"'},
    )


@router.delete("/{session_id}", status_code=204, responses=responses(404, 409, 503))
def delete_session(session_id: SessionId, recorder: RecorderDep) -> Response:
    store = _store(recorder)
    record = _get(store, session_id)
    if record.state == "recording":
        raise HTTPException(
            409,
            detail=f"session {session_id} is recording; POST /api/v1/sessions/{session_id}/stop "
            "first (a trajectory's session ends with the trajectory)",
        )
    store.delete_session(session_id)
    return Response(status_code=204)
