"""`scopt retime SCENE TRAJ.json --out timed.{json,yaml,csv}`: time an existing plan for a controller."""

from __future__ import annotations

import argparse

from .common import (EXIT_INVALID, EXIT_OK, add_scene_arguments, add_timing_arguments, check_output,
                     check_trajectory_format, input_files, load_problem, retime_arguments, scene_and_trajectory,
                     timing_lines)

HELP = "time a trajectory within the velocity and acceleration limits (JSON, MoveIt YAML or CSV)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    parser.add_argument("trajectory", nargs="?", metavar="TRAJ.json", help="the plan (as plan --out writes)")
    t = parser.add_argument_group("timing")
    add_timing_arguments(t)
    o = parser.add_argument_group("output")
    o.add_argument("--out", metavar="TIMED", required=True,
                   help="write the timed trajectory here: .json (scopt), .yaml (moveit_msgs/RobotTrajectory) or .csv")
    o.add_argument("--force", action="store_true", help="overwrite an existing --out file")


def run(args) -> int:
    from ..errors import OutputError
    from ..timing import retime
    from ..trajectory_io import load_trajectory
    from .common import _usage

    path = scene_and_trajectory(args)
    inputs = input_files(args)
    out = check_output(args.out, args.force, "--out", inputs)
    check_trajectory_format(args.out, "--out")
    kwargs = retime_arguments(args)
    problem = load_problem(args)
    positions = load_trajectory(path, problem.joint_names)
    timed = retime(problem, positions, **kwargs)
    try:
        timed.write(out, overwrite=args.force, inputs=inputs)
    except OutputError as exc:
        raise _usage(exc, "--out") from None
    print("\n".join([f"{problem.name}: " + timing_lines(timed)[0]] + timing_lines(timed)[1:]))
    print(f"wrote {out}" + ("" if timed.success else " (\"success\": false)"))
    return EXIT_OK if timed.success else EXIT_INVALID
