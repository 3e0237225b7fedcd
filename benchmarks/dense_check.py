"""Benchmark: the dense check (`scopt.validate`) of planned trajectories, with and without the
motion bounds that skip states a pair's earlier answer already proves beyond the query.

    python benchmarks/dense_check.py [--data ../shared/data/mbm-dev] [--ids 0002,0003,0007,0009]
                                     [--resolutions 0.01,0.005,0.003,0.002] [--rounds 3]

Plans problems `--ids` of every scenario (defaults), then checks each plan at each resolution
(rad) with the planner's query distance (2 cm), `scopt.collision._MOTION_BOUNDS` off and on in
alternating rounds in this one process (on at every resolution here; `scopt.validate` uses
them from `MOTION_BOUNDS_RESOLUTION` down); each check's time is the least over the rounds. Prints
per resolution: total and median time, exact FCL calls, and the median per-problem ratio
off / on; and whether every report (validity, smallest distance and pair, clearance state by
state) is the same both ways (it must be).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import scopt  # noqa: E402
from scopt import collision  # noqa: E402
from scopt.validate import validate  # noqa: E402

validate_module = sys.modules["scopt.validate"]  # the module: `scopt.validate` is also the function

QUERY = 0.02  # m: the planner's dense-check query at the default margin (`planner._validation_query`)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--ids", default="0002,0003,0007,0009", help="problem numbers of each scenario")
    parser.add_argument("--resolutions", default="0.01,0.005,0.003,0.002", help="dense-check resolutions, rad, comma-separated")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    validate_module.MOTION_BOUNDS_RESOLUTION = np.inf  # the bounds at every resolution, to measure them
    cases = []
    for scenario in sorted(p for p in args.data.iterdir() if p.is_dir()):
        for i in args.ids.split(","):
            scene, request = scenario / f"scene{i}.yaml", scenario / f"request{i}.yaml"
            if scene.is_file() and request.is_file():
                problem = scopt.load_scene(scene, request=request)
                cases.append((f"{scenario.name}/{i}", problem, scopt.plan(problem).positions))
    print(f"{len(cases)} plans, query {QUERY * 1000:.0f} mm, {args.rounds} rounds\n")
    print(f"{'resolution':>10}  {'bounds':>6}  {'total s':>8}  {'median ms':>9}  {'exact calls':>11}  {'ratio off/on':>12}  same")
    for resolution in (float(r) for r in args.resolutions.split(",")):
        best = {on: np.full(len(cases), np.inf) for on in (False, True)}
        calls = {on: 0 for on in (False, True)}
        reports = {}
        for r in range(args.rounds):
            for on in ((False, True) if r % 2 == 0 else (True, False)):
                collision._MOTION_BOUNDS = on
                for k, (_, problem, positions) in enumerate(cases):
                    before = problem.world.exact_calls
                    t0 = time.perf_counter()
                    report = validate(problem, positions, resolution, QUERY)
                    best[on][k] = min(best[on][k], time.perf_counter() - t0)
                    if r == 0:
                        calls[on] += problem.world.exact_calls - before
                        reports[on, k] = report
        collision._MOTION_BOUNDS = True
        same = all(_same(reports[False, k], reports[True, k]) for k in range(len(cases)))
        ratio = float(np.median(best[False] / best[True]))
        for on in (False, True):
            print(f"{resolution:10g}  {'on' if on else 'off':>6}  {best[on].sum():8.3f}  {np.median(best[on]) * 1000:9.2f}  "
                  f"{calls[on]:11d}  {ratio if on else 1.0:12.2f}  {'yes' if same else 'NO'}")
    return 0


def _same(a, b) -> bool:
    return (a.valid == b.valid and a.min_distance == b.min_distance and a.min_distance_pair == b.min_distance_pair
            and a.first_collision == b.first_collision and np.array_equal(a.clearance, b.clearance))


if __name__ == "__main__":
    sys.exit(main())
