"""Satellite tracking in the running console: predict passes, plan one, pre-position and
follow it through the CommandService (a waypoint trajectory on the loop's clock).

A track job: plan the pass (:func:`pedestal_core.trackplan.plan_track`) from the pose the
pedestal is in; goto the plan's first pose at once at the goto rate (pre-position);
at ``AOS - lead``, once that goto has ended, start the rest of the plan as a waypoint
trajectory whose first row is the pose reached and which joins the plan JOIN_S later (the
pedestal is already on its first pose, so the trajectory's clock starts within a tick and
stays on the satellite's time). A pass already in progress is joined where the slew can reach
it, and the time missed is reported. The sync offset is applied (sky -> mechanical) to every
waypoint. A goto or stop from any front door during the pass preempts it (phase
``preempted``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from backend.background import BACKGROUND
from backend.services.commands import CommandInvalid, CommandService
from backend.sky.pointing import PointingCalibration
from backend.sky.predictor import PassPredictor
from pedestal_core.element_age import ElementAge, ElementAgeLimits
from pedestal_core.geometry import Geometry
from pedestal_core.modes import Mode
from pedestal_core.orbits import Observer, OrbitError, Pass, Satellite, parse_tle
from pedestal_core.pass_prediction import Prediction, PredictionRequest
from pedestal_core.trackplan import TrackLimits, TrackPlan, plan_track

log = logging.getLogger(__name__)

SOURCE = "track"
WAYPOINT_STEP_S = 0.5
"""Waypoint spacing of the trajectory (the loop's cubic spline interpolates between them)."""
JOIN_MARGIN_S = 3.0
"""Joining a pass in progress: time allowed beyond the computed slew for the settling."""
JOIN_S = 2.0
"""The trajectory starts at the pose the pedestal is at and joins the plan this much later."""
CREATE_MARGIN_S = 0.3
"""Time allowed for building and checking the trajectory before its clock starts."""
ARRIVAL_TIMEOUT_S = 60.0
PITCH_EDGE_DEG = 0.01
"""Waypoints keep this far inside the pitch envelope so that the spline never overshoots it."""

PREEMPT_POLL_S = 1.0
"""How often a running track checks that its trajectory still runs (a goto preempts it)."""

Phase = Literal["waiting", "tracking", "done", "cancelled", "failed", "preempted"]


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
    trajectory_start_unix_s: float | None = None
    """The UTC time of the trajectory's t = 0: its ``elapsed_s`` in the state is the command
    for satellite time ``start + elapsed_s + lead_s``."""
    detail: str = ""
    task: asyncio.Task[None] | None = field(default=None, repr=False)

    def public(self, now_unix_s: float) -> dict[str, Any]:
        return {
            "satellite": self.satellite,
            "phase": self.phase,
            "detail": self.detail,
            "trajectory_id": self.trajectory_id,
            "joined_late_s": self.joined_late_s,
            "trajectory_start_unix_s": self.trajectory_start_unix_s,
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
        age_limits: ElementAgeLimits | None = None,
        predictor: PassPredictor,
    ) -> None:
        self._commands = commands
        self._predictor = predictor
        self._calibration = calibration
        self._geometry = geometry
        self.default_observer = observer
        self.lead_s = lead_s
        self._clock = clock
        self.age_limits = age_limits or ElementAgeLimits.for_beamwidth()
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

    async def predict(
        self,
        satellite: Satellite,
        *,
        hours: float,
        min_elevation_deg: float,
        from_unix_s: float | None = None,
        compare_azimuth_deg: tuple[float, float] | None = None,
    ) -> Prediction:
        """The passes in ``hours`` from ``from_unix_s`` (default: now) and how many of them
        need a 360 deg unwind, for how long, under the configured azimuth envelope and
        (``compare_azimuth_deg``: min, max) under another one
        (:func:`pedestal_core.trackplan.envelope_cost`); computed in the pass predictor's
        own process (:mod:`backend.sky.predictor`)."""
        start = self._clock() if from_unix_s is None else from_unix_s
        request = PredictionRequest(
            satellite, start, hours * 3600.0, min_elevation_deg, self.limits, self._geometry,
            compare_azimuth_deg)
        try:
            return await self._predictor.predict(request)
        except OrbitError as exc:
            raise orbit_invalid(exc) from exc

    def element_age(
        self, satellite: Satellite, at_unix_s: float, *, accept_stale: bool = False
    ) -> ElementAge:
        """The element set's age at ``at_unix_s`` (the pass); a 422 on ``tle`` naming the
        epoch, the age and the limit when it is past ``age_limits.refuse_days``, unless
        ``accept_stale``. Stale (past ``warn_days``) is logged and reported, not refused."""
        age = ElementAge(satellite.epoch_unix_s, at_unix_s, self.age_limits)
        if age.status == "too_stale" and not accept_stale:
            raise CommandInvalid("tle", None, "", message="tle: " + age.message())
        if age.status != "fresh":
            log.warning("%s: %s", satellite.tle.name, age.message())
        return age

    async def track(self, satellite: Satellite, pass_: Pass) -> TrackJob:
        """Plan ``pass_``, pre-position now, and follow it at its time (see module doc)."""
        state = self._commands.state()
        here_sky = self._calibration.to_sky(state.pitch_deg, state.azimuth_deg)
        try:
            plan = await BACKGROUND.run(
                plan_track, satellite, pass_, self.limits, geometry=self._geometry,
                lead_s=self.lead_s, start_pose_deg=here_sky)
        except OrbitError as exc:
            raise orbit_invalid(exc) from exc
        # the configured goto rate, not the limit: a slew towards the horizon at the limit
        # overshoots on a loaded machine, and the loop faults 3 deg outside the envelope
        rate = self._commands.goto_rate_deg_s
        now = self._clock()
        first = self._first_command_unix_s(plan, (state.pitch_deg, state.azimuth_deg), rate, now)
        # checked now (422 at once), built again from the pose reached when the track starts
        await self._commands.create_trajectory(
            {"kind": "waypoints", "points": self._waypoints(plan, first)})
        await self.cancel()
        pose = self._mechanical(plan, first)
        await self._commands.goto(pose[0], pose[1], rate, source=SOURCE)
        job = TrackJob(satellite.tle.name, pass_, plan,
                       joined_late_s=first - float(plan.command_unix_s[0]))
        job.task = asyncio.create_task(self._follow(job, first))
        self.job = job
        return job

    def _first_command_unix_s(
        self, plan: TrackPlan, here: tuple[float, float], rate_deg_s: float, now: float
    ) -> float:
        """The plan's first command, or (pass in progress, or too close) the first one the
        pedestal can reach: the slew at the goto rate and the loop's acceleration, plus a
        margin for settling."""
        t_cmd = plan.command_unix_s
        accel = self._commands.limits.accel_deg_s2
        first = float(t_cmd[0])
        for _ in range(3):  # the pose to reach moves with the start time; converges fast
            pose = self._mechanical(plan, max(first, now))
            distance = max(abs(pose[0] - here[0]), abs(pose[1] - here[1]))
            slew = distance / rate_deg_s + rate_deg_s / accel + JOIN_MARGIN_S
            first = max(float(t_cmd[0]), now + slew)
        if first >= float(t_cmd[-1]) - 10.0:
            raise CommandInvalid(
                "pass_index", None, "",
                message=f"pass_index: the pass ends in {t_cmd[-1] - now:.0f} s, too soon to "
                        f"reach it (the slew takes {first - now:.0f} s)")
        return first

    def _mechanical(self, plan: TrackPlan, t_unix_s: float) -> tuple[float, float]:
        """The plan's command at ``t_unix_s`` as a mechanical pose inside the envelope."""
        t_cmd = plan.command_unix_s
        pitch = float(np.interp(t_unix_s, t_cmd, plan.command_pitch_deg))
        azimuth = float(np.interp(t_unix_s, t_cmd, plan.command_azimuth_deg))
        mp, ma = self._calibration.to_mechanical(pitch, azimuth)
        env = self._geometry.envelope
        mp = min(max(mp, env.pitch_min_deg + PITCH_EDGE_DEG), env.pitch_max_deg - PITCH_EDGE_DEG)
        return mp, min(max(ma, env.azimuth_min_deg), env.azimuth_max_deg)

    def _waypoints(
        self, plan: TrackPlan, start_unix_s: float, here: tuple[float, float] | None = None
    ) -> list[list[float]]:
        """Mechanical waypoints every WAYPOINT_STEP_S from ``start_unix_s`` (t = 0) to the last
        command. With ``here`` (the pose the pedestal is at) the first row is that pose and the
        plan is joined JOIN_S later, so that the trajectory's clock starts at once."""
        t_cmd = plan.command_unix_s
        join = start_unix_s + (JOIN_S if here is not None else 0.0)
        grid = np.arange(join, float(t_cmd[-1]), WAYPOINT_STEP_S)
        rows = [] if here is None else [[0.0, here[0], here[1]]]
        rows += [[float(t - start_unix_s), *self._mechanical(plan, float(t))] for t in grid]
        return rows

    async def _follow(self, job: TrackJob, start_at_unix_s: float) -> None:
        try:
            await asyncio.sleep(max(start_at_unix_s - self._clock(), 0.0))
            await self._wait_for_arrival(job)
            state = self._commands.state()
            begin = self._clock() + CREATE_MARGIN_S
            info = await self._commands.create_trajectory({"kind": "waypoints", "points":
                self._waypoints(job.plan, begin, (state.pitch_deg, state.azimuth_deg))})
            await asyncio.sleep(max(begin - self._clock(), 0.0))
            await self._commands.start_trajectory(info.id, source=SOURCE)
            job.trajectory_start_unix_s = begin
            job.trajectory_id = info.id
            job.phase = "tracking"
            log.info("tracking %s until LOS in %.0f s", job.satellite,
                     job.pass_.los_unix_s - self._clock())
            while self._clock() < job.pass_.los_unix_s:
                await asyncio.sleep(min(PREEMPT_POLL_S, max(job.pass_.los_unix_s
                                                            - self._clock(), 0.0)))
                running = self._commands.state().trajectory
                if running is None or running.id != info.id or running.phase == "done":
                    if self._clock() < job.pass_.los_unix_s - PREEMPT_POLL_S:
                        job.phase = "preempted"
                        job.detail = "another command took over the pedestal before LOS"
                        return
                    break
            job.phase = "done"
        except asyncio.CancelledError:
            job.phase = "cancelled"
            raise
        except Exception as exc:  # reported in the job's status, not lost in a task
            job.phase, job.detail = "failed", str(exc)
            log.warning("track %s failed: %s", job.satellite, exc)

    async def _wait_for_arrival(self, job: TrackJob) -> None:
        """Until the pre-positioning goto has ended (hold); anything else took over."""
        deadline = self._clock() + ARRIVAL_TIMEOUT_S
        while True:
            mode = self._commands.state().mode
            if mode == Mode.HOLD:
                return
            if mode != Mode.GOTO:
                raise RuntimeError(f"pre-positioning was interrupted (mode {mode})")
            if self._clock() > deadline:
                raise RuntimeError(f"pre-positioning took more than {ARRIVAL_TIMEOUT_S:g} s")
            await asyncio.sleep(0.05)

    async def cancel(self) -> None:
        """End the current job; a motion it started decelerates and holds."""
        job = self.job
        if job is None or job.task is None or job.task.done():
            return
        job.task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await job.task
        if self._commands.state().mode in (Mode.GOTO, Mode.TRAJECTORY):
            await self._commands.stop(source=SOURCE)

    def status(self) -> dict[str, Any] | None:
        return None if self.job is None else self.job.public(self._clock())
