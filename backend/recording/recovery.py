"""Crash recovery: at start-up, sessions still marked ``recording`` become ``interrupted``.

A session is left ``recording`` only when the server died without closing it (``kill -9``,
a power cut, an OOM kill). Every batch the writer committed before that is in the file;
recovery keeps those samples, sets the end time from the last of them and computes the
summary over them, so an interrupted session lists, shows and downloads like any other.
"""

from __future__ import annotations

from backend.recording.store import SessionStore
from backend.recording.summary import SummaryAccumulator

INTERRUPTED_REASON = "server stopped without closing the session; found open at the next start"


def recover_interrupted(store: SessionStore) -> list[int]:
    """Mark every open session ``interrupted``; returns their ids."""
    recovered: list[int] = []
    for session_id in store.sessions_in_state("recording"):
        record = store.get_session(session_id)
        if record is None:
            continue
        summary = SummaryAccumulator().add_all(store.iter_sample_batches(session_id)).result()
        summary["dropped_samples"] = record.dropped_samples
        store.finish_session(
            session_id,
            state="interrupted",
            end_unix_s=record.start_unix_s + summary["duration_s"],
            end_reason=INTERRUPTED_REASON,
            summary=summary,
        )
        recovered.append(session_id)
    return recovered
