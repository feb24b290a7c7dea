"""Satellite tracking in the running console: predict passes, plan one, pre-position and
follow it through the CommandService (a waypoint trajectory on the loop's clock).

A track job: plan the pass (:func:`pedestal_core.trackplan.plan_track`) from the pose the
pedestal is in; goto the plan's first pose at once (pre-position, well before AOS); at
``AOS - lead`` start the plan as a waypoint trajectory (the pedestal is already on its first
pose, so its clock starts within a tick); report the phase until LOS. A pass already in
progress is joined: the plan is cut to start once the slew there is done, and the part missed
is reported. The sync offset is applied (sky -> mechanical) before the waypoints are made.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from backend.services.commands import CommandInvalid, CommandService
from backend.services.pointing import PointingCalibration
from pedestal_core.geometry import Geometry
from pedestal_core.orbits import Observer, OrbitError, Pass, Satellite, parse_tle, predict_passes
from pedestal_core.trackplan import TrackLimits, TrackPlan, plan_track

log = logging.getLogger(__name__)

SOURCE = "track"
WAYPOINT_STEP_S = 0.5
"""Waypoint spacing of the trajectory (the loop's cubic spline interpolates between them)."""
JOIN_MARGIN_S = 3.0
"""Joining a pass in progress: time allowed beyond the computed slew for the settling."""
PITCH_EDGE_DEG = 0.01
"""Waypoints keep this far inside the pitch envelope so that the spline never overshoots it."""

Phase = Literal["waiting", "tracking", "done", "cancelled", "failed"]


def orbit_invalid(exc: OrbitError) -> CommandInvalid:
    """An OrbitError as the 422 the API gives for any bad value (field from its message)."""
    text = str(exc)
    name = text.split(" ", 1)[0].split("=")[0].strip(":") or "tle"
    return CommandInvalid(name, None, "", message=text)


@dataclass
class TrackJob:
    satellite: str
    pass_: Pass
    plan: TrackPlan
    phase: Phase = "waiting"
    trajectory_id: str | None = None
    joined_late_s: float = 0.0
    detail: str = ""
    task: asyncio.Task[None] | None = field(default=None, repr=False)

    def public(self, now_unix_s: float) -> dict[str, Any]:
        return {
            "satellite": self.satellite,
            "phase": self.phase,
            "detail": self.detail,
            "trajectory_id": self.trajectory_id,
            "joined_late_s": self.joined_late_s,
            "seconds_to_aos": self.pass_.aos_unix_s - now_unix_s,
            "seconds_to_los": self.pass_.los_unix_s - now_unix_s,
            "plan": self.plan.summary(),
            "polar": {
                "t_unix_s": self.plan.t_unix_s[::10].tolist(),
                "pitch_deg": self.plan.target_pitch_deg[::10].tolist(),
                "azimuth_deg": self.plan.target_azimuth_deg[::10].tolist(),
            },
        }


class TrackingService:
    """One track job at a time; a new one replaces the old (which stops)."""

    def __init__(
        self,
        commands: CommandService,
        calibration: PointingCalibration,
        geometry: Geometry,
        *,
        observer: Observer | None,
        lead_s: float,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self._commands = commands
        self._calibration = calibration
        self._geometry = geometry
        self.default_observer = observer
        self.lead_s = lead_s
        self._clock = clock
        self.limits = TrackLimits(max_slider_rate_deg_s=commands.limits.max_slider_speed_deg_s)
        self.job: TrackJob | None = None

    def now_unix_s(self) -> float:
        return self._clock()

    def satellite(self, tle_text: str, observer: Observer | None) -> Satellite:
        where = observer or self.default_observer
        if where is None:
            raise CommandInvalid(
                "observer", None, "",
                message="observer is required: give latitude_deg, longitude_deg, height_m, "
                        "or configure observer_latitude_deg and observer_longitude_deg")
        try:
            return Satellite(parse_tle(tle_text), where)
        except OrbitError as exc:
            raise orbit_invalid(exc) from exc

    def passes(
        self, satellite: Satellite, *, hours: float, min_elevation_deg: float
    ) -> list[Pass]:
        try:
            return predict_passes(satellite, self._clock(), hours * 3600.0,
                                  min_elevation_deg=min_elevation_deg)
        except OrbitError as exc:
            raise orbit_invalid(exc) from exc

    async def track(self, satellite: Satellite, pass_: Pass) -> TrackJob:
        """Plan ``pass_``, pre-position now, and follow it at its time (see module doc)."""
        state = self._commands.state()
        start = self._calibration.to_sky(state.pitch_deg, state.azimuth_deg)
        try:
            plan = await asyncio.to_thread(
                plan_track, satellite, pass_, self.limits, geometry=self._geometry,
                lead_s=self.lead_s, start_pose_deg=start)
        except OrbitError as exc:
            raise orbit_invalid(exc) from exc
        points, joined_late = self._waypoints(plan)
        info = await self._commands.create_trajectory({"kind": "waypoints", "points": points})
        await self.cancel()
        first_pitch, first_az = points[0][1], points[0][2]
        await self._commands.goto(first_pitch, first_az, source=SOURCE)
        job = TrackJob(satellite.tle.name, pass_, plan, trajectory_id=info.id,
                       joined_late_s=joined_late)
        start_at = float(plan.command_unix_s[0]) + joined_late
        job.task = asyncio.create_task(self._follow(job, start_at, info.id))
        self.job = job
        return job

    def _waypoints(self, plan: TrackPlan) -> tuple[list[list[float]], float]:
        """Mechanical waypoints every WAYPOINT_STEP_S; cut at the start for a pass in progress
        (returns the seconds missed)."""
        now = self._clock()
        slew = (plan.preposition_s or 0.0) + JOIN_MARGIN_S
        t_cmd = plan.command_unix_s
        first = max(float(t_cmd[0]), now + slew)
        joined_late = first - float(t_cmd[0])
        if first >= float(t_cmd[-1]) - 10.0:
            raise CommandInvalid(
                "pass_index", None, "",
                message=f"pass_index: the pass ends in {t_cmd[-1] - now:.0f} s, too soon to "
                        f"reach it (the slew takes {slew:.0f} s)")
        grid = np.arange(first, float(t_cmd[-1]), WAYPOINT_STEP_S)
        pitch = np.interp(grid, t_cmd, plan.command_pitch_deg)
        azimuth = np.interp(grid, t_cmd, plan.command_azimuth_deg)
        env = self._geometry.envelope
        low, high = env.pitch_min_deg + PITCH_EDGE_DEG, env.pitch_max_deg - PITCH_EDGE_DEG
        rows = []
        for t, p, a in zip(grid - grid[0], pitch, azimuth, strict=True):
            mp, ma = self._calibration.to_mechanical(float(p), float(a))
            mp = min(max(mp, low), high)
            ma = min(max(ma, env.azimuth_min_deg), env.azimuth_max_deg)
            rows.append([float(t), mp, ma])
        return rows, joined_late

    async def _follow(self, job: TrackJob, start_at_unix_s: float, trajectory_id: str) -> None:
        try:
            await asyncio.sleep(max(start_at_unix_s - self._clock(), 0.0))
            await self._commands.start_trajectory(trajectory_id, source=SOURCE)
            job.phase = "tracking"
            log.info("tracking %s until LOS in %.0f s", job.satellite,
                     job.pass_.los_unix_s - self._clock())
            await asyncio.sleep(max(job.pass_.los_unix_s - self._clock(), 0.0))
            job.phase = "done"
        except asyncio.CancelledError:
            job.phase = "cancelled"
            raise
        except Exception as exc:  # reported in the job's status, not lost in a task
            job.phase, job.detail = "failed", str(exc)
            log.warning("track %s failed: %s", job.satellite, exc)

    async def cancel(self) -> None:
        """End the current job; a motion it started decelerates and holds."""
        job = self.job
        if job is None or job.task is None or job.task.done():
            return
        job.task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await job.task
        if self._commands.state().mode in ("goto", "trajectory"):
            await self._commands.stop(source=SOURCE)

    def status(self) -> dict[str, Any] | None:
        return None if self.job is None else self.job.public(self._clock())


PATH_STEP_S = 10.0
"""Spacing of the sky path returned with each pass (for the dashboard's polar plot)."""


def pass_public(p: Pass, satellite: Satellite | None = None) -> dict[str, Any]:
    """A pass as JSON; with ``satellite``, its sky path every PATH_STEP_S (compass azimuth)."""
    out = asdict(p) | {"duration_s": p.duration_s}
    if satellite is not None:
        t = np.append(np.arange(p.aos_unix_s, p.los_unix_s, PATH_STEP_S), p.los_unix_s)
        look = satellite.look_angles(t)
        out["path"] = {"t_unix_s": t.tolist(), "azimuth_deg": look.azimuth_deg.tolist(),
                       "elevation_deg": look.elevation_deg.tolist()}
    return out
