"""The writer thread: takes samples from a queue and commits them in batches, off the loop.

The control loop calls :meth:`SessionWriter.offer` once per recorded tick. ``offer`` appends a
tuple to a ``collections.deque`` (one atomic operation under the GIL, no lock the writer could
hold) and returns; when the queue already holds ``capacity`` items it drops the sample and
counts it instead, so the loop never waits on disk, however slow or broken the disk is.

The writer wakes every ``commit_interval_s`` (default 0.25 s, at most 0.5 s, so that a ``kill -9``
loses at most the last half second), drains the queue and commits what it
took in one transaction. Session starts and ends travel through the same queue, so every
sample lands in the session that was open when the loop produced it. A failing disk (full,
read-only, gone) does not raise into anyone: the writer keeps the unwritten rows (up to
``capacity``), reports the error in :attr:`status` and retries at the next interval; once the
store is back the error clears. Threading: only this thread writes samples; ``status`` is a
snapshot other threads may read at any time.
"""

from __future__ import annotations

import collections
import concurrent.futures
import itertools
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from backend.recording.columns import Sample
from backend.recording.recovery import recover_interrupted
from backend.recording.retention import RetentionPolicy, apply_retention
from backend.recording.store import SessionMeta, SessionRecord, SessionStore, StoreUnavailable
from backend.recording.summary import SummaryAccumulator

log = logging.getLogger(__name__)

DEFAULT_COMMIT_INTERVAL_S = 0.25
MAX_COMMIT_INTERVAL_S = 0.5
DEFAULT_CAPACITY = 60 * 200  # one minute of samples at the default 200 Hz loop rate
RETRY_INTERVAL_S = 5.0


@dataclass(frozen=True, slots=True)
class WriterStatus:
    """What /health and the state's faults report about recording."""

    available: bool
    error: str | None
    active_session_id: int | None
    queue_depth: int
    dropped_samples: int  # since the server started: queue full or store failing
    committed_samples: int
    last_commit_unix_s: float | None
    recovered_sessions: tuple[int, ...] = ()


@dataclass(slots=True)
class _Begin:
    meta: SessionMeta
    future: concurrent.futures.Future[int] = field(default_factory=concurrent.futures.Future)


@dataclass(slots=True)
class _End:
    reason: str
    future: concurrent.futures.Future[SessionRecord | None] = field(
        default_factory=concurrent.futures.Future
    )


@dataclass(slots=True)
class _Open:
    """The session the writer is filling."""

    id: int
    next_seq: int = 0
    summary: SummaryAccumulator = field(default_factory=SummaryAccumulator)
    dropped_seen: int = 0  # value of the drop counter when this session's count was last taken


