"""Throughput of batch planning: the mbm-dev problems with 1 and 2 worker processes and with Ray.

    python benchmarks/batch.py [--data ../shared/data/mbm-dev] [--limit N] [--no-ray] [--ray-address auto]

Plans the same problems three times through `scopt.plan_many` (process x1, process x2,
ray with 2 CPUs), prints problems per second and the ratios to one worker, and checks that
the three runs give bit-identical trajectories. Ray's start-up is included in its time,
unless `--ray-address` names a running cluster (`ray start --head --num-cpus 2` first: the
cluster workflow, where start-up is paid once, not per batch).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scopt.batch import Failure, find_jobs, plan_many  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--no-ray", action="store_true")
    parser.add_argument("--ray-address", default=None, help="a running Ray cluster (e.g. auto) instead of a new local one")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    jobs = find_jobs([args.data])
    if args.limit:
        seen: dict = {}
        jobs = [j for j in jobs if seen.setdefault(j.scenario, []).append(j) or len(seen[j.scenario]) <= args.limit]
    jobs = [j.with_settings("scp", {}) for j in jobs]
    runs = [("process x1", dict(workers=1)), ("process x2", dict(workers=2))]
    if not args.no_ray:
        runs.append(("ray x2", dict(workers=2, executor="ray", ray_address=args.ray_address)))
    results, rates = {}, {}
    for label, kwargs in runs:
        t0 = time.perf_counter()
        out = dict(plan_many(jobs, **kwargs))
        wall = time.perf_counter() - t0
        results[label] = out
        rates[label] = len(jobs) / wall
        ok = sum(1 for r in out.values() if not isinstance(r, Failure) and r.success)
        print(f"{label:12s} {len(jobs)} problems, {ok} valid, {wall:7.1f} s, {rates[label]:.3f} problems/s, "
              f"{rates[label] / rates['process x1']:.2f}x", flush=True)
    reference = results["process x1"]
    identical = all(not isinstance(reference[n], Failure) and not isinstance(r[n], Failure)
                    and np.array_equal(reference[n].positions, r[n].positions)
                    for r in results.values() for n in reference)
    print(f"trajectories bit-identical across all runs: {identical}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
