"""Retention: drop the oldest finished sessions by age, then by the database's total size.

Defaults (configurable): keep 90 days, and at most 2,000 MB of samples. At 200 Hz a session
takes about 140 MB an hour (measured by ``benchmarks/bench_recording.py``: 196 bytes a row),
so 2 GB holds some fourteen hours of runs; a session still recording is never deleted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from backend.recording.store import SessionStore

DEFAULT_MAX_AGE_DAYS = 90.0
DEFAULT_MAX_TOTAL_MB = 2000.0


@dataclass(frozen=True, slots=True)
class RetentionPolicy:
    """``None`` disables that limit."""

    max_age_days: float | None = DEFAULT_MAX_AGE_DAYS
    max_total_mb: float | None = DEFAULT_MAX_TOTAL_MB

    def __post_init__(self) -> None:
        for name in ("max_age_days", "max_total_mb"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"retention {name} = {value!r} must be above 0 (or None)")


def apply_retention(
    store: SessionStore, policy: RetentionPolicy, now_unix_s: float | None = None
) -> list[int]:
    """Delete what the policy no longer keeps; returns the deleted ids, oldest first."""
    now = time.time() if now_unix_s is None else now_unix_s
    deleted: list[int] = []
    candidates = store.sessions_oldest_first()
    if policy.max_age_days is not None:
        cutoff = now - policy.max_age_days * 86400.0
        while candidates and candidates[0][1] < cutoff:
            session_id, _ = candidates.pop(0)
            store.delete_session(session_id)
            deleted.append(session_id)
    if policy.max_total_mb is not None:
        limit = policy.max_total_mb * 1e6
        while candidates and store.used_bytes() > limit:
            session_id, _ = candidates.pop(0)
            store.delete_session(session_id)
            deleted.append(session_id)
    return deleted
