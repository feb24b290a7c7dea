"""The session store on a real SQLite file: schema, WAL, paging, streaming reads, delete."""

from __future__ import annotations

import sqlite3

import pytest

from backend.recording.columns import COLUMN_NAMES, INDEX, SAMPLE_COLUMNS
from backend.recording.store import DB_FILE_NAME, SessionMeta, SessionStore, StoreUnavailable


def row(t_s: float, pitch_error_deg: float | None = 0.0, mode: str = "trajectory") -> tuple:
    values: list = [float(i) + t_s for i in range(len(COLUMN_NAMES))]
    values[INDEX["t_s"]] = t_s
    values[INDEX["tick"]] = round(t_s * 200)
    values[INDEX["pitch_error_deg"]] = pitch_error_deg
    values[INDEX["azimuth_error_deg"]] = None if pitch_error_deg is None else -pitch_error_deg
    values[INDEX["mode"]] = mode
    values[INDEX["faults"]] = ""
    values[INDEX["phase"]] = "running" if mode == "trajectory" else mode
    return tuple(values)


@pytest.fixture
def store(tmp_path):
    s = SessionStore.open(tmp_path / "data")
    yield s
    s.close()


def test_open_creates_the_directory_and_a_wal_database(tmp_path):
    store = SessionStore.open(tmp_path / "a" / "b")
    try:
        assert (tmp_path / "a" / "b" / DB_FILE_NAME).is_file()
        conn = sqlite3.connect(tmp_path / "a" / "b" / DB_FILE_NAME)
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        cols = [r[1] for r in conn.execute("PRAGMA table_info(samples)")]
        assert cols == ["session_id", "seq", *COLUMN_NAMES]
        conn.close()
    finally:
        store.close()


def test_every_sample_column_has_a_unit_or_is_text():
    for c in SAMPLE_COLUMNS:
        assert (c.sql_type == "REAL") == (c.unit != ""), c
        assert c.sql_type != "REAL" or c.name.endswith(("_s", "_deg", "_deg_s", "_v", "_a"))


