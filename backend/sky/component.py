"""The sky-pointing part of the service, started by the app's lifespan as one component:
the sync offset, the satellite tracker (with its pass predictor's process) and the rotctld
server (unless ``--no-rotctld``).

Exposed to routes as ``app.state.sky`` (:class:`Sky`; ``backend/api/deps.py``: ``SkyDep``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from dataclasses import dataclass

from backend.api.security import rotctld_allowed
from backend.console import Console
from backend.sky.pointing import PointingCalibration
from backend.sky.predictor import PassPredictor
from backend.sky.rotctld import RotctldConfig, RotctldServer
from backend.sky.tracking import TrackingService
from pedestal_core.element_age import ElementAgeLimits
from pedestal_core.orbits import Observer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Sky:
    calibration: PointingCalibration
    tracking: TrackingService
    rotctld: RotctldServer | None


def configured_observer(console: Console) -> Observer | None:
    s = console.settings
    if s.observer_latitude_deg is None or s.observer_longitude_deg is None:
        return None
    return Observer(s.observer_latitude_deg, s.observer_longitude_deg, s.observer_height_m)


@contextlib.asynccontextmanager
async def run_sky(console: Console) -> AsyncIterator[Sky]:
    settings = console.settings
    calibration = PointingCalibration(console.geometry.envelope)
    predictor = PassPredictor()
    tracking = TrackingService(console.commands, calibration, console.geometry,
                               observer=configured_observer(console),
                               lead_s=settings.track_lead_s, clock=console.clock,
                               age_limits=ElementAgeLimits.for_beamwidth(
                                   settings.antenna_beamwidth_deg),
                               predictor=predictor)
    rotctld = None
    unregister = None
    if settings.rotctld and not rotctld_allowed(settings):
        log.warning("rotctld is off: a token is set and rotctld has no authentication "
                    "(turn it on explicitly with rotctld = true for loopback clients)")
    if rotctld_allowed(settings):
        rotctld = RotctldServer(console.commands, calibration, RotctldConfig(
            host=settings.rotctld_host, port=settings.rotctld_port,
            park_pitch_deg=settings.park_pitch_deg, park_azimuth_deg=settings.park_azimuth_deg,
            smoothing=settings.rotctld_smoothing))
        await rotctld.start()
        unregister = console.commands.snapshots.register(rotctld)
    try:
        yield Sky(calibration, tracking, rotctld)
    finally:
        await tracking.cancel()
        await asyncio.to_thread(predictor.close)
        if unregister is not None:
            unregister()
        if rotctld is not None:
            await rotctld.close()
