"""Benchmark: cost of one collision evaluation (CollisionPenalty residuals + linearize).

    python benchmarks/collision_eval.py [--data ../shared/data/mbm-dev] [--per-scenario 2] [--repeats 5]
    python benchmarks/collision_eval.py --against /path/to/old/checkout

One evaluation is what the SQP loop pays per linearization: the discrete query at every
waypoint, the midpoint query, the swept query between waypoints, and the gradient rows.
It is timed (median of `repeats`, cache cleared each time) on the first `per-scenario`
problems of every MotionBenchMaker scenario, at two trajectories each:
  line  the straight joint-space line from start to goal (24 waypoints, the default), and
  mid   a mid-optimization trajectory: the planner's iterate after 5 QP solves, stored in
        benchmarks/data/collision_eval_trajectories.npz (so every version sees the same one;
        `--make-trajectories` regenerates it with the checkout's planner).
It prints per-case milliseconds, exact FCL calls and hulls built per evaluation (qhull
runs, FCL convex objects), and the rows reported. With `--against OLD` (a checkout, e.g.
`git archive <commit> | tar -x -C /tmp/old`), both versions are loaded in this process
(the old one as a renamed copy) and evaluated alternately on every case, so that machine
noise hits both alike; the table gives per-case ratios and the largest residual difference.
"""

from __future__ import annotations

import argparse
import json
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
    from scopt.scenes import load_scene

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


def counters(world, col, stats):
    """Wrap the collision module `col` to count qhull runs and FCL convex objects built (and
    their vertices) into `stats`, and time `world`'s discrete and swept queries."""

    col._eval_stats = stats  # the wrappers count into the latest world's stats

    def wrap(name, fn):
        def inner(*a, **k):
            out = fn(*a, **k)
            if name == "hull_triangles":
                col._eval_stats["qhull"] += 1
            else:
                col._eval_stats["convex"] += 1
                col._eval_stats["vertices"] += len(a[0])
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


def import_scopt(repo: Path, alias: str = "scopt"):
    """The scopt package of checkout `repo`; under another name (a copy in a temporary folder)
    so that two versions can run in one process."""
    import importlib
    import shutil
    import tempfile

    if alias == "scopt":
        sys.path.insert(0, str(repo.resolve()))
    else:
        folder = Path(tempfile.mkdtemp(prefix="collision_eval_"))
        shutil.copytree(repo.resolve() / "scopt", folder / alias)
        sys.path.insert(0, str(folder))
    return importlib.import_module(alias)


def run(args) -> list:
    """Rows per case, one list per package: this checkout (or the single --repo) and, with
    --against, the other checkout, evaluated alternately in this process."""
    packages = [import_scopt(args.repo[0])]
    if args.against is not None:
        packages.insert(0, import_scopt(args.against, "scopt_against"))
    import importlib

    warnings.simplefilter("ignore")
    stored = np.load(TRAJECTORIES)
    out = [[] for _ in packages]
    for name, scene, request in problems(args.data, args.per_scenario):
        setups = []
        for pkg in packages:
            mod = {m: importlib.import_module(f"{pkg.__name__}.{m}") for m in ("options", "planner", "terms", "collision")}
            opts = mod["options"].PlannerOptions()
            problem = pkg.load_scene(scene, request=request)
            world = problem.world
            term = mod["terms"].CollisionPenalty(world, problem.start, problem.goal, opts.waypoints, opts.safety_margin,
                                                 opts.collision_buffer, opts.swept_collision, opts.self_collision)
            stats = {"qhull": 0, "convex": 0, "vertices": 0, "t_discrete": 0.0, "t_swept": 0.0}
            counters(world, mod["collision"], stats)
            setups.append((world, term, stats))
        t = np.linspace(0.0, 1.0, setups[0][1].num_waypoints)[:, None]  # scopt.planner.straight_line
        cases = [("line", (1 - t) * setups[0][1].start + t * setups[0][1].goal)]
        if name in stored:
            cases.append(("mid", stored[name]))
        for label, traj in cases:
            times = [[] for _ in packages]
            first = [None for _ in packages]
            for rep in range(-1, args.repeats):  # rep -1: a warm-up (one-time per-body setup), not recorded
                for i, (world, term, stats) in enumerate(setups):
                    term._cache_key = None  # older checkouts
                    term._cache = {} if isinstance(getattr(term, "_cache", None), dict) else None
                    world.exact_calls = 0
                    for key in stats:
                        stats[key] = 0
                    t0 = time.perf_counter()
                    h = term.residuals(traj)
                    term.linearize(traj)
                    if rep >= 0:
                        times[i].append(time.perf_counter() - t0)
                    if rep == 0:
                        first[i] = (world.exact_calls, dict(stats), h)
            for i in range(len(packages)):
                calls, counts, h = first[i]
                out[i].append({
                    "case": f"{name}:{label}", "ms": 1000 * float(np.median(times[i])), "calls": int(calls),
                    "convex": counts["convex"], "qhull": counts["qhull"], "vertices": counts["vertices"],
                    "rows": len(h), "violation": float(np.maximum(h, 0).sum()),
                    "residuals": sorted(float(v) for v in h),
                    "ms_discrete": 1000 * counts["t_discrete"], "ms_swept": 1000 * counts["t_swept"],
                })
    return out