def test_a_data_dir_that_is_a_file_is_unavailable_with_the_path_in_the_message(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(StoreUnavailable, match="file"):
        SessionStore.open(blocker / "data")


def test_session_round_trips_its_metadata(store):
    meta = SessionMeta(
        name="paper-exp",
        kind="trajectory",
        decimation=2,
        loop_rate_hz=200.0,
        controller={"mode": "fpi", "kp": 1.5},
        trajectory={"name": "paper-exp"},
        geometry={"R_mm": 124.24},
        software_version="0.1.0",
        start_unix_s=1e9,
    )
    sid = store.create_session(meta)
    rec = store.get_session(sid)
    assert (rec.name, rec.kind, rec.state, rec.decimation) == (
        "paper-exp",
        "trajectory",
        "recording",
        2,
    )
    assert rec.controller == {"mode": "fpi", "kp": 1.5}
    assert rec.geometry == {"R_mm": 124.24}
    assert rec.start_unix_s == 1e9 and rec.end_unix_s is None
    store.finish_session(
        sid, state="completed", end_unix_s=1e9 + 5, end_reason="done", summary={"duration_s": 5.0}
    )
    rec = store.get_session(sid)
    assert (rec.state, rec.end_unix_s, rec.summary) == ("completed", 1e9 + 5, {"duration_s": 5.0})


def test_finish_refuses_an_unknown_state(store):
    sid = store.create_session(SessionMeta(name="x", kind="manual"))
    with pytest.raises(ValueError, match="'done'"):
        store.finish_session(sid, state="done", end_unix_s=0, end_reason="", summary={})


def test_samples_read_back_in_order_batch_by_batch_with_nulls_kept(store):
    sid = store.create_session(SessionMeta(name="x", kind="manual"))
    rows = [row(i / 200, None if i % 7 == 0 else 0.01 * i) for i in range(1234)]
    store.append_samples(sid, 0, rows[:1000])
    store.append_samples(sid, 1000, rows[1000:], dropped=3)
    batches = list(store.iter_sample_batches(sid, batch_rows=500))
    assert [len(b) for b in batches] == [500, 500, 234]
    assert [r for b in batches for r in b] == rows
    rec = store.get_session(sid)
    assert (rec.sample_count, rec.dropped_samples) == (1234, 3)


def test_a_failed_batch_leaves_nothing_behind(store):
    sid = store.create_session(SessionMeta(name="x", kind="manual"))
    store.append_samples(sid, 0, [row(0.0)])
    store.append_samples(sid, 2, [row(0.01)])
    with pytest.raises(sqlite3.IntegrityError):
        store.append_samples(sid, 1, [row(0.005), row(0.01)])  # seq 1 is new, seq 2 is taken
    assert store.get_session(sid).sample_count == 2
    assert [r for b in store.iter_sample_batches(sid) for r in b] == [row(0.0), row(0.01)]


def test_list_is_newest_first_and_paged(store):
    ids = [
        store.create_session(SessionMeta(name=f"s{i}", kind="manual", start_unix_s=100 + i))
        for i in range(7)
    ]
    total, page1 = store.list_sessions(offset=0, limit=3)
    _, page3 = store.list_sessions(offset=6, limit=3)
    assert total == 7
    assert [r.id for r in page1] == ids[::-1][:3]
    assert [r.id for r in page3] == [ids[0]]


def test_delete_removes_the_session_and_its_samples_and_ids_are_not_reused(store):
    sid = store.create_session(SessionMeta(name="x", kind="manual"))
    store.append_samples(sid, 0, [row(i / 200) for i in range(100)])
    assert store.delete_session(sid) is True
    assert store.get_session(sid) is None
    assert list(store.iter_sample_batches(sid)) == []
    assert store.delete_session(sid) is False
    assert store.create_session(SessionMeta(name="y", kind="manual")) > sid


def test_a_second_connection_reads_while_the_first_writes(store, tmp_path):
    sid = store.create_session(SessionMeta(name="x", kind="manual"))
    store.append_samples(sid, 0, [row(0.0)])
    other = SessionStore(store.path)
    try:
        assert other.get_session(sid).sample_count == 1
        reader = other.iter_sample_batches(sid, batch_rows=1)
        assert next(reader) == [row(0.0)]
        store.append_samples(sid, 1, [row(0.005)])  # writer not blocked by an open reader
        assert next(reader) == [row(0.005)]
    finally:
        other.close()


def test_a_file_from_before_loop_t_s_and_phase_gets_the_columns_and_keeps_its_rows(tmp_path):
    old_columns = [c for c in SAMPLE_COLUMNS if c.name not in ("loop_t_s", "phase")]
    with sqlite3.connect(tmp_path / DB_FILE_NAME) as conn:
        conn.execute(
            "CREATE TABLE samples (session_id INTEGER NOT NULL, seq INTEGER NOT NULL, "
            + ", ".join(f"{c.name} {c.sql_type}" for c in old_columns)
            + ", PRIMARY KEY (session_id, seq)) WITHOUT ROWID"
        )
        conn.execute(
            "INSERT INTO samples (session_id, seq, t_s, mode) VALUES (99, 0, 12.5, 'hold')"
        )
    store = SessionStore.open(tmp_path)
    try:
        sid = store.create_session(SessionMeta(name="new", kind="manual"))
        store.append_samples(sid, 0, [row(0.0)])
        (new,) = [r for batch in store.iter_sample_batches(sid, 10) for r in batch]
        assert new[INDEX["phase"]] == "running"
        (old,) = [r for batch in store.iter_sample_batches(99, 10) for r in batch]
        assert old[INDEX["t_s"]] == 12.5 and old[INDEX["phase"]] is None
    finally:
        store.close()
