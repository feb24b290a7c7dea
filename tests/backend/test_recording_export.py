"""Streamed CSV and JSON export: parse back to exactly what was stored, batch by batch."""

from __future__ import annotations

import csv
import io
import json
import tracemalloc

import pytest

from backend.recording.columns import COLUMN_NAMES, INDEX, SAMPLE_COLUMNS, UNITS
from backend.recording.export import file_name, iter_export
from backend.recording.store import SessionMeta, SessionStore
from tests.backend.test_recording_store import row


@pytest.fixture
def session(tmp_path):
    store = SessionStore.open(tmp_path)
    sid = store.create_session(
        SessionMeta(name="paper exp/α run", kind="trajectory", start_unix_s=1_765_000_000.0)
    )
    rows = [row(i / 200, None if i < 3 else 0.001 * i) for i in range(12_345)]
    store.append_samples(sid, 0, rows)
    yield store, store.get_session(sid), rows
    store.close()


def parsed_value(column: str, text: str):
    kind = next(c.sql_type for c in SAMPLE_COLUMNS if c.name == column)
    if kind == "TEXT":
        return text
    return None if text == "" else float(text)


def test_csv_has_the_unit_bearing_header_and_every_row_exactly(session):
    store, record, rows = session
    chunks = list(iter_export(store, record, "csv"))
    assert len(chunks) > 2  # streamed: a header chunk, then one chunk per batch
    reader = csv.reader(io.StringIO("".join(chunks)))
    header = next(reader)
    assert header == list(COLUMN_NAMES)
    back = [tuple(parsed_value(c, v) for c, v in zip(header, line, strict=True)) for line in reader]
    assert back == rows
    assert back[0][INDEX["pitch_error_deg"]] is None


def test_json_parses_to_the_session_columns_units_and_rows(session):
    store, record, rows = session
    doc = json.loads("".join(iter_export(store, record, "json")))
    assert doc["session"]["id"] == record.id
    assert doc["session"]["start_utc"].startswith("2025-12-06T")
    assert doc["columns"] == list(COLUMN_NAMES)
    assert doc["units"] == UNITS and doc["units"]["speed1_deg_s"] == "deg/s"
    assert [tuple(r) for r in doc["samples"]] == rows


def test_an_empty_session_exports_a_header_and_an_empty_array(tmp_path):
    store = SessionStore.open(tmp_path)
    try:
        record = store.get_session(store.create_session(SessionMeta(name="e", kind="manual")))
        assert "".join(iter_export(store, record, "csv")) == ",".join(COLUMN_NAMES) + "\n"
        assert json.loads("".join(iter_export(store, record, "json")))["samples"] == []
    finally:
        store.close()


def test_file_name_holds_the_session_name_date_and_id(session):
    _, record, _ = session
    assert file_name(record, "csv") == f"paper-exp-run_2025-12-06_session-{record.id}.csv"
    assert file_name(record, "json").endswith(".json")


def test_an_unknown_format_is_refused_by_name(session):
    store, record, _ = session
    with pytest.raises(ValueError, match="'xml'"):
        iter_export(store, record, "xml")


def _export_peak_bytes(store: SessionStore, record, fmt: str) -> tuple[int, int]:
    """(bytes exported, peak Python memory while exporting, chunks thrown away as they come)."""
    tracemalloc.start()
    try:
        total = sum(len(chunk) for chunk in iter_export(store, record, fmt, batch_rows=1000))
        return total, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_export_memory_does_not_grow_with_the_session_length(tmp_path):
    store = SessionStore.open(tmp_path)
    try:
        records = []
        for n in (3_000, 9_000):  # 3 and 9 read batches of 1,000 rows
            sid = store.create_session(SessionMeta(name=f"{n} rows", kind="manual"))
            store.append_samples(sid, 0, [row(i / 200) for i in range(n)])
            records.append(store.get_session(sid))
        for fmt in ("csv", "json"):
            (short_bytes, short_peak), (long_bytes, long_peak) = (
                _export_peak_bytes(store, r, fmt) for r in records
            )
            assert long_bytes > 2.5 * short_bytes
            assert long_peak < 1.3 * short_peak, (fmt, short_peak, long_peak)
    finally:
        store.close()
