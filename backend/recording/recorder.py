"""The recorder: the service component that opens and closes sessions and feeds the writer.

It listens to every control-loop tick (``ControlLoop.add_tick_listener``) and, on the loop's
thread, does only this per tick: compare the tick's mode and trajectory id with the previous
tick's, and, while a session is open, turn every ``decimation``-th tick into a row tuple and
:meth:`~backend.recording.writer.SessionWriter.offer` it. Opening a session, the SQL, the
summary and retention all happen in the writer thread.

When sessions open and close:

* every trajectory run is recorded automatically: a session opens on the first tick in
  ``trajectory`` mode (the approach to the first pose included) and closes on the first tick
  in any other mode (``hold`` after it finished; ``goto``/``hold``/``estop``/``fault`` when
  something preempted it) or when another trajectory replaces it; that first tick is the
  run's last row, and after an estop or a fault every tick until both motors report 0 V;
* an operator opens one by hand (:meth:`Recorder.start_manual`, ``POST /api/v1/sessions``) and
  closes it (:meth:`Recorder.stop_manual`); a trajectory run while it is open is part of it;
* one session at a time: asking for a second one while one is open is refused
  (:class:`RecordingConflict`, HTTP 409) with the open session's id;
* at shutdown the open session is closed (``server shutdown``); after a crash the next start
  marks it ``interrupted`` (:mod:`backend.recording.recovery`).

Threading: ``on_tick``, ``start_manual`` and ``stop_manual`` run on the service's event loop
thread (the control loop's), so the recorder's own fields need no lock; the writer is the
only other thread.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
from collections.abc import Callable
from concurrent.futures import Future
from importlib import metadata
from pathlib import Path
from typing import Any

from backend.recording.columns import Sample
from backend.recording.retention import RetentionPolicy
from backend.recording.store import SessionMeta, SessionRecord, SessionStore, StoreUnavailable
from backend.recording.writer import DEFAULT_COMMIT_INTERVAL_S, SessionWriter, WriterStatus
from pedestal_core.modes import Mode

log = logging.getLogger(__name__)

MAX_DECIMATION = 1000
WRITER_REPLY_TIMEOUT_S = 30.0
"""How long a route waits for the writer to open or close a session (it answers within one
commit interval unless the disk hangs)."""
MAX_NAME_LENGTH = 100
STOP_MODES = (Mode.ESTOP, Mode.FAULT)
STOP_TAIL_TICKS = 100
"""At most this many ticks after an estop or a fault are added to the run that it ended (it
takes one or two for the motors to report 0 V)."""


class RecordingConflict(Exception):
    """A session is already open (or none is): HTTP 409 with this detail."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


def software_version() -> str:
    try:
        return metadata.version("pedestal")
    except metadata.PackageNotFoundError:
        return "unknown"


def sample_row(s: Any, t0_s: float, phase: str) -> Sample:
    """A :class:`backend.control_loop.TickSample` as a row in column order (NaN -> NULL);
    ``t0_s`` is the loop time of the session's first row, ``phase`` the tick's phase."""
    return (
        s.t_s - t0_s,
        s.tick,
        s.pitch_ref_deg,
        s.azimuth_ref_deg,
        s.pitch_deg,
        s.azimuth_deg,
        s.pitch_error_deg,
        s.azimuth_error_deg,
        s.theta1_deg,
        s.theta2_deg,
        s.speed1_deg_s,
        s.speed2_deg_s,
        s.speed1_ref_deg_s,
        s.speed2_ref_deg_s,
        s.voltage1_v,
        s.voltage2_v,
        s.current1_a,
        s.current2_a,
        s.mode,
        "; ".join(s.faults),
        s.t_s,
        phase,
        s.pitch_true_deg,
        s.azimuth_true_deg,
        s.pitch_ref_deg - s.pitch_true_deg,
        s.azimuth_ref_deg - s.azimuth_true_deg,
    )


@dataclasses.dataclass(slots=True)
class _OpenSession:
    kind: str  # "trajectory" | "manual"
    name: str
    decimation: int
    trajectory_id: str | None
    future: Future[int]
    ticks: int = 0
    t0_s: float | None = None
    closing: str | None = None
    """Set when an estop or a fault ended the run: the reason it closes with."""
    tail_ticks: int = 0
    running_trajectory: str | None = None
    """The trajectory whose clock has started (its approach is over)."""

    def row(self, sample: Any) -> Sample:
        if self.t0_s is None:
            self.t0_s = sample.t_s
        return sample_row(sample, self.t0_s, self.phase(sample))

    def phase(self, sample: Any) -> str:
        """approach | running for a trajectory tick, else the mode."""
        if sample.mode != Mode.TRAJECTORY:
            return str(sample.mode)
        if sample.trajectory_elapsed_s > 0.0:
            self.running_trajectory = sample.trajectory_id
        return "running" if self.running_trajectory == sample.trajectory_id else "approach"


