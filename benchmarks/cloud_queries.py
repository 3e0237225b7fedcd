"""Benchmark: the cost of the point-cloud queries alone, replayed from recorded plans.

    python benchmarks/cloud_queries.py record [--data ../shared/data/mbm-dev] [--ids 0002,0006,0009]
                                              [--skip box_panda/scene0006,...] [--out cloud_queries.pkl] [--force]
    python benchmarks/cloud_queries.py time cloud_queries.pkl [--rounds 3] [--against /path/to/other/checkout]

A cloud plan's QP solves change with the nearest-box search's order (a different box within
the tolerance is a different row, and the SQP is chaotic in such rows), so a faster query can
give a slower plan on one problem and a faster one on the next: planning times compare query
code badly. This benchmark holds the queries fixed. `record` plans each problem against its
simulated 3-camera cloud (`point_clouds.sensed_cloud`) and stores the cloud and every
discrete and swept query the plan made (its frames and arguments, the dense validation's
included). `time` rebuilds each problem, replays its queries in order and prints the least
CPU time per query of each problem over `rounds` runs; with `--against`, the other checkout
replays them too (this script, with that checkout's scopt and benchmarks first on the path),
in a process of its own, the two alternating round by round so that the
machine's drift meets both, and the table gives per-problem ratios (this checkout / the other),
their geometric mean, and whether the two return the same rows.
"""

from __future__ import annotations

import argparse
import math
import pickle
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SKIP = "box_panda/scene0006,bookshelf_small_panda/scene0006"  # failures and long restarts: 40 % of the time


def record(args) -> int:
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "benchmarks"))
    from mbm import find_problems
    from point_clouds import cloud_problem, sensed_cloud

    import scopt
    from scopt import cloud_collision
    from scopt.scenes import load_scene

    skip = set(args.skip.split(",")) if args.skip else set()
    log: list = []
    calls: list = []
    discrete, swept = cloud_collision.CloudQueries.distances, cloud_collision.CloudQueries.swept

    def recording(method, kind):
        def wrapped(self, *a, **k):
            out = method(self, *a, **k)
            calls.append((kind, a, k))
            return out
        return wrapped

    cloud_collision.CloudQueries.distances = recording(discrete, "discrete")
    cloud_collision.CloudQueries.swept = recording(swept, "swept")
    for scenario, scene, request in find_problems(args.data, ids=set(args.ids.split(","))):
        if f"{scenario}/{scene.stem}" in skip:
            continue
        truth = load_scene(scene, request=request)
        cloud = sensed_cloud(truth, 0.01)
        calls = []
        scopt.plan(cloud_problem(truth, cloud))
        log.append({"name": f"{scenario}/{scene.stem}", "scene": str(scene), "request": str(request),
                    "points": cloud.points, "resolution": cloud.resolution, "queries": calls})
        print(f"{scenario}/{scene.stem}: {len(calls)} queries", flush=True)
    args.out.write_bytes(pickle.dumps(log))
    print(f"{sum(len(p['queries']) for p in log)} queries of {len(log)} plans -> {args.out}")
    return 0


def replay(path: Path, rounds: int, out: Path | None) -> dict:
    """{problem: least CPU s per query} of this process's scopt replaying the recording; the
    rows of the last round to `out`."""
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "benchmarks"))
    from point_clouds import cloud_problem

    from scopt.point_cloud import PointCloud
    from scopt.scenes import load_scene

    log = pickle.loads(path.read_bytes())
    best: dict = {}
    rows: dict = {}
    for _ in range(rounds):
        for p in log:
            truth = load_scene(Path(p["scene"]), request=Path(p["request"]))
            world = cloud_problem(truth, PointCloud(p["points"], p["resolution"], "cloud")).world
            t = time.process_time()
            got = [world.distances_from_frames(*a, **k) if kind == "discrete" else
                   world.swept_distances_from_frames(*a, **k) for kind, a, k in p["queries"]]
            per_query = (time.process_time() - t) / max(1, len(p["queries"]))
            best[p["name"]] = min(best.get(p["name"], np.inf), per_query)
            rows[p["name"]] = [(c.config, c.body, c.obstacle, c.distance) for c in got]
    if out is not None:
        out.write_bytes(pickle.dumps(rows))
    return best


def same_rows(a: dict, b: dict) -> bool:
    return all(len(a[k]) == len(b[k]) and all(all(np.array_equal(x, y) for x, y in zip(u, v))
                                              for u, v in zip(a[k], b[k])) for k in a)


def time_queries(args) -> int:
    if args.against is None:
        best = replay(args.recording, args.rounds, None)
        for name, t in best.items():
            print(f"{name:44s} {1000 * t:7.2f} ms/query")
        print(f"sum of per-problem ms/query: {1000 * sum(best.values()):.1f}")
        return 0
    mine, other = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        rows = {which: Path(tmp) / f"{which}.pkl" for which in ("mine", "other")}
        for _ in range(args.rounds):  # alternating, one round each at a time
            for which, checkout, into in (("mine", REPO, mine), ("other", args.against, other)):
                out = subprocess.run([sys.executable, str(Path(__file__)), "_replay", str(args.recording),
                                      str(rows[which]), str(checkout)], capture_output=True, text=True, check=True)
                for line in out.stdout.splitlines():
                    name, t = line.rsplit(" ", 1)
                    into[name] = min(into.get(name, np.inf), float(t))
        same = same_rows(pickle.loads(rows["mine"].read_bytes()), pickle.loads(rows["other"].read_bytes()))
    ratios = []
    print(f"{'problem':44s} {'this':>8s} {'other':>8s} {'ratio':>6s}  (ms per query, least of {args.rounds})")
    for name, t in mine.items():
        ratios.append(t / other[name])
        print(f"{name:44s} {1000 * t:8.2f} {1000 * other[name]:8.2f} {ratios[-1]:6.3f}")
    geomean = math.exp(sum(map(math.log, ratios)) / len(ratios))
    print(f"geometric mean ratio (this / other): {geomean:.3f}; rows identical: {same}")
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_replay":  # one round in a checkout of its own: recording, rows out, checkout
        global REPO
        REPO = Path(argv[3]).resolve()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name, t in replay(Path(argv[1]), 1, Path(argv[2])).items():
                print(f"{name} {t!r}")
        return 0
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="plan the problems and store their cloud queries")
    rec.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    rec.add_argument("--ids", default="0002,0006,0009", help="problem numbers of every scenario, comma-separated")
    rec.add_argument("--skip", default=DEFAULT_SKIP, help="scenario/scene names left out, comma-separated")
    rec.add_argument("--out", type=Path, default=Path("cloud_queries.pkl"))
    rec.add_argument("--force", action="store_true", help="replace --out if it exists")
    tim = sub.add_parser("time", help="replay a recording and time its queries")
    tim.add_argument("recording", type=Path)
    tim.add_argument("--rounds", type=int, default=3)
    tim.add_argument("--against", type=Path, default=None, help="another checkout to time beside this one")
    args = parser.parse_args(argv)
    if args.command == "record":
        if args.out.exists() and not args.force:
            print(f"{args.out} exists: give another --out, or --force to replace it", file=sys.stderr)
            return 2
        if not args.data.is_dir():
            print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
            return 2
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return record(args)
    return time_queries(args)


if __name__ == "__main__":
    sys.exit(main())
