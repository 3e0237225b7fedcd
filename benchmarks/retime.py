"""Benchmark: retiming of the shipped Panda scenes and of MotionBenchMaker problems.

    python benchmarks/retime.py [--data ../shared/data/mbm-dev] [--limit 3] [--json out.json]
                                [--velocity-scaling 1] [--acceleration-scaling 1] [--jerk]

Plans every problem with the defaults, retimes every valid plan (`Result.retime`, path
"auto": toppra over the spline, the stops if its check fails) and reports per problem: the
duration (s), the path used and whether it needed the remedy, how far below the limits the
timing had to aim so that the executed trajectory stays within them, and an independent
check of what is executed - the samples interpolated by scipy's quintic BPoly, evaluated
at 1 kHz and differentiated by second differences - against the velocity and acceleration
limits (the worst ratio over all joints; must be <= 1.01), plus whether `success` agrees
with the dense check of the executed states. One process, one problem at a time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import scopt  # noqa: E402
from scopt import timing  # noqa: E402
from scopt.scenes import load_scene  # noqa: E402

from mbm import find_problems  # noqa: E402


def independent_ratios(timed, limits, rate=1000.0) -> tuple:
    """Worst |qd| / limit and |qdd| / limit over joints of the executed trajectory, by scipy's
    quintic interpolation of the samples and plain finite differences at `rate`."""
    from scipy.interpolate import BPoly

    t = timed.times
    grid = np.arange(0.0, t[-1], 1.0 / rate)
    q = np.column_stack([BPoly.from_derivatives(t, np.column_stack([timed.positions[:, j], timed.velocities[:, j],
                                                                     timed.accelerations[:, j]]))(grid)
                         for j in range(timed.positions.shape[1])])
    h = 1.0 / rate
    v = np.abs(np.diff(q, axis=0) / h).max(axis=0) / limits.velocity
    a = np.abs(np.diff(q, 2, axis=0) / h ** 2).max(axis=0) / limits.acceleration
    return float(v.max()), float(a.max())


def run(name, group, problem, kwargs) -> dict:
    result = scopt.plan(problem)
    row = {"group": group, "problem": name, "planned": result.success}
    if not result.success:
        return row
    t0 = time.perf_counter()
    timed = result.retime(**kwargs)
    elapsed = time.perf_counter() - t0
    limits = timing.dynamic_limits(problem, kwargs.get("jerk_limits")).scaled(
        kwargs.get("velocity_scaling", 1.0), kwargs.get("acceleration_scaling", 1.0))
    v, a = independent_ratios(timed, limits)
    dense_ok = timed.report.dense.valid
    row.update({
        "success": timed.success, "duration_s": timed.duration, "path": timed.metrics["path"],
        "remedy": timed.metrics.get("remedy"), "aim": timed.metrics["aimed_at_fraction_of_limits"],
        "deviation_rad": timed.metrics["path_deviation_rad"], "velocity_ratio": v, "acceleration_ratio": a,
        "within_1pct": v <= 1.01 and a <= 1.01, "dense_valid": dense_ok,
        "agrees": timed.success == (dense_ok and v <= 1.01 and a <= 1.01), "retime_s": elapsed,
        "min_distance_mm": timed.report.dense.min_distance * 1000,
    })
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    ap.add_argument("--limit", type=int, default=3, help="problems per MotionBenchMaker scenario (0: all)")
    ap.add_argument("--velocity-scaling", type=float, default=1.0)
    ap.add_argument("--acceleration-scaling", type=float, default=1.0)
    ap.add_argument("--jerk", action="store_true", help="the robot's jerk limits too")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    kwargs = {"velocity_scaling": args.velocity_scaling, "acceleration_scaling": args.acceleration_scaling,
              "jerk_limits": "robot" if args.jerk else None}
    jobs = [(p.stem, "shipped", lambda p=p: load_scene(p)) for p in sorted((REPO / "scenes").glob("panda_*.yaml"))]
    if args.data.is_dir():
        for scenario, scene, request in find_problems(args.data, limit=args.limit or None):
            jobs.append((scene.stem, scenario, lambda s=scene, r=request: load_scene(s, request=r)))
    else:
        print(f"(no MotionBenchMaker data at {args.data}: shipped scenes only)")
    rows = []
    print(f"{'group':24s} {'problem':22s} {'ok':>3s} {'dur s':>7s} {'path':>6s} {'remedy':>6s} {'aim':>5s} "
          f"{'v/lim':>6s} {'a/lim':>6s} {'dev mrad':>8s} {'clr mm':>6s} {'agree':>5s} {'t s':>5s}")
    for name, group, load in jobs:
        row = run(name, group, load(), kwargs)
        rows.append(row)
        if not row["planned"]:
            print(f"{group:24s} {name:22s}  planning failed: not timed")
            continue
        print(f"{group:24s} {name:22s} {'yes' if row['success'] else 'NO':>3s} {row['duration_s']:7.3f} "
              f"{row['path']:>6s} {'yes' if row['remedy'] else '-':>6s} {row['aim']:5.2f} {row['velocity_ratio']:6.3f} "
              f"{row['acceleration_ratio']:6.3f} {row['deviation_rad'] * 1000:8.3f} {row['min_distance_mm']:6.1f} "
              f"{'yes' if row['agrees'] else 'NO':>5s} {row['retime_s']:5.2f}", flush=True)
    timed = [r for r in rows if r["planned"]]
    print()
    print(f"problems: {len(rows)}, planned: {len(timed)}, retimed valid: {sum(r['success'] for r in timed)}, "
          f"needed the remedy (stops): {sum(bool(r['remedy']) for r in timed)}, "
          f"within 1 % at 1 kHz: {sum(r['within_1pct'] for r in timed)}, success agrees with the checks: "
          f"{sum(r['agrees'] for r in timed)}")
    if timed:
        d = np.array([r["duration_s"] for r in timed])
        print(f"duration s: median {np.median(d):.3f}, min {d.min():.3f}, max {d.max():.3f}; worst velocity ratio "
              f"{max(r['velocity_ratio'] for r in timed):.4f}, worst acceleration ratio "
              f"{max(r['acceleration_ratio'] for r in timed):.4f}; median retime time "
              f"{np.median([r['retime_s'] for r in timed]):.2f} s")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0 if all(r["success"] and r["within_1pct"] and r["agrees"] for r in timed) else 1


if __name__ == "__main__":
    sys.exit(main())
