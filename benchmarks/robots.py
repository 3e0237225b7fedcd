"""Planning for third-party arms: example-robot-data's UR5, Kinova, xArm7, Panda, Z1, SO-101.

    pip install example-robot-data
    python benchmarks/robots.py [--problems K] [--robots ur5,kinova] [--scenes table,shelf,walls]

Each robot is loaded from its own URDF (and SRDF, where it has one) with package:// URIs
resolved through `package_path` (example-robot-data's share folder), as a user would load
it. Scenes are written here, scaled by the robot's reach R: `table` (a table top under the
whole workspace, 3 cm below the base), `shelf` (the table and a two-board shelf in front),
`walls` (the table and walls left, right and behind). Start and goal are drawn from a seeded
generator: collision-free, inside the limits, at least 1.5 rad apart, those
whose straight joint-space line collides first. Prints, per robot, the
successes (`Result.success`: the dense check, nothing else), the median planning time (wall and
CPU) and, as a ratio, the shipped Panda's median CPU time on its own problems in the same scenes
(scaled to its reach), planned alternately with the robot's in the same run so that both see
the same machine load; the QPs and exact FCL calls per plan, the collision bodies, their
vertices and the self and world pairs the optimizer checks.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import scopt  # noqa: E402

#: robot -> (URDF, SRDF or None, load_robot keyword arguments), paths inside example-robot-data's robots/
ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", None, {}),
    "ur5_srdf": ("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", {}),
    "kinova": ("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf", {}),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", {}),
    "panda": ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf", {"group": "arm"}),
    "z1": ("z1_description/urdf/z1.urdf", "z1_description/srdf/z1.srdf", {}),
    "so101": ("so_arm_description/urdf/so101.urdf", None, {"tip_link": "gripper_link"}),
}
SCENES = ("table", "shelf", "walls")


def robots_dir() -> Path | None:
    """example-robot-data's robots/ folder (its packages), None when it is not installed."""
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        folder = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots"))
    except (ImportError, PackageNotFoundError):
        return None
    return folder if folder.is_dir() else None


def load(name: str, robots: Path) -> scopt.Robot:
    """One robot of ROBOTS, its package:// URIs resolved from example-robot-data's share folder."""
    urdf, srdf, kwargs = ROBOTS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scopt.RobotModelWarning)  # e.g. Z1's SRDF chain names a link it lacks
        return scopt.load_robot(robots / urdf, srdf=None if srdf is None else robots / srdf,
                                package_path=[robots.parent, robots], **kwargs)


def reach(robot: scopt.Robot, samples: int = 200) -> float:
    """The largest distance (m) of a link origin from the base over seeded configurations."""
    rng = np.random.default_rng(0)
    q = rng.uniform(_lower(robot), _upper(robot), size=(samples, robot.dof))
    frames = robot.forward_kinematics(q)
    return float(np.max(np.linalg.norm(frames[:, :, :3, 3], axis=-1)))


def _sampling_range(robot) -> tuple:
    """(lower, upper) (n,) of the sampled joint values: the limits, at most 2π wide around their middle."""
    finite = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    centre = np.where(finite, (np.where(finite, robot.lower, 0) + np.where(finite, robot.upper, 0)) / 2, 0.0)
    return np.maximum(robot.lower, centre - np.pi), np.minimum(robot.upper, centre + np.pi)


def _lower(robot):
    return _sampling_range(robot)[0]


def _upper(robot):
    return _sampling_range(robot)[1]


def obstacles(scene: str, r: float) -> list:
    """The obstacles of a scene for a robot of reach r (m), base at the origin."""
    box = lambda name, size, pos: scopt.Obstacle.at(name, scopt.Box(size), position=pos)  # noqa: E731
    out = [box("table", (2.4 * r, 2.4 * r, 0.04), (0.4 * r, 0.0, -0.05))]  # top at z = -0.03
    if scene == "shelf":
        x, depth, width, height = 0.75 * r, 0.3 * r, 1.0 * r, 1.1 * r
        out += [box("shelf_left", (depth, 0.02, height), (x, width / 2, height / 2 - 0.03)),
                box("shelf_right", (depth, 0.02, height), (x, -width / 2, height / 2 - 0.03)),
                box("shelf_board", (depth, width, 0.02), (x, 0.0, 0.45 * r)),
                box("shelf_top", (depth, width, 0.02), (x, 0.0, height - 0.03))]
    elif scene == "walls":
        out += [box("wall_left", (2.0 * r, 0.04, 1.5 * r), (0.3 * r, 0.7 * r, 0.72 * r)),
                box("wall_right", (2.0 * r, 0.04, 1.5 * r), (0.3 * r, -0.7 * r, 0.72 * r)),
                box("wall_back", (0.04, 1.4 * r, 1.5 * r), (-0.55 * r, 0.0, 0.72 * r))]
    elif scene != "table":
        raise ValueError(f"unknown scene {scene!r}; scenes: {', '.join(SCENES)}")
    return out


