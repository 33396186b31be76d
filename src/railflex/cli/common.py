"""Options and parsing shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from railflex.exceptions import ConfigurationError, RailflexError
from railflex.robot import RAIL_AXES, Robot, load_robot


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """ROBOT, --rail, --travel, --tool."""
    parser.add_argument(
        "robot", nargs="?", default="rail_arm", metavar="ROBOT",
        help="URDF path or robot name (rail_arm, rail_arm_paper, ur5, ur10, panda, ...); "
             "default: the bundled rail_arm",
    )
    parser.add_argument("--rail", metavar="AXIS",
                        help="mount the arm on a prismatic rail along x, y or z")
    parser.add_argument("--travel", metavar="MIN:MAX", default="0:1",
                        help="rail travel in metres (default 0:1)")
    parser.add_argument("--tool", metavar="FRAME", help="tool frame (default: last frame)")


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def parse_range(text: str, what: str) -> tuple[float, float]:
    """``MIN:MAX`` into two finite floats with MIN < MAX."""
    parts = text.split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise RailflexError(f"{what} {text!r} is not MIN:MAX (two numbers), e.g. 0:1") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
        raise RailflexError(f"{what} {text!r} must be finite with MIN < MAX")
    return lo, hi


def robot_from_args(args: argparse.Namespace) -> Robot:
    if args.rail is not None and args.rail not in RAIL_AXES:
        raise RailflexError(f"--rail {args.rail!r} is not a rail axis; choose x, y or z")
    travel = parse_range(args.travel, "--travel")
    return load_robot(args.robot, rail=args.rail, travel_m=travel, tool=args.tool)


def parse_floats(text: str, what: str) -> np.ndarray:
    """A comma-separated list of finite numbers."""
    items = [t.strip() for t in text.split(",")]
    values = []
    for i, item in enumerate(items):
        try:
            value = float(item)
        except ValueError:
            raise RailflexError(f"{what}: item {i + 1} ({item!r}) is not a number") from None
        if not math.isfinite(value):
            raise RailflexError(f"{what}: item {i + 1} ({item!r}) is not finite")
        values.append(value)
    return np.array(values)


def parse_positions(text: str | None, robot: Robot) -> np.ndarray:
    """``--q`` into joint positions (nv,) [rad or m]; None gives the home configuration."""
    if text is None:
        return robot.home_positions()
    values = parse_floats(text, "--q")
    if values.size != robot.nv:
        raise ConfigurationError(
            f"--q has {values.size} values but {robot.name} has {robot.nv} joints "
            f"({', '.join(robot.joint_names)})"
        )
    robot.check_within_limits(values)
    return values


def emit_json(payload: dict[str, Any]) -> None:
    json.dump(payload, sys.stdout, allow_nan=False, default=_to_builtin)
    sys.stdout.write("\n")


def _to_builtin(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")
