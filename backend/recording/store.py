"""The session store: one SQLite file (standard-library ``sqlite3``, WAL mode) in the data dir.

Two tables: ``sessions`` (one row per recording: name, kind, state, start and end, the
controller and its parameters, the trajectory, the geometry, the software version, the
summary) and ``samples`` (the rows of :mod:`backend.recording.columns`, clustered by
``(session_id, seq)`` so a session reads back and deletes as one contiguous range).

Durability: WAL with ``synchronous=FULL``, so a committed batch survives a killed process and
a power cut alike; at four commits a second the fsyncs cost nothing the control loop sees,
because only the writer thread commits. Each thread gets its own connection (SQLite
connections must not be shared between threads while in use); WAL lets the API read while
the writer writes. ``auto_vacuum=INCREMENTAL`` returns a deleted session's pages to the disk.

States: ``recording`` (open), ``completed`` (ended normally), ``interrupted`` (found open at
the next start: the server died mid-recording; its committed samples are kept).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from backend.recording.columns import COLUMN_NAMES, SAMPLE_COLUMNS, Sample

DB_FILE_NAME = "sessions.sqlite3"
STATES: tuple[str, ...] = ("recording", "completed", "interrupted")
BUSY_TIMEOUT_MS = 5000

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL,
    kind TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ({", ".join(repr(s) for s in STATES)})),
    start_unix_s REAL NOT NULL,
    end_unix_s REAL,
    end_reason TEXT,
    decimation INTEGER NOT NULL,
    loop_rate_hz REAL,
    controller_json TEXT,
    trajectory_json TEXT,
    geometry_json TEXT,
    software_version TEXT,
    summary_json TEXT,
    sample_count INTEGER NOT NULL DEFAULT 0,
    dropped_samples INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS sessions_by_start ON sessions (start_unix_s);
CREATE TABLE IF NOT EXISTS samples (
    session_id INTEGER NOT NULL,
    seq INTEGER NOT NULL,
    {", ".join(f"{c.name} {c.sql_type}" for c in SAMPLE_COLUMNS)},
    PRIMARY KEY (session_id, seq)
) WITHOUT ROWID;
"""
_INSERT_SAMPLE = (
    f"INSERT INTO samples (session_id, seq, {', '.join(COLUMN_NAMES)}) "
    f"VALUES (?, ?, {', '.join('?' for _ in COLUMN_NAMES)})"
)
_SELECT_SAMPLES = (
    f"SELECT {', '.join(COLUMN_NAMES)} FROM samples "
    "WHERE session_id = ? AND seq >= ? AND seq < ? ORDER BY seq"
)


def _add_missing_sample_columns(conn: sqlite3.Connection) -> None:
    """A file written by an older version lacks the newer sample columns: add them (empty in
    the old rows), so that old and new sessions live in one file."""
    have = {row[1] for row in conn.execute("PRAGMA table_info(samples)")}
    for column in SAMPLE_COLUMNS:
        if column.name not in have:
            conn.execute(f"ALTER TABLE samples ADD COLUMN {column.name} {column.sql_type}")
    conn.commit()


class StoreUnavailable(RuntimeError):
    """The data directory or the database cannot be written (read-only, full, missing)."""


@dataclass(frozen=True, slots=True)
class SessionMeta:
    """What is known about a session when it starts."""

    name: str
    kind: str  # "trajectory" | "manual"
    decimation: int = 1
    loop_rate_hz: float | None = None
    controller: Any = None
    trajectory: Any = None
    geometry: Any = None
    software_version: str | None = None
    start_unix_s: float = field(default_factory=time.time)


@dataclass(frozen=True, slots=True)
class SessionRecord:
    """A stored session, as the API and the CLI show it."""

    id: int
    name: str
    kind: str
    state: str
    start_unix_s: float
    end_unix_s: float | None
    end_reason: str | None
    decimation: int
    loop_rate_hz: float | None
    controller: Any
    trajectory: Any
    geometry: Any
    software_version: str | None
    summary: dict[str, Any] | None
    sample_count: int
    dropped_samples: int


