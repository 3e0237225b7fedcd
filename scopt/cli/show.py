"""`scopt show SCENE TRAJ.json --out plan.png`: a picture of the trajectory in its scene."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import (EXIT_OK, add_scene_arguments, add_trajectory_arguments, check_output, check_resolution,
                     bounded_int, input_files, load_problem, scene_and_trajectory, view_angles, write_picture)

HELP = "draw a trajectory in its scene, with joint and clearance plots (PNG)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    add_trajectory_arguments(parser, "trajectory JSON (as plan --out writes)",
                             "dense check resolution for the clearance plot")
    parser.add_argument("--out", metavar="OUT.png", help="picture to write (default: TRAJ.png next to the trajectory)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing picture")
    parser.add_argument("--snapshots", type=bounded_int(1000), default=6, metavar="K",
                        help="waypoints the robot is drawn at (default 6)")
    parser.add_argument("--view", type=view_angles, metavar="ELEV,AZIM",
                        help="3D view angles in degrees (default 22,-58)")
    parser.add_argument("--title", help="figure title (default: the problem's name)")


def run(args) -> int:
    from ..trajectory_io import load_trajectory
    from ..viz import plot_trajectory, require_matplotlib

    require_matplotlib()
    path = Path(scene_and_trajectory(args))
    check_resolution(args.resolution)
    inputs = input_files(args)
    png = check_output(args.out if args.out is not None else path.with_suffix(".png"), args.force, "--out", inputs)
    problem = load_problem(args)
    positions = load_trajectory(path, problem.joint_names)
    fig = plot_trajectory(problem, positions, resolution=args.resolution, snapshots=args.snapshots,
                          view=args.view, title=args.title)
    write_picture(fig, png, args.force, "--out", inputs)
    print(f"wrote {png}")
    return EXIT_OK
