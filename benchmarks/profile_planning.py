"""Profile: where planning time goes, by function, over a fixed set of MotionBenchMaker problems.

    python benchmarks/profile_planning.py [--data ../shared/data/mbm-dev] [--ids 0003,0007] [--top 30]
                                 [--sort cumulative|tottime] [--out profile.pstats] [--set key=value ...]

Plans problems `--ids` of every scenario with the defaults under cProfile and prints the
top functions, then the planner's own breakdown (collision, QP build, QP solve, validation,
other) summed over the set. The same fixed set run to run, so two checkouts can be compared;
times under cProfile are inflated (roughly 1.5-2x), so compare shares, not seconds.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import scopt  # noqa: E402
from scopt.options import parse_option_assignments  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--ids", default="0003,0007", help="problem numbers of each scenario, comma-separated")
    parser.add_argument("--top", type=int, default=30)
    parser.add_argument("--sort", default="cumulative", choices=("cumulative", "tottime"))
    parser.add_argument("--out", type=Path, default=None, help="also save the raw pstats here")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="planner options")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    options = parse_option_assignments(args.set)
    problems = []
    for scenario in sorted(p for p in args.data.iterdir() if p.is_dir()):
        for i in args.ids.split(","):
            scene, request = scenario / f"scene{i}.yaml", scenario / f"request{i}.yaml"
            if scene.is_file() and request.is_file():
                problems.append((f"{scenario.name}/{i}", scopt.load_scene(scene, request=request)))
    warnings.simplefilter("ignore")
    profiler = cProfile.Profile()
    totals: dict = {}
    t0 = time.perf_counter()
    valid = 0
    profiler.enable()
    for _, problem in problems:
        result = scopt.plan(problem, **options)
        valid += result.success
        for key, value in result.metrics.get("timings", {}).items():
            totals[key] = totals.get(key, 0.0) + value
        totals["planning_time_s"] = totals.get("planning_time_s", 0.0) + result.metrics["planning_time_s"]
    profiler.disable()
    wall = time.perf_counter() - t0
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats(args.sort).print_stats(args.top)
    print(stream.getvalue())
    if args.out:
        profiler.dump_stats(str(args.out))
    total = totals.pop("planning_time_s", 0.0)
    print(f"{len(problems)} problems, {valid} valid, {wall:.1f} s under the profiler")
    for key, value in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {key:20s} {value:8.2f} s  {100 * value / max(total, 1e-12):5.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
