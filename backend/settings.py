"""The console's settings, in layers: defaults < TOML file < ``PEDESTAL_*`` environment < flags.

One pydantic field per setting; adding a setting is one field in :class:`Settings` (the name is
the TOML key, ``PEDESTAL_<NAME>`` is the environment variable, ``--name-with-dashes`` the flag
if a command registers one). :func:`load_settings` remembers where each value came from
(``Settings.sources``) so that ``pedestal config show`` can print value and source.

A config file holds the settings as top-level keys (``port = 8001``); an unknown key is refused
by name, so a typo never falls back to a default silently. Environment values are strings that
pydantic converts (``PEDESTAL_PORT=8001``); an empty string means "unset" for optional fields.
"""

from __future__ import annotations

import ipaddress
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
)

ENV_PREFIX = "PEDESTAL_"

Source = Literal["default", "file", "env", "flag"]


class SettingsError(ValueError):
    """A setting that cannot be used; the message names the setting, its value and source."""


class Settings(BaseModel):
    """Every setting of the console service, with its default and the reason for it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    host: str = Field("127.0.0.1", description="address to bind; loopback unless a token is set")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port (0: any free port)")
    board: Literal["sim", "serial"] = Field("sim", description="motor board backend")
    serial_port: str | None = Field(
        None,
        validate_default=True,
        description="serial board: device path (/dev/ttyUSB0, or a board-emulator --link)",
    )
    serial_baud: int = Field(
        115200,
        ge=50,
        le=4_000_000,
        description="serial board: line rate; 115200 carries 200 Hz with 43 % to spare "
        "(docs/serial-protocol.md)",
    )
    rate_hz: float = Field(
        200.0,
        gt=0,
        le=1000,
        description="control loop rate; 200 Hz is the paper's controller rate (section 5)",
    )
    data_dir: Path = Field(
        Path("data"), description="where recorded sessions and other state are kept"
    )
    recording_decimation: int = Field(
        1, ge=1, le=1000, description="record every Nth control-loop tick (1: every tick)"
    )
    recording_commit_interval_s: float = Field(
        0.25,
        gt=0,
        le=0.5,
        description="the recorder commits at least this often; a crash loses at most this",
    )
    recording_max_age_days: float = Field(
        90.0, gt=0, description="recorded sessions older than this are deleted"
    )
    recording_max_total_mb: float = Field(
        2000.0,
        gt=0,
        description="oldest recorded sessions are deleted beyond this size (~140 MB/h at 200 Hz)",
    )
    token: str | None = Field(
        None, min_length=8, description="bearer token every API request must carry"
    )
    allowed_hosts: str = Field(
        "",
        max_length=2000,
        description="comma-separated host names (as in the browser's address bar) the console "
        "answers besides loopback, the bound address and the machine's name; a request with "
        "another Host header is refused (DNS rebinding)",
    )
    config: Path | None = Field(None, description="the TOML file these settings were read from")
    geometry: dict[str, float] | None = Field(
        None,
        description="[geometry] table of the config file: R_mm, Rp_mm, d_mm, H0_mm, L_mm, d1_mm "
        "(paper Table IV where omitted)",
    )
    limits: dict[str, float] | None = Field(
        None,
        description="[limits] table of the config file: pitch_min_deg, pitch_max_deg, "
        "azimuth_min_deg, azimuth_max_deg (0..90 and -180..180 where omitted)",
    )
    geometry_file: Path | None = Field(
        None, description="geometry TOML replacing paper Table IV (see README, Kinematics)"
    )
    static_dir: Path = Field(
        Path(__file__).resolve().parent.parent / "frontend_static",
        description="the dashboard's files, served at /",
    )
    goto_rate_deg_s: float = Field(
        10.0, gt=0, description="default attitude rate of a goto when max_rate_deg_s is omitted"
    )
    accel_deg_s2: float = Field(
        40.0,
        gt=0,
        description="attitude acceleration limit of goto, jog and stop ramps (per axis)",
    )
    max_slider_speed_deg_s: float | None = Field(
        None,
        gt=0,
        description="clamp on slider speed references; default: the plant's rated rail speed",
    )
    max_rate_deg_s: float | None = Field(
        None,
        gt=0,
        description="largest goto/jog attitude rate; default: what the sliders allow at the "
        "steepest dtheta/dpitch with both axes at that rate",
    )
    jog_deadman_s: float = Field(
        0.5, gt=0, le=5, description="a jog stops unless refreshed within this time"
    )
    ws_messages_per_s: float = Field(
        50.0, gt=0, le=1000,
        description="commands a WebSocket client may send per second, sustained, with a burst "
        "of as many (the dashboard's jog sends 10); beyond it they are dropped with a 429 "
        "error; an estop never is",
    )  # fmt: skip
    motion_service_timeout_s: float = Field(
        2.0, gt=0, le=30,
        description="the motion process stops the motion (then motors off) when the service "
        "has not been heard from for this long (the service hangs or died)",
    )
    motion_realtime_priority: int = Field(
        20, ge=0, le=99,
        description="SCHED_FIFO priority the motion process asks for (0: none; where refused "
        "it takes nice -10 and says so in the log and /health)",
    )
    motion_wake_lead_ms: float = Field(
        0.5, ge=0, le=2,
        description="the motion loop wakes this long before each tick is due and waits out the "
        "rest on the CPU, so that a wake-up late by up to this much does not make the tick "
        "late; costs this share of a core per period (0.5 of 5 ms: 10 %); at most a quarter "
        "of the period is used (0: sleep to the deadline). 0.5 ms: above the wake-up p99 of a "
        "plain real-time sleeper on the 2-core VM of 2026-12-24 (0.14-0.46 ms)",
    )
    motion_command_guard_ms: float = Field(
        1.5, ge=0, le=10,
        description="the motion process reads no command in this last stretch before a tick "
        "(a lookup-table controller takes about 1 ms to receive and swap in): what arrives "
        "then waits until that tick has run; at most half the period is used; an estop that "
        "arrives then still goes to the board at once (the shared counter is checked)",
    )
    service_realtime_priority: int = Field(
        0, ge=0, le=98,
        description="SCHED_FIFO priority of the service's event loop thread once it runs (0: "
        "none; below motion_realtime_priority): the estop's way through HTTP then waits for "
        "no other process on a loaded machine; its worker threads stay at normal priority",
    )
    sim_start_pitch_deg: float = Field(
        45.0, description="simulated board: pitch the pedestal rests at when the service starts"
    )
    sim_start_azimuth_deg: float = Field(
        0.0, description="simulated board: azimuth the pedestal rests at when the service starts"
    )
    rotctld: bool = Field(True, description="serve Hamlib's rotctld protocol (--no-rotctld: off)")
    rotctld_host: str = Field(
        "127.0.0.1", description="rotctld address; loopback only (the protocol has no token)"
    )
    rotctld_port: int = Field(4533, ge=0, le=65535, description="rotctld TCP port (Hamlib's)")
    rotctld_smoothing: bool = Field(
        False, description="rotctld P: follow the rate estimated from successive commands "
        "between them, at most 10 deg beyond the last one (README, rotctld)")
    park_pitch_deg: float = Field(
        90.0, description="rotctld K / park: pitch of the stow pose (zenith, dish face up)"
    )
    park_azimuth_deg: float = Field(0.0, description="park: azimuth of the stow pose")
    observer_latitude_deg: float | None = Field(
        None, ge=-90, le=90, description="the pedestal's geodetic latitude (satellite tracking)"
    )
    observer_longitude_deg: float | None = Field(
        None, ge=-180, le=360, description="the pedestal's longitude, east positive"
    )
    observer_height_m: float = Field(0.0, ge=-500, le=10000, description="height above WGS-84")
    track_lead_s: float = Field(
        0.0, ge=0, le=5,
        description="satellite tracking leads the target by this much; the reported pose then "
        "leads the satellite by it (0: the pose reported is on the target)",
    )
    antenna_beamwidth_deg: float = Field(
        10.0, gt=0, le=90,
        description="half-power beamwidth of the antenna; sets how old an element set may be "
        "(warn at 2.0 days, refuse at 11.3 days for 10 deg: pedestal_core/element_age.py)",
    )
    controller: str = Field(
        "table-iii",
        description="outer controller at start-up: a preset (table-iii, table-iii-pi, none) or "
        "the path of a tuned parameter file written by pedestal tune",
    )
    log_level: Literal["debug", "info", "warning", "error"] = Field("info")
    log_json: bool = Field(False, description="logs as one JSON object per line (--log-json)")
    viser: bool = Field(True, description="serve the live 3D view (viser); off with --no-viser")
    viser_port: int = Field(
        8080,
        ge=0,
        le=65535,
        description="port of the 3D view (viser's default 8080; 0: any free port; if taken, "
        "viser takes the next free one; GET /api/v1/config reports the port bound)",
    )
    viser_pixel_ratio: float | None = Field(
        None,
        gt=0,
        le=4,
        description="pixels the 3D view draws per CSS pixel (viser's fixedDpr; unset: the "
        "screen's own, which viser lowers to three quarters while it renders slowly). Below 1 "
        "for a console PC without a GPU: under software WebGL the view took 1.5 cores at the "
        "screen's ratio, 0.55 at 0.5",
    )

    _sources: dict[str, Source] = PrivateAttr(default_factory=dict)

    @field_validator("serial_port")
    @classmethod
    def _serial_board_needs_a_port(cls, value: str | None, info: ValidationInfo) -> str | None:
        if info.data.get("board") == "serial" and not value:
            raise ValueError("board = 'serial' needs the device path: --serial-port PATH")
        return value

    @property
    def sources(self) -> dict[str, Source]:
        """Where each setting's value came from: default, file, env or flag."""
        return {name: self._sources.get(name, "default") for name in type(self).model_fields}

    def describe(self) -> list[tuple[str, Any, Source]]:
        """(name, value, source) for every setting, in declaration order."""
        src = self.sources
        return [(name, getattr(self, name), src[name]) for name in type(self).model_fields]


