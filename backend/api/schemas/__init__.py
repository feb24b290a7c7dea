"""Wire models of the API: what a route answers, in one place, visible in the OpenAPI schema.

:mod:`.config` (``GET /config``: ``ConfigPublic`` and its parts). The request models of the
motion, track and trajectory routes and the state snapshot still live beside their routes and
in :mod:`backend.services.state`.
"""

from backend.api.schemas.config import (
    ConfigPublic,
    GeometryPublic,
    LimitsPublic,
    RatesPublic,
    ViserPublic,
)

__all__ = ["ConfigPublic", "GeometryPublic", "LimitsPublic", "RatesPublic", "ViserPublic"]