class Recorder:
    """Records sessions from the control loop's ticks into ``<data_dir>/sessions.sqlite3``.

    ``loop`` needs ``add_tick_listener(fn) -> remove`` and ``rate_hz``; ``controller_config``
    returns the outer loop's configuration (JSON-ready); ``trajectory_info(id)`` describes a
    trajectory (JSON-ready, or None).
    """

    def __init__(
        self,
        *,
        loop: Any,
        data_dir: str | Path,
        geometry: Any = None,
        controller_config: Callable[[], Any] = lambda: None,
        trajectory_info: Callable[[str], Any] = lambda trajectory_id: {"id": trajectory_id},
        decimation: int = 1,
        commit_interval_s: float = DEFAULT_COMMIT_INTERVAL_S,
        retention: RetentionPolicy | None = None,
        capacity: int | None = None,
    ) -> None:
        self.decimation = check_decimation(decimation)
        self._loop = loop
        self._geometry = _jsonable(geometry)
        self._controller_config = controller_config
        self._trajectory_info = trajectory_info
        rate = float(getattr(loop, "rate_hz", 200.0))
        self.writer = SessionWriter(
            data_dir,
            commit_interval_s=commit_interval_s,
            retention=retention,
            capacity=capacity or max(1, int(60 * rate)),
        )
        self._open: _OpenSession | None = None
        self._last_mode: str | None = None
        self._last_trajectory: str | None = None
        self._remove_listener: Callable[[], None] | None = None

    # -- lifecycle -------------------------------------------------------------------------

    async def start(self) -> None:
        await asyncio.to_thread(self.writer.start)
        self._remove_listener = self._loop.add_tick_listener(self.on_tick)

    async def stop(self) -> None:
        if self._remove_listener is not None:
            self._remove_listener()
            self._remove_listener = None
        if self._open is not None:
            self._close("server shutdown")
        await asyncio.to_thread(self.writer.close)

    # -- what the API and the state show ---------------------------------------------------

    @property
    def store(self) -> SessionStore:
        """The store for reads and deletes; :class:`StoreUnavailable` when it cannot be used."""
        store = self.writer.store
        if store is None:
            raise StoreUnavailable(
                self.writer.status.error
                or "recording store is not open yet (recovering interrupted sessions)"
            )
        return store

    @property
    def status(self) -> WriterStatus:
        return self.writer.status

    def active_session_id(self) -> int | None:
        """The open session's id (None while none is open, or before the writer created it)."""
        if self._open is None or not self._open.future.done():
            return None
        if self._open.future.exception() is not None:
            return None
        return self._open.future.result()

    def faults(self) -> list[str]:
        """Recording problems for the state's ``faults`` (empty when all is well)."""
        error = self.writer.status.error
        return [] if error is None else [error]

    def health(self) -> dict[str, Any]:
        st = self.writer.status
        return {
            "ok": st.available,
            "error": st.error,
            "data_dir": str(self.writer.data_dir),
            "active_session_id": self.active_session_id(),
            "queue_depth": st.queue_depth,
            "dropped_samples": st.dropped_samples,
            "committed_samples": st.committed_samples,
            "recovered_sessions": list(st.recovered_sessions),
        }

    # -- hand-started sessions -------------------------------------------------------------

    async def start_manual(self, name: str, decimation: int | None = None) -> int:
        """Open a named session now; returns its id. 409 when one is open, 503 when the store
        cannot be written."""
        name = check_name(name)
        dec = self.decimation if decimation is None else check_decimation(decimation)
        self._refuse_if_open()
        self._begin("manual", name, dec, None)
        assert self._open is not None
        try:
            return await asyncio.wait_for(
                asyncio.wrap_future(self._open.future), WRITER_REPLY_TIMEOUT_S
            )
        except (StoreUnavailable, TimeoutError) as exc:
            self._close("could not be opened")
            raise StoreUnavailable(str(exc) or "the session writer did not answer") from exc

    async def stop_manual(self, session_id: int) -> SessionRecord | None:
        """Close the open session if it is ``session_id``; returns the finished record."""
        active = self.active_session_id()
        if self._open is None or active != session_id:
            detail = f"session {session_id} is not recording" + (
                "" if active is None else f"; session {active} is"
            )
            raise RecordingConflict(detail)
        try:
            return await asyncio.wait_for(
                asyncio.wrap_future(self._close("stopped by operator")), WRITER_REPLY_TIMEOUT_S
            )
        except TimeoutError:
            return None

    # -- the tick listener (the control loop's thread; must stay cheap) --------------------

    def on_tick(self, sample: Any) -> None:
        """The tick listener: the control loop calls it at the end of every tick."""
        mode = sample.mode
        tid = sample.trajectory_id if mode == Mode.TRAJECTORY else None
        if tid != self._last_trajectory or mode != self._last_mode:
            ending = self._open
            if (
                ending is not None
                and ending.kind == "trajectory"
                and tid is None
                and ending.closing is None
                and mode not in STOP_MODES
            ):
                # The tick that ended the run (the hold, the goto) is its last row, whatever
                # the decimation.
                self.writer.offer(ending.row(sample))
            self._transition(mode, tid)
            self._last_mode, self._last_trajectory = mode, tid
        session = self._open
        if session is None:
            return
        if session.closing is not None:
            # An estop or a fault ended the run: record every tick until both motors report
            # 0 V (the board's feedback lags the command by a tick), so the stop is in the data.
            self.writer.offer(session.row(sample))
            session.tail_ticks -= 1
            if _motors_off(sample) or session.tail_ticks <= 0:
                self._close(session.closing)
            return
        if session.ticks % session.decimation == 0:
            self.writer.offer(session.row(sample))
        session.ticks += 1

    def _transition(self, mode: str, tid: str | None) -> None:
        session = self._open
        if session is not None and session.closing is not None:
            self._close(session.closing)  # the mode changed again before the motors stopped
            session = None
        if session is not None and session.kind == "trajectory" and tid != session.trajectory_id:
            if mode in STOP_MODES and tid is None:
                session.closing = f"trajectory ended: mode {mode}"
                session.tail_ticks = STOP_TAIL_TICKS
            elif tid is not None:
                self._close(f"replaced by trajectory {tid}")
            elif mode == Mode.HOLD:
                self._close("trajectory finished or stopped; holding")
            else:
                self._close(f"trajectory ended: mode {mode}")
        if tid is not None and self._open is None:
            info = self._trajectory_info(tid)
            name = str(info.get("name", tid)) if isinstance(info, dict) else tid
            self._begin("trajectory", name, self.decimation, tid, info)

    # -- opening and closing through the writer's queue ------------------------------------

    def _refuse_if_open(self) -> None:
        if self._open is not None:
            active = self.active_session_id()
            which = f"session {active}" if active is not None else "a session"
            raise RecordingConflict(
                f"{which} ({self._open.kind} {self._open.name!r}) is recording; "
                + (
                    "it ends with its trajectory"
                    if self._open.kind == "trajectory"
                    else f"POST /api/v1/sessions/{active}/stop first"
                )
            )

    def _begin(
        self, kind: str, name: str, decimation: int, tid: str | None, trajectory: Any = None
    ) -> None:
        rate = float(getattr(self._loop, "rate_hz", math.nan))
        meta = SessionMeta(
            name=name,
            kind=kind,
            decimation=decimation,
            loop_rate_hz=rate,
            controller=_jsonable(self._controller_config()),
            trajectory=_jsonable(trajectory),
            geometry=self._geometry,
            software_version=software_version(),
        )
        future = self.writer.begin(meta)
        future.add_done_callback(_log_failed_begin)
        self._open = _OpenSession(kind, name, decimation, tid, future)

    def _close(self, reason: str) -> Future[SessionRecord | None]:
        self._open = None
        return self.writer.end(reason)


def _motors_off(sample: Any) -> bool:
    """Both armature voltages at 0 (or not reported)."""
    return all(not (abs(v) > 0.0) for v in (sample.voltage1_v, sample.voltage2_v))


def _log_failed_begin(future: Future[int]) -> None:
    exc = future.exception()
    if exc is not None:
        log.warning("session not recorded: %s", exc)


def check_name(name: str) -> str:
    name = name.strip()
    if not 1 <= len(name) <= MAX_NAME_LENGTH:
        raise ValueError(f"name = {name!r} must be 1 to {MAX_NAME_LENGTH} characters")
    return name


def check_decimation(decimation: int) -> int:
    if isinstance(decimation, bool) or not isinstance(decimation, int):
        raise ValueError(f"decimation = {decimation!r} must be an integer")
    if not 1 <= decimation <= MAX_DECIMATION:
        raise ValueError(f"decimation = {decimation} must be within [1, {MAX_DECIMATION}]")
    return decimation


def _jsonable(value: Any) -> Any:
    """pydantic models and dataclasses as plain data; everything else as it is."""
    if value is None:
        return None
    if hasattr(value, "model_dump"):
        return value.model_dump(mode="json")
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(value).items()}
    return value
