"""The two inner speed loops (paper Fig. 4, Eq. 15) as they run in the timer interrupt.

Every tick (``loop_rate_hz``, 1 kHz for the prototype) :meth:`SpeedLoops.tick`:

1. counts the tick and the watchdog down (the watchdog lives here, not in the main loop, so a
   hung main loop still stops the motors ``watchdog_ms`` after the last SPEED/ENABLE);
2. reads the estop input: open -> ESTOP latched, motors off in this tick;
3. per motor, reads the encoder and measures the slider speed as a small board does
   (M-method): the count difference over the last ``speed_window_ticks`` ticks;
4. while enabled, runs Eq. 15 with a filtered derivative and adds the back-EMF feed-forward
   of the reference, ``u = Kff r + Kp e + D``, ``D_k = a D_{k-1} + (Kd / (tau + dt)) (e_k -
   e_{k-1})``, ``a = tau / (tau + dt)``, limits ``u`` to the supply and sets the PWM duty.

No allocation is allowed in a MicroPython hard interrupt (the heap is locked: a float, a
tuple, a list or an int beyond 2**30 raises MemoryError). So the loop is integer fixed
point: speeds in 0.01 deg/s (as on the wire), volts in mV, gains in 1/256 steps, every
product bounded well below 2**30 by the clamps below (checked in :class:`SpeedLoops`'s
constructor and by a property test). CPython runs the same integers, bit for bit.
"""

SHIFT = 8
"""Gains are integers in units of 2**-SHIFT."""
HALF = 1 << (SHIFT - 1)
MEAS_SHIFT = 12
"""The counts-to-speed factor is an integer in units of 2**-MEAS_SHIFT."""
MEAS_HALF = 1 << (MEAS_SHIFT - 1)
DUTY_MAX = 65535
"""Full-scale PWM duty (``duty_u16``); the HAL maps sign to direction."""
SPEED_CLAMP = 32767
"""Measured speeds saturate at the int16 of the wire (327.67 deg/s)."""
SMALL_INT = 1 << 30
"""MicroPython's small-int range on the RP2040: beyond it an int is a heap object."""


class Motor:
    """One speed loop's state (all small ints, preallocated)."""

    def __init__(self, index: int, window: int) -> None:
        self.index = index
        self.ring = [0] * window
        self.ring_at = 0
        self.counts = 0
        self.speed = 0  # measured, 0.01 deg/s
        self.ref = 0  # reference, 0.01 deg/s
        self.e_prev = 0
        self.d_mv = 0
        self.first = 1
        self.u_mv = 0
        self.duty = 0

    def preload(self, counts: int) -> None:
        """Fill the measurement window with ``counts`` (speed 0), outside the interrupt."""
        for k in range(len(self.ring)):
            self.ring[k] = counts
        self.counts = counts
        self.speed = 0


