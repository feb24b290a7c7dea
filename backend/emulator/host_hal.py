"""The firmware's host HAL: the reference firmware's core on the simulated plant.

:class:`PlantHal` is what ``firmware/hal_pico.py`` is on the Pico, backed by the simulated
plant of :mod:`pedestal_core.plant` (the plant a :class:`pedestal_core.drive.SpeedLoopDrive`
packs): the encoders read the plant's quantised counts, a PWM duty becomes armature volts
(``duty / 65535 x supply``), the estop input is a flag, and a current sensor (which the
Pico board lacks) reads the plant's current. The PD speed loops are *not* the drive's: they
are the firmware's (:mod:`firmware.core.speed`), so the emulator and a flashed Pico run the
same code.

:class:`FirmwareHost` is the board in real time: :meth:`FirmwareHost.advance_to` runs the
speed-loop interrupt once per period, each followed by one plant step of the same length,
up to the given instant, and :meth:`FirmwareHost.receive` hands received bytes to the
firmware's main-loop side.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable

import numpy as np

from firmware.core.board import Board
from firmware.core.config import BoardConfig, prototype_feedforward_v_per_deg_s
from firmware.core.speed import DUTY_MAX
from firmware.core.wire import CAP_CURRENT, CAP_ZERO
from pedestal_core.drive import DEFAULT_GAINS, SpeedLoopDrive
from pedestal_core.geometry import Geometry
from pedestal_core.kinematics import inverse
from pedestal_core.plant import N_STATE, S_I, measured_rail_rad, plant_reset, plant_step

STALL_TICKS = 50
"""A catch-up longer than this many periods is a stall of the emulator process (not
scheduled on a busy machine): a board's MCU would have kept up, so the backlog is skipped
rather than run without the frames that arrived meanwhile (which would trip the watchdog)."""


def counts_per_rev_of(drive: SpeedLoopDrive) -> float:
    """Encoder counts per rail revolution of the drive's plant: pulses x quadrature x gear
    ratio x (rail radius / pinion radius); 87,216.5 for the prototype. Rounded to float32,
    as HELLO_INFO carries it."""
    m = drive.plant_params.motor
    ratio = drive.geometry.R_mm / drive.plant_params.drive_train.pinion_radius_mm
    value = m.encoder_pulses_per_rev * m.encoder_quadrature * m.gear_ratio * ratio
    if m.encoder_on_output_shaft:
        value /= m.gear_ratio
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"counts_per_rev = {value!r} must be a positive number")
    return struct.unpack("<f", struct.pack("<f", value))[0]


def config_of(drive: SpeedLoopDrive, watchdog_ms: int = 200) -> BoardConfig:
    """The firmware configuration for this plant: its encoder scale, supply and back-EMF
    constant, with the simulated drive's default speed-loop gains and measurement window."""
    p = drive.plant_params
    g = DEFAULT_GAINS
    rate_hz = round(1.0 / drive.plant_step_s)
    return BoardConfig(
        counts_per_rev=counts_per_rev_of(drive),
        feedforward_v_per_deg_s=prototype_feedforward_v_per_deg_s(
            p.motor.ke_v_s_rad, p.motor.gear_ratio, drive.geometry.R_mm,
            p.drive_train.pinion_radius_mm,
        ) if g.feedforward else 0.0,
        kp_v_per_deg_s=g.kp_v_per_deg_s,
        kd_v_s_per_deg_s=g.kd_v_s_per_deg_s,
        tau_d_s=g.tau_d_s,
        loop_rate_hz=rate_hz,
        speed_window_ticks=max(1, round(g.speed_window_s * rate_hz)),
        supply_v=p.motor.supply_v,
        watchdog_ms=watchdog_ms,
        capabilities=CAP_ZERO | CAP_CURRENT,  # voltages are commanded, currents measured
    )  # fmt: skip


