"""`scopt check SCENE TRAJ.json`: the dense collision, limit and endpoint check of any trajectory."""

from __future__ import annotations

import argparse

import numpy as np

from .common import (EXIT_INVALID, EXIT_OK, add_scene_arguments, add_trajectory_arguments, check_resolution,
                     clearance_text, load_problem, mm, scaling, scene_and_trajectory)

HELP = "check a trajectory file against a scene (dense collision check)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    add_trajectory_arguments(parser, 'trajectory JSON: {"joint_names": [...], "positions": [[...], ...]} '
                                     "(as plan --out writes); a timed one (.json with time_from_start, MoveIt "
                                     ".yaml, .csv) is checked as it will be executed",
                             "largest joint step between checked states")
    parser.add_argument("--velocity-scaling", type=scaling, default=1.0, metavar="S",
                        help="timed trajectories: check against this fraction of the velocity limits (default 1)")
    parser.add_argument("--acceleration-scaling", type=scaling, default=1.0, metavar="S",
                        help="timed trajectories: check against this fraction of the acceleration limits (default 1)")


def run(args) -> int:
    from ..trajectory_io import load_timed_trajectory
    from ..validate import endpoint_errors, validate

    path = scene_and_trajectory(args)
    check_resolution(args.resolution)
    problem = load_problem(args)
    data = load_timed_trajectory(path, problem.joint_names)
    positions = data.positions
    timing = None
    if data.times is not None:
        from ..timing import check_timed, dynamic_limits

        limits = dynamic_limits(problem).scaled(args.velocity_scaling, args.acceleration_scaling)
        timing = check_timed(problem, data.times, positions, data.velocities, data.accelerations, limits,
                             resolution=args.resolution)
        report = timing.dense
        how = {(True, True): "quintic", (True, False): "cubic Hermite", (False, False): "cubic spline"}[
            (data.velocities is not None, data.accelerations is not None)]
        lines = [f"trajectory: {path}: {len(positions)} samples x {positions.shape[1]} joints, "
                 f"duration {data.times[-1]:.3f} s",
                 f"executed: the samples' {how} interpolation at {timing.rate:g} Hz; velocities and accelerations "
                 f"by finite differences, within {timing.tolerance * 100:g} % of the limits ({limits.source})",
                 f"dense check: {report.states_checked} executed states, at most {args.resolution:g} rad apart"]
        peaks = ", ".join(f"{n} {v * lim:.2f} ({v * 100:.0f} %)" for n, v, lim in
                          zip(problem.joint_names, timing.velocity_ratio, limits.velocity))
        lines.append(f"peak velocity, rad/s (of the limit): {peaks}")
        lines.append("peak acceleration, % of the limit: "
                     + ", ".join(f"{n} {v * 100:.0f}" for n, v in zip(problem.joint_names, timing.acceleration_ratio)))
    else:
        report = validate(problem, positions, resolution=args.resolution)
        lines = [f"trajectory: {path}: {len(positions)} waypoints x {positions.shape[1]} joints",
                 f"dense check: {report.states_checked} states, at most {args.resolution:g} rad apart"]
    valid = report.valid and (timing is None or timing.valid)
    if valid:
        lines.append(f"VALID: {clearance_text(report.min_distance, report.min_distance_pair)}")
    else:
        lines.append("INVALID")
        if timing is not None and timing.first_violation is not None:
            lines.append(f"  dynamics: {timing.summary()[len('invalid: '):]}")
        if report.first_collision is not None:
            c = report.first_collision
            k = int(np.floor(c["time"]))
            where = (f"at t = {timing.seconds(c['time']):.3f} s" if timing is not None
                     else f"at waypoint {k}" if abs(c["time"] - k) < 1e-9
                     else f"between waypoints {k} and {k + 1} (at {c['time']:.2f})")
            lines.append(f"  first collision: {c['pair']} {where}, penetration {mm(-c['distance'])}")
            lines.append(f"  {clearance_text(report.min_distance, report.min_distance_pair)}")
        else:
            lines.append(f"  collision-free; {clearance_text(report.min_distance, report.min_distance_pair)}")
        if not report.within_limits:
            v = report.limit_violations[0]
            j = problem.joint_names.index(v["joint"])
            lines.append(f"  joint limits: {v['joint']} = {v['value']:.4f} outside [{problem.robot.lower[j]:.4f}, "
                         f"{problem.robot.upper[j]:.4f}] "
                         + (f"at t = {timing.seconds(v['time']):.3f} s" if timing is not None
                            else f"at waypoint {v['time']:.2f}")
                         + (f" (and {len(report.limit_violations) - 1} more states)"
                            if len(report.limit_violations) > 1 else ""))
        for e in endpoint_errors(problem, positions):
            if e["joint"] is None:  # a pose goal
                lines.append(f"  endpoints: the {e['waypoint']} waypoint misses the goal pose by "
                             f"{e['error'] * 1000:.3g} mm, {e['orientation_error']:.4g} rad")
            else:
                lines.append(f"  endpoints: the {e['waypoint']} waypoint differs from the {e['endpoint']}"
                             f" by {e['error']:.4g} ({e['joint']})")
    if report.static_contacts:
        lines.append("static pairs (no planning joint moves them; not checked): "
                     + ", ".join(f"{name} {mm(d)}" for name, d in report.static_contacts))
    print("\n".join(lines))
    return EXIT_OK if valid else EXIT_INVALID
