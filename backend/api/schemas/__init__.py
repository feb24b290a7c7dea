"""Every wire model of the API in one place: the request bodies, the answers, and the messages
of the WebSocket. Routes import them from here; all of them are in the OpenAPI document
(the WebSocket's as components, ``WsClientMessage`` and ``WsServerMessage``:
:mod:`backend.api.openapi`).

Modules, one per area:

* :mod:`.motion`: ``GotoRequest``, ``JogRequest``, ``ZeroRequest``; every motion command
  answers ``CommandsAccepted``.
* :mod:`.trajectories`: the ``POST /trajectories`` specs (``TrajectorySpec``, one model per
  ``kind``); the answer is ``TrajectoryInfo``.
* :mod:`.sessions`: ``SessionCreate``, ``SessionPublic``, ``SessionPage``.
* :mod:`.sky`: ``TrackRequest`` (with ``ObserverIn``, ``AzimuthRangeIn``), ``OffsetIn``,
  ``SyncIn``.
* :mod:`.health`: ``HealthPublic``.
* :mod:`.config`: ``ConfigPublic`` and its parts.
* :mod:`.websocket`: the client's messages (``WsJog``, ``WsStop``, ``WsEstop``, ``WsSetRate``;
  the union ``WsClientMessage``) and the server's (``WsState``, ``WsAck``, ``WsError``).

Models a service builds and returns stay with it and are re-exported here: ``StatePublic``
(:mod:`backend.services.state`), ``TrajectoryInfo`` (:mod:`backend.services.trajectories`),
``ControllerConfig`` (:mod:`backend.services.controller`), ``CommandsAccepted``
(:mod:`backend.services.commands`). Services never import this package.
"""

from backend.api.schemas.config import (
    ConfigPublic,
    GeometryPublic,
    LimitsPublic,
    RatesPublic,
    ViserPublic,
)
from backend.api.schemas.health import HealthPublic
from backend.api.schemas.motion import CommandsAccepted, GotoRequest, JogRequest, ZeroRequest
from backend.api.schemas.sessions import SessionCreate, SessionPage, SessionPublic
from backend.api.schemas.sky import AzimuthRangeIn, ObserverIn, OffsetIn, SyncIn, TrackRequest
from backend.api.schemas.trajectories import (
    AxisSineSpec,
    CsvSpec,
    PaperSpec,
    PointToPointSpec,
    PoseSpec,
    SineSpec,
    TrajectorySpec,
    WaypointsSpec,
)
from backend.api.schemas.websocket import (
    WsAck,
    WsClientMessage,
    WsError,
    WsEstop,
    WsJog,
    WsServerMessage,
    WsSetRate,
    WsState,
    WsStop,
)
from backend.services.controller import AxisGainsModel, BacklashModel, ControllerConfig
from backend.services.state import (
    AttitudePublic,
    ControllerSummary,
    LinkPublic,
    LoopStats,
    MotorsPublic,
    RecordingPublic,
    StatePublic,
    TrajectoryProgress,
    UnwindPublic,
)
from backend.services.trajectories import PosePublic, TrajectoryInfo

__all__ = [
    "AttitudePublic",
    "AxisGainsModel",
    "AxisSineSpec",
    "AzimuthRangeIn",
    "BacklashModel",
    "CommandsAccepted",
    "ConfigPublic",
    "ControllerConfig",
    "ControllerSummary",
    "CsvSpec",
    "GeometryPublic",
    "GotoRequest",
    "HealthPublic",
    "JogRequest",
    "LimitsPublic",
    "LinkPublic",
    "LoopStats",
    "MotorsPublic",
    "ObserverIn",
    "OffsetIn",
    "PaperSpec",
    "PointToPointSpec",
    "PosePublic",
    "PoseSpec",
    "RatesPublic",
    "RecordingPublic",
    "SessionCreate",
    "SessionPage",
    "SessionPublic",
    "SineSpec",
    "StatePublic",
    "SyncIn",
    "TrackRequest",
    "TrajectoryInfo",
    "TrajectoryProgress",
    "TrajectorySpec",
    "UnwindPublic",
    "ViserPublic",
    "WaypointsSpec",
    "WsAck",
    "WsClientMessage",
    "WsError",
    "WsEstop",
    "WsJog",
    "WsServerMessage",
    "WsSetRate",
    "WsState",
    "WsStop",
    "ZeroRequest",
]