def _loads(text: str | None) -> Any:
    return None if text is None else json.loads(text)


def _record(row: sqlite3.Row) -> SessionRecord:
    return SessionRecord(
        id=row["id"],
        name=row["name"],
        kind=row["kind"],
        state=row["state"],
        start_unix_s=row["start_unix_s"],
        end_unix_s=row["end_unix_s"],
        end_reason=row["end_reason"],
        decimation=row["decimation"],
        loop_rate_hz=row["loop_rate_hz"],
        controller=_loads(row["controller_json"]),
        trajectory=_loads(row["trajectory_json"]),
        geometry=_loads(row["geometry_json"]),
        software_version=row["software_version"],
        summary=_loads(row["summary_json"]),
        sample_count=row["sample_count"],
        dropped_samples=row["dropped_samples"],
    )


class SessionStore:
    """Sessions and their samples in ``<data_dir>/sessions.sqlite3``.

    ``SessionStore.open(data_dir)`` creates the directory and the schema; it raises
    :class:`StoreUnavailable` naming the path and the reason when it cannot.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._all_lock = threading.Lock()

    @classmethod
    def open(cls, data_dir: str | Path) -> SessionStore:
        data_dir = Path(data_dir)
        try:
            data_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreUnavailable(f"data directory {data_dir}: {exc.strerror or exc}") from exc
        store = cls(data_dir / DB_FILE_NAME)
        try:
            conn = store._conn()
            conn.execute("PRAGMA auto_vacuum = INCREMENTAL")  # only takes on a new file
            mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if mode.lower() != "wal":
                raise StoreUnavailable(f"{store.path}: journal_mode is {mode!r}, not WAL")
            conn.executescript(_SCHEMA)
            _add_missing_sample_columns(conn)
        except sqlite3.Error as exc:
            store.close()
            raise StoreUnavailable(f"database {store.path}: {exc}") from exc
        return store

    # -- connections -----------------------------------------------------------------------

    def _conn(self) -> sqlite3.Connection:
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = sqlite3.connect(
                self.path,
                timeout=BUSY_TIMEOUT_MS / 1000,
                isolation_level=None,
                check_same_thread=False,  # only so close() may close it from another thread
            )
            conn.row_factory = sqlite3.Row
            conn.execute("PRAGMA synchronous = FULL")
            conn.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            self._local.conn = conn
            with self._all_lock:
                self._all.append(conn)
        return conn

    def close(self) -> None:
        with self._all_lock:
            conns, self._all = self._all, []
        for conn in conns:
            try:
                conn.close()
            except sqlite3.Error:
                pass
        self._local = threading.local()

    # -- writing (the writer thread; the API for deletes) ----------------------------------

    def create_session(self, meta: SessionMeta) -> int:
        conn = self._conn()
        cur = conn.execute(
            "INSERT INTO sessions (name, kind, state, start_unix_s, decimation, loop_rate_hz,"
            " controller_json, trajectory_json, geometry_json, software_version)"
            " VALUES (?, ?, 'recording', ?, ?, ?, ?, ?, ?, ?)",
            (
                meta.name,
                meta.kind,
                meta.start_unix_s,
                meta.decimation,
                meta.loop_rate_hz,
                json.dumps(meta.controller),
                json.dumps(meta.trajectory),
                json.dumps(meta.geometry),
                meta.software_version,
            ),
        )
        row_id = cur.lastrowid  # set by the INSERT above
        if row_id is None:
            raise StoreUnavailable("the session row was not inserted")
        return int(row_id)

    def append_samples(
        self, session_id: int, first_seq: int, rows: Sequence[Sample], dropped: int = 0
    ) -> None:
        """Insert ``rows`` as seq ``first_seq, first_seq+1, ...`` in one transaction."""
        conn = self._conn()
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.executemany(
                _INSERT_SAMPLE,
                ((session_id, first_seq + i, *row) for i, row in enumerate(rows)),
            )
            conn.execute(
                "UPDATE sessions SET sample_count = sample_count + ?,"
                " dropped_samples = dropped_samples + ? WHERE id = ?",
                (len(rows), dropped, session_id),
            )
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            raise

    def finish_session(
        self,
        session_id: int,
        *,
        state: str,
        end_unix_s: float,
        end_reason: str,
        summary: dict[str, Any],
    ) -> None:
        if state not in STATES[1:]:
            raise ValueError(f"state {state!r} must be one of {STATES[1:]}")
        self._conn().execute(
            "UPDATE sessions SET state = ?, end_unix_s = ?, end_reason = ?, summary_json = ?"
            " WHERE id = ?",
            (state, end_unix_s, end_reason, json.dumps(summary), session_id),
        )

    def delete_session(self, session_id: int) -> bool:
        """Delete a session and its samples; False when there is no such session."""
        conn = self._conn()
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.execute("DELETE FROM samples WHERE session_id = ?", (session_id,))
            gone = conn.execute("DELETE FROM sessions WHERE id = ?", (session_id,)).rowcount
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            raise
        conn.execute("PRAGMA incremental_vacuum")
        return gone > 0

    # -- reading ---------------------------------------------------------------------------

    def get_session(self, session_id: int) -> SessionRecord | None:
        row = self._conn().execute("SELECT * FROM sessions WHERE id = ?", (session_id,)).fetchone()
        return None if row is None else _record(row)

    def list_sessions(self, *, offset: int = 0, limit: int = 50) -> tuple[int, list[SessionRecord]]:
        """``(total, page)``: newest first (by start time, then id)."""
        conn = self._conn()
        total = conn.execute("SELECT COUNT(*) FROM sessions").fetchone()[0]
        rows = conn.execute(
            "SELECT * FROM sessions ORDER BY start_unix_s DESC, id DESC LIMIT ? OFFSET ?",
            (limit, offset),
        ).fetchall()
        return int(total), [_record(r) for r in rows]

    def sessions_in_state(self, state: str) -> list[int]:
        rows = (
            self._conn()
            .execute("SELECT id FROM sessions WHERE state = ? ORDER BY id", (state,))
            .fetchall()
        )
        return [int(r[0]) for r in rows]

    def iter_sample_batches(
        self, session_id: int, batch_rows: int = 5000
    ) -> Iterator[list[Sample]]:
        """The session's samples in order, ``batch_rows`` at a time (plain tuples).

        Each batch is its own short query over a range of ``seq`` (the writer numbers a
        session's samples 0, 1, 2, ... with no gaps), so no read transaction stays open across
        a long download and consecutive batches may come from different threads. Samples
        committed while the iteration runs are included.
        """
        lo = 0
        while True:
            cur = self._conn().cursor()
            cur.row_factory = None
            rows = cur.execute(_SELECT_SAMPLES, (session_id, lo, lo + batch_rows)).fetchall()
            if not rows:
                return
            yield rows
            if len(rows) < batch_rows:
                return
            lo += batch_rows

    def used_bytes(self) -> int:
        """Bytes the database's live pages take (the file less its free pages)."""
        conn = self._conn()
        page_size = conn.execute("PRAGMA page_size").fetchone()[0]
        pages = conn.execute("PRAGMA page_count").fetchone()[0]
        free = conn.execute("PRAGMA freelist_count").fetchone()[0]
        return int((pages - free) * page_size)

    def sessions_oldest_first(self, exclude_state: str = "recording") -> list[tuple[int, float]]:
        rows = (
            self._conn()
            .execute(
                "SELECT id, start_unix_s FROM sessions WHERE state != ? ORDER BY start_unix_s, id",
                (exclude_state,),
            )
            .fetchall()
        )
        return [(int(r[0]), float(r[1])) for r in rows]
