"""`scopt check SCENE TRAJ.json`: the dense collision, limit and endpoint check of any trajectory."""

from __future__ import annotations

import argparse

import numpy as np

from .common import (EXIT_INVALID, EXIT_OK, add_scene_arguments, add_trajectory_arguments, check_resolution,
                     clearance_text, load_problem, mm, scene_and_trajectory)

HELP = "check a trajectory file against a scene (dense collision check)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    add_trajectory_arguments(parser, 'trajectory JSON: {"joint_names": [...], "positions": [[...], ...]} '
                                     "(as plan --out writes)", "largest joint step between checked states")


def run(args) -> int:
    from ..trajectory_io import load_trajectory
    from ..validate import endpoint_errors, validate

    path = scene_and_trajectory(args)
    check_resolution(args.resolution)
    problem = load_problem(args)
    positions = load_trajectory(path, problem.joint_names)
    report = validate(problem, positions, resolution=args.resolution)
    lines = [f"trajectory: {path}: {len(positions)} waypoints x {positions.shape[1]} joints",
             f"dense check: {report.states_checked} states, at most {args.resolution:g} rad apart"]
    if report.valid:
        lines.append(f"VALID: {clearance_text(report.min_distance, report.min_distance_pair)}")
    else:
        lines.append("INVALID")
        if report.first_collision is not None:
            c = report.first_collision
            k = int(np.floor(c["time"]))
            where = (f"at waypoint {k}" if abs(c["time"] - k) < 1e-9
                     else f"between waypoints {k} and {k + 1} (at {c['time']:.2f})")
            lines.append(f"  first collision: {c['pair']} {where}, penetration {mm(-c['distance'])}")
            lines.append(f"  {clearance_text(report.min_distance, report.min_distance_pair)}")
        else:
            lines.append(f"  collision-free; {clearance_text(report.min_distance, report.min_distance_pair)}")
        if not report.within_limits:
            v = report.limit_violations[0]
            j = problem.joint_names.index(v["joint"])
            lines.append(f"  joint limits: {v['joint']} = {v['value']:.4f} outside [{problem.robot.lower[j]:.4f}, "
                         f"{problem.robot.upper[j]:.4f}] at waypoint {v['time']:.2f}"
                         + (f" (and {len(report.limit_violations) - 1} more states)"
                            if len(report.limit_violations) > 1 else ""))
        for e in endpoint_errors(problem, positions):
            if e["joint"] is None:  # a pose goal
                lines.append(f"  endpoints: the {e['waypoint']} waypoint misses the goal pose by "
                             f"{e['error'] * 1000:.3g} mm, {e['orientation_error']:.4g} rad")
            else:
                lines.append(f"  endpoints: the {e['waypoint']} waypoint differs from the {e['endpoint']}"
                             f" by {e['error']:.4g} ({e['joint']})")
    print("\n".join(lines))
    return EXIT_OK if report.valid else EXIT_INVALID
