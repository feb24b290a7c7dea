"""The motor board emulator (``pedestal board-emulator``): a process behind a pseudo-terminal
that speaks docs/serial-protocol.md like the real board, running the Step 3 plant and its PD
speed loops (:class:`pedestal_core.drive.SpeedLoopDrive`), the watchdog and the estop.

Modules: :mod:`.board` the board's behaviour (pure, given the time), :mod:`.line` the serial
line's timing at a baud rate and the fault injector, :mod:`.pty_port` the pseudo-terminal,
:mod:`.server` the loop that ties them together.
"""
