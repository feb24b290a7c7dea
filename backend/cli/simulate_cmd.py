"""``pedestal simulate``: one closed-loop run (Figs. 6, 10) on the simulated plant."""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

from backend.cli import CliError
from backend.cli.track_sim import add_track_arguments, run_track
from pedestal_core.calibration import CalibrationError, PlantSetup, setup_from_mapping
from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI, OuterLoopConfig
from pedestal_core.drive import DriveError
from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError
from pedestal_core.geometry_loader import load_geometry
from pedestal_core.plant import PlantError, PlantParams
from pedestal_core.simulate import SimConfig, SimResult, SimulationError, simulate
from pedestal_core.trajectory import (
    PAPER_TRAJECTORIES,
    Trajectory,
    TrajectoryError,
    trajectory_from_spec,
    waypoints_from_csv,
)

CONTROLLERS = {"none": PRESETS["none"], "pi": TABLE_III_PI, "fpi": TABLE_III}
PLANT_DIR = Path(__file__).resolve().parent.parent / "plants"
PLANT_PRESETS: dict[str, Path | None] = {
    "default": None,
    "prototype": PLANT_DIR / "prototype.toml",
}
"""``--plant NAME``: ``default`` is pedestal_core.plant's defaults (what the console's simulated
board runs); ``prototype`` the plant fitted to the paper's prototype by ``pedestal calibrate``
(written to backend/plants/prototype.toml)."""
PLANT_HELP = (
    "plant: default (our JGA25 drive, the console's simulated board), prototype (fitted to "
    "the paper's prototype by `pedestal calibrate`), or a .toml/.json file"
)
PROGRESS_MIN_SIM_S = 20.0
DEFAULT_CONTROLLER_RATE_HZ = 200.0
"""``--controller-rate`` when neither the command line nor the plant file gives one."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="closed-loop run on the simulated plant (Figs. 6, 10)")
    p.add_argument(
        "--trajectory",
        metavar="NAME",
        help="paper-sim (Eq. 22), paper-exp (Eq. 25), a waypoint .csv or a spec .json",
    )
    p.add_argument(
        "--controller",
        choices=tuple(CONTROLLERS),
        default="fpi",
        help="outer loop: none (nPCtrl), pi or fpi (default; Table III)",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="controller JSON (OuterLoopConfig, or a tune result with 'controller')",
    )
    p.add_argument("--plant", metavar="NAME|FILE", help=PLANT_HELP)
    p.add_argument("--geometry", metavar="FILE", help="geometry TOML (default: Table IV)")
    p.add_argument(
        "--inference",
        choices=("exact", "lut"),
        default=None,
        help="fuzzy inference: exact centroid or lookup table (default: the params')",
    )
    p.add_argument("--duration", type=float, metavar="S", help="simulated seconds")
    p.add_argument("--seed", type=int, default=0, metavar="N")
    p.add_argument("--controller-rate", type=float, default=None, metavar="HZ",
                   help="outer-loop rate (default: the plant file's, else 200)")
    p.add_argument("--plant-rate", type=float, default=1000.0, metavar="HZ")
    p.add_argument(
        "--start-pitch",
        type=float,
        metavar="DEG",
        help="start at rest here instead of the first pose (with --start-azimuth)",
    )
    p.add_argument("--start-azimuth", type=float, metavar="DEG")
    p.add_argument("--out", metavar="FILE.csv", help="write the whole table as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="plot attitude and errors")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_track_arguments(p)
    p.set_defaults(func=_run)


def load_trajectory(name: str) -> Trajectory:
    """A named paper trajectory, a waypoint CSV file or a JSON spec file."""
    if name in PAPER_TRAJECTORIES:
        return PAPER_TRAJECTORIES[name]()
    path = Path(name)
    if not path.suffix:
        raise CliError(
            f"argument --trajectory: {name!r} is neither {' nor '.join(PAPER_TRAJECTORIES)} "
            "nor a .csv/.json file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CliError(f"argument --trajectory: cannot read {name}: {exc.strerror}") from exc
    try:
        if path.suffix.lower() == ".csv":
            return waypoints_from_csv(text)
        try:
            spec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CliError(
                f"argument --trajectory: {name} is not JSON ({exc.msg} at line {exc.lineno})"
            ) from exc
        return trajectory_from_spec(spec)
    except TrajectoryError as exc:
        raise CliError(f"argument --trajectory: {name}: {exc}") from exc


def read_controller_file(path: str, flag: str) -> OuterLoopConfig:
    """A controller JSON (``OuterLoopConfig.to_dict()``, or a tune result with
    ``controller``); errors name ``flag``."""
    try:
        data: Any = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise CliError(f"argument {flag}: cannot read {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise CliError(f"argument {flag}: {path} is not JSON ({exc.msg})") from exc
    if isinstance(data, dict) and isinstance(data.get("controller"), dict):
        data = data["controller"]
    try:
        return OuterLoopConfig.from_dict(data)
    except (ValueError, TypeError, AttributeError) as exc:
        raise CliError(f"argument {flag}: {path}: {exc}") from exc


def load_controller(mode: str, params: str | None, inference: str | None) -> OuterLoopConfig:
    config = CONTROLLERS[mode]
    if params:
        config = replace(read_controller_file(params, "--params"), mode=mode)
    if inference:
        config = replace(config, inference=inference)
    return config


def load_setup(name: str | None) -> PlantSetup:
    """A plant preset (:data:`PLANT_PRESETS`) or file as a :class:`PlantSetup`."""
    if not name:
        return PlantSetup()
    if name in PLANT_PRESETS:
        preset = PLANT_PRESETS[name]
        if preset is None:
            return PlantSetup()
        path = str(preset)
    elif Path(name).suffix in (".toml", ".json"):
        path = name
    else:
        raise CliError(
            f"argument --plant: {name!r} is neither {' nor '.join(PLANT_PRESETS)} nor a "
            ".toml/.json file"
        )
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise CliError(f"argument --plant: cannot read {path}: {exc.strerror}") from exc
    try:
        data = tomllib.loads(text) if path.endswith(".toml") else json.loads(text)
        return setup_from_mapping(data)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise CliError(f"argument --plant: {path} does not parse: {exc}") from exc
    except (PlantError, CalibrationError, DriveError, TypeError) as exc:
        raise CliError(f"argument --plant: {path}: {exc}") from exc


def load_plant(name: str | None) -> PlantParams | None:
    """The plant alone of :func:`load_setup` (``None``: the default)."""
    return load_setup(name).plant if name else None


def load_geometry_arg(path: str | None) -> Geometry:
    if not path:
        return TABLE_IV
    try:
        return load_geometry(path)
    except (OSError, GeometryError) as exc:
        raise CliError(f"argument --geometry {path}: {exc}") from exc


def _config(args: argparse.Namespace, setup: PlantSetup | None = None) -> SimConfig:
    start = None
    if (args.start_pitch is None) != (args.start_azimuth is None):
        raise CliError("arguments --start-pitch and --start-azimuth go together")
    if args.start_pitch is not None:
        for flag, value in (
            ("--start-pitch", args.start_pitch),
            ("--start-azimuth", args.start_azimuth),
        ):
            if not math.isfinite(value):
                raise CliError(f"argument {flag}: {value} is not a finite number")
        start = (args.start_pitch, args.start_azimuth)
    try:
        rate = args.controller_rate
        if rate is None:
            rate = (setup.controller_rate_hz if setup and setup.controller_rate_hz
                    else DEFAULT_CONTROLLER_RATE_HZ)
        return SimConfig(
            controller_rate_hz=rate,
            plant_rate_hz=args.plant_rate,
            duration_s=args.duration,
            start_pose_deg=start,
            seed=args.seed,
        )
    except SimulationError as exc:
        flags = {
            "controller_rate_hz": "--controller-rate",
            "plant_rate_hz": "--plant-rate",
            "duration_s": "--duration",
        }
        name = next((f for key, f in flags.items() if str(exc).startswith(key)), "--plant-rate")
        raise CliError(f"argument {name}: {exc}") from exc


class ProgressBar:
    """A one-line bar on stderr, only when stderr is a terminal."""

    def __init__(self, label: str) -> None:
        self.label = label

    def __call__(self, fraction: float) -> None:
        width = 40
        filled = int(round(width * fraction))
        sys.stderr.write(
            f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %"
        )
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _run(args: argparse.Namespace) -> int:
    if (args.trajectory is None) == (args.track is None):
        raise CliError("arguments --trajectory and --track: give exactly one")
    if args.track is not None:
        track_setup = load_setup(args.plant)
        if args.controller_rate is None:
            args.controller_rate = track_setup.controller_rate_hz or DEFAULT_CONTROLLER_RATE_HZ
        return run_track(args, load_controller(args.controller, args.params, args.inference),
                         load_plant(args.plant), load_geometry_arg(args.geometry))
    trajectory = load_trajectory(args.trajectory)
    controller = load_controller(args.controller, args.params, args.inference)
    setup = load_setup(args.plant)
    geometry = load_geometry_arg(args.geometry)
    config = _config(args, setup)
    duration = config.duration_s or trajectory.duration_s
    progress = None
    if sys.stderr.isatty() and duration >= PROGRESS_MIN_SIM_S:
        progress = ProgressBar(f"simulating {duration:g} s")
    try:
        result = simulate(
            trajectory, controller, plant=setup.plant, speed_gains=setup.speed_gains,
            geometry=geometry, config=config, progress=progress,
        )
    except TrajectoryError as exc:
        raise CliError(f"trajectory {trajectory.name} refused: {exc}") from exc
    _write_outputs(result, args)
    if args.json:
        print(json.dumps(result.summary()))
    else:
        _print_text(result)
    return 0


def _write_outputs(result: SimResult, args: argparse.Namespace) -> None:
    from backend.cli.sim_report import plot_result, write_csv

    for flag, path, writer in (("--out", args.out, write_csv), ("--plot", args.plot, plot_result)):
        if path:
            try:
                writer(result, path)
            except OSError as exc:
                raise CliError(f"argument {flag}: cannot write {path}: {exc.strerror}") from exc


def _print_text(result: SimResult) -> None:
    s = result.summary()
    print(
        f"trajectory {s['trajectory']}, controller {s['controller']}, "
        f"{s['sim_s']:g} s simulated in {s['wall_s']:.3f} s"
    )
    for pose, scores in s["scores"].items():
        for axis in ("pitch", "azimuth"):
            lo, hi = scores[axis]["error_band_deg"]
            print(
                f"{pose:8s} {axis:8s} ITAE {scores[axis]['itae']:12.4f} deg.s^2   error band "
                f"[{lo:+.4f}, {hi:+.4f}] deg"
            )
    print("measured: encoder-derived pose (the paper's and a real board's); "
          "true: the pose behind the tooth gap (simulation only)")
