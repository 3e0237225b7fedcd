"""Benchmark: every MotionBenchMaker problem of a folder, planned with the defaults, with the time breakdown.

    python benchmarks/mbm.py [--data ../shared/data/mbm-dev] [--solver clarabel] [--optimizer scp]
                             [--limit N] [--ids 0003,0007] [--json out.json] [--set key=value ...]
                             [--repeat N]

Prints one line per problem, then one row per scenario and one overall: success (valid
under the dense check), median / p95 / max planning time, the median time in collision
(all of it, and its discrete and swept parts where the collision term reports them),
validation, QP build, QP solve and the rest, median QP solves (over all attempts) and exact
FCL calls, the minimum clearance, and "rechecked": successes that a second dense check at
half the resolution (0.005 rad) disputes (must be 0). One process, one problem at a time.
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

import scopt  # noqa: E402
from scopt.options import parse_option_assignments  # noqa: E402
from scopt.scenes import load_scene  # noqa: E402

#: timing columns of the breakdown (metrics["timings"] keys), ms in the table
PARTS = ("collision_s", "discrete_s", "swept_s", "validation_s", "qp_build_s", "qp_solve_s", "other_s")


def find_problems(data: Path, limit=None, ids=None) -> list:
    """(scenario, scene path, request path) for every sceneNNNN/requestNNNN pair under `data`."""
    out = []
    for scene in sorted(data.glob("*/scene*.yaml")):
        request = scene.with_name(scene.name.replace("scene", "request"))
        if request.is_file() and (ids is None or scene.stem.replace("scene", "") in ids):
            out.append((scene.parent.name, scene, request))
    if limit:
        seen: dict = {}
        out = [p for p in out if seen.setdefault(p[0], []).append(p) or len(seen[p[0]]) <= limit]
    return out


def run_problem(scenario, scene, request, solver, optimizer, options, repeat: int = 1) -> dict:
    """One problem's row. With `repeat` > 1 the problem is planned that many times, each from
    a world that remembers nothing (`CollisionWorld.forget`), and the least planning time is
    kept: a plan is deterministic, so the least is the run least disturbed by other jobs (the
    trajectories must agree, or the script stops)."""
    problem = load_scene(scene, request=request)
    result = None
    for _ in range(max(1, repeat)):
        problem.world.forget()
        run = scopt.plan(problem, solver=solver, optimizer=optimizer, **options)
        if result is not None:
            if not np.array_equal(run.positions, result.positions):
                raise SystemExit(f"{scene}: two plans of the same problem differ")
            run.metrics["planning_time_s"] = min(run.metrics["planning_time_s"], result.metrics["planning_time_s"])
        result = run
    m = result.metrics
    recheck = scopt.validate(problem, result.positions, resolution=0.005).valid if result.success else None
    row = {
        "scenario": scenario, "problem": scene.stem, "success": result.success, "status": result.status,
        "planning_time_s": m["planning_time_s"], "qp_solves": m.get("qp_solves_all_attempts", 0),
        "iterations": m.get("iterations", 0), "exact_calls": m.get("exact_distance_calls", 0),
        "min_distance_m": m["min_distance_m"], "attempts": m["attempts"], "initialization": m["initialization"],
        "smoothness_cost": m["smoothness_cost"], "recheck_valid": recheck,
    }
    timings = m.get("timings", {})
    for part in PARTS:
        row[part] = timings.get(part, np.nan)
    return row


def summarize(rows: list) -> dict:
    t = np.array([r["planning_time_s"] for r in rows])
    ok = np.array([r["success"] for r in rows])
    clearance = [r["min_distance_m"] for r in rows if r["success"]]
    out = {
        "problems": len(rows),
        "success": int(ok.sum()),
        "disputed": sum(1 for r in rows if r["success"] and not r["recheck_valid"]),
        "median_time_s": float(np.median(t)),
        "p95_time_s": float(np.percentile(t, 95)),
        "max_time_s": float(np.max(t)),
        "median_qp_solves": float(np.median([r["qp_solves"] for r in rows])),
        "median_exact_calls": float(np.median([r["exact_calls"] for r in rows])),
        "qp_share": float(np.nansum([r["qp_solve_s"] for r in rows]) / max(t.sum(), 1e-12)),
        "min_clearance_mm": 1000 * float(np.min(clearance)) if clearance else float("nan"),
        "median_smoothness": float(np.median([r["smoothness_cost"] for r in rows])),
    }
    for part in PARTS:
        values = np.array([r[part] for r in rows], dtype=float)
        out[f"median_{part}"] = float(np.median(values)) if np.all(np.isfinite(values)) else float("nan")
    return out


def print_tables(by_scenario: dict) -> None:
    head = (f"{'scenario':24s} {'success':>8s} {'median s':>9s} {'p95 s':>7s} {'max s':>7s} {'QPs':>4s} "
            f"{'calls':>6s} {'clr mm':>6s} {'disp':>4s}")
    print(head)
    print("-" * len(head))
    for name, s in by_scenario.items():
        print(f"{name:24s} {s['success']:>3d}/{s['problems']:<4d} {s['median_time_s']:9.3f} {s['p95_time_s']:7.3f} "
              f"{s['max_time_s']:7.3f} {s['median_qp_solves']:4.0f} {s['median_exact_calls']:6.0f} "
              f"{s['min_clearance_mm']:6.1f} {s['disputed']:4d}")
    print()
    labels = {"collision_s": "collision", "discrete_s": "discrete", "swept_s": "swept", "validation_s": "validate",
              "qp_build_s": "QP build", "qp_solve_s": "QP solve", "other_s": "other"}
    head = f"{'median ms':24s} " + " ".join(f"{labels[p]:>9s}" for p in PARTS)
    print(head)
    print("-" * len(head))
    for name, s in by_scenario.items():
        print(f"{name:24s} " + " ".join(f"{1000 * s[f'median_{p}']:9.1f}" for p in PARTS))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--solver", default=None)
    parser.add_argument("--optimizer", default="scp")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--ids", default=None, help="only these problem numbers, comma-separated (e.g. 0003,0007)")
    parser.add_argument("--json", type=Path, default=None, help="write per-problem rows and summaries here")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="planner options")
    parser.add_argument("--quiet", action="store_true", help="no line per problem")
    parser.add_argument("--repeat", type=int, default=1,
                        help="plan each problem N times and keep the least time (less noise; same plans)")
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
        row = run_problem(scenario, scene, request, args.solver, args.optimizer, options, args.repeat)
        rows.append(row)
        if not args.quiet:
            print(f"{scenario:24s} {scene.stem:10s} {'ok  ' if row['success'] else 'FAIL'} {row['status']:15s} "
                  f"{row['planning_time_s']:7.3f} s  qp {row['qp_solves']:3d}  calls {row['exact_calls']:6d}  "
                  f"attempts {row['attempts']}  clearance {1000 * row['min_distance_m']:6.1f} mm  "
                  f"[{row['initialization']}]", flush=True)
    by_scenario = {s: summarize([r for r in rows if r["scenario"] == s]) for s in sorted({r["scenario"] for r in rows})}
    by_scenario["overall"] = summarize(rows)
    print()
    print_tables(by_scenario)
    print(f"\nsolver={args.solver or 'default'} optimizer={args.optimizer} options={options} "
          f"wall time {time.perf_counter() - t_all:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "by_scenario": by_scenario}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
