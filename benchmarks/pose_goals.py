"""Benchmark: every MotionBenchMaker problem as a pose goal, against the same problem's joint goal.

    python benchmarks/pose_goals.py [--data ../shared/data/mbm-dev] [--limit N] [--ids 0003,0007]
                                    [--solver clarabel] [--json out.json] [--set key=value ...]

Each problem is planned twice with the defaults, in the same process: as given (joint goal),
and with the goal replaced by the pose of `panda_hand` at the joint goal (forward
kinematics, orientation included: a `scopt.PoseGoal` with 1 mm and 0.01 rad tolerances).
A pose-goal plan is valid when the dense check passes (collision-free, inside the limits,
start exact) and the final pose is within 1 mm and 0.01 rad; it is also rechecked at half the
validation resolution. Prints one line per problem, then per scenario and overall: valid
counts, median planning times and their ratio (pose / joint), and how often the reached
configuration differs from the problem's joint goal (max joint difference > 0.05 rad:
another IK branch or another point of the redundant arm's self-motion).

Measured (mbm-dev, all 70, defaults, 2 shared cores, 2026-12-16, commit after 266df6f):
pose goals 70/70 valid (joint goals 70/70), median 5.14 s against 3.79 s (ratio 1.36),
final errors <= 0.502 mm and 0.0050 rad (the deadband's aim is half the tolerances), 64/70
reached configurations differ from the joint goal by more than 0.05 rad; none disputed by
the recheck at 0.005 rad.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import scopt  # noqa: E402
from mbm import find_problems  # noqa: E402
from scopt.goals import PoseGoal, pose_of  # noqa: E402
from scopt.options import parse_option_assignments  # noqa: E402
from scopt.scenes import load_scene  # noqa: E402

LINK = "panda_hand"
POSITION_TOLERANCE = 1e-3  # m
ORIENTATION_TOLERANCE = 1e-2  # rad
DIFFERENT = 0.05  # rad: a reached configuration this far from the joint goal (max norm) counts as different


def pose_problem(problem):
    """The problem with its joint goal replaced by the pose of LINK there (quaternion x, y, z, w)."""
    position, quaternion = pose_of(problem.robot, problem.goal, LINK)
    return problem.with_goal(PoseGoal(LINK, position, quaternion, POSITION_TOLERANCE, ORIENTATION_TOLERANCE))


def run_problem(scenario, scene, request, solver, options) -> dict:
    problem = load_scene(scene, request=request)
    joint = scopt.plan(problem, solver=solver, **options)
    posed = pose_problem(problem)
    pose = scopt.plan(posed, solver=solver, **options)
    m = pose.metrics
    pos_err, rot_err = m["goal_position_error_m"], m["goal_orientation_error_rad"]
    start_exact = bool(np.array_equal(pose.positions[0], problem.start))
    valid = bool(pose.success and start_exact and pos_err <= POSITION_TOLERANCE and rot_err <= ORIENTATION_TOLERANCE)
    recheck = scopt.validate(posed, pose.positions, resolution=0.005).valid if valid else None
    difference = float(np.abs(pose.positions[-1] - problem.goal).max())
    return {
        "scenario": scenario, "problem": scene.stem,
        "joint_success": joint.success, "joint_time_s": joint.metrics["planning_time_s"],
        "pose_success": valid, "pose_status": pose.status, "pose_time_s": m["planning_time_s"],
        "goal_position_error_m": pos_err, "goal_orientation_error_rad": rot_err,
        "start_exact": start_exact, "recheck_valid": recheck, "goal_difference_rad": difference,
        "different_configuration": difference > DIFFERENT, "ik_solutions": m.get("ik_solutions", 0),
        "ik_time_s": m.get("ik_time_s", 0.0), "attempts": m["attempts"], "initialization": m["initialization"],
        "min_distance_m": m["min_distance_m"], "message": pose.message,
    }


def summarize(rows: list) -> dict:
    tj = np.array([r["joint_time_s"] for r in rows])
    tp = np.array([r["pose_time_s"] for r in rows])
    ok = [r for r in rows if r["pose_success"]]
    return {
        "problems": len(rows),
        "joint_valid": sum(r["joint_success"] for r in rows),
        "pose_valid": len(ok),
        "disputed": sum(1 for r in ok if not r["recheck_valid"]),
        "joint_median_s": float(np.median(tj)),
        "pose_median_s": float(np.median(tp)),
        "ratio": float(np.median(tp) / max(np.median(tj), 1e-12)),
        "pose_max_s": float(tp.max()),
        "median_ik_s": float(np.median([r["ik_time_s"] for r in rows])),
        "different": sum(r["different_configuration"] for r in ok),
        "max_position_error_mm": 1000 * max((r["goal_position_error_m"] for r in ok), default=float("nan")),
        "max_orientation_error_rad": max((r["goal_orientation_error_rad"] for r in ok), default=float("nan")),
    }


def print_table(by_scenario: dict) -> None:
    head = (f"{'scenario':24s} {'joint ok':>9s} {'pose ok':>9s} {'joint med s':>11s} {'pose med s':>10s} "
            f"{'ratio':>6s} {'pose max s':>10s} {'IK ms':>6s} {'differs':>7s} {'max mm':>7s} {'max rad':>8s} {'disp':>4s}")
    print(head)
    print("-" * len(head))
    for name, s in by_scenario.items():
        n = s["problems"]
        print(f"{name:24s} {s['joint_valid']:>4d}/{n:<4d} {s['pose_valid']:>4d}/{n:<4d} {s['joint_median_s']:11.3f} "
              f"{s['pose_median_s']:10.3f} {s['ratio']:6.2f} {s['pose_max_s']:10.3f} {1000 * s['median_ik_s']:6.0f} "
              f"{s['different']:>3d}/{s['pose_valid']:<3d} {s['max_position_error_mm']:7.3f} "
              f"{s['max_orientation_error_rad']:8.4f} {s['disputed']:4d}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--solver", default=None)
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--ids", default=None, help="only these problem numbers, comma-separated (e.g. 0003,0007)")
    parser.add_argument("--json", type=Path, default=None, help="write per-problem rows and summaries here")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="planner options")
    parser.add_argument("--quiet", action="store_true", help="no line per problem")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    options = parse_option_assignments(args.set)
    ids = set(args.ids.split(",")) if args.ids else None
    problems = find_problems(args.data, args.limit, ids)
    warnings.simplefilter("ignore")
    rows = []
    t_all = time.perf_counter()
    for scenario, scene, request in problems:
        r = run_problem(scenario, scene, request, args.solver, options)
        rows.append(r)
        if not args.quiet:
            print(f"{scenario:24s} {scene.stem:10s} joint {'ok  ' if r['joint_success'] else 'FAIL'} "
                  f"{r['joint_time_s']:6.2f} s | pose {'ok  ' if r['pose_success'] else 'FAIL'} {r['pose_status']:14s} "
                  f"{r['pose_time_s']:6.2f} s  err {1000 * r['goal_position_error_m']:.3f} mm "
                  f"{r['goal_orientation_error_rad']:.4f} rad  dq {r['goal_difference_rad']:.2f}  IK {r['ik_solutions']} "
                  f"attempts {r['attempts']} [{r['initialization']}]", flush=True)
    by_scenario = {s: summarize([r for r in rows if r["scenario"] == s]) for s in sorted({r["scenario"] for r in rows})}
    by_scenario["overall"] = summarize(rows)
    print()
    print_table(by_scenario)
    print(f"\nsolver={args.solver or 'default'} options={options} wall time {time.perf_counter() - t_all:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "by_scenario": by_scenario}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