def problems(robot: scopt.Robot, scene: str, count: int, seed: int = 0, walk: int = 60, candidates: int = 60) -> list:
    """`count` problems in `scene`: seeded start/goal pairs, collision-free.

    Uniform samples of a 6-DOF arm are rarely free (the arm folds into itself or the table),
    so the states come from a seeded random walk (`walk` steps) through free space from the
    first free sample; of `candidates` pairs, those whose straight line collides come first."""
    world = scopt.CollisionWorld(robot, obstacles(scene, reach(robot)))
    rng = np.random.default_rng(seed)
    lo, hi = _lower(robot), _upper(robot)
    current = None
    for _ in range(100):
        q = rng.uniform(lo, hi, size=(256, robot.dof))
        free = q[world.is_collision_free(q, margin=0.0)]
        if len(free):
            current = free[0]
            break
    if current is None:
        return []
    states = [current]
    for _ in range(walk):
        steps = np.clip(current + rng.normal(0.0, 0.6, size=(32, robot.dof)), lo, hi)
        free = steps[world.is_collision_free(steps, margin=0.0)]
        if len(free):
            current = free[0]
            states.append(current)
    pairs = [(i, j) for i in range(len(states)) for j in range(i + 1, len(states))
             if np.linalg.norm(states[j] - states[i]) >= 1.5]
    pairs = [pairs[k] for k in rng.permutation(len(pairs))]
    blocked, clear = [], []  # pairs whose straight line collides come first: those need planning
    for i, j in pairs[:candidates]:
        problem = scopt.Problem(robot, world, states[i], states[j])
        line = np.linspace(states[i], states[j], 24)
        (clear if world.is_collision_free(line).all() else blocked).append(problem)
        if len(blocked) >= count:
            break
    out = (blocked + clear)[:count]
    for k, problem in enumerate(out):
        problem.name = f"{robot.name}/{scene}/{k}"
    return out


def mesh_summary(robot: scopt.Robot) -> str:
    """Decomposed meshes, their worst protrusion and under-coverage (mm), the conversion time (s)."""
    conversions = [c for cs in robot.mesh_conversions.values() for c in cs]
    parts = [c for c in conversions if c.method == "decomposition"]
    if not parts:
        return f"{len(conversions)} hulls"
    return (f"{len(parts)}/{len(conversions)} decomposed, protrusion max {max(c.protrusion for c in parts) * 1e3:.2f}, "
            f"uncovered max {max(c.coverage_gap for c in parts) * 1e3:.1f} p99 {max(c.coverage_p99 for c in parts) * 1e3:.1f}, "
            f"conversion {sum(c.seconds for c in conversions):.0f} s of CPU per process (cached or not)")


def hull_vertices(robot: scopt.Robot) -> tuple:
    """(median, max) vertex count of the robot's convex collision bodies (0, 0 without any)."""
    counts = [len(b.shape.vertices) for b in robot.collision_bodies if hasattr(b.shape, "vertices")]
    return (int(statistics.median(counts)), max(counts)) if counts else (0, 0)


def pair_counts(robot: scopt.Robot, scene: str) -> tuple:
    """(self pairs, world pairs) of collision bodies the optimizer checks in `scene`."""
    world = scopt.CollisionWorld(robot, obstacles(scene, reach(robot)))
    return len(world.self_pairs), len(world.world_pairs)


