"""The outer attitude controller's configuration at the API boundary (GET/PUT /controller).

Wraps :class:`pedestal_core.control.OuterLoopConfig` (mode none | pi | fpi, per-axis gains of
Eqs. 16-17, the fuzzy systems): the body is checked by pydantic (each gain finite, limits
positive; 422 names the field), the fuzzy systems by :mod:`pedestal_core.fuzzy`. Accepted
bodies: the configuration itself (``{"mode": "fpi", "pitch": {...}, "azimuth": {...}}``), a
preset (``{"preset": "table-iii"}``), or a tuning file as written by ``pedestal tune``
(its ``controller`` entry is used). The service starts on paper Table III (FPI).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from backend.control_loop import warm_up
from backend.services.excerpt import excerpt
from backend.services.fields import (
    WHOLE_NUMBER,
    StrictInteger,
    StrictNumber,
    integer_field,
    number_field,
)
from pedestal_core.control import (
    DEFAULT_LUT_SIZE,
    DEFAULT_RATE_LIMIT_DEG_S,
    PRESETS,
    TABLE_III,
    DualLoopController,
    OuterLoopConfig,
)
from pedestal_core.geometry import Geometry

DEFAULT_PRESET = "table-iii"
MAX_LUT_SIZE = 601
"""The API's bound on ``lut_size`` (the core takes up to 4001): the table is built by exact
inference on lut_size^2 points, about 1 s at 601 on one core, 7.8 s at 1500."""


GAIN_LIMITS: dict[str, tuple[float, float]] = {
    "kp0": (0.0, 150.0),
    "ki0": (0.0, 3000.0),
    "k_e": (1e-4, 100.0),
    "k_ec": (1e-4, 100.0),
    "ku1": (0.0, 100.0),
    "ku2": (0.0, 100.0),
    "rate_limit_deg_s": (0.1, 30.0),
}
"""Accepted range of each outer-loop parameter. Gains are never negative (a negative kp0
drives away from the target until the envelope fault); the upper bounds are the tuner's
(``pedestal_core.tuning``: kp0 <= 150, ki0 <= 3000; DE's optimum on the simulated plant lies
near ki0 1,700-2,300), so every tuned file loads and nothing beyond what the tuner explored on
the simulated plant does; the correction's rate limit stays below the slider capacity
(32.8 deg/s), so no setting removes it."""


def _gain(name: str, description: str) -> Any:
    """The limits of gain ``name`` (:data:`GAIN_LIMITS`), for ``Annotated[StrictNumber, ...]``."""
    low, high = GAIN_LIMITS[name]
    return number_field(description, ge=low, le=high)


class AxisGainsModel(BaseModel):
    """Outer-loop gains of one axis (Eqs. 16-17); attitude in deg, output in deg/s."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    kp0: Annotated[StrictNumber, _gain("kp0", "PI initial proportional gain, 1/s")]
    ki0: Annotated[StrictNumber, _gain("ki0", "PI initial integral gain, 1/s^2")]
    k_e: Annotated[StrictNumber, _gain("k_e", "quantisation factor of e, 1/deg")] = 1.0
    k_ec: Annotated[StrictNumber, _gain("k_ec", "quantisation factor of ec, s/deg")] = 1.0
    ku1: Annotated[StrictNumber, _gain("ku1", "scaling factor of dKp")] = 1.0
    ku2: Annotated[StrictNumber, _gain("ku2", "scaling factor of dKi")] = 1.0
    rate_limit_deg_s: Annotated[
        StrictNumber, _gain("rate_limit_deg_s", "output and integrator limit of the correction")
    ] = DEFAULT_RATE_LIMIT_DEG_S
    tau_ec_s: Annotated[float, Strict()] = Field(
        0.0, ge=0, le=10, description="time constant of the fuzzy input's error-rate filter, s"
    )


class BacklashModel(BaseModel):
    """Tooth-gap compensation of the outer loop (pedestal_core.control.BacklashCompensation);
    measure the gaps on the pedestal as docs/hardware.md says."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    gap1_deg: float = Field(0.0, ge=0, le=10, description="slider D's tooth gap on the rail, deg")
    gap2_deg: float = Field(0.0, ge=0, le=10, description="slider A's tooth gap on the rail, deg")
    speed_scale_deg_s: float = Field(
        0.5, ge=0.01, le=100, description="slider speed over which the side switches, deg/s"
    )


class ControllerConfig(BaseModel):
    """The outer loop as the API shows and takes it."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["none", "pi", "fpi"]
    inference: Literal["exact", "lut"] = "exact"
    lut_size: Annotated[
        StrictInteger,
        integer_field("grid points per input of the lookup table", ge=2, le=MAX_LUT_SIZE),
        WHOLE_NUMBER,
    ] = DEFAULT_LUT_SIZE
    pitch: AxisGainsModel
    azimuth: AxisGainsModel
    fis_pitch: dict[str, Any] | None = Field(
        None, description="fuzzy system (pedestal fuzzy describe --json); null: Table II"
    )
    fis_azimuth: dict[str, Any] | None = None
    backlash: BacklashModel = Field(
        default_factory=BacklashModel, description="tooth-gap compensation (gaps 0: off)"
    )

    @classmethod
    def from_core(cls, config: OuterLoopConfig) -> ControllerConfig:
        """The core's configuration as the API shows it (entries the API does not know yet are
        left out rather than failing the whole response)."""
        data = config.to_dict()
        return cls.model_validate({k: v for k, v in data.items() if k in cls.model_fields})

    def to_core(self) -> OuterLoopConfig:
        """Build the core configuration; ``ValueError`` names what the core refused."""
        return OuterLoopConfig.from_dict(self.model_dump())