class PlantHal:
    """The Pico's peripherals as the simulated plant (one instance per board)."""

    def __init__(self, drive: SpeedLoopDrive, counts_per_rev: float) -> None:
        self.params = drive.packed.params
        self.load_table = drive.packed.load_table
        self.step_s = drive.plant_step_s
        self.supply_v = drive.plant_params.motor.supply_v
        self.counts_per_rad = counts_per_rev / (2.0 * math.pi)
        self.state = np.zeros((2, N_STATE))
        self.duty = [0, 0]
        self.counts = [0, 0]
        self.estop_open = False
        self.sent: list[bytes] = []

    def reset(self, theta1_deg: float, theta2_deg: float) -> None:
        """At rest at these rail angles; the encoders read them (a zeroed board)."""
        plant_reset(self.params, self.state, math.radians(theta1_deg), math.radians(theta2_deg))
        self._read_encoders()

    def step(self) -> None:
        """One plant step under the duties the interrupt set."""
        scale = self.supply_v / DUTY_MAX
        plant_step(
            self.params, self.load_table, self.state,
            self.duty[0] * scale, self.duty[1] * scale, self.step_s,
        )  # fmt: skip
        self._read_encoders()

    def _read_encoders(self) -> None:
        for m in range(2):
            rail_rad = measured_rail_rad(self.params, self.state, m)
            self.counts[m] = round(rail_rad * self.counts_per_rad)

    # ---- the firmware's HAL interface ---------------------------------------------------

    def read_counts(self, m: int) -> int:
        return self.counts[m]

    def set_duty(self, m: int, duty: int) -> None:
        self.duty[m] = duty

    def estop_input(self) -> bool:
        return self.estop_open

    def current_ma(self, m: int) -> int:
        return round(float(self.state[m, S_I]) * 1000.0)

    def write(self, data: bytes | memoryview) -> None:
        self.sent.append(bytes(data))


class FirmwareHost:
    """The firmware core on the plant, in real time from ``start_s``."""

    def __init__(
        self,
        drive: SpeedLoopDrive,
        *,
        start_deg: tuple[float, float],
        watchdog_ms: int = 200,
        now_s: float = 0.0,
    ) -> None:
        self.config = config_of(drive, watchdog_ms)
        self.hal = PlantHal(drive, self.config.counts_per_rev)
        self.hal.reset(*start_deg)
        self.board = Board(self.config, self.hal)
        self.board.loops.m1.preload(self.hal.counts[0])
        self.board.loops.m2.preload(self.hal.counts[1])
        self.board.zero(self.hal.counts[0], self.hal.counts[1])  # the emulator starts zeroed
        self.rate_hz = self.config.loop_rate_hz
        self._start_s = now_s
        self.ticks = 0
        self.stalls = 0

    def advance_to(self, now_s: float) -> int:
        """Run the interrupt and the plant up to ``now_s``; returns the periods run."""
        due = int((now_s - self._start_s) * self.rate_hz) - self.ticks
        if due > STALL_TICKS:
            self._start_s += (due - STALL_TICKS) / self.rate_hz
            due = STALL_TICKS
            self.stalls += 1
        due = max(0, due)
        self._periods(due)
        return due

    def run_ticks(self, n: int) -> None:
        """Exactly ``n`` periods, whatever the clock (tests on the board's own time)."""
        self._periods(n)
        self._start_s -= n / self.rate_hz

    def _periods(self, n: int) -> None:
        """``n`` speed-loop interrupts, each followed by one plant step of its length."""
        tick, step = self.board.loops.tick, self.hal.step
        for _ in range(n):
            tick()
            step()
        self.ticks += n

    def receive(self, data: bytes) -> list[bytes]:
        """Hand received bytes to the firmware; the reply frames it wrote, in order."""
        self.board.receive(data)
        sent, self.hal.sent = self.hal.sent, []
        return sent


def firmware_host_at(
    geometry: Geometry,
    *,
    pitch_deg: float,
    azimuth_deg: float,
    seed: int = 0,
    watchdog_ms: int = 200,
    clock: Callable[[], float] = time.monotonic,
) -> FirmwareHost:
    """The board at rest at this pose (zeroed), its plant compiled, its real time starting
    at ``clock()``; raises :class:`~pedestal_core.kinematics.KinematicsError` for a pose the
    mechanism cannot reach."""
    theta1, theta2 = inverse(math.radians(pitch_deg), math.radians(azimuth_deg), geometry)
    drive = SpeedLoopDrive(geometry=geometry, seed=seed)
    start_deg = (math.degrees(theta1), math.degrees(theta2))
    FirmwareHost(drive, start_deg=start_deg).run_ticks(1)  # compile the plant before serving
    return FirmwareHost(drive, start_deg=start_deg, watchdog_ms=watchdog_ms, now_s=clock())
