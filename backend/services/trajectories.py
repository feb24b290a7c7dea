"""Trajectories the operator uploads: built and checked once, kept by id, started by id.

Specs are those of :func:`pedestal_core.trajectory.trajectory_from_spec` (paper-sim, paper-exp,
sine, point-to-point, waypoints, csv). Each is checked against the envelope and the slider
speed limit (Eq. 14) with :data:`SPEED_MARGIN` of the motor's rated speed, so that the
feedback loops keep some headroom; a refusal names the time, axis, value and limit. Building
and checking (up to 200,001 samples) run in a low-priority worker thread
(:mod:`backend.background`), never on the service's event loop. The store keeps the newest
:data:`MAX_STORED` trajectories.
"""

from __future__ import annotations

import secrets
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import BaseModel, Field

from backend.background import BACKGROUND
from pedestal_core.geometry import Geometry
from pedestal_core.trajectory import (
    Trajectory,
    TrajectoryError,
    TrajectoryLimits,
    trajectory_from_spec,
)

SPEED_MARGIN = 0.9
"""Fraction of the slider speed limit a trajectory may ask for by itself; the remaining 10 %
is left to the outer loop's corrections (the paper's Eq. 25 needs 22 of 32.8 deg/s)."""
MAX_STORED = 64
PREVIEW_POINTS = 200

RunStatus = Literal["ready", "approach", "running", "completed", "stopped"]


class PosePublic(BaseModel):
    pitch_deg: float
    azimuth_deg: float


class TrajectoryInfo(BaseModel):
    """A stored trajectory: what POST /trajectories returns and GET /trajectories/{id} shows."""

    id: str
    name: str
    kind: str
    duration_s: float
    start: PosePublic = Field(description="the first pose (a start moves there first)")
    status: RunStatus = "ready"
    elapsed_s: float = 0.0
    progress: float = Field(0.0, ge=0, le=1)
    preview: dict[str, list[float]] | None = Field(
        None, description=f"{PREVIEW_POINTS} samples of t_s, pitch, azimuth, rates, speeds"
    )


@dataclass
class _Stored:
    trajectory: Trajectory
    kind: str
    info: TrajectoryInfo
    """What was stored (status "ready"); :meth:`TrajectoryStore.info` adds the run status."""
    preview: dict[str, list[float]] = field(default_factory=dict)
    status: RunStatus = "ready"
    elapsed_s: float = 0.0

    def public(self) -> TrajectoryInfo:
        duration = self.info.duration_s
        return self.info.model_copy(update={
            "status": self.status,
            "elapsed_s": self.elapsed_s,
            "progress": min(1.0, self.elapsed_s / duration) if duration > 0 else 1.0,
        })  # fmt: skip


LIVE: tuple[RunStatus, ...] = ("approach", "running")


class InvalidTrajectory(ValueError):
    """A spec or trajectory that is refused; ``field`` and ``message`` for the 422."""

    def __init__(self, error: TrajectoryError) -> None:
        super().__init__(str(error))
        self.field = error.axis
        self.value = error.value
        self.message = str(error)


def _build(
    spec: dict[str, Any], geometry: Geometry, slider_speed_max_deg_s: float
) -> tuple[Trajectory, dict[str, list[float]]]:
    try:
        trajectory = trajectory_from_spec(spec)
        trajectory.check(
            geometry,
            TrajectoryLimits(slider_speed_max_deg_s=slider_speed_max_deg_s, margin=SPEED_MARGIN),
        )
        preview = trajectory.preview(PREVIEW_POINTS, geometry).as_dict()
    except TrajectoryError as exc:
        raise InvalidTrajectory(exc) from exc
    return trajectory, preview


class TrajectoryStore:
    """Holds checked trajectories by id and their run status. Ids are random (``t-`` and 16
    hex digits, 64 bits): a page on another origin cannot guess the id of a trajectory to
    start it.

    The run status has one source: the statuses the control loop sends with every tick and
    every reply, fed to :meth:`observe` (a listener on the loop's mirror). Nothing else sets
    it."""

    def __init__(self, geometry: Geometry, slider_speed_max_deg_s: float) -> None:
        self._geometry = geometry
        self._speed_max = slider_speed_max_deg_s
        self._items: OrderedDict[str, _Stored] = OrderedDict()

    async def create(self, spec: dict[str, Any]) -> TrajectoryInfo:
        trajectory, preview = await BACKGROUND.run(_build, spec, self._geometry, self._speed_max)
        tid = f"t-{secrets.token_hex(8)}"
        p0, a0 = trajectory.start_pose_deg()
        info = TrajectoryInfo(
            id=tid,
            name=trajectory.name,
            kind=str(spec.get("kind")),
            duration_s=trajectory.duration_s,
            start=PosePublic(pitch_deg=p0, azimuth_deg=a0),
        )
        self._items[tid] = _Stored(trajectory, info.kind, info, preview)
        while len(self._items) > MAX_STORED:
            self._items.popitem(last=False)
        return info.model_copy(update={"preview": preview})

    def get(self, trajectory_id: str) -> _Stored | None:
        return self._items.get(trajectory_id)

    def name_of(self, trajectory_id: str) -> str:
        item = self._items.get(trajectory_id)
        return item.info.name if item else trajectory_id

    def info(self, trajectory_id: str) -> TrajectoryInfo | None:
        """The stored trajectory with its run status, or None."""
        item = self._items.get(trajectory_id)
        return item.public() if item else None

    def observe(
        self,
        progress: tuple[str, str, float, float] | None,
        ended: tuple[str, str, float] | None,
    ) -> None:
        """The loop's status: ``progress`` (id, phase, elapsed_s, duration_s) of the
        trajectory in the loop or None, ``ended`` (id, "completed" | "stopped", elapsed_s) of
        the newest that ended. A run the loop no longer reports as live, and whose end the
        service never saw (lost ticks, a motion process that died), is stopped."""
        live: str | None = None
        if ended is not None:
            self._set(ended[0], "completed" if ended[1] == "completed" else "stopped", ended[2])
        if progress is not None:
            tid, phase, elapsed, _ = progress
            if phase in LIVE:
                live = tid
                self._set(tid, "approach" if phase == "approach" else "running", elapsed)
            elif phase == "done":
                self._set(tid, "completed", elapsed)
        for tid, item in self._items.items():
            if item.status in LIVE and tid != live:
                item.status = "stopped"

    def _set(self, trajectory_id: str, status: RunStatus, elapsed_s: float) -> None:
        item = self._items.get(trajectory_id)
        if item is not None:
            item.status, item.elapsed_s = status, elapsed_s
