"""``railflex view``: the robot and its deflected ghost in the browser (meshcat).

The nominal robot is drawn solid, the deflected one semi-transparent with its deflection
multiplied by ``--scale``, and an arrow goes from the nominal tool point to the deflected one.
``--map`` adds an error map (a parquet file of tool positions and error norms) as coloured points.
The scene is served on localhost until Ctrl-C (or ``--duration``), or written to ``--html``.
"""

from __future__ import annotations

import argparse
import math
import time
import webbrowser
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from railflex.cli.common import add_robot_arguments, parse_positions, robot_from_args
from railflex.exceptions import OutputError, ParameterError
from railflex.robot import Robot

if TYPE_CHECKING:
    from railflex.viewer import Pose

#: Columns ``--map`` reads: tool position in the world [m] and error norm [m].
MAP_COLUMNS = ("tool_x_m", "tool_y_m", "tool_z_m", "error_norm_m")
DEFAULT_SCALE = 100.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "view",
        help="3D view in the browser: the robot, its deflected ghost and the tool error",
        description="Show the nominal robot (solid) and the deflected robot (semi-transparent, "
        "deflection multiplied by --scale) with an arrow from the nominal tool point "
        "to the deflected one, served on localhost or written to --html.",
    )
    add_robot_arguments(parser)
    parser.add_argument(
        "--q",
        metavar="Q1,...,Qn",
        help="joint positions [rad, m for prismatic], model order; default home",
    )
    parser.add_argument(
        "--scale",
        metavar="S",
        default=str(DEFAULT_SCALE),
        help=f"multiply the deflection by S > 0 to see it (default {DEFAULT_SCALE:g})",
    )
    parser.add_argument(
        "--html",
        metavar="FILE",
        help="write a standalone HTML page of the scene and exit (no server)",
    )
    parser.add_argument(
        "--map",
        metavar="FILE.parquet",
        help="error map to show as points coloured by error: columns "
        + ", ".join(MAP_COLUMNS)
        + " [m]",
    )
    parser.add_argument(
        "--no-browser", action="store_true", help="do not open a browser, only print the address"
    )
    parser.add_argument(
        "--duration",
        metavar="SECONDS",
        help="stop the server after SECONDS (default: run until Ctrl-C)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from railflex import viewer

    scale = parse_positive(args.scale, "--scale")
    duration = None if args.duration is None else parse_positive(args.duration, "--duration")
    html_path = None if args.html is None else viewer.check_writable(args.html)
    error_map = None if args.map is None else read_error_map(args.map)

    robot = robot_from_args(args)
    positions = parse_positions(args.q, robot)
    nominal = viewer.Pose.from_robot(robot, robot.q_from_positions(positions))
    rest, q_deflected, ghost_tool = _ghost_configuration(robot, positions, args)
    ghost = viewer.Pose(
        rest.model, rest.visual_model, viewer.exaggerate(rest.model, rest.q, q_deflected, scale)
    )

    view = viewer.SceneView(
        nominal, ghost, robot.tool_frame, ghost_tool, scale=scale, open_server=html_path is None
    )
    try:
        error_um = float(np.linalg.norm(view.tool_error_m)) * 1e6
        print(
            f"{robot.name}: tool error {error_um:.4g} µm at {robot.tool_frame!r}, drawn x {scale:g}"
        )
        print("note: the deflection is a placeholder until the compliance layer is wired in")
        if error_map is not None:
            points, values = error_map
            print(view.show_point_cloud(points, values).text)
        if html_path is not None:
            view.write_html(html_path)
            print(f"wrote {html_path}")
            return 0
        if view.port_note:
            print(f"note: {view.port_note}")
        print(f"view at {view.url}")
        if not args.no_browser and not webbrowser.open(view.url, new=2):
            print("(no browser could be opened; open the address above)")
        _serve(duration)
    except KeyboardInterrupt:
        print("stopped")
    finally:
        view.close()
    return 0


def _serve(duration_s: float | None) -> None:
    """Keep the server up for ``duration_s`` seconds, or until Ctrl-C / SIGTERM."""
    if duration_s is None:
        print("Ctrl-C to stop")
    deadline = math.inf if duration_s is None else time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        time.sleep(min(left, 0.5))


def parse_positive(text: str, what: str) -> float:
    """A finite number > 0, or :class:`ParameterError` naming the option."""
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{what} {text!r} is not a number; give a number > 0") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{what} must be a finite number > 0, got {text}")
    return value


def read_error_map(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions (N, 3) [m] and error norms (N,) [m] of a parquet error map.

    Rows with a missing or non-finite value are left out.

    Raises:
        OutputError: the file cannot be read, lacks a column of :data:`MAP_COLUMNS`, or has no
            finite row.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    source = Path(path)
    if not source.is_file():
        raise OutputError(f"error map {source} does not exist (or is not a file)")
    try:
        names = pq.read_schema(source).names
    except (OSError, pa.ArrowException) as exc:
        raise OutputError(f"cannot read the error map {source} as parquet: {exc}") from exc
    missing = [c for c in MAP_COLUMNS if c not in names]
    if missing:
        raise OutputError(
            f"error map {source} lacks the column(s) {', '.join(missing)}; expected columns "
            f"{', '.join(MAP_COLUMNS)} [m]; it has: {', '.join(names) or 'none'}"
        )
    try:
        table = pq.read_table(source, columns=list(MAP_COLUMNS))
        columns = [
            table.column(c).to_numpy(zero_copy_only=False).astype(float) for c in MAP_COLUMNS
        ]
    except (OSError, pa.ArrowException, TypeError, ValueError) as exc:
        raise OutputError(
            f"cannot read the columns {', '.join(MAP_COLUMNS)} of {source} as numbers: {exc}"
        ) from exc
    data = np.column_stack(columns) if columns[0].size else np.empty((0, 4))
    finite = np.isfinite(data).all(axis=1)
    if not finite.any():
        raise OutputError(f"error map {source} has no row with finite {', '.join(MAP_COLUMNS)}")
    if not finite.all():
        print(
            f"note: {int((~finite).sum())} rows of {source} with missing or non-finite values "
            "left out"
        )
    data = data[finite]
    return data[:, :3], data[:, 3]


def _ghost_configuration(
    robot: Robot, positions: np.ndarray, args: argparse.Namespace
) -> tuple[Pose, np.ndarray, str]:
    """The deflected robot, before exaggeration.

    Returns:
        The ghost's model and visual geometry at rest (its ``q`` is the nominal configuration
        embedded in the ghost model), its deflected configuration (ghost nq,) and its tool frame.
        ``run`` draws ``exaggerate(model, rest.q, q_deflected, scale)``.
    """
    # TODO(compliance): replaced by the compliance layer. Placeholder: the same robot with a
    # small offset (0.2 mrad) on each revolute joint, no real deflection.
    from railflex.viewer import Pose

    rest = Pose.from_robot(robot, robot.q_from_positions(positions))
    offset = np.array(
        [
            0.0 if robot.joint_kind(j) == "prismatic" else 2e-4
            for j in range(1, robot.model.njoints)
            for _ in range(robot.model.nvs[j])
        ]
    )
    return rest, robot.q_from_positions(positions + offset), robot.tool_frame