def print_table(rows: list, label: str = "") -> None:
    print(f"{'case':44s} {'ms':>8s} {'calls':>6s} {'qhull':>6s} {'convex':>6s} {'rows':>5s}  {label}")
    for r in rows:
        print(f"{r['case']:44s} {r['ms']:8.2f} {r['calls']:6d} {r['qhull']:6d} {r['convex']:6d} {r['rows']:5d}")
    ms = np.array([r["ms"] for r in rows])
    print(f"{'median / total':44s} {np.median(ms):8.2f} {sum(r['calls'] for r in rows):6d} "
          f"{sum(r['qhull'] for r in rows):6d} {sum(r['convex'] for r in rows):6d} {sum(r['rows'] for r in rows):5d}"
          f"   (total {ms.sum():.1f} ms)")


def compare_table(labels: list, merged: list) -> None:
    """Per case: ms, exact calls, qhull runs and convex objects of each version; the ratio of
    the first's time to the last's, and the largest difference of their sorted residuals."""
    head = f"{'case':44s}" + "".join(f" {'ms':>7s} {'calls':>5s} {'qhull':>5s} {'conv':>5s}" for _ in labels)
    print(head + "   ratio  max |dh| (m)")
    ratios = {"line": [], "mid": []}
    for r0 in merged[0]:
        line = f"{r0['case']:44s}"
        for rows in merged:
            r = {x["case"]: x for x in rows}[r0["case"]]
            line += f" {r['ms']:7.2f} {r['calls']:5d} {r['qhull']:5d} {r['convex']:5d}"
        last = {x["case"]: x for x in merged[-1]}[r0["case"]]
        ratio = r0["ms"] / max(last["ms"], 1e-9)
        ratios[r0["case"].rsplit(":", 1)[1]].append(ratio)
        a, b = np.array(r0["residuals"]), np.array(last["residuals"])
        diff = f"{np.abs(a - b).max():.1e}" if len(a) == len(b) and len(a) else f"rows {len(a)} vs {len(b)}"
        print(line + f"  {ratio:6.2f}  {diff}")
    for label, rows in zip(labels, merged):
        ms = np.array([r["ms"] for r in rows])
        per = {k: np.median([r["ms"] for r in rows if r["case"].endswith(k)]) for k in ("line", "mid")}
        n = len(rows)
        print(f"{label:14s} per evaluation: median {np.median(ms):6.2f} ms (line {per['line']:6.2f}, mid {per['mid']:6.2f}), "
              f"mean {ms.mean():6.2f} ms; mean exact calls {sum(r['calls'] for r in rows) / n:5.0f}, "
              f"qhull {sum(r['qhull'] for r in rows) / n:5.1f}, convex {sum(r['convex'] for r in rows) / n:5.1f} "
              f"({sum(r['vertices'] for r in rows) / n:.0f} vertices); time in discrete / swept queries "
              f"{sum(r['ms_discrete'] for r in rows) / n:5.1f} / {sum(r['ms_swept'] for r in rows) / n:5.1f} ms")
    allr = ratios["line"] + ratios["mid"]
    print(f"speed-up ({labels[0]} time / {labels[-1]} time): median per case {np.median(allr):.2f}x "
          f"(line {np.median(ratios['line']):.2f}x, mid {np.median(ratios['mid']):.2f}x), "
          f"mean time {sum(r['ms'] for r in merged[0]) / sum(r['ms'] for r in merged[-1]):.2f}x")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--per-scenario", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--repo", type=Path, default=REPO, help="checkout to import scopt from (default: this one)")
    parser.add_argument("--against", type=Path, default=None,
                        help="another checkout (e.g. a `git archive` export of the old version) to time in the same process")
    parser.add_argument("--json", type=Path, default=None, help="write the rows here")
    parser.add_argument("--make-trajectories", action="store_true")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    args.repo = [args.repo]
    if args.make_trajectories:
        sys.path.insert(0, str(args.repo[0].resolve()))
        return make_trajectories(args)
    results = run(args)
    if args.json:
        args.json.write_text(json.dumps(results))
    print(f"per-case medians of {args.repeats} evaluations (cache cleared each time)"
          + (", the two versions alternating in one process" if args.against else ""))
    if args.against is None:
        print_table(results[0], str(args.repo[0]))
    else:
        compare_table([str(args.against.name or args.against), str(args.repo[0].name or args.repo[0])], results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
