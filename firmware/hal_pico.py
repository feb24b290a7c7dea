"""The Raspberry Pi Pico's hardware layer (RP2040, MicroPython): what the core needs, no more.

Wiring (docs/hardware.md has the full table; GP numbers, physical pins in brackets):

==================  ==============  ======================================================
signal              Pico            notes
==================  ==============  ======================================================
PWMA, AIN1, AIN2    GP2, GP3, GP4   TB6612FNG channel A: motor 1 (slider D, theta1)
                    [4, 5, 6]
PWMB, BIN1, BIN2    GP6, GP7, GP8   channel B: motor 2 (slider A, theta2)
                    [9, 10, 11]
encoder 1 A, B      GP10, GP11      PIO0 state machine 0 (A and B on consecutive pins)
                    [14, 15]
encoder 2 A, B      GP12, GP13      PIO0 state machine 1 (the same program, shared)
                    [16, 17]
estop sense         GP22 [29]       high = switch closed; the switch also feeds STBY
safe mode           GP15 [20]       tied to GND at power-up: firmware does not start
==================  ==============  ======================================================

* **Encoders**: a PIO program decodes quadrature in hardware (a 16-entry jump table on the
  previous and current A/B levels, after the pico-examples ``quadrature_encoder`` design:
  every edge counts, 4 counts per pulse, far beyond the ~8,000 edges/s a JGA25 makes at its
  rated speed). It keeps the count in its Y register, starting at ``COUNT_BIAS`` so the
  value pushed to the RX FIFO stays a positive small int: reading it in the interrupt then
  allocates nothing. The jump table must sit at instruction 0, so the program is padded to
  the PIO block's 32 instructions; both encoders' state machines share it in PIO0. With A
  leading B the count falls: if a slider's counts fall when it moves clockwise (seen from
  above), swap that encoder's A and B wires (docs/hardware.md, section 2).
* **PWM**: 20 kHz (above hearing) on PWMA/PWMB, direction on IN1/IN2; duty 0 with IN1 = IN2
  = 0 is the driver's "stop" (outputs off).
* **Estop**: 3V3 -> normally-closed switch -> the TB6612FNG's STBY and GP22, with 10 kOhm
  from that node to GND. Opening the switch (or a broken wire) takes STBY low, which turns
  the driver's outputs off in hardware whatever the Pico does; the firmware reads GP22 every
  speed-loop tick and latches ESTOP.
* **Timer**: ``machine.Timer`` at the loop rate with ``hard=True`` (a hard interrupt:
  lowest jitter; the core allocates nothing in it); ports without the ``hard`` keyword
  schedule it as a soft interrupt instead, which ``bench.py`` reports.
"""

import sys

import rp2
from machine import PWM, Pin, Timer

COUNT_BIAS = 1 << 29
"""Start value of the PIO counters: +-536 million counts (6,000 rail turns) from it stay
below MicroPython's small-int limit of 2**30, so no read ever allocates."""
PWM_FREQ_HZ = 20000

PIN_PWMA, PIN_AIN1, PIN_AIN2 = 2, 3, 4
PIN_PWMB, PIN_BIN1, PIN_BIN2 = 6, 7, 8
PIN_ENC1_A = 10  # B on 11
PIN_ENC2_A = 12  # B on 13
PIN_ESTOP_SENSE = 22
PIN_SAFE_MODE = 15


@rp2.asm_pio(in_shiftdir=rp2.PIO.SHIFT_LEFT, out_shiftdir=rp2.PIO.SHIFT_RIGHT)
def quadrature():
    # jump table, index = previous AB << 2 | current AB
    jmp("update")  # 00 -> 00
    jmp("decrement")  # 00 -> 01
    jmp("increment")  # 00 -> 10
    jmp("update")  # 00 -> 11 (both changed: lost, ignore)
    jmp("increment")  # 01 -> 00
    jmp("update")  # 01 -> 01
    jmp("update")  # 01 -> 10
    jmp("decrement")  # 01 -> 11
    jmp("decrement")  # 10 -> 00
    jmp("update")  # 10 -> 01
    jmp("update")  # 10 -> 10
    jmp("increment")  # 10 -> 11
    jmp("update")  # 11 -> 00
    jmp("increment")  # 11 -> 01
    label("decrement")  # 11 -> 10: y - 1 (the jump target is the next instruction)
    jmp(y_dec, "update")
    wrap_target()
    label("update")  # 11 -> 11
    mov(isr, y)
    push(noblock)
    out(isr, 2)  # the previous AB, kept in OSR
    in_(pins, 2)  # the current AB
    mov(osr, isr)
    mov(pc, isr)  # into the jump table
    label("increment")  # y + 1 = ~(~y - 1)
    mov(y, invert(y))
    jmp(y_dec, "increment_done")
    label("increment_done")
    mov(y, invert(y))
    wrap()
    # padding to 32 instructions: the program must load at offset 0
    nop()
    nop()
    nop()
    nop()
    nop()
    nop()
    nop()
    nop()