def env_name(field: str) -> str:
    """The environment variable of a setting: ``rate_hz`` -> ``PEDESTAL_RATE_HZ``."""
    return ENV_PREFIX + field.upper()


def read_config_file(path: Path) -> dict[str, Any]:
    """Read a settings TOML file; unknown keys are refused by name."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingsError(f"config {path}: cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"config {path}: does not parse as TOML: {exc}") from exc
    known = set(Settings.model_fields) - {"config"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise SettingsError(
            f"config {path}: unknown setting(s) {unknown}; known: {', '.join(sorted(known))}"
        )
    return data


def _from_env(env: Mapping[str, str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for name in Settings.model_fields:
        value = env.get(env_name(name))
        if value is None:
            continue
        if value == "" and Settings.model_fields[name].default is None:
            continue  # an empty optional setting means "unset"
        out[name] = value
    return out


def load_settings(
    flags: Mapping[str, Any] | None = None, env: Mapping[str, str] | None = None
) -> Settings:
    """Merge the layers (defaults < file < environment < flags) and validate once.

    ``flags`` holds only what the user typed (``None`` values are ignored). The config file is
    ``flags["config"]``, else ``PEDESTAL_CONFIG``. A bad value raises :class:`SettingsError`
    naming the setting, the value, where it came from and the limit.
    """
    flags = {k: v for k, v in (flags or {}).items() if v is not None}
    env_values = _from_env(os.environ if env is None else env)
    layers: list[tuple[Source, dict[str, Any]]] = []
    config_path = flags.get("config", env_values.get("config"))
    if config_path:
        layers.append(("file", read_config_file(Path(config_path))))
    layers += [("env", env_values), ("flag", flags)]
    merged: dict[str, Any] = {}
    sources: dict[str, Source] = {}
    for source, values in layers:
        for name, value in values.items():
            merged[name] = value
            sources[name] = source
    try:
        settings = Settings(**merged)
    except ValidationError as exc:
        raise SettingsError(_explain(exc, merged, sources)) from None
    settings._sources.update(sources)
    return settings


def _explain(exc: ValidationError, merged: Mapping[str, Any], sources: Mapping[str, str]) -> str:
    parts = []
    for err in exc.errors():
        name = str(err["loc"][0]) if err["loc"] else "?"
        where = {"env": f"environment {env_name(name)}", "flag": "command line"}.get(
            sources.get(name, ""), sources.get(name, "default")
        )
        parts.append(f"{name} = {merged.get(name)!r} ({where}): {err['msg']}")
    return "; ".join(parts)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_exposure(settings: Settings) -> None:
    """Refuse to bind beyond loopback without a token (the API can move the antenna)."""
    if not is_loopback(settings.host) and not settings.token:
        raise SettingsError(
            f"refusing to bind host = {settings.host!r} without a token: anyone who can reach "
            "it could move the antenna. Set a token (at least 8 characters) with --token TOKEN, "
            f"{env_name('token')}=TOKEN or token = \"...\" in the config file, or bind 127.0.0.1"
        )
