"""The recording benchmark's synthetic session: what `make bench` writes and downloads must be
rows the store takes, column for column (its hour stopped `make bench` with an AssertionError
once the recording gained columns the benchmark did not know)."""

from __future__ import annotations

from backend.recording.columns import INDEX, SAMPLE_COLUMNS
from backend.recording.store import SessionMeta, SessionStore
from benchmarks.bench_recording import _hour_of_rows


def test_the_benchmarks_rows_fill_every_column_and_read_back_unchanged(tmp_path):
    rows = _hour_of_rows(400)
    assert all(len(r) == len(SAMPLE_COLUMNS) for r in rows)
    assert [r[INDEX["tick"]] for r in rows] == list(range(400))
    store = SessionStore.open(tmp_path)
    try:
        sid = store.create_session(SessionMeta(name="bench rows", kind="manual"))
        store.append_samples(sid, 0, rows)
        back = [tuple(r) for batch in store.iter_sample_batches(sid) for r in batch]
    finally:
        store.close()
    assert back == rows
