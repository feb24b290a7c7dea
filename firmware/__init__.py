"""The reference motor-board firmware (docs/serial-protocol.md, docs/hardware.md).

``firmware.core`` is plain Python that runs unchanged on MicroPython and CPython: the wire
format, the board's state machine and watchdog, and the PD speed loops of paper Eq. 15. The
hardware layers are thin: ``firmware.hal_pico`` (Raspberry Pi Pico: PIO encoders, PWM for a
TB6612FNG, the estop input, a hardware timer) and, on the host, ``backend.emulator.host_hal``
(the simulated plant of ``pedestal_core``), which ``pedestal board-emulator`` runs.
"""