class ControllerService:
    """Holds the outer loop's configuration and builds controllers for the control loop."""

    def __init__(self, *, geometry: Geometry, rate_hz: float) -> None:
        self.geometry = geometry
        self.rate_hz = rate_hz
        self._core = TABLE_III
        self.config = ControllerConfig.from_core(TABLE_III)
        self.preset: str | None = DEFAULT_PRESET

    def build(self) -> DualLoopController:
        return DualLoopController(self._core)

    def replace(self, config: ControllerConfig, preset: str | None = None) -> DualLoopController:
        """Adopt ``config`` (checked by the core first) and return its controller."""
        controller = self.prepare(config)
        self.adopt(controller, preset)
        return controller

    @staticmethod
    def prepare(config: ControllerConfig) -> DualLoopController:
        """The controller for ``config``, built and compile-warmed but not adopted: the slow
        half (a lookup table, numba), safe to run in a worker thread."""
        controller = DualLoopController(config.to_core())
        warm_up(controller)
        return controller

    def adopt(self, controller: DualLoopController, preset: str | None = None) -> None:
        """Make ``controller``'s configuration the one in force (what GET /controller shows)."""
        self._core = controller.config
        self.config = ControllerConfig.from_core(controller.config)
        self.preset = preset


def preset_config(name: str) -> ControllerConfig:
    """A named preset of :data:`pedestal_core.control.PRESETS`; KeyError if unknown."""
    return ControllerConfig.from_core(PRESETS[name])


class ControllerDocumentError(ValueError):
    """A controller document (preset, configuration or tuning file) that cannot be used."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        self.errors = errors
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))


def parse_controller_document(body: dict[str, Any]) -> tuple[ControllerConfig, str | None]:
    """What PUT /controller and the ``controller`` setting accept: ``{"preset": NAME}``, a
    configuration as GET /controller shows it, or a ``pedestal tune`` output file (its
    ``controller`` entry). Returns the configuration and the preset name (None otherwise);
    raises :class:`ControllerDocumentError` with pydantic-shaped errors naming the field."""
    if "preset" in body and set(body) != {"preset"}:
        extra = sorted(set(body) - {"preset"})[0]
        raise ControllerDocumentError(
            [{"type": "extra_forbidden", "loc": [extra], "input": None,
              "msg": f"{extra} is not allowed beside preset"}]
        )
    if set(body) == {"preset"}:
        name = body["preset"]
        if not isinstance(name, str) or name not in PRESETS:
            known = ", ".join(sorted(PRESETS))
            raise ControllerDocumentError(
                [{"type": "value_error", "loc": ["preset"], "input": name,
                  "msg": f"preset = {excerpt(name)} is unknown; known: {known}"}]
            )
        return preset_config(name), name
    if isinstance(body.get("controller"), dict):
        mixed = sorted(set(body) & set(ControllerConfig.model_fields))
        if mixed:  # a configuration and a tuning file at once: which one was meant?
            raise ControllerDocumentError(
                [{"type": "value_error", "loc": [mixed[0]], "input": None,
                  "msg": f"{mixed[0]} is a configuration field beside a tuning file's "
                  "controller entry; send one or the other"}]
            )
        body = body["controller"]  # a `pedestal tune` result file, accepted as is
    try:
        return ControllerConfig.model_validate(body), None
    except ValidationError as exc:
        raise ControllerDocumentError(
            [{**e, "loc": list(e["loc"])} for e in exc.errors(include_context=False)]
        ) from None


def load_controller_setting(value: str) -> tuple[ControllerConfig, str | None]:
    """The ``controller`` setting: a preset name, or the path of a JSON file that
    :func:`parse_controller_document` accepts. ``ValueError`` says what is wrong with it."""
    if value in PRESETS:
        return preset_config(value), value
    path = Path(value)
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        known = ", ".join(sorted(PRESETS))
        raise ValueError(
            f"controller = {value!r} is neither a preset ({known}) nor a readable file: "
            f"{exc.strerror or exc}"
        ) from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"controller = {value!r}: the file is not JSON: {exc}") from None
    if not isinstance(body, dict):
        raise ValueError(f"controller = {value!r}: the file must hold a JSON object")
    try:
        return parse_controller_document(body)
    except ControllerDocumentError as exc:
        raise ValueError(f"controller = {value!r}: {exc}") from None
