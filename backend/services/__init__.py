"""Services between the front doors (REST, WebSocket, rotctld, viser) and the control loop.

* :mod:`.commands`: ``CommandService``, the one path to the motors; every door calls it.
* :mod:`.snapshot` and :mod:`.state`: the state snapshot (``StatePublic``) built from the
  loop's ticks; :mod:`.telemetry`: its fan-out to WebSocket clients.
* :mod:`.trajectories`: uploaded trajectories, kept by id; :mod:`.controller`: the outer
  loop's configuration at the API boundary; :mod:`.limits`: the console's motion limits.
* :mod:`.fields` (strict number fields of the request models) and :mod:`.excerpt` (short
  excerpts of refused input) serve the models at the boundary.
"""
