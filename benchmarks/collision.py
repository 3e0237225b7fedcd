"""Benchmark: signed distances of a 32-waypoint Panda trajectory in a MotionBenchMaker bookshelf.

    python benchmarks/collision.py [--data ../shared/data/mbm-dev] [--repeats 50]

Times (median of repeats) the discrete query (all links vs world plus self, every waypoint),
the swept query (every segment), and counts the exact FCL calls each makes. The trajectory is
the straight joint-space line from start to goal, which passes close to the shelf.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scopt.scenes import load_scene  # noqa: E402


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--scene", default="bookshelf_small_panda/scene0001")
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--query", type=float, default=0.05, help="query distance, m (margin + buffer)")
    args = parser.parse_args(argv)
    scene = args.data / f"{args.scene}.yaml"
    if not scene.is_file():
        print(f"no scene at {scene} (give --data)", file=sys.stderr)
        return 2
    problem = load_scene(scene, request=Path(str(scene).replace("scene0", "request0")))
    world, robot = problem.world, problem.robot
    Q = np.linspace(problem.start, problem.goal, 32)
    t_fk, kin = timed(lambda: robot.kinematics(Q), args.repeats)
    frames = kin.frames
    world.exact_calls = 0
    t_discrete, d = timed(lambda: world.distances_from_frames(frames, args.query), args.repeats)
    calls_discrete = world.exact_calls // args.repeats
    world.exact_calls = 0
    t_swept_plain, s = timed(lambda: world.swept_distances_from_frames(frames, args.query), args.repeats)
    calls_swept_plain = world.exact_calls // args.repeats
    world.exact_calls = 0
    t_swept, s2 = timed(lambda: world.swept_distances_from_frames(frames, args.query, discrete=(d, args.query)), args.repeats)
    calls_swept = world.exact_calls // args.repeats
    pairs = len(world.world_pairs) + len(world.self_pairs)
    print(f"scene {args.scene}: {len(world.obstacles)} obstacles, {len(world.body_indices)} robot bodies, "
          f"{len(world.world_pairs)} world + {len(world.self_pairs)} self pairs per state "
          f"({pairs * 32} pair-states), query distance {args.query} m, median of {args.repeats}")
    print(f"  forward kinematics (32 x {len(robot.link_names)} frames)   {1000 * t_fk:8.3f} ms")
    print(f"  discrete, 32 waypoints, world + self          {1000 * t_discrete:8.3f} ms   "
          f"{calls_discrete:5d} exact FCL calls, {len(d)} pairs reported")
    print(f"  swept, 31 segments, world (sphere prefilter)  {1000 * t_swept_plain:8.3f} ms   "
          f"{calls_swept_plain:5d} exact FCL calls, {len(s)} pairs reported")
    print(f"  swept, with the discrete lower bounds         {1000 * t_swept:8.3f} ms   "
          f"{calls_swept:5d} exact FCL calls, {len(s2)} pairs reported")
    return 0


if __name__ == "__main__":
    sys.exit(main())