class _Encoder:
    def __init__(self, sm_id: int, pin_a: int) -> None:
        a = Pin(pin_a, Pin.IN, Pin.PULL_UP)
        Pin(pin_a + 1, Pin.IN, Pin.PULL_UP)
        self.sm = rp2.StateMachine(sm_id, quadrature, in_base=a)
        self.sm.put(COUNT_BIAS)
        self.sm.exec("pull()")
        self.sm.exec("mov(y, osr)")
        self.sm.active(1)

    def read(self) -> int:
        """The newest count (interrupt-safe: drains the FIFO the program keeps filling)."""
        sm = self.sm
        n = sm.rx_fifo()
        while n > 0:
            sm.get()
            n -= 1
        return sm.get() - COUNT_BIAS


class _Channel:
    def __init__(self, pwm_pin: int, in1: int, in2: int) -> None:
        self.in1 = Pin(in1, Pin.OUT, value=0)
        self.in2 = Pin(in2, Pin.OUT, value=0)
        self.pwm = PWM(Pin(pwm_pin))
        self.pwm.freq(PWM_FREQ_HZ)
        self.pwm.duty_u16(0)

    def set(self, duty: int) -> None:
        if duty > 0:
            self.in2.value(0)
            self.in1.value(1)
            self.pwm.duty_u16(duty)
        elif duty < 0:
            self.in1.value(0)
            self.in2.value(1)
            self.pwm.duty_u16(-duty)
        else:
            self.pwm.duty_u16(0)
            self.in1.value(0)
            self.in2.value(0)


def safe_mode_requested() -> bool:
    """GP15 tied to GND at power-up: keep the REPL (for a reflash), start nothing."""
    return Pin(PIN_SAFE_MODE, Pin.IN, Pin.PULL_UP).value() == 0


class PicoHal:
    """Encoders, H-bridge, estop input, serial line and timer of the reference board."""

    def __init__(self) -> None:
        self.ch1 = _Channel(PIN_PWMA, PIN_AIN1, PIN_AIN2)
        self.ch2 = _Channel(PIN_PWMB, PIN_BIN1, PIN_BIN2)
        self.enc1 = _Encoder(0, PIN_ENC1_A)
        self.enc2 = _Encoder(1, PIN_ENC2_A)
        self.estop_pin = Pin(PIN_ESTOP_SENSE, Pin.IN)  # external 10 kOhm pull-down
        self.timer = None
        self.hard_timer = True

    # ---- interrupt side (no allocation) -------------------------------------------------

    def read_counts(self, m: int) -> int:
        if m == 0:
            return self.enc1.read()
        return self.enc2.read()

    def set_duty(self, m: int, duty: int) -> None:
        if m == 0:
            self.ch1.set(duty)
        else:
            self.ch2.set(duty)

    def estop_input(self) -> bool:
        return self.estop_pin.value() == 0

    # ---- main-loop side -----------------------------------------------------------------

    def current_ma(self, m: int) -> int:
        return 0  # no current sensor on a TB6612FNG board (capability CURRENT clear)

    def write(self, data) -> None:
        """Raw bytes to the USB serial port (``sys.stdout.buffer``: no newline translation)."""
        sys.stdout.buffer.write(data)

    def start_timer(self, rate_hz: int, callback) -> None:
        """Call ``callback(timer)`` at ``rate_hz``, in a hard interrupt where the port can."""
        try:
            self.timer = Timer(mode=Timer.PERIODIC, freq=rate_hz, callback=callback, hard=True)
        except TypeError:
            self.hard_timer = False
            self.timer = Timer(mode=Timer.PERIODIC, freq=rate_hz, callback=callback)

    def stop(self) -> None:
        if self.timer is not None:
            self.timer.deinit()
        self.ch1.set(0)
        self.ch2.set(0)