def _row(name: str, robot: scopt.Robot, load_s: float, results: list, blocked: int, reference: list, scenes) -> str:
    """One table row: the robot's successes, times and work next to the reference's in the same run."""
    times = [r.metrics["planning_time_s"] for r in results]
    cpu = [r.metrics["cpu_s"] for r in results]
    ref_cpu = [r.metrics["cpu_s"] for r in reference]
    qps = [r.metrics.get("qp_solves_all_attempts", 0) for r in results]
    calls = [r.metrics.get("exact_distance_calls", 0) for r in results]
    collision = sum(r.metrics.get("timings", {}).get("collision_s", 0.0) for r in results) / max(sum(times), 1e-9)
    clear = [r.metrics["min_distance_m"] * 1000 for r in results if r.success]
    selfp, worldp = pair_counts(robot, scenes[0])
    median = statistics.median(times)
    cpu_median, ref_median = statistics.median(cpu), statistics.median(ref_cpu) if ref_cpu else float("nan")
    vmed, vmax = hull_vertices(robot)
    return (f"{name:<10} {robot.dof:>3} {load_s:>7.2f} {reach(robot):>7.2f} {sum(r.success for r in results):>4}/{len(results):<3}"
            f" {blocked:>5} {median:>7.2f} {cpu_median:>7.2f} {ref_median:>7.2f} {cpu_median / ref_median:>6.2f} {max(times):>6.2f}"
            f" {statistics.median(qps):>5.0f} {statistics.median(calls):>7.0f} {collision:>5.0%}"
            f" {len(robot.collision_bodies):>6} {vmed:>4}/{vmax:<4} {selfp:>5} {worldp:>5}"
            f"  {min(clear) if clear else float('nan'):.1f}; {mesh_summary(robot)}")


def _timed_plan(problem) -> scopt.Result:
    """`scopt.plan(problem)` with its CPU seconds in `metrics["cpu_s"]` (less noisy than wall time on a shared machine)."""
    t0 = time.process_time()
    result = scopt.plan(problem)
    result.metrics["cpu_s"] = time.process_time() - t0
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problems", type=int, default=4, help="problems per robot and scene (default 4)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated (default: all)")
    parser.add_argument("--scenes", default=",".join(SCENES), help="comma-separated (default: all)")
    parser.add_argument("--hulls", action="store_true", help="convex hulls only (SCOPT_MESH_DECOMPOSITION=off)")
    parser.add_argument("--reference", default="panda",
                        help="shipped robot planned in the same scenes, alternating with each robot (default panda; "
                             "'none' for no reference)")
    args = parser.parse_args(argv)
    if args.hulls:
        import os

        os.environ["SCOPT_MESH_DECOMPOSITION"] = "off"
    robots = robots_dir()
    if robots is None:
        print("example-robot-data is not installed (pip install example-robot-data)", file=sys.stderr)
        return 2
    scenes = args.scenes.split(",")
    reference_problems = []
    if args.reference != "none":
        reference = scopt.load_robot(args.reference)
        reference_problems = [p for scene in scenes for p in problems(reference, scene, args.problems)]
    print(f"reference: shipped {args.reference} ({len(reference_problems)} problems), planned alternating with each "
          "robot's; med s: median wall time; cpu s: median CPU time (time.process_time) of one plan; ratio = cpu s / "
          "the reference's median CPU time in the same run; QPs, calls: median per problem (all attempts); "
          "coll: collision share of the planning time; verts: median/max vertices per body; pairs: self, world "
          f"(scene {scenes[0]})", flush=True)
    print(f"{'robot':<10} {'dof':>3} {'load s':>7} {'reach':>7} {'success':>8} {'lineh':>5} {'med s':>7} {'cpu s':>7} {'ref cpu':>7}"
          f" {'ratio':>6} {'max s':>6} {'QPs':>5} {'calls':>7} {'coll':>5} {'bodies':>6} {'verts':>9} {'selfp':>5}"
          f" {'wldp':>5}  clearance min mm; meshes", flush=True)
    for name in args.robots.split(","):
        t0 = time.perf_counter()
        robot = load(name, robots)
        load_s = time.perf_counter() - t0
        own = [p for scene in scenes for p in problems(robot, scene, args.problems)]
        if not own:
            print(f"{name:<10} no collision-free states found")
            continue
        results, reference_results, blocked = [], [], 0
        for k, problem in enumerate(own):
            line = np.linspace(problem.start, problem.goal, 32)
            blocked += not scopt.validate(problem, line).valid
            result = _timed_plan(problem)
            results.append(result)
            if not result.success:
                print(f"  {problem.name}: {result.status}: {result.message[:150]}")
            if k < len(reference_problems):
                reference_results.append(_timed_plan(reference_problems[k]))
        for problem in reference_problems[len(own):]:
            reference_results.append(_timed_plan(problem))
        print(_row(name, robot, load_s, results, blocked, reference_results, scenes), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
