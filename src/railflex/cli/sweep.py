"""``railflex sweep``: the tool error against one stiffness k_e or inertia J_e, others held.

Each parameter is scaled over a log-spaced range of factors (default 0.1x..10x, 41 points) at
one configuration (paper eq. 19, Fig. 3). ``--out DIR`` writes ``sweep.csv`` (errors in um)
and ``sweep.png`` (one row per parameter family, one column per error component).
"""

from __future__ import annotations

import argparse

import numpy as np

from railflex.cli.common import (
    add_compliance_arguments,
    add_json_argument,
    add_load_argument,
    add_q_argument,
    add_robot_arguments,
    elastic_from_args,
    emit_json,
    parse_load,
    parse_positions,
    parse_range,
    robot_from_args,
)
from railflex.cli.study_options import add_out_argument, out_dir, show_progress
from railflex.studies.parameters import log_scales, parse_parameters
from railflex.studies.sweep import sweep, write_sweep_csv


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "sweep",
        help="tool error against each stiffness k_e and inertia J_e (Fig. 3)",
        description=__doc__.splitlines()[0] if __doc__ else None,
    )
    add_robot_arguments(parser)
    add_compliance_arguments(parser)
    add_load_argument(parser)
    add_q_argument(parser)
    parser.add_argument(
        "--params",
        metavar="LIST",
        help="parameters to sweep: all (default), k, J, or names such as k_e1,J_e3 (k1, J3)",
    )
    parser.add_argument(
        "--range",
        metavar="MIN:MAX",
        default="0.1:10",
        help="scale factors of each parameter, 0 < MIN < MAX (default 0.1:10)",
    )
    parser.add_argument(
        "--points", type=int, default=41, help="number of log-spaced factors (default 41)"
    )
    add_out_argument(parser, None, "sweep.csv and sweep.png")
    add_json_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    robot = robot_from_args(args)
    positions = parse_positions(args.q, robot)
    elastic = elastic_from_args(args, robot)
    params = parse_parameters(args.params, elastic.spec)
    scales = log_scales(*parse_range(args.range, "--range"), args.points)
    load = parse_load(args.load, args.method)
    result = sweep(
        elastic, positions, args.method, params, scales, load_n=load, progress=show_progress()
    )
    files = []
    if args.out is not None:
        from railflex.studies.plots import plot_sweep

        folder = out_dir(args.out)
        files.append(str(write_sweep_csv(result, folder / "sweep.csv")))
        title = f"{robot.name}, method {args.method}, compliance {elastic.spec.name}"
        files.append(str(plot_sweep(result, folder / "sweep.png", title)))
    if args.json:
        emit_json(
            {
                "robot": robot.name,
                "compliance": elastic.spec.name,
                **result.to_dict(),
                "files": files,
            }
        )
        return 0
    print(
        f"{robot.name}: method {args.method}, compliance {elastic.spec.name}; q = "
        + np.array2string(positions, precision=4, separator=", ")
    )
    print(
        f"|e| at q (every scale 1): {np.linalg.norm(result.nominal_error_m) * 1e6:.4f} um; "
        f"scale factors {scales[0]:g} .. {scales[-1]:g} ({len(scales)} points)"
    )
    print(
        f"{'parameter':<12}{'nominal':>13}  {'unit':<8}{'|e| at MIN [um]':>17}"
        f"{'|e| at MAX [um]':>17}{'min..max |e| [um]':>24}"
    )
    for s in result.sweeps:
        norm = s.norm_m * 1e6
        print(
            f"{s.parameter.name:<12}{s.nominal:>13.5g}  {s.parameter.unit:<8}{norm[0]:>17.4f}"
            f"{norm[-1]:>17.4f}{f'{norm.min():.4f} .. {norm.max():.4f}':>24}"
        )
    for f in files:
        print(f"wrote {f}")
    return 0
