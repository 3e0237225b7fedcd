"""Benchmark: CHOMP's covariant solve A^{-1} G is linear in the number of waypoints.

    python benchmarks/chomp_scaling.py [--dof 7] [--waypoints 50 500] [--repeats 200]

For each N (waypoints, endpoints included) it times one covariant solve for all n joints
at once: `CovariantMetric.solve` (one banded Cholesky factor of the (N-2, N-2)
acceleration metric, reused; scipy's `cho_solve_banded`) and LAPACK's dpbtrs called
directly, which is what `cho_solve_banded` wraps (the difference is scipy's fixed per-call
overhead of a few microseconds). For reference: the metric's setup (sparse assembly by
`reduced_smoothness` plus the banded factorization, once per CHOMP run) and a dense
`numpy.linalg.solve` of the same system (its time depends on BLAS threading; use
OPENBLAS_NUM_THREADS=1 on a busy machine). The error column compares the banded and dense
answers; it grows with N because cond(A) ~ N^4. Prints medians over the repeats (after a
warm-up) and the ratio of the largest N to the smallest: about the ratio of the N's for
a linear-time solve, less where the fixed overhead dominates.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scipy.linalg import lapack  # noqa: E402

from scopt.optimizers.chomp import CovariantMetric  # noqa: E402
from scopt.terms import reduced_smoothness  # noqa: E402

WEIGHTS = {1: 0.0, 2: 1.0, 3: 0.0}  # the planner's default: acceleration only


def median_time(fn, repeats: int) -> float:
    """Median wall time of fn() over `repeats` calls, s (after 5 warm-up calls)."""
    for _ in range(5):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(waypoints: int, dof: int, repeats: int) -> dict:
    """Median times (s) of the banded solve, the factorization and a dense solve."""
    rng = np.random.default_rng(0)
    G = rng.normal(size=(waypoints - 2, dof))
    metric = CovariantMetric(waypoints, WEIGHTS)
    dense = reduced_smoothness(waypoints, WEIGHTS)[0].toarray()
    step = metric.solve(G)
    error = float(np.abs(step - np.linalg.solve(dense, G)).max() / np.abs(step).max())
    return {
        "waypoints": waypoints,
        "solve_s": median_time(lambda: metric.solve(G), repeats),
        "lapack_s": median_time(lambda: lapack.dpbtrs(metric.factor, G, lower=0), repeats),
        "setup_s": median_time(lambda: CovariantMetric(waypoints, WEIGHTS), max(10, repeats // 10)),
        "dense_s": median_time(lambda: np.linalg.solve(dense, G), max(10, repeats // 10)),
        "relative_error": error,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dof", type=int, default=7, help="joints n (default 7)")
    parser.add_argument("--waypoints", type=int, nargs="+", default=[50, 500], help="N values (default 50 500)")
    parser.add_argument("--repeats", type=int, default=200, help="timed calls per measurement (default 200)")
    args = parser.parse_args(argv)
    rows = [measure(N, args.dof, args.repeats) for N in sorted(args.waypoints)]
    print(f"covariant solve A^-1 G, n = {args.dof} joints, acceleration metric (bandwidth 2), median of {args.repeats}")
    print(f"{'N':>6} {'solve us':>10} {'lapack us':>10} {'setup us':>10} {'dense us':>10} {'rel. error':>11}")
    for r in rows:
        print(f"{r['waypoints']:>6} {r['solve_s'] * 1e6:>10.1f} {r['lapack_s'] * 1e6:>10.1f} "
              f"{r['setup_s'] * 1e6:>10.1f} "
              f"{r['dense_s'] * 1e6:>10.1f} {r['relative_error']:>11.2e}")
    if len(rows) >= 2:
        lo, hi = rows[0], rows[-1]
        print(f"ratio N={hi['waypoints']} / N={lo['waypoints']} (N ratio {hi['waypoints'] / lo['waypoints']:.0f}x): "
              f"solve {hi['solve_s'] / lo['solve_s']:.1f}x, lapack {hi['lapack_s'] / lo['lapack_s']:.1f}x, "
              f"dense {hi['dense_s'] / lo['dense_s']:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
