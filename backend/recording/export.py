"""Streamed CSV and JSON of one session, batch by batch: an hour never sits in memory.

CSV: one header row of :data:`~backend.recording.columns.COLUMN_NAMES` (each name carries its
unit: ``t_s``, ``pitch_deg``, ``speed1_deg_s``, ``voltage1_v``), one row per sample, empty
fields where a value is NULL (no target). Floats are written with ``repr`` so they read back
bit for bit. JSON: ``{"session": {...}, "columns": [...], "units": {...}, "samples": [[...],
...]}``, rows as arrays in column order (a third of the size of one object per row).
File names: ``<name>_<YYYY-MM-DD>_session-<id>.<ext>``, name reduced to ``[A-Za-z0-9._-]``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import re
from collections.abc import Iterator
from datetime import UTC, datetime
from typing import Any, Literal, overload

from backend.recording.columns import COLUMN_NAMES, UNITS
from backend.recording.store import SessionRecord, SessionStore

Format = Literal["csv", "json"]
MEDIA_TYPES: dict[str, str] = {"csv": "text/csv; charset=utf-8", "json": "application/json"}


@overload
def iso_utc(unix_s: float) -> str: ...
@overload
def iso_utc(unix_s: None) -> None: ...
@overload
def iso_utc(unix_s: float | None) -> str | None: ...


def iso_utc(unix_s: float | None) -> str | None:
    """ISO 8601 UTC with milliseconds; None stays None."""
    if unix_s is None:
        return None
    return datetime.fromtimestamp(unix_s, UTC).isoformat(timespec="milliseconds")


def session_dict(record: SessionRecord) -> dict[str, Any]:
    """The session's metadata as JSON-ready data (with ISO 8601 UTC start and end)."""
    data = dataclasses.asdict(record)
    data["start_utc"] = iso_utc(record.start_unix_s)
    data["end_utc"] = iso_utc(record.end_unix_s)
    return data


_ENDED_BY = re.compile(r"\bmode (estop|fault)\b")


def session_outcome(record: SessionRecord) -> str:
    """What a list says of a session: ``estopped`` or ``fault`` for a run an estop or a fault
    ended (its state is ``completed``, its end reason ``... mode estop``), else its state. The
    dashboard's list (frontend_static/js/sessions.js, ``outcome``) reads it the same way."""
    ended = _ENDED_BY.search(record.end_reason or "")
    if record.state == "completed" and ended:
        return "estopped" if ended.group(1) == "estop" else "fault"
    return record.state


def file_name(record: SessionRecord, fmt: Format) -> str:
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", record.name).strip("-.") or "session"
    day = datetime.fromtimestamp(record.start_unix_s, UTC).strftime("%Y-%m-%d")
    return f"{slug[:60]}_{day}_session-{record.id}.{fmt}"


BATCH_ROWS = 5000
"""Rows read and formatted at a time: about 1 MB of CSV, a few MB of Python objects."""


def iter_csv(
    store: SessionStore, record: SessionRecord, batch_rows: int = BATCH_ROWS
) -> Iterator[str]:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMN_NAMES)
    yield buf.getvalue()
    for batch in store.iter_sample_batches(record.id, batch_rows):
        buf.seek(0)
        buf.truncate()
        writer.writerows(batch)  # csv writes None as an empty field
        yield buf.getvalue()


def _json_value(value: object) -> object:
    # JSON has no NaN/inf: write null rather than an unparsable token.
    if isinstance(value, float) and (value != value or value in (float("inf"), float("-inf"))):
        return None
    return value


def iter_json(
    store: SessionStore, record: SessionRecord, batch_rows: int = BATCH_ROWS
) -> Iterator[str]:
    head = {"session": session_dict(record), "columns": list(COLUMN_NAMES), "units": UNITS}
    yield json.dumps(head)[:-1] + ', "samples": ['
    first = True
    for batch in store.iter_sample_batches(record.id, batch_rows):
        try:
            text = json.dumps(batch, allow_nan=False)[1:-1]
        except ValueError:  # an infinite value somewhere in the batch
            text = json.dumps([[_json_value(v) for v in row] for row in batch])[1:-1]
        yield text if first else "," + text
        first = False
    yield "]}"


def iter_export(
    store: SessionStore, record: SessionRecord, fmt: Format, batch_rows: int = BATCH_ROWS
) -> Iterator[str]:
    if fmt == "csv":
        return iter_csv(store, record, batch_rows)
    if fmt == "json":
        return iter_json(store, record, batch_rows)
    raise ValueError(f"format {fmt!r} must be 'csv' or 'json'")
