"""The writer thread: the producer never blocks, batches land in order, sessions open and close
through the queue, and a store that cannot be written is reported, never raised at the loop."""

from __future__ import annotations

import pytest

from backend.recording.store import SessionMeta, SessionStore, StoreUnavailable
from backend.recording.writer import SessionWriter
from tests.backend.conftest import wait_for
from tests.backend.test_recording_store import row


@pytest.fixture
def writer(tmp_path):
    w = SessionWriter(tmp_path / "data", commit_interval_s=0.05)
    w.start()
    yield w
    w.close()


def test_commit_interval_above_half_a_second_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"commit_interval_s = 0\.6 must be within \(0, 0\.5\]"):
        SessionWriter(tmp_path, commit_interval_s=0.6)


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path):
    w = SessionWriter(tmp_path / "data", capacity=10)  # not started: nothing drains the queue
    results = [w.offer(row(i / 200)) for i in range(25)]
    assert results == [True] * 10 + [False] * 15
    assert w.status.dropped_samples == 15
    assert w.status.queue_depth == 10


def test_samples_are_committed_in_order_into_the_open_session(writer):
    sid = writer.begin(SessionMeta(name="run", kind="manual")).result(timeout=10)
    rows = [row(i / 200, 0.01) for i in range(500)]
    for r in rows:
        writer.offer(r)
    wait_for(lambda: writer.status.committed_samples == 500)
    assert [r for b in writer.store.iter_sample_batches(sid) for r in b] == rows
    assert writer.status.active_session_id == sid


def test_end_completes_the_session_with_its_summary(writer):
    sid = writer.begin(SessionMeta(name="run", kind="trajectory")).result(timeout=10)
    for i in range(201):
        writer.offer(row(i / 200, 0.5))
    record = writer.end("trajectory finished").result(timeout=10)
    assert record.id == sid and record.state == "completed"
    assert record.end_reason == "trajectory finished"
    assert record.sample_count == 201
    assert record.summary["samples"] == 201
    assert record.summary["duration_s"] == pytest.approx(1.0)
    assert record.summary["axes"]["pitch"]["itae"] == pytest.approx(0.5 * 1.0 * 1.005 / 2)
    assert record.summary["dropped_samples"] == 0
    assert writer.status.active_session_id is None


def test_samples_offered_between_sessions_belong_to_neither(writer):
    first = writer.begin(SessionMeta(name="a", kind="manual"))
    writer.offer(row(0.0))
    writer.end("stopped")
    writer.offer(row(0.005))  # nothing open: not recorded
    second = writer.begin(SessionMeta(name="b", kind="manual"))
    writer.offer(row(0.01))
    writer.end("stopped").result(timeout=10)
    a, b = first.result(timeout=1), second.result(timeout=1)
    assert [r for x in writer.store.iter_sample_batches(a) for r in x] == [row(0.0)]
    assert [r for x in writer.store.iter_sample_batches(b) for r in x] == [row(0.01)]


def test_an_unwritable_data_dir_is_reported_and_begin_fails_without_raising_at_offer(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    w = SessionWriter(blocker / "data", commit_interval_s=0.05)
    w.start()
    try:
        status = w.status
        assert not status.available
        assert "recording unavailable" in status.error and str(blocker) in status.error
        with pytest.raises(StoreUnavailable):
            w.begin(SessionMeta(name="x", kind="manual")).result(timeout=10)
        assert w.offer(row(0.0)) is True
    finally:
        w.close()


def test_close_writes_everything_queued(tmp_path):
    w = SessionWriter(tmp_path / "data", commit_interval_s=0.5)
    w.start()
    sid = w.begin(SessionMeta(name="x", kind="manual")).result(timeout=10)
    for i in range(300):
        w.offer(row(i / 200))
    w.close()
    store = SessionStore(tmp_path / "data" / "sessions.sqlite3")
    try:
        assert store.get_session(sid).sample_count == 300
    finally:
        store.close()
