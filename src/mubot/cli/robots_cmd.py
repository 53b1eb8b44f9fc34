"""``mubot robots``: the robot presets and their key dimensions; one robot's description, or its
body exported for MuJoCo (MJCF) or ROS/Gazebo (URDF)."""

from __future__ import annotations

import argparse
import math
import sys

from .. import outputs
from ..errors import ConfigError
from .common import emit, writable_file

EXPORTS = {"mjcf": ".xml", "urdf": ".urdf"}


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", nargs="?", metavar="NAME_OR_TOML", help="one robot (default: list the presets)")
    p.add_argument("--export", choices=tuple(EXPORTS), help="write the robot as MuJoCo MJCF or URDF (ROS, Gazebo)")
    p.add_argument("--out", metavar="FILE", help="with --export: the file to write (default: stdout)")
    p.add_argument("--overwrite", action="store_true", help="with --out: replace an existing file")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def describe(name: str) -> dict:
    from ..robot import load_robot

    r = load_robot(name)
    return {
        "name": r.name,
        "segments": r.n_segments,
        "joints": r.n_joints,
        "length_m": r.length,
        "mass_kg": r.mass(),
        "max_width_m": r.max_width(),
        "max_depth_m": r.max_depth(),
        "joint_range_deg": [math.degrees(r.joints[0].lower), math.degrees(r.joints[0].upper)],
        "voltage_limit_v": r.joints[0].actuator.voltage_limit,
        "description": r.description,
    }


def _export(args: argparse.Namespace) -> int:
    from ..robot import load_robot
    from ..robot.mjcf import to_mjcf
    from ..robot.urdf import to_urdf

    if args.robot is None:
        raise ConfigError("--export: name the robot to export (mubot robots NAME --export mjcf|urdf)")
    out = writable_file(args.out, "--out", tuple(dict.fromkeys((EXPORTS[args.export], ".xml")))) if args.out else None
    if out is not None:
        outputs.check_file(out, args.overwrite)
    robot = load_robot(args.robot)
    text = to_mjcf(robot, limits=True) if args.export == "mjcf" else to_urdf(robot)
    if out is None:
        if args.json:
            emit({"robot": robot.name, "format": args.export, "text": text}, True)
        else:
            sys.stdout.write(text)
        return 0
    outputs.write_file(out, text, args.overwrite)
    if args.json:
        emit({"robot": robot.name, "format": args.export, "out": str(out)}, True)
    else:
        print(f"mubot robots: wrote {robot.name} as {args.export.upper()} to {out}")
    return 0


def run(args: argparse.Namespace) -> int:
    from ..robot import list_presets

    if args.export:
        return _export(args)
    if args.out or args.overwrite:
        raise ConfigError(f"{'--out' if args.out else '--overwrite'}: only with --export mjcf|urdf")
    robots = [describe(n) for n in ([args.robot] if args.robot else list_presets())]
    if args.json:
        emit({"robots": robots} if args.robot is None else robots[0], True)
        return 0
    print(f"{'name':<13} {'seg':>3} {'length':>8} {'mass':>8} {'width':>7} {'depth':>7} {'range':>8}  description")
    for r in robots:
        print(
            f"{r['name']:<13} {r['segments']:>3} {r['length_m']:>6.3f} m {r['mass_kg'] * 1e3:>6.1f} g "
            f"{r['max_width_m'] * 1e3:>4.1f}mm {r['max_depth_m'] * 1e3:>4.1f}mm {r['joint_range_deg'][1]:>6.1f}°  "
            f"{r['description']}"
        )
    return 0