class SessionWriter:
    """Owns the store's writes in one daemon thread. ``start()`` then ``offer/begin/end``."""

    def __init__(
        self,
        data_dir: str | Path,
        *,
        commit_interval_s: float = DEFAULT_COMMIT_INTERVAL_S,
        capacity: int = DEFAULT_CAPACITY,
        retention: RetentionPolicy | None = None,
    ) -> None:
        if not 0 < commit_interval_s <= MAX_COMMIT_INTERVAL_S:
            raise ValueError(
                f"commit_interval_s = {commit_interval_s!r} must be within "
                f"(0, {MAX_COMMIT_INTERVAL_S}] s"
            )
        if capacity < 1:
            raise ValueError(f"capacity = {capacity!r} must be at least 1 sample")
        self.data_dir = Path(data_dir)
        self.commit_interval_s = commit_interval_s
        self.capacity = capacity
        self.retention = retention or RetentionPolicy()
        self._queue: collections.deque[Any] = collections.deque()
        self._dropped = itertools.count()  # next() only from the producer's thread
        self._dropped_total = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="session-writer", daemon=True)
        self._store: SessionStore | None = None
        self._open: _Open | None = None
        self._pending: list[Sample] = []
        self._committed = 0
        self._last_commit: float | None = None
        self._error: str | None = None
        self._recovered: tuple[int, ...] = ()
        self._next_retry = 0.0
        self._ready = threading.Event()

    # -- producer side (the control loop's thread) -----------------------------------------

    def offer(self, row: Sample) -> bool:
        """Queue one sample; never blocks. False (and counted) when the queue is full."""
        if len(self._queue) >= self.capacity:
            self._dropped_total = next(self._dropped) + 1
            return False
        self._queue.append(row)
        return True

    def begin(self, meta: SessionMeta) -> concurrent.futures.Future[int]:
        """Open a session; samples offered after this call belong to it. Resolves to its id."""
        item = _Begin(meta)
        self._queue.append(item)  # control items are never dropped
        self._wake.set()
        return item.future

    def end(self, reason: str) -> concurrent.futures.Future[SessionRecord | None]:
        """Close the open session after the samples offered before this call."""
        item = _End(reason)
        self._queue.append(item)
        self._wake.set()
        return item.future

    # -- lifecycle -------------------------------------------------------------------------

    def start(self, wait_s: float = 10.0) -> None:
        """Start the thread and wait until it has opened (or failed to open) the store."""
        self._thread.start()
        self._ready.wait(wait_s)

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then stop the thread and close the store."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    @property
    def status(self) -> WriterStatus:
        return WriterStatus(
            available=self._store is not None and self._error is None,
            error=self._error,
            active_session_id=None if self._open is None else self._open.id,
            queue_depth=len(self._queue) + len(self._pending),
            dropped_samples=self._dropped_total,
            committed_samples=self._committed,
            last_commit_unix_s=self._last_commit,
            recovered_sessions=self._recovered,
        )

    @property
    def store(self) -> SessionStore | None:
        return self._store

    # -- the thread ------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._ensure_store()
            self._ready.set()
            while True:
                self._wake.wait(self.commit_interval_s)
                self._wake.clear()
                stopping = self._stop.is_set()
                if self._store is None:
                    self._ensure_store()  # a data directory that becomes writable is picked up
                self._drain()
                if stopping and not self._queue:
                    break
        except Exception:  # never let the thread die silently
            log.exception("session writer crashed")
            self._error = "session writer crashed; see the server log"
        finally:
            self._ready.set()
            if self._store is not None:
                self._store.close()

    def _ensure_store(self) -> bool:
        if self._store is not None:
            return True
        now = time.monotonic()
        if now < self._next_retry:
            return False
        self._next_retry = now + RETRY_INTERVAL_S
        try:
            store = SessionStore.open(self.data_dir)
            self._recovered = tuple(recover_interrupted(store))
            apply_retention(store, self.retention)
        except (StoreUnavailable, OSError, Exception) as exc:  # noqa: B014 - report any cause
            self._error = f"recording unavailable: {exc}"
            log.warning("%s", self._error)
            return False
        self._store = store
        self._error = None
        return True

    def _drain(self) -> None:
        take = len(self._queue)
        batch: list[Sample] = []
        for _ in range(take):
            item = self._queue.popleft()
            if isinstance(item, tuple):
                batch.append(item)
            else:
                self._flush(batch)
                batch = []
                try:
                    self._control(item)
                except Exception as exc:  # whoever waits on it gets an answer, never a hang
                    log.exception("session writer: %s failed", type(item).__name__)
                    if not item.future.done():
                        item.future.set_exception(StoreUnavailable(f"recording failed: {exc}"))
        self._flush(batch)

    def _flush(self, rows: list[Sample]) -> None:
        if self._open is None:
            return  # no open session (it failed to open): nothing to attribute these to
        if rows:
            room = self.capacity - len(self._pending)
            self._pending.extend(rows[:room])
            if len(rows) > room:
                self._dropped_total += len(rows) - room
        store = self._store if self._pending and self._ensure_store() else None
        if store is None:
            return
        session = self._open
        dropped_now = self._dropped_total
        try:
            store.append_samples(
                session.id,
                session.next_seq,
                self._pending,
                dropped=dropped_now - session.dropped_seen,
            )
        except Exception as exc:  # full disk, read-only file, I/O error: keep rows, retry
            self._error = f"recording write failed: {exc}"
            log.warning("%s (%d rows kept for retry)", self._error, len(self._pending))
            return
        session.summary.add(self._pending)
        session.next_seq += len(self._pending)
        session.dropped_seen = dropped_now
        self._committed += len(self._pending)
        self._last_commit = time.time()
        self._pending = []
        self._error = None

    def _control(self, item: _Begin | _End) -> None:
        if isinstance(item, _Begin):
            if self._open is not None:
                self._finish("superseded by a new session")
            store = self._store if self._ensure_store() else None
            if store is None:
                item.future.set_exception(StoreUnavailable(self._error or "store unavailable"))
                return
            try:
                session_id = store.create_session(item.meta)
            except Exception as exc:
                self._error = f"recording unavailable: {exc}"
                item.future.set_exception(StoreUnavailable(self._error))
                return
            self._open = _Open(session_id, dropped_seen=self._dropped_total)
            item.future.set_result(session_id)
        else:
            item.future.set_result(self._finish(item.reason))

    def _finish(self, reason: str) -> SessionRecord | None:
        session = self._open
        if session is None:
            return None
        self._flush([])
        self._open = None
        lost = len(self._pending)
        self._pending = []
        if self._store is None:
            return None  # stays "recording" in the file: recovered as interrupted next start
        summary = session.summary.result()
        try:
            record = self._store.get_session(session.id)
            summary["dropped_samples"] = (0 if record is None else record.dropped_samples) + lost
            self._store.finish_session(
                session.id,
                state="completed",
                end_unix_s=time.time(),
                end_reason=reason,
                summary=summary,
            )
            apply_retention(self._store, self.retention)
            return self._store.get_session(session.id)
        except Exception as exc:  # left "recording": the next start recovers it as interrupted
            self._error = f"recording write failed: {exc}"
            log.warning("could not close session %d: %s", session.id, exc)
            return None
