"""Benchmark: cost of one collision evaluation (CollisionPenalty residuals + linearize).

    python benchmarks/collision_eval.py [--data ../shared/data/mbm-dev] [--per-scenario 2] [--repeats 5]
    python benchmarks/collision_eval.py --repo /path/to/old/checkout --repo . [--rounds 3]

One evaluation is what the SQP loop pays per linearization: the discrete query at every
waypoint, the midpoint query, the swept query between waypoints, and the gradient rows.
It is timed (median of `repeats`, cache cleared each time) on the first `per-scenario`
problems of every MotionBenchMaker scenario, at two trajectories each:
  line  the straight joint-space line from start to goal (24 waypoints, the default), and
  mid   a mid-optimization trajectory: the planner's iterate after 5 QP solves, stored in
        benchmarks/data/collision_eval_trajectories.npz (so every version sees the same one;
        `--make-trajectories` regenerates it with the checkout's planner).
It prints per-case milliseconds, exact FCL calls and hulls built per evaluation (qhull
runs, FCL convex objects), and the rows reported. With several `--repo`, each checkout runs in its own process, alternating
for `rounds` rounds (the machine is noisy: compare within one invocation), and the table
gives per-case ratios against the first checkout plus the largest residual difference.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
REPO = HERE.parents[1]
TRAJECTORIES = REPO / "benchmarks" / "data" / "collision_eval_trajectories.npz"


def problems(data: Path, per_scenario: int) -> list:
    out = []
    for scenario in sorted(p for p in data.iterdir() if p.is_dir()):
        scenes = sorted(scenario.glob("scene*.yaml"))[:per_scenario]
        for scene in scenes:
            request = scene.with_name(scene.name.replace("scene", "request"))
            if request.is_file():
                out.append((f"{scenario.name}/{scene.stem}", scene, request))
    return out


def make_trajectories(args) -> int:
    import scopt
    from scopt.scene import load_scene

    warnings.simplefilter("ignore")
    store = {}
    for name, scene, request in problems(args.data, args.per_scenario):
        problem = load_scene(scene, request=request)
        result = scopt.plan(problem, max_iterations=5, restarts=0)
        store[name] = np.asarray(result.positions, float)
        print(f"{name}: {result.status}", flush=True)
    TRAJECTORIES.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(TRAJECTORIES, **store)
    print(f"wrote {TRAJECTORIES}")
    return 0


STATS = {"qhull": 0, "convex": 0, "vertices": 0, "t_discrete": 0.0, "t_swept": 0.0}


def counters(world):
    """Wrap the collision layer to count qhull runs, FCL convex objects built (and their
    vertices) and to time the discrete and swept queries."""
    import scopt.collision as col

    stats = STATS

    def wrap(name, fn):
        def inner(*a, **k):
            out = fn(*a, **k)
            if name == "hull_triangles":
                stats["qhull"] += 1
            else:
                stats["convex"] += 1
                stats["vertices"] += len(a[0])
            return out
        return inner

    for name in ("hull_triangles", "fcl_convex", "fcl_convex_points"):
        fn = getattr(col, name, None)
        if fn is not None and not hasattr(fn, "_counted"):
            wrapped = wrap(name, fn)
            wrapped._counted = True
            setattr(col, name, wrapped)
    for meth, key in (("distances_from_frames", "t_discrete"), ("swept_distances_from_frames", "t_swept")):
        f = getattr(world, meth)

        def timed(*a, _f=f, _key=key, **k):
            t0 = time.perf_counter()
            out = _f(*a, **k)
            stats[_key] += time.perf_counter() - t0
            return out

        setattr(world, meth, timed)
    return stats


def run(args) -> list:
    sys.path.insert(0, str(args.repo[0].resolve()))
    import scopt  # noqa: F401
    from scopt.options import PlannerOptions
    from scopt.planner import straight_line
    from scopt.scene import load_scene
    from scopt.terms import CollisionPenalty

    warnings.simplefilter("ignore")
    stored = np.load(TRAJECTORIES)
    opts = PlannerOptions()
    rows = []
    for name, scene, request in problems(args.data, args.per_scenario):
        problem = load_scene(scene, request=request)
        world = problem.world
        term = CollisionPenalty(world, problem.start, problem.goal, opts.waypoints, opts.safety_margin,
                                opts.collision_buffer, opts.swept_collision, opts.self_collision)
        stats = counters(world)
        cases = [("line", straight_line(problem.start, problem.goal, opts.waypoints))]
        if name in stored:
            cases.append(("mid", stored[name]))
        for label, traj in cases:
            times = []
            for rep in range(args.repeats):
                term._cache_key = None
                world.exact_calls = 0
                for key in stats:
                    stats[key] = 0
                t0 = time.perf_counter()
                h = term.residuals(traj)
                lin = term.linearize(traj)
                times.append(time.perf_counter() - t0)
                if rep == 0:
                    first = (world.exact_calls, dict(stats), h)
            calls, counts, h = first
            rows.append({
                "case": f"{name}:{label}", "ms": 1000 * float(np.median(times)), "calls": int(calls),
                "convex": counts["convex"], "qhull": counts["qhull"], "vertices": counts["vertices"],
                "rows": int(len(h)), "violation": float(np.maximum(h, 0).sum()),
                "residuals": sorted(float(v) for v in h),
                "ms_discrete": 1000 * counts["t_discrete"], "ms_swept": 1000 * counts["t_swept"],
            })
    return rows


def print_table(rows: list, label: str = "") -> None:
    print(f"{'case':44s} {'ms':>8s} {'calls':>6s} {'qhull':>6s} {'convex':>6s} {'rows':>5s}  {label}")
    for r in rows:
        print(f"{r['case']:44s} {r['ms']:8.2f} {r['calls']:6d} {r['qhull']:6d} {r['convex']:6d} {r['rows']:5d}")
    ms = np.array([r["ms"] for r in rows])
    print(f"{'median / total':44s} {np.median(ms):8.2f} {sum(r['calls'] for r in rows):6d} "
          f"{sum(r['qhull'] for r in rows):6d} {sum(r['convex'] for r in rows):6d} {sum(r['rows'] for r in rows):5d}"
          f"   (total {ms.sum():.1f} ms)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--per-scenario", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--repo", type=Path, action="append", default=None, help="checkout to import scopt from (repeatable)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds when several --repo are given")
    parser.add_argument("--json", type=Path, default=None, help="write the rows here")
    parser.add_argument("--make-trajectories", action="store_true")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    args.repo = args.repo or [REPO]
    if args.make_trajectories:
        sys.path.insert(0, str(args.repo[0].resolve()))
        return make_trajectories(args)
    if len(args.repo) == 1:
        rows = run(args)
        if args.json:
            args.json.write_text(json.dumps(rows))
        else:
            print_table(rows, str(args.repo[0]))
        return 0
    # Several checkouts: one process each, alternating, best-of-rounds medians per case.
    import tempfile

    results = {i: [] for i in range(len(args.repo))}
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(args.rounds):
            for i, repo in enumerate(args.repo):
                out = Path(tmp) / f"{rnd}_{i}.json"
                cmd = [sys.executable, str(HERE), "--data", str(args.data), "--per-scenario", str(args.per_scenario),
                       "--repeats", str(args.repeats), "--repo", str(repo), "--json", str(out)]
                subprocess.run(cmd, check=True)
                results[i].append(json.loads(out.read_text()))
    merged = []
    for i in range(len(args.repo)):
        rows = results[i][0]
        for r in rows:
            r["ms"] = float(np.median([rr[r["case"]]["ms"] for rr in ({x["case"]: x for x in res} for res in results[i])]))
        merged.append(rows)
    base = {r["case"]: r for r in merged[0]}
    print(f"median over {args.rounds} alternating rounds of the per-case medians ({args.repeats} repeats)")
    head = f"{'case':44s}" + "".join(f" {'ms':>7s} {'calls':>6s} {'qhull':>5s} {'conv':>5s}" for _ in args.repo)
    print(head + "   ratio  max |dh| (m)")
    ratios = []
    for r0 in merged[0]:
        line = f"{r0['case']:44s}"
        for rows in merged:
            r = {x["case"]: x for x in rows}[r0["case"]]
            line += f" {r['ms']:7.2f} {r['calls']:6d} {r['qhull']:5d} {r['convex']:5d}"
        last = {x["case"]: x for x in merged[-1]}[r0["case"]]
        ratio = r0["ms"] / max(last["ms"], 1e-9)
        ratios.append(ratio)
        a, b = np.array(r0["residuals"]), np.array(last["residuals"])
        diff = f"{np.abs(a - b).max():.1e}" if len(a) == len(b) and len(a) else f"rows {len(a)} vs {len(b)}"
        line += f"  {ratio:6.2f}  {diff}"
        print(line)
    for i, (repo, rows) in enumerate(zip(args.repo, merged)):
        ms = np.array([r["ms"] for r in rows])
        print(f"[{i}] {str(repo):40s} median {np.median(ms):7.2f} ms  total {ms.sum():8.1f} ms  "
              f"calls {sum(r['calls'] for r in rows):6d}  qhull {sum(r['qhull'] for r in rows):5d}  "
              f"convex {sum(r['convex'] for r in rows):5d} ({sum(r['vertices'] for r in rows)} vertices)  "
              f"discrete {sum(r['ms_discrete'] for r in rows):7.1f} ms  swept {sum(r['ms_swept'] for r in rows):7.1f} ms")
    print(f"speed-up of the last over the first: median per case {np.median(ratios):.2f}x, "
          f"total {sum(r['ms'] for r in merged[0]) / sum(r['ms'] for r in merged[-1]):.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
