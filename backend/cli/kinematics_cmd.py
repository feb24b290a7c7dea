"""``pedestal kinematics inverse|forward|table``: the kinematics of paper section 3 from a shell."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from backend.cli import CliError
from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError
from pedestal_core.geometry_loader import load_geometry
from pedestal_core.kinematics import KinematicsError, dtheta_dpitch, forward, inverse, theta_rad

_ARGUMENT_OF = {
    "pitch_deg": "--pitch",
    "azimuth_deg": "--azimuth",
    "theta1_deg": "--theta1",
    "theta2_deg": "--theta2",
    "theta_deg": "--theta1/--theta2",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("kinematics", help="inverse/forward kinematics and a table (paper sec. 3)")
    p.add_argument("--geometry", metavar="FILE", help="geometry TOML (default: paper Table IV)")
    ksub = p.add_subparsers(dest="kinematics_command", required=True)

    inv = ksub.add_parser("inverse", help="(pitch, azimuth) -> slider angles")
    inv.add_argument("--pitch", type=float, required=True, metavar="DEG")
    inv.add_argument("--azimuth", type=float, required=True, metavar="DEG")
    inv.add_argument("--json", action="store_true", help="print one JSON object")
    inv.set_defaults(func=_inverse)

    fwd = ksub.add_parser("forward", help="slider angles -> (pitch, azimuth)")
    fwd.add_argument("--theta1", type=float, required=True, metavar="DEG")
    fwd.add_argument("--theta2", type=float, required=True, metavar="DEG")
    fwd.add_argument("--json", action="store_true", help="print one JSON object")
    fwd.set_defaults(func=_forward)

    tab = ksub.add_parser("table", help="theta and dtheta/dpitch over the pitch range")
    tab.add_argument("--step", type=float, default=10.0, metavar="DEG")
    tab.set_defaults(func=_table)


def _geometry(args: argparse.Namespace) -> Geometry:
    if not args.geometry:
        return TABLE_IV
    try:
        return load_geometry(args.geometry)
    except (OSError, GeometryError) as exc:
        raise CliError(f"--geometry {args.geometry}: {exc}") from exc


def _kinematics_error(exc: KinematicsError) -> CliError:
    argument = _ARGUMENT_OF.get(exc.quantity, exc.quantity)
    return CliError(f"argument {argument}: {exc}")


def _inverse(args: argparse.Namespace) -> int:
    g = _geometry(args)
    try:
        phi = math.radians(args.pitch)
        t1, t2 = inverse(phi, math.radians(args.azimuth), g)
        theta = theta_rad(phi, g)
        slope = dtheta_dpitch(phi, g)
    except KinematicsError as exc:
        raise _kinematics_error(exc) from exc
    result = {
        "theta1_deg": math.degrees(t1),
        "theta2_deg": math.degrees(t2),
        "theta_deg": math.degrees(theta),
        "dtheta_dpitch": slope,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"theta1 = {result['theta1_deg']:.6f} deg  (slider D)")
        print(f"theta2 = {result['theta2_deg']:.6f} deg  (slider A)")
        print(f"theta  = {result['theta_deg']:.6f} deg, dtheta/dpitch = {slope:.7f}")
    return 0


def _forward(args: argparse.Namespace) -> int:
    g = _geometry(args)
    try:
        phi, gamma = forward(math.radians(args.theta1), math.radians(args.theta2), g)
    except KinematicsError as exc:
        raise _kinematics_error(exc) from exc
    result = {"pitch_deg": math.degrees(phi), "azimuth_deg": math.degrees(gamma)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"pitch   = {result['pitch_deg']:.6f} deg")
        print(f"azimuth = {result['azimuth_deg']:.6f} deg")
    return 0


def _table(args: argparse.Namespace) -> int:
    g = _geometry(args)
    if not (math.isfinite(args.step) and 0.01 <= args.step <= 90.0):
        raise CliError(f"argument --step: {args.step} must be within [0.01, 90] deg")
    env = g.envelope
    pitch_deg = np.arange(env.pitch_min_deg, env.pitch_max_deg + 1e-9, args.step)
    if pitch_deg[-1] < env.pitch_max_deg - 1e-9:
        pitch_deg = np.append(pitch_deg, env.pitch_max_deg)
    phi = np.radians(pitch_deg)
    theta = np.degrees(np.asarray(theta_rad(phi, g)))
    slope = np.asarray(dtheta_dpitch(phi, g))
    print(
        f"Geometry: R={g.R_mm} Rp={g.Rp_mm} d={g.d_mm} H0={g.H0_mm} L={g.L_mm} d1={g.d1_mm} mm,"
        f" alpha={g.alpha_deg:.4f} deg"
    )
    print(
        f"{'pitch_deg':>10} {'theta_deg':>12} {'theta1_deg':>12} {'theta2_deg':>12} "
        f"{'dtheta/dpitch':>14}"
    )
    for p, t, s in zip(pitch_deg, theta, slope, strict=True):
        print(f"{p:10.3f} {t:12.6f} {t:12.6f} {-t:12.6f} {s:14.7f}")
    print("(theta1/theta2 at azimuth 0; add the azimuth to both for any other)")
    return 0