class SpeedLoops:
    """Both motors' speed loops, the watchdog countdown and the estop input (the interrupt's
    work). The main loop writes ``ref`` and calls :meth:`enable`, :meth:`disable`,
    :meth:`feed`; everything else is written only here."""

    def __init__(self, config, hal) -> None:
        self.hal = hal
        rate = config.loop_rate_hz
        dt_s = 1.0 / rate
        w = config.speed_window_ticks
        self.window = w
        # 0.01 deg/s per (count per window): 36000 / (counts_per_rev * w * dt)
        self.k_meas = round(36000.0 / (config.counts_per_rev * w * dt_s) * (1 << MEAS_SHIFT))
        cdps = 0.01  # deg/s per 0.01 deg/s
        # gains in mV per 0.01 deg/s, x 2**SHIFT
        self.kp_q = round(config.kp_v_per_deg_s * 1000.0 * cdps * (1 << SHIFT))
        self.kff_q = round(config.feedforward_v_per_deg_s * 1000.0 * cdps * (1 << SHIFT))
        self.kd_q = round(
            config.kd_v_s_per_deg_s * 1000.0 * cdps / (config.tau_d_s + dt_s) * (1 << SHIFT)
        )
        self.a_q = round(config.tau_d_s / (config.tau_d_s + dt_s) * (1 << SHIFT))
        # counts per window beyond the int16 speed range are a glitch, not a speed: clamped
        self.delta_clamp = (SPEED_CLAMP << MEAS_SHIFT) // max(1, self.k_meas) + 1
        self.u_max_mv = round(config.supply_v * 1000.0)
        self.d_max_mv = 4 * self.u_max_mv
        self.watchdog_ticks = config.watchdog_ticks
        self._check_bounds()
        self.m1 = Motor(0, w)
        self.m2 = Motor(1, w)
        self.enabled = 0
        self.estop = 0  # latched ESTOP (request or input)
        self.watchdog = 0  # latched WATCHDOG trip
        self.wd_left = 0
        self.ticks = 0  # wraps at 2**30 (a small int)
        self.watchdog_trips = 0
        self.estop_trips = 0

    def _check_bounds(self) -> None:
        """Every product of :meth:`_step` stays a small int, for any input the clamps admit."""
        e_max = 2 * SPEED_CLAMP
        worst = (
            self.kp_q * e_max + self.kff_q * SPEED_CLAMP + HALF,
            self.kd_q * 2 * e_max + self.a_q * self.d_max_mv + HALF,
            self.delta_clamp * self.k_meas + (1 << MEAS_SHIFT),
            self.u_max_mv * DUTY_MAX,
        )
        for value in worst:
            if value >= SMALL_INT:
                raise ValueError("speed-loop gains too large for integer arithmetic: "
                                 + repr(value) + " >= 2**30")

    # ---- main loop side ---------------------------------------------------------------

    def enable(self) -> None:
        """Start both loops from zero references and feed the watchdog (order matters: the
        interrupt may run between any two lines, so ``enabled`` is set last)."""
        for m in (self.m1, self.m2):
            m.ref = 0
            m.first = 1
            m.d_mv = 0
        self.wd_left = self.watchdog_ticks
        self.watchdog = 0
        self.enabled = 1

    def disable(self) -> None:
        """Both motors off now (not at the next tick): the interrupt cannot run in the middle
        of this, and it keeps them off while ``enabled`` is 0."""
        self.enabled = 0
        self.m1.ref = 0
        self.m2.ref = 0
        self._off()

    def feed(self) -> None:
        """An accepted SPEED or ENABLE: the watchdog starts again."""
        self.wd_left = self.watchdog_ticks

    # ---- the interrupt ----------------------------------------------------------------

    def tick(self) -> None:
        """One speed-loop period. Runs in a hard interrupt: integers only, no allocation."""
        self.ticks = (self.ticks + 1) & (SMALL_INT - 1)
        if self.hal.estop_input():
            if not self.estop:
                self.estop = 1
                self.estop_trips += 1
            self.enabled = 0
        if self.enabled:
            self.wd_left -= 1
            if self.wd_left <= 0:
                self.enabled = 0
                self.watchdog = 1
                self.watchdog_trips += 1
        on = self.enabled
        self._step(self.m1, on)
        self._step(self.m2, on)

    def _step(self, m: Motor, on: int) -> None:
        c = self.hal.read_counts(m.index)
        j = m.ring_at
        delta = c - m.ring[j]
        m.ring[j] = c
        j += 1
        if j == self.window:
            j = 0
        m.ring_at = j
        m.counts = c
        if delta > self.delta_clamp:
            delta = self.delta_clamp
        elif delta < -self.delta_clamp:
            delta = -self.delta_clamp
        # products are rounded half away from zero: the loop is the same for both directions
        x = delta * self.k_meas
        if x >= 0:
            speed = (x + MEAS_HALF) >> MEAS_SHIFT
        else:
            speed = -((MEAS_HALF - x) >> MEAS_SHIFT)
        if speed > SPEED_CLAMP:
            speed = SPEED_CLAMP
        elif speed < -SPEED_CLAMP:
            speed = -SPEED_CLAMP
        m.speed = speed
        if not on:
            m.first = 1
            m.d_mv = 0
            m.u_mv = 0
            if m.duty != 0:
                m.duty = 0
                self.hal.set_duty(m.index, 0)
            return
        ref = m.ref
        e = ref - speed
        if m.first:
            m.first = 0
            d = 0
        else:
            x = self.a_q * m.d_mv + self.kd_q * (e - m.e_prev)
            if x >= 0:
                d = (x + HALF) >> SHIFT
            else:
                d = -((HALF - x) >> SHIFT)
            if d > self.d_max_mv:
                d = self.d_max_mv
            elif d < -self.d_max_mv:
                d = -self.d_max_mv
        m.e_prev = e
        m.d_mv = d
        x = self.kp_q * e + self.kff_q * ref
        if x >= 0:
            u = ((x + HALF) >> SHIFT) + d
        else:
            u = d - ((HALF - x) >> SHIFT)
        u_max = self.u_max_mv
        if u > u_max:
            u = u_max
        elif u < -u_max:
            u = -u_max
        m.u_mv = u
        if u >= 0:
            duty = (u * DUTY_MAX) // u_max
        else:
            duty = -((-u * DUTY_MAX) // u_max)
        m.duty = duty
        self.hal.set_duty(m.index, duty)

    def _off(self) -> None:
        for m in (self.m1, self.m2):
            m.duty = 0
            m.u_mv = 0
        self.hal.set_duty(0, 0)
        self.hal.set_duty(1, 0)
