"""The motor board emulator (``pedestal board-emulator``): a process behind a pseudo-terminal
that runs the reference firmware (``firmware/core``: protocol, state machine, watchdog, PD
speed loops of Eq. 15) on a host HAL backed by the simulated plant
(:mod:`pedestal_core.plant`), so the emulator and a flashed Pico can never drift apart.

Modules: :mod:`.host_hal` the firmware's hardware layer on the simulated plant and the
real-time runner, :mod:`.line` the serial line's timing at a baud rate and the fault
injector, :mod:`.pty_port` the pseudo-terminal, :mod:`.server` the loop that ties them
together, :mod:`.loopback` the same loop on a thread of the caller's process, on an in-process
line (no pty), for tests.
"""
