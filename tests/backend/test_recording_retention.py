"""Retention by age and by total size: oldest finished sessions go first, an open one never."""

from __future__ import annotations

import pytest

from backend.recording.retention import RetentionPolicy, apply_retention
from backend.recording.store import SessionMeta, SessionStore
from tests.backend.test_recording_store import row

DAY_S = 86400.0


@pytest.fixture
def store(tmp_path):
    s = SessionStore.open(tmp_path)
    yield s
    s.close()


def finished(store: SessionStore, start_unix_s: float, n_rows: int = 10) -> int:
    sid = store.create_session(SessionMeta(name="s", kind="manual", start_unix_s=start_unix_s))
    store.append_samples(sid, 0, [row(i / 200) for i in range(n_rows)])
    store.finish_session(
        sid, state="completed", end_unix_s=start_unix_s + 1, end_reason="", summary={}
    )
    return sid


def test_sessions_older_than_the_age_limit_are_deleted(store):
    now = 1e9
    old = finished(store, now - 40 * DAY_S)
    young = finished(store, now - 2 * DAY_S)
    deleted = apply_retention(store, RetentionPolicy(max_age_days=30, max_total_mb=None), now)
    assert deleted == [old]
    assert store.get_session(old) is None and store.get_session(young) is not None


def test_oldest_go_first_until_the_total_size_fits(store):
    ids = [finished(store, 1000.0 + i, n_rows=5000) for i in range(4)]
    per_session = store.used_bytes() / 4
    limit_mb = 2.5 * per_session / 1e6
    deleted = apply_retention(
        store, RetentionPolicy(max_age_days=None, max_total_mb=limit_mb), 2000.0
    )
    assert deleted == ids[:2]
    assert store.used_bytes() <= limit_mb * 1e6


def test_an_open_session_is_never_deleted(store):
    open_id = store.create_session(SessionMeta(name="live", kind="manual", start_unix_s=1.0))
    store.append_samples(open_id, 0, [row(i / 200) for i in range(5000)])
    apply_retention(store, RetentionPolicy(max_age_days=1, max_total_mb=0.001), 1e9)
    assert store.get_session(open_id).state == "recording"


def test_a_limit_of_zero_is_refused_by_name():
    with pytest.raises(ValueError, match="max_total_mb = 0"):
        RetentionPolicy(max_total_mb=0)
