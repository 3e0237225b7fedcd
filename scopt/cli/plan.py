"""`scopt plan SCENE --out traj.json`: plan; exit 0 for a valid trajectory, 1 when planning failed."""

from __future__ import annotations

import argparse

from ..errors import UsageError
from .common import (EXIT_INVALID, EXIT_OK, add_scene_arguments, add_set_argument, add_timing_arguments, check_output,
                     check_trajectory_format, clearance_text, distinct_outputs, input_files, integer, load_problem,
                     nonnegative_float, one_line, positive_float, retime_arguments, set_options, timing_lines,
                     write_output, write_picture)

HELP = "plan a trajectory; exit 0 when it is valid, 1 when planning failed"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..optimizers import optimizer_names

    add_scene_arguments(parser)
    p = parser.add_argument_group("planner")
    names = optimizer_names()
    p.add_argument("--optimizer", choices=names, default=names[0],
                   help=f"{' or '.join(names)} (default {names[0]}, TrajOpt-style SCP)")
    p.add_argument("--solver", help="QP solver of scp: clarabel (default), osqp, proxqp, piqp, highs, scs")
    p.add_argument("--waypoints", type=integer, metavar="N", help="waypoints including start and goal")
    p.add_argument("--safety-margin", type=nonnegative_float, metavar="M", help="clearance to aim for, m")
    p.add_argument("--time-limit", type=positive_float, metavar="S", help="wall-time budget, s")
    p.add_argument("--seed", type=integer, help="seed of the restart sequence")
    add_set_argument(p)
    t = parser.add_argument_group("timing (with --retime)")
    t.add_argument("--retime", action="store_true",
                   help="time the plan within the velocity and acceleration limits; --out gets the timed trajectory")
    add_timing_arguments(t)
    o = parser.add_argument_group("output")
    o.add_argument("--out", metavar="TRAJ.json", help="write the Result JSON here (also when planning fails); with "
                                                      "--retime .json, .yaml (MoveIt RobotTrajectory) or .csv")
    o.add_argument("--plot", metavar="OUT.png", help="save the picture of `scopt show` here")
    o.add_argument("--force", action="store_true", help="overwrite existing --out / --plot files")
    talk = o.add_mutually_exclusive_group()
    talk.add_argument("--verbose", "-v", action="store_true", help="print the optimizer's iteration table")
    talk.add_argument("--quiet", "-q", action="store_true", help="print nothing; the exit status tells")


def plan_options(args) -> dict:
    """The planner options of the arguments: --set, then the named options (later wins)."""
    options = set_options(args)
    for key in ("solver", "waypoints", "safety_margin", "time_limit", "seed"):
        value = getattr(args, key)
        if value is not None:
            options[key] = value
    if args.verbose:
        options["verbose"] = True
    elif args.quiet:
        options["verbose"] = False
    return options


def plan_summary(result) -> str:
    """One line: status, validity, iterations, QP solves, time, clearance and pair, initialization."""
    m = result.metrics
    verdict = "valid" if result.success else "INVALID"
    iters = m.get("iterations")
    pair = m.get("min_distance_pair") or ""
    clearance = m.get("min_distance_m")
    return (f"{result.status}, {verdict}: {iters if iters is not None else 0} iterations, "
            f"{m.get('qp_solves', 0)} QP solves, {m.get('planning_time_s', 0.0):.2f} s; "
            f"{clearance_text(clearance, pair)}"
            + f"; initialization: {m.get('initialization')} ({m.get('attempts', 1)} tried)"
            + (f"; final pose off by {m['goal_position_error_m'] * 1000:.3f} mm, {m['goal_orientation_error_rad']:.4f} rad"
               if "goal_position_error_m" in m else ""))


def run(args) -> int:
    from ..planner import plan

    inputs = input_files(args)
    out = check_output(args.out, args.force, "--out", inputs)
    if args.retime:
        check_trajectory_format(args.out, "--out")
        timing = retime_arguments(args)
    elif args.out is not None and str(args.out).lower().endswith((".yaml", ".yml", ".csv")):
        raise UsageError(f"--out {args.out}: YAML and CSV hold timed trajectories; add --retime")
    png = check_output(args.plot, args.force, "--plot", inputs)
    distinct_outputs([out, png], "--out and --plot name the same file")
    if png is not None:
        from ..viz import require_matplotlib

        require_matplotlib()
    if args.waypoints is not None and args.waypoints < 3:
        raise UsageError(f"--waypoints {args.waypoints}: expected at least 3 (start, one free waypoint, goal)")
    problem = load_problem(args)
    options = plan_options(args)
    result = plan(problem, optimizer=args.optimizer, **options)
    timed = None
    if args.retime and result.success:
        timed = result.retime(**timing)
    if out is not None:
        if timed is not None:
            write_output(out, timed.text(_format(out)), args.force, "--out", inputs)
        elif not args.retime or _format(out) == "json":
            write_output(out, result.to_json() + "\n", args.force, "--out", inputs)
        else:
            out = None  # an untimed failure has no place in a controller's format
    if png is not None:
        from ..viz import plot_trajectory

        fig = plot_trajectory(problem, result.positions, report=result.validation,
                              safety_margin=result.metrics.get("safety_margin_m"),
                              title=f"{problem.name}: {args.optimizer}" + (f" / {result.metrics['solver']}"
                                                                           if result.metrics.get("solver") else ""))
        write_picture(fig, png, args.force, "--plot", inputs)
    if not args.quiet:
        print(f"{problem.name}: {plan_summary(result)}")
        for warning in result.metrics.get("warnings", []):
            print(f"  warning: {one_line(warning)}")
        if not result.success:
            print(f"  {one_line(result.message)}")
            if result.validation is not None and not result.validation.valid:
                print(f"  dense check: {result.validation.summary()}")
        if timed is not None:
            print("\n".join(timing_lines(timed)))
        elif args.retime:
            print("  not timed: planning failed" + (" (the untimed best attempt is written)" if out is not None
                                                    else f"; nothing written to {args.out}"))
        if out is not None:
            print(f"wrote {out}" + ("" if result.success and (timed is None or timed.success)
                                    else " (the best attempt; \"success\": false)"))
        if png is not None:
            print(f"wrote {png}")
    return EXIT_OK if result.success and (timed is None or timed.success) else EXIT_INVALID


def _format(path) -> str:
    from ..timing import format_of

    return format_of(path)
