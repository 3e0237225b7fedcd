"""A/B benchmark of two checkouts on the MotionBenchMaker problems, in one run.

    python benchmarks/compare.py --old /path/to/old/checkout [--new .] [--data ../shared/data/mbm-dev]
                                 [--limit N] [--ids 0003,0007] [--json out.json]
                                 [--set-old KEY=VALUE ...] [--set-new KEY=VALUE ...]
    python benchmarks/compare.py --old . --set-new collision_buffer=0.08   # two settings, one checkout

Starts one worker process per checkout (each imports its own scopt) and sends them the
same problems alternately, so both see the same machine load: on a busy machine the
ratios stay fair even when the seconds do not. Each plan uses the checkout's defaults,
changed by `--set-old` / `--set-new` (planner options, as `scopt plan --set`).
Prints per scenario and overall, for each side: valid count, median / p95 / max planning
time, and the median ratio old/new per problem; then every problem whose outcome differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

#: the worker: read "scene request" lines, plan with the defaults, print one JSON line each
WORKER = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
sys.path.insert(0, sys.argv[1])
options = json.loads(sys.argv[2])
import scopt
try:
    from scopt.scenes import load_scene
except ImportError:
    from scopt.scene import load_scene
for line in sys.stdin:
    scene, request = line.split()
    problem = load_scene(scene, request=request)
    cpu = time.process_time()
    result = scopt.plan(problem, **options)
    cpu = time.process_time() - cpu
    m = result.metrics
    print(json.dumps({"success": bool(result.success), "status": result.status,
                      "time": m["planning_time_s"], "qps": m.get("qp_solves_all_attempts", m.get("qp_solves", 0)),
                      "clearance": m.get("min_distance_m"), "cost": m.get("smoothness_cost"),
                      "cpu": cpu}), flush=True)
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--old", type=Path, required=True, help="the checkout to compare against")
    parser.add_argument("--new", type=Path, default=REPO)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--ids", default=None, help="only these problem numbers, comma-separated")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--set-old", nargs="*", default=[], metavar="KEY=VALUE", help="planner options, old side")
    parser.add_argument("--set-new", nargs="*", default=[], metavar="KEY=VALUE", help="planner options, new side")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from scopt.options import parse_option_assignments

    settings = {"old": parse_option_assignments(args.set_old), "new": parse_option_assignments(args.set_new)}
    problems = []
    for scene in sorted(args.data.glob("*/scene*.yaml")):
        request = scene.with_name(scene.name.replace("scene", "request"))
        if request.is_file() and (args.ids is None or scene.stem[5:] in args.ids.split(",")):
            problems.append((scene.parent.name, scene, request))
    if args.limit:
        seen: dict = {}
        problems = [p for p in problems if seen.setdefault(p[0], []).append(p) or len(seen[p[0]]) <= args.limit]
    sides = {"old": args.old.resolve(), "new": args.new.resolve()}
    workers = {k: subprocess.Popen([sys.executable, "-c", WORKER, str(v), json.dumps(settings[k])], stdin=subprocess.PIPE,
                                   stdout=subprocess.PIPE, text=True, cwd=str(v)) for k, v in sides.items()}
    rows = []
    for i, (scenario, scene, request) in enumerate(problems):
        row = {"scenario": scenario, "problem": scene.stem}
        order = ("old", "new") if i % 2 == 0 else ("new", "old")  # neither side always goes first
        for side in order:
            w = workers[side]
            w.stdin.write(f"{scene} {request}\n")
            w.stdin.flush()
            row[side] = json.loads(w.stdout.readline())
        rows.append(row)
        print(f"{scenario:24s} {scene.stem:10s} old {row['old']['time']:7.3f} s {'ok' if row['old']['success'] else 'FAIL':4s}"
              f" new {row['new']['time']:7.3f} s {'ok' if row['new']['success'] else 'FAIL':4s}"
              f" ratio {row['old']['time'] / max(row['new']['time'], 1e-9):5.2f}", flush=True)
    for w in workers.values():
        w.stdin.close()
        w.wait()
    print()
    head = (f"{'scenario':24s} {'old ok':>7s} {'old med':>8s} {'old p95':>8s} {'old max':>8s}  "
            f"{'new ok':>7s} {'new med':>8s} {'new p95':>8s} {'new max':>8s}  {'ratio':>6s}")
    print(head)
    print("-" * len(head))
    groups = {s: [r for r in rows if r["scenario"] == s] for s in sorted({r["scenario"] for r in rows})}
    groups["overall"] = rows
    summary = {}
    for name, rs in groups.items():
        line, summary[name] = f"{name:24s}", {}
        for side in ("old", "new"):
            t = np.array([r[side]["time"] for r in rs])
            ok = sum(r[side]["success"] for r in rs)
            summary[name][side] = {"valid": ok, "problems": len(rs), "median_s": float(np.median(t)),
                                   "p95_s": float(np.percentile(t, 95)), "max_s": float(t.max())}
            line += f" {ok:>3d}/{len(rs):<3d} {np.median(t):8.3f} {np.percentile(t, 95):8.3f} {t.max():8.3f} "
        ratio = float(np.median([r["old"]["time"] / max(r["new"]["time"], 1e-9) for r in rs]))
        summary[name]["median_ratio"] = ratio
        print(line + f" {ratio:6.2f}")
    both = [r for r in rows if r["old"]["success"] and r["new"]["success"]]
    if both:
        cpu = float(np.median([r["old"]["cpu"] / max(r["new"]["cpu"], 1e-9) for r in both]))
        cost = float(np.median([r["new"]["cost"] / max(r["old"]["cost"], 1e-300) for r in both]))
        qps = {side: int(sum(r[side]["qps"] for r in rows)) for side in ("old", "new")}
        clear = {side: 1000 * min(r[side]["clearance"] for r in both) for side in ("old", "new")}
        summary["overall"].update(cpu_ratio=cpu, cost_ratio=cost, qp_solves=qps, min_clearance_mm=clear)
        print(f"median CPU-time ratio old/new {cpu:.2f}; QP solves old {qps['old']} new {qps['new']}; median "
              f"smoothness cost new/old {cost:.3f}; smallest clearance old {clear['old']:.1f} mm new "
              f"{clear['new']:.1f} mm (problems valid on both sides)")
    differ = [r for r in rows if r["old"]["success"] != r["new"]["success"]]
    for r in differ:
        print(f"outcome differs: {r['scenario']}/{r['problem']}: old {r['old']['status']}, new {r['new']['status']}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
