"""The HTTP and WebSocket API under ``/api/v1``: thin routes over the services.

:mod:`.main` includes the routers of :mod:`.routes` (one per resource); :mod:`.deps` is how a
route reaches the services (``CommandsDep``, ``SkyDep``, ...); :mod:`.security` is the door
policy (token, Host and Origin checks); :mod:`.errors` and :mod:`.responses` shape the error
answers; :mod:`.openapi` narrows the served schema to the console's configuration and adds the
WebSocket's messages to it; :mod:`.schemas` holds every wire model (request bodies, answers,
WebSocket messages).
"""
