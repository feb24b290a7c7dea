"""Pointing at the sky: the sync offset, the satellite tracker and the rotctld server.

The app's lifespan starts the feature as one component (:func:`run_sky`) and routes reach it as
``app.state.sky`` (:class:`Sky`; ``backend/api/deps.py``: ``SkyDep``). Every motion goes through
the :class:`~backend.services.commands.CommandService`, like REST's.

Modules:

* :mod:`backend.sky.component`: :class:`Sky` and :func:`run_sky` (what this package exports).
* :mod:`backend.sky.pointing`: the az/el sync offset and the azimuth envelope rules (seam,
  unwind) shared by rotctld and the track routes.
* :mod:`backend.sky.tracking`: pass prediction, planning and following in the running console.
* :mod:`backend.sky.rotctld`: Hamlib's rotator network protocol on TCP (the server).
* :mod:`backend.sky.rotctld_protocol`: the pure part of that protocol (parsing, replies).
"""

from backend.sky.component import Sky, configured_observer, run_sky

__all__ = ["Sky", "configured_observer", "run_sky"]
