"""Benchmark: every MotionBenchMaker problem of a folder, planned with the defaults.

    python benchmarks/mbm.py [--data ../shared/data/mbm-dev] [--solver osqp] [--optimizer scp]
                             [--limit N] [--json out.json] [--set key=value ...]

Prints one row per scenario and one overall: success (valid under the dense check),
median and 95th-percentile planning time, median QP solves, QP share of the time, and the
minimum clearance. One process, one problem at a time.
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
from scopt.scenes import load_scene  # noqa: E402


def find_problems(data: Path) -> list:
    """(scenario, scene path, request path) for every sceneNNNN/requestNNNN pair under `data`."""
    out = []
    for scene in sorted(data.glob("*/scene*.yaml")):
        request = scene.with_name(scene.name.replace("scene", "request"))
        if request.is_file():
            out.append((scene.parent.name, scene, request))
    return out


def parse_value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def summarize(rows: list) -> dict:
    t = np.array([r["planning_time_s"] for r in rows])
    qp = np.array([r["qp_solve_s"] for r in rows])
    ok = np.array([r["success"] for r in rows])
    clearance = [r["min_distance_m"] for r in rows if r["success"]]
    return {
        "problems": len(rows),
        "success": int(ok.sum()),
        "success_rate": float(ok.mean()) if len(rows) else 0.0,
        "median_time_s": float(np.median(t)) if len(t) else float("nan"),
        "p95_time_s": float(np.percentile(t, 95)) if len(t) else float("nan"),
        "median_qp_solves": float(np.median([r["qp_solves"] for r in rows])) if rows else float("nan"),
        "qp_share": float(qp.sum() / max(t.sum(), 1e-12)),
        "min_clearance_mm": 1000 * float(np.min(clearance)) if clearance else float("nan"),
        "median_clearance_mm": 1000 * float(np.median(clearance)) if clearance else float("nan"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--solver", default=None)
    parser.add_argument("--optimizer", default="scp")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--json", type=Path, default=None, help="write per-problem rows and summaries here")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="planner options")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    options = dict(kv.split("=", 1) for kv in args.set)
    options = {k: parse_value(v) for k, v in options.items()}
    problems = find_problems(args.data)
    if args.limit:
        seen: dict = {}
        problems = [p for p in problems if seen.setdefault(p[0], []).append(p) or len(seen[p[0]]) <= args.limit]
    warnings.simplefilter("ignore")
    rows = []
    t_all = time.perf_counter()
    for scenario, scene, request in problems:
        problem = load_scene(scene, request=request)
        result = scopt.plan(problem, solver=args.solver, optimizer=args.optimizer, **options)
        m = result.metrics
        row = {
            "scenario": scenario, "problem": scene.stem, "success": result.success, "status": result.status,
            "planning_time_s": m["planning_time_s"], "qp_solves": m.get("qp_solves", 0),
            "iterations": m.get("iterations", 0), "qp_solve_s": m.get("timings", {}).get("qp_solve_s", 0.0),
            "min_distance_m": m["min_distance_m"], "attempts": m["attempts"], "initialization": m["initialization"],
            "smoothness_cost": m["smoothness_cost"],
        }
        rows.append(row)
        print(f"{scenario:24s} {scene.stem:10s} {'ok  ' if result.success else 'FAIL'} {result.status:15s} "
              f"{row['planning_time_s']:7.3f} s  qp {row['qp_solves']:3d}  attempts {row['attempts']}  "
              f"clearance {1000 * row['min_distance_m']:6.1f} mm  [{row['initialization']}]", flush=True)
    by_scenario = {}
    for scenario in sorted({r["scenario"] for r in rows}):
        by_scenario[scenario] = summarize([r for r in rows if r["scenario"] == scenario])
    overall = summarize(rows)
    print()
    header = f"{'scenario':24s} {'success':>9s} {'median s':>9s} {'p95 s':>8s} {'QPs':>5s} {'QP share':>9s} {'min clr mm':>11s}"
    print(header)
    print("-" * len(header))
    for name, s in [*by_scenario.items(), ("overall", overall)]:
        print(f"{name:24s} {s['success']:>4d}/{s['problems']:<4d} {s['median_time_s']:9.3f} {s['p95_time_s']:8.3f} "
              f"{s['median_qp_solves']:5.0f} {100 * s['qp_share']:8.1f}% {s['min_clearance_mm']:11.1f}")
    print(f"\nsolver={args.solver or 'default'} optimizer={args.optimizer} options={options} "
          f"wall time {time.perf_counter() - t_all:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "by_scenario": by_scenario, "overall": overall}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
