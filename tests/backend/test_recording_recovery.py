"""Crash recovery on a real file: a session left open becomes interrupted, samples kept."""

from __future__ import annotations

import pytest

from backend.recording.recovery import recover_interrupted
from backend.recording.store import SessionMeta, SessionStore
from tests.backend.test_recording_store import row


def test_an_open_session_becomes_interrupted_with_its_samples_and_summary(tmp_path):
    store = SessionStore.open(tmp_path)
    sid = store.create_session(SessionMeta(name="cut", kind="trajectory", start_unix_s=5000.0))
    rows = [row(10.0 + i / 200, 0.25) for i in range(401)]
    store.append_samples(sid, 0, rows)
    done = store.create_session(SessionMeta(name="ok", kind="manual"))
    store.finish_session(done, state="completed", end_unix_s=1.0, end_reason="x", summary={})
    store.close()  # the process "dies" here: nothing finished the first session

    store = SessionStore.open(tmp_path)
    try:
        assert recover_interrupted(store) == [sid]
        rec = store.get_session(sid)
        assert rec.state == "interrupted"
        assert rec.end_unix_s == pytest.approx(5002.0)
        assert rec.summary["samples"] == 401
        assert rec.summary["axes"]["pitch"]["itae"] == pytest.approx(0.25 * 2.0 * 2.005 / 2)
        assert [r for b in store.iter_sample_batches(sid) for r in b] == rows
        assert store.get_session(done).state == "completed"
        assert recover_interrupted(store) == []
    finally:
        store.close()
