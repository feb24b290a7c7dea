"""Everything of the console with I/O and time, on top of :mod:`pedestal_core`.

* The service: :mod:`.app` (``create_app(settings)``), :mod:`.server` (uvicorn on a precise
  event loop), :mod:`.console` (the wired parts the components share), :mod:`.control_loop`
  (the fixed-rate loop), :mod:`.settings`, :mod:`.doors` (bounded work at every door),
  :mod:`.logs`, :mod:`.clock`, :mod:`.timer_selector`.
* Its parts: :mod:`.api` (REST and WebSocket, thin routes), :mod:`.services` (the one path to
  the motors and the state snapshot), :mod:`.boards` (simulated and serial motor boards),
  :mod:`.sky` (sync offset, satellite tracking, rotctld), :mod:`.recording` (sessions on disk),
  :mod:`.viewer` (the live 3D view).
* Tools: :mod:`.cli` (the ``pedestal`` command), :mod:`.emulator` (the motor board emulator).

Architecture and contracts: ``docs/architecture.md``.
"""
