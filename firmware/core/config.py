"""What one board is: encoder scale, speed-loop gains and rate, supply, watchdog, limits.

A plain class (MicroPython has no dataclasses). :data:`PROTOTYPE` is the paper's prototype:
two JGA25-2418 motors (Table V: 12 V, 18 P/rev Hall encoders on the motor shaft) with the
78:1 gearbox, 8 mm pinions on the 124.24 mm rail of Table IV (the plant's values,
pedestal_core/plant.py). The speed-loop gains are the simulated drive's defaults
(pedestal_core/drive.py, ``SpeedGains``), so the emulator and the Pico run the same loop.
"""

from firmware.core.wire import CAP_ZERO

_DEG_PER_RAD = 57.29577951308232


class ConfigError(ValueError):
    """A board setting out of range; names the field, the value and the limit."""


class BoardConfig:
    """Settings of one board (SI units and degrees of rail, as named)."""

    def __init__(
        self,
        counts_per_rev: float,
        feedforward_v_per_deg_s: float,
        kp_v_per_deg_s: float = 0.7,
        kd_v_s_per_deg_s: float = 0.0003,
        tau_d_s: float = 0.002,
        loop_rate_hz: int = 1000,
        speed_window_ticks: int = 5,
        supply_v: float = 12.0,
        watchdog_ms: int = 200,
        max_speed_deg_s: float = 327.67,
        capabilities: int = CAP_ZERO,
        firmware_major: int = 1,
        firmware_minor: int = 0,
    ) -> None:
        self.counts_per_rev = counts_per_rev
        self.feedforward_v_per_deg_s = feedforward_v_per_deg_s
        self.kp_v_per_deg_s = kp_v_per_deg_s
        self.kd_v_s_per_deg_s = kd_v_s_per_deg_s
        self.tau_d_s = tau_d_s
        self.loop_rate_hz = loop_rate_hz
        self.speed_window_ticks = speed_window_ticks
        self.supply_v = supply_v
        self.watchdog_ms = watchdog_ms
        self.max_speed_deg_s = max_speed_deg_s
        self.capabilities = capabilities
        self.firmware_major = firmware_major
        self.firmware_minor = firmware_minor
        _check("counts_per_rev", counts_per_rev, 100.0, 1e7)
        _check("loop_rate_hz", loop_rate_hz, 100, 5000)
        _check("speed_window_ticks", speed_window_ticks, 1, 64)
        _check("supply_v", supply_v, 1.0, 32.0)
        _check("watchdog_ms", watchdog_ms, 10, 10000)
        _check("max_speed_deg_s", max_speed_deg_s, 0.01, 327.67)
        _check("tau_d_s", tau_d_s, 0.0, 1.0)
        _check("kp_v_per_deg_s", kp_v_per_deg_s, 0.0, 5.0)
        _check("kd_v_s_per_deg_s", kd_v_s_per_deg_s, 0.0, 0.05)
        _check("feedforward_v_per_deg_s", feedforward_v_per_deg_s, 0.0, 5.0)

    @property
    def watchdog_ticks(self) -> int:
        return max(1, (self.watchdog_ms * self.loop_rate_hz + 999) // 1000)


def _check(name: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:  # also False for NaN
        raise ConfigError("BoardConfig." + name + " = " + repr(value)
                          + " must lie in [" + repr(low) + ", " + repr(high) + "]")


def prototype_feedforward_v_per_deg_s(
    ke_v_s_rad: float, gear_ratio: float, rail_radius_mm: float, pinion_radius_mm: float
) -> float:
    """Back-EMF of the reference speed: ``Ke w_motor`` per deg/s of slider speed on the rail,
    ``Ke (R N / r_p) (pi / 180)`` (the same feed-forward as the simulated drive)."""
    return ke_v_s_rad * gear_ratio * rail_radius_mm / pinion_radius_mm / _DEG_PER_RAD


PROTOTYPE = BoardConfig(
    counts_per_rev=18 * 4 * 78 * 124.24 / 8,  # 87,216.5: P/rev x quadrature x gear x R / r_p
    feedforward_v_per_deg_s=prototype_feedforward_v_per_deg_s(0.013798, 78.0, 124.24, 8.0),
)
