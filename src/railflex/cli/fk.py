"""``railflex fk``: tool position [m] and rotation matrix at a configuration."""

from __future__ import annotations

import argparse

import numpy as np

from railflex.cli.common import (
    add_json_argument,
    add_q_argument,
    add_robot_arguments,
    emit_json,
    parse_positions,
    robot_from_args,
)
from railflex.kinematics import tool_pose


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("fk", help="tool pose at a joint configuration")
    add_robot_arguments(parser)
    add_q_argument(parser)
    add_json_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    robot = robot_from_args(args)
    positions = parse_positions(args.q, robot)
    pose = tool_pose(robot, robot.q_from_positions(positions))
    if args.json:
        emit_json(
            {
                "robot": robot.name,
                "tool_frame": robot.tool_frame,
                "joint_names": robot.joint_names,
                "q": positions,
                "position_m": pose.translation,
                "rotation": pose.rotation,
            }
        )
        return 0
    print(f"tool frame {robot.tool_frame!r} of {robot.name}")
    print("position [m]: " + np.array2string(pose.translation, precision=6, suppress_small=True))
    print("rotation:")
    print(np.array2string(pose.rotation, precision=6, suppress_small=True))
    return 0
