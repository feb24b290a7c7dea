"""``pedestal fuzzy describe|eval|export``: the FPI controller's fuzzy system (paper sec. 4.2)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from backend.cli import CliError
from pedestal_core.control import OuterLoopConfig
from pedestal_core.fuzzy import (
    FuzzyError,
    FuzzySystem,
    system_from_dict,
    system_from_fis,
    system_to_dict,
    system_to_fis,
    table_ii_system,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fuzzy", help="describe, evaluate and export the fuzzy system (sec. 4.2)")
    fsub = p.add_subparsers(dest="fuzzy_command", required=True)

    def params_args(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--params",
            metavar="FILE",
            help="fuzzy system (.json from describe/export, MATLAB .fis) or a controller/tune "
            "result JSON; default: Table II with the default sets",
        )
        q.add_argument(
            "--axis",
            choices=("pitch", "azimuth"),
            default="pitch",
            help="which axis's system to take from a controller/tune JSON (default pitch)",
        )

    d = fsub.add_parser("describe", help="the whole system (sets, rules) as JSON")
    params_args(d)
    d.add_argument("--json", action="store_true", help="print JSON (the only format)")
    d.set_defaults(func=_describe)

    e = fsub.add_parser("eval", help="crisp (dKp, dKi) for quantised inputs (e, ec)")
    params_args(e)
    e.add_argument("--e", type=float, required=True, metavar="X", help="quantised error")
    e.add_argument("--ec", type=float, required=True, metavar="Y", help="quantised error rate")
    e.add_argument("--method", choices=("exact", "sampled", "lut"), default="exact")
    e.add_argument("--samples", type=int, default=None, metavar="N",
                   help="output samples (sampled, default 101) or grid size (lut, default 241)")
    e.add_argument("--json", action="store_true", help='print {"dkp": .., "dki": ..}')
    e.set_defaults(func=_eval)

    x = fsub.add_parser("export", help="write the system as MATLAB .fis or JSON")
    params_args(x)
    x.add_argument("--format", choices=("fis", "json"), required=True)
    x.add_argument("--out", required=True, metavar="FILE")
    x.add_argument("--name", default="pedestal_fpi", help="system name in the .fis file")
    x.set_defaults(func=_export)


def _from_json(data: Any, axis: str) -> FuzzySystem:
    if not isinstance(data, dict):
        raise FuzzyError("top level must be a JSON object")
    if "inputs" in data:
        return system_from_dict(data)
    controller = data.get("controller", data)
    if isinstance(controller, dict) and "mode" in controller:
        try:
            config = OuterLoopConfig.from_dict(controller)
        except ValueError as exc:
            raise FuzzyError(str(exc)) from exc
        return config.fis_pitch if axis == "pitch" else config.fis_azimuth
    raise FuzzyError("neither a fuzzy system ('inputs') nor a controller ('mode')")


def load_system(path: str | None, axis: str = "pitch") -> FuzzySystem:
    """The system in ``path`` (.fis or JSON), or Table II's when ``path`` is None."""
    if path is None:
        return table_ii_system()
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise CliError(f"argument --params: cannot read {path}: {exc.strerror}") from exc
    try:
        if path.endswith(".fis"):
            return system_from_fis(text)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise FuzzyError(f"not JSON ({exc.msg} at line {exc.lineno})") from exc
        return _from_json(data, axis)
    except FuzzyError as exc:
        raise CliError(f"argument --params: {path}: {exc}") from exc


def _describe(args: argparse.Namespace) -> int:
    print(json.dumps(system_to_dict(load_system(args.params, args.axis)), indent=2))
    return 0


def _eval(args: argparse.Namespace) -> int:
    fs = load_system(args.params, args.axis)
    lo, hi = fs.universe
    clipped = {}
    for name in ("e", "ec"):
        value = getattr(args, name)
        if math.isnan(value):
            raise CliError(f"argument --{name}: nan is not a number")
        clipped[name] = not (lo <= value <= hi)
    try:
        dkp, dki = fs.evaluate(args.e, args.ec, args.method, args.samples)
    except FuzzyError as exc:
        raise CliError(f"argument --samples: {exc}") from exc
    result = {
        "dkp": dkp,
        "dki": dki,
        "e": min(max(args.e, lo), hi),
        "ec": min(max(args.ec, lo), hi),
        "clipped": clipped,
        "universe": [lo, hi],
        "method": args.method,
    }
    if args.json:
        print(json.dumps(result))
    else:
        for name in ("e", "ec"):
            if clipped[name]:
                value = getattr(args, name)
                print(f"{name} = {value} clipped to {result[name]} (universe {lo}..{hi})")
        print(f"dKp = {dkp:.6f}")
        print(f"dKi = {dki:.6f}")
    return 0


def _export(args: argparse.Namespace) -> int:
    fs = load_system(args.params, args.axis)
    if args.format == "fis":
        text = system_to_fis(fs, args.name)
    else:
        text = json.dumps(system_to_dict(fs), indent=2) + "\n"
    try:
        Path(args.out).write_text(text)
    except OSError as exc:
        raise CliError(f"argument --out: cannot write {args.out}: {exc.strerror}") from exc
    print(f"wrote {args.out} ({args.format})")
    return 0
