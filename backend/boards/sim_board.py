"""The simulated motor board: pedestal_core.plant under its PD speed loops, in real time.

Wraps :class:`pedestal_core.drive.SpeedLoopDrive` (two DC gear motors, friction, backlash,
attitude-dependent load, encoder quantisation, inner PD speed loops of Eq. 15). Each
:meth:`~backend.boards.base.Board.exchange` first advances the drive by the real time elapsed
since the previous exchange under the previous command (what a real board did meanwhile),
returns the feedback sampled now, and applies the new command from now on. So an estop sent in
one tick shows zero volts in the next tick's feedback, exactly as on hardware.

The drive starts at rest at ``sim_start_pitch_deg`` / ``sim_start_azimuth_deg`` (settings).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from backend.boards.base import DISABLED, Board, BoardCommand, BoardFeedback, BoardLinkError
from pedestal_core.kinematics import inverse

if TYPE_CHECKING:
    from backend.settings import Settings
    from pedestal_core.drive import SpeedLoopDrive
    from pedestal_core.geometry import Geometry

MAX_CATCH_UP_S = 1.0
"""Longest interval simulated in one exchange; a longer stall (the process was suspended) is
simulated as this long and counted in ``link.details["stalls"]``."""


class SimulatedBoard(Board):
    """In-process board backend running the plant model in real time (like python-can's
    virtual bus: the same loop and the same tests run without hardware)."""

    name = "sim"

    def __init__(self, settings: Settings, geometry: Geometry, *, seed: int = 0) -> None:
        super().__init__()
        self._geometry = geometry
        self._seed = seed
        self._start_pitch_deg = settings.sim_start_pitch_deg
        self._start_azimuth_deg = settings.sim_start_azimuth_deg
        self._command = DISABLED
        self._last_s = 0.0
        self._drive: SpeedLoopDrive | None = None
        self._zero_offsets_deg = (0.0, 0.0)
        self.link.details["stalls"] = 0

    @property
    def supports_zero(self) -> bool:
        return True

    async def _open(self) -> None:
        from pedestal_core.drive import SpeedLoopDrive

        theta1, theta2 = inverse(  # like a real pedestal, it may rest outside the envelope
            math.radians(self._start_pitch_deg),
            math.radians(self._start_azimuth_deg),
            self._geometry,
            check_limits=False,
        )
        self._drive = SpeedLoopDrive(geometry=self._geometry, seed=self._seed)
        self._drive.reset(theta1_deg=math.degrees(theta1), theta2_deg=math.degrees(theta2))
        self._command = DISABLED
        self._last_s = time.perf_counter()

    async def _exchange(self, command: BoardCommand) -> BoardFeedback:
        now = time.perf_counter()
        elapsed = now - self._last_s
        self._last_s = now
        if elapsed > MAX_CATCH_UP_S:
            self.link.details["stalls"] = int(self.link.details["stalls"]) + 1
            elapsed = MAX_CATCH_UP_S
        previous = self._command
        if self._drive is None:
            raise BoardLinkError("the simulated board is not open")
        fb = self._drive.advance(
            previous.speed1_ref_deg_s,
            previous.speed2_ref_deg_s,
            elapsed,
            enabled=previous.enabled and not previous.estop,
        )
        self._command = command
        if command.zero_theta_deg is not None and not command.enabled:
            # like the real board's ZERO: the counters read these angles from now on
            self._zero_offsets_deg = (
                command.zero_theta_deg[0] - fb.theta1_deg,
                command.zero_theta_deg[1] - fb.theta2_deg,
            )
        offset1, offset2 = self._zero_offsets_deg
        true1, true2 = self._drive.true_rail_deg()  # behind the tooth gap: the sim knows it
        return BoardFeedback(
            t_s=fb.t_s,
            theta1_deg=fb.theta1_deg + offset1,
            theta2_deg=fb.theta2_deg + offset2,
            speed1_deg_s=fb.speed1_deg_s,
            speed2_deg_s=fb.speed2_deg_s,
            voltage1_v=fb.voltage1_v,
            voltage2_v=fb.voltage2_v,
            current1_a=fb.current1_a,
            current2_a=fb.current2_a,
            status=frozenset({"estop"}) if previous.estop else frozenset(),
            theta1_true_deg=true1 + offset1,
            theta2_true_deg=true2 + offset2,
        )
