"""`scopt show SCENE TRAJ.json --out plan.png|plan.html`: a picture of the trajectory in its scene, or an
interactive 3D page (one offline HTML file)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import (EXIT_OK, add_scene_arguments, add_trajectory_arguments, check_output, check_resolution,
                     bounded_int, input_files, load_problem, scene_and_trajectory, view_angles, write_output,
                     write_picture)

HELP = "draw a trajectory in its scene: joint and clearance plots (PNG), or an interactive 3D page (.html)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    add_trajectory_arguments(parser, "trajectory (as plan --out or retime --out write: .json, .yaml, .csv)",
                             "dense check resolution for the clearance plot")
    parser.add_argument("--out", metavar="OUT.png",
                        help="picture to write (default: TRAJ.png next to the trajectory); a .html name writes the "
                             "interactive 3D view (pip install 'scopt[view]')")
    parser.add_argument("--force", action="store_true", help="overwrite an existing picture")
    parser.add_argument("--snapshots", type=bounded_int(1000), default=6, metavar="K",
                        help="waypoints the robot is drawn at (default 6)")
    parser.add_argument("--view", type=view_angles, metavar="ELEV,AZIM",
                        help="3D view angles in degrees (default 22,-58)")
    parser.add_argument("--title", help="figure title (default: the problem's name)")
    parser.add_argument("--frames", type=bounded_int(100000), default=240, metavar="F",
                        help="HTML: animation frames, evenly in time (default 240)")


def run(args) -> int:
    from ..trajectory_io import load_timed_trajectory

    path = Path(scene_and_trajectory(args))
    check_resolution(args.resolution)
    inputs = input_files(args)
    html = args.out is not None and Path(args.out).suffix.lower() in (".html", ".htm")
    if html:
        from ..view3d import _plotly_js

        _plotly_js()  # fail early when plotly is missing
    else:
        from ..viz import require_matplotlib

        require_matplotlib()
    out = check_output(args.out if args.out is not None else path.with_suffix(".png"), args.force, "--out", inputs)
    problem = load_problem(args)
    data = load_timed_trajectory(path, problem.joint_names)
    if html:
        from ..view3d import trajectory_html

        text = trajectory_html(problem, data.positions, data.times, title=args.title, resolution=args.resolution,
                               max_frames=args.frames)
        write_output(out, text, args.force, "--out", inputs)
    else:
        from ..viz import plot_trajectory

        fig = plot_trajectory(problem, data.positions, resolution=args.resolution, snapshots=args.snapshots,
                              view=args.view, title=args.title, times=data.times, velocities=data.velocities,
                              accelerations=data.accelerations)
        write_picture(fig, out, args.force, "--out", inputs)
    print(f"wrote {out}")
    return EXIT_OK
