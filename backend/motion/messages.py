"""What crosses the channel (:mod:`backend.motion.channel`) between the two processes.

In: :class:`MotionConfig` once at start, then :class:`Command` (each answered by a
:class:`Reply`). Out: :class:`Hello` once the loop runs, :class:`Tick` every control period
(dropped when the service is slow to read; the next one counts what was lost), and
:class:`LogEntry` and :class:`Reply` messages, which are never dropped (kept and sent again
on the next tick when the buffer is full). Every :class:`Tick` and :class:`Reply` carries the
loop's :class:`MotionStatus`, the newest trajectory's end included, so a reader that lost
ticks still learns how a run ended. The estop does not travel here: it is
a counter in :class:`backend.motion.channel.SharedBlock`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from backend.boards.base import LinkStatus
from backend.compact_pickle import pickled_by_fields
from backend.control_loop import PeriodSummary, TickSample
from backend.settings import Settings
from pedestal_core.control import DualLoopController
from pedestal_core.geometry import Geometry
from pedestal_core.modes import Mode


@dataclass(frozen=True)
class MotionConfig:
    """Everything the motion process needs to build its board and control loop."""

    settings: Settings
    geometry: Geometry
    controller: DualLoopController
    max_slider_speed_deg_s: float
    max_rate_deg_s: float
    """The fastest attitude rate a motion can have (what a stop decelerates from)."""
    service_timeout_s: float
    """With no heartbeat from the service for this long, the loop stops the motion."""
    log_level: str = "info"
    log_json: bool = False


@dataclass(frozen=True)
class Command:
    """A call of one :class:`backend.control_loop.ControlLoop` command by name."""

    request_id: int
    name: str
    args: tuple[Any, ...] = ()


@pickled_by_fields
@dataclass(frozen=True, slots=True)
class MotionStatus:
    """What the service mirrors of the loop besides the tick sample."""

    ticks: int
    overruns: int
    mode: Mode
    faults: tuple[str, ...]
    goal: tuple[float, float] | None
    progress: tuple[str, str, float, float] | None
    """(id, phase, elapsed_s, duration_s) of the trajectory in the loop, None without one."""
    ended: tuple[str, str, float] | None
    """(id, "completed" | "stopped", elapsed_s) of the newest trajectory that ended."""
    controller_mode: str
    envelope_fault_only: bool
    outside_envelope_deg: float
    period: PeriodSummary
    link: LinkStatus
    dropped_ticks: int


@dataclass(frozen=True)
class Hello:
    """The loop runs: its clock origin (``time.perf_counter``, the same clock in both
    processes on Linux), what the board can do and the scheduling it got."""

    pid: int
    t0_perf_s: float
    supports_zero: bool
    scheduling: str
    status: MotionStatus


@pickled_by_fields
@dataclass(frozen=True, slots=True)
class Tick:
    sample: TickSample
    status: MotionStatus


@dataclass(frozen=True)
class Reply:
    request_id: int
    status: MotionStatus
    error: str | None = None


@dataclass(frozen=True)
class LogEntry:
    """A log record of the motion process, for the service's own log (one stream): the
    record's attributes that :func:`logging.makeLogRecord` takes back."""

    record: dict[str, Any]
