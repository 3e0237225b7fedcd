"""Benchmark: MotionBenchMaker problems planned against simulated depth clouds of their obstacles.

    python benchmarks/point_clouds.py [--data ../shared/data/mbm-dev] [--limit N] [--ids 0003,0007]
                                      [--resolution 0.01] [--noise 0.0] [--fit cells] [--unseen 0.01]
                                      [--scenarios box_panda,cage_panda] [--unknown occupied] [--json out.json]
                                      [--camera-distance 1.2] [--elevation 1.3,0.3,1.3] [--spread 100]
                                      [--fov 87] [--pixels 848x480] [--wrist 0.4] [--repeat 1]
    python benchmarks/point_clouds.py --speed-check      # the 100,000-point cloud against its primitives (the box)
    python benchmarks/point_clouds.py --speed-check --scenarios all   # ... of problem 0001 of every scenario
    python benchmarks/point_clouds.py --octree-check     # fcl.OcTree against the merged boxes, per query

For each problem: three simulated depth cameras (`scopt.sensors.cameras_around`, each a
RealSense D435 in its 848 x 480 depth mode, 87 degrees: `scopt.sensors.REALSENSE_D435`;
`--fov`, `--pixels` change them), 1.2 m (`CAMERA_DISTANCE`) from the obstacles' centroid on a 100 degree arc
facing the robot: the outer two 1.3 m above the centroid, the middle one 0.3 m, so that
both the tops and the undersides of tables are seen; `--camera-distance`, `--elevation` (one height per camera),
`--spread` change them; `--wrist D` adds a fourth, a wrist camera D m back from the grasp
along its approach axis, looking at it) see the obstacles (a map made with the robot out of the way;
`--robot-in-view`: the robot at its start too, which hides what is behind it); the cloud
(thinned to one point per 5 mm) gets the space no camera saw by the `--unknown` rule
(default occupied: every unknown cell inside the seen obstacles' extent; `near`: the unseen
cells within `--unseen` of an obstacle cell; none where the robot stands at the start or
the goal), becomes a `scopt.PointCloud` at `--resolution` (whole cells by default),
self-filtered (1 cm padding) at the start, and replaces the primitives. The plan
is made against the cloud and checked with the dense check against the true primitives.
Prints valid % (against the truth), false successes (success against the cloud while
penetrating the truth by more than the resolution), and the median planning time against
the primitives in the same run, with their ratio, in wall time and in this process's CPU
time (less disturbed by other jobs on a shared machine); with `--repeat N`, each the least of
N runs of the same (deterministic) plan.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import scopt  # noqa: E402
from scopt.point_cloud import PointCloud, robot_mask  # noqa: E402
from scopt.options import parse_option_assignments  # noqa: E402
from scopt.problem import Problem  # noqa: E402
from scopt.scenes import load_scene  # noqa: E402
from scopt.sensors import (  # noqa: E402
    REALSENSE_D435, DepthCamera, cameras_around, simulate_cloud, simulate_scan, thin_cloud, unknown_points, unseen_points)

sys.path.insert(0, str(REPO / "benchmarks"))
from mbm import find_problems  # noqa: E402

#: unobserved cells within this many cells (of the resolution) of an observed obstacle cell are
#: occupied (the `--unknown near` rule)
UNSEEN_CELLS = 1
#: the cameras' horizontal field of view (degrees) and pixels: a RealSense D435's depth mode
D435_FOV = float(np.degrees(REALSENSE_D435["fov"]))
D435_PIXELS = (REALSENSE_D435["width"], REALSENSE_D435["height"])
#: m: the cameras' horizontal distance from the obstacles' centroid. Swept on the 70 mbm-dev
#: problems (valid against the truth): 1.0 m 64/70 (too close to see the tables' extent), 1.2 m
#: 70/70, 1.3 m 70/70, 1.4 m 69/70, 1.6 m 65/70 (too far and low to see into the lidded box);
#: chosen on these problems (docs/point_clouds.md), so the hidden ones may sit differently.
CAMERA_DISTANCE = 1.2
#: how unobserved space counts (`--unknown`): occupied inside the seen obstacles' extent, occupied
#: only next to an obstacle cell, or free
UNKNOWN_RULES = ("occupied", "near", "free")
#: how the space the robot hides from the cameras counts (`--robot-shadow`), with `--unknown occupied`:
#: unknown (so occupied), free, or occupied only next to an obstacle cell (the "near" rule)
ROBOT_SHADOW_RULES = ("occupied", "free", "near")


def sensed_cloud(problem, resolution=0.01, noise=0.0, seed=0, fit="cells", padding=0.01, spacing=0.005,
                 shadow=0.0, unseen=None, spread=100.0, elevation=(1.3, 0.3, 1.3), unknown="occupied",
                 robot_shadow="occupied", sample=None, unknown_depth=None, robot_in_view=False,
                 distance=CAMERA_DISTANCE, wrist=None, fov=D435_FOV, pixels=D435_PIXELS) -> PointCloud:
    """The simulated depth cloud of a problem's obstacles (and its robot at the start, then
    self-filtered) as a PointCloud. Cameras: one per `elevation` (m above the obstacles'
    centroid) on an arc of `spread` degrees, `distance` (m) from the centroid horizontally,
    facing the robot; with `wrist` (m), also `wrist_camera`. Unobserved space by the `unknown` rule:

    - "occupied" (default): every cell inside the extent of the seen obstacle cells (their
      bounding box, one cell wider) that no camera ray crossed is occupied
      (`scopt.sensors.unknown_points`); with `robot_shadow="free"`, the space the robot
      hides from a camera (behind its own points) counts as seen free; with `unknown_depth`
      (m), only the unknown cells that deep behind an obstacle point along its ray;
    - "near": only the unobserved cells within `unseen` (m; default UNSEEN_CELLS cells) of an
      obstacle cell (`scopt.sensors.unseen_points`);
    - "free": what no camera saw is free (MoveIt's octomap).

    Either fill leaves out the cells where the robot stands at the start and at a joint goal
    (within the self filter's `padding`): the task says the robot can be there. `sample`:
    keep that many of the cameras' obstacle points (seeded), before the fill. `robot_in_view`
    False (default): the cameras see the obstacles only (a map made with the robot out of the
    way, as the task's ray casting against the scene's primitives is), so the robot hides
    nothing; True: they see the robot at its start too, which the self filter then removes,
    and the robot's shadow is unknown space (`robot_shadow`)."""
    if unknown not in UNKNOWN_RULES or robot_shadow not in ROBOT_SHADOW_RULES:
        raise ValueError(f"unknown = {unknown!r} (one of {UNKNOWN_RULES}), robot_shadow = {robot_shadow!r}")
    unseen = UNSEEN_CELLS * resolution if unseen is None else unseen
    placed = [(o.shape, o.pose) for o in problem.world.obstacles]
    robot = []
    if robot_in_view:
        frames = problem.robot.kinematics(problem.start[None]).frames[0]
        robot = [(b.shape, frames[b.link_index] @ b.origin) for b in problem.robot.collision_bodies]
    centre = np.mean([o.pose[:3, 3] for o in problem.world.obstacles], axis=0)
    model = dict(width=int(pixels[0]), height=int(pixels[1]), fov=np.radians(fov))
    cameras = cameras_around(centre, len(elevation), distance=distance, elevation=elevation, spread=np.radians(spread),
                             **model)
    if wrist is not None:
        cameras.append(wrist_camera(problem, wrist, **model))
    if unknown == "occupied":
        scan = simulate_scan(placed + robot, cameras, noise=noise, seed=seed)
        points = thin_cloud(scan.hits, spacing)
        obstacle = ~robot_mask(problem.robot, problem.start, points, padding)
        on_robot = np.zeros(len(scan.points), bool)
        on_robot[np.nonzero(scan.returned)[0]] = robot_mask(problem.robot, problem.start, scan.hits, padding)
        cells = np.floor(points[obstacle] / resolution)
        bounds = np.stack([cells.min(axis=0) - 1, cells.max(axis=0) + 2]) * resolution
        fill = unknown_points(scan.points, scan.origins, resolution, bounds, occupied=~on_robot,
                              returned=scan.returned, see_through=on_robot if robot_shadow != "occupied" else None,
                              depth=unknown_depth, near=unseen if robot_shadow == "near" else 0.0)
        points = np.concatenate([_sample(points[obstacle], sample), _outside_robot(problem, fill, padding)])
    else:
        points, origins = simulate_cloud(placed + robot, cameras, noise=noise, seed=seed, shadow=shadow,
                                         with_origins=True)
        points, kept = thin_cloud(points, spacing, return_index=True)
        obstacle = ~robot_mask(problem.robot, problem.start, points, padding)
        fill = np.zeros((0, 3))
        if unknown == "near" and unseen > 0:
            fill = _outside_robot(problem, unseen_points(points, origins[kept], resolution, unseen, obstacle), padding)
        points = np.concatenate([_sample(points[obstacle], sample), fill])
    return PointCloud(points, resolution, "cloud", fit=fit).without_robot(problem.robot, problem.start, padding)


def wrist_camera(problem, distance: float, **kwargs) -> DepthCamera:
    """The view of the grasp before it: a camera `distance` (m) back from the robot's tool point
    at the goal (its last link's frame: the Panda's panda_grasptarget) along the tool's approach
    axis (its z), looking at that point, as a wrist camera sees the object from a pre-grasp pose."""
    if problem.pose_goal is not None:
        raise ValueError("the wrist view needs a joint goal")
    tool = problem.robot.kinematics(problem.goal[None]).frames[0][-1]
    return DepthCamera.looking_at(tool[:3, 3] - distance * tool[:3, 2], tool[:3, 3], **kwargs)


def _sample(points: np.ndarray, count) -> np.ndarray:
    """`count` of the points (P, 3), drawn with a seeded generator (with replacement if fewer); all with None."""
    if count is None:
        return points
    return points[np.random.default_rng(0).choice(len(points), count, replace=len(points) < count)]


def _outside_robot(problem, fill: np.ndarray, padding: float) -> np.ndarray:
    """The fill points (U, 3) not within `padding` of the robot at its start or joint goal: an
    inferred cell never overrules the task."""
    fill = fill[~robot_mask(problem.robot, problem.start, fill, padding)]
    if problem.pose_goal is None:
        fill = fill[~robot_mask(problem.robot, problem.goal, fill, padding)]
    return fill


def _in_scenarios(problems, names: str) -> list:
    """The (scenario, scene, request) problems of the comma-separated scenario `names`, in that order."""
    order = names.split(",")
    return sorted((p for p in problems if p[0] in order), key=lambda p: order.index(p[0]))


def cloud_problem(problem, cloud: PointCloud) -> Problem:
    """The problem with its obstacles replaced by the cloud."""
    return Problem(problem.robot, problem.world.with_obstacles([cloud]), problem.start, problem.goal,
                   dict(problem.options), problem.name + " (cloud)", problem.source)


def camera_options(args) -> dict:
    """The cameras' `sensed_cloud` arguments from the command line."""
    return dict(distance=args.camera_distance, elevation=args.elevation, spread=args.spread, wrist=args.wrist,
                fov=args.fov, pixels=args.pixels)


def timed_plan(problem, repeat: int = 1, options=None):
    """(result, CPU s) of planning `problem`, the least CPU and wall time of `repeat` runs, each
    from an empty memo (a plan is deterministic: every run gives the same trajectory, so the
    least time is the least disturbed by other jobs on a shared machine; the result's
    planning_time_s is set to the least wall time)."""
    best_cpu, best_wall, result = np.inf, np.inf, None
    for _ in range(max(1, repeat)):
        problem.world.forget()
        cpu = time.process_time()
        run = scopt.plan(problem, **(options or {}))
        cpu = time.process_time() - cpu
        if result is not None and not np.array_equal(run.positions, result.positions):
            warnings.warn(f"{problem.name}: two plans of the same problem differ; the first one's time is kept")
            break
        best_cpu, best_wall = min(best_cpu, cpu), min(best_wall, run.metrics["planning_time_s"])
        result = result or run
    result.metrics["planning_time_s"] = best_wall
    return result, best_cpu


def run_problem(scenario, scene, request, args) -> dict:
    truth = load_scene(scene, request=request)
    t = time.perf_counter()
    cloud = sensed_cloud(truth, args.resolution, args.noise, fit=args.fit, shadow=args.shadow, unseen=args.unseen,
                         unknown=args.unknown, robot_shadow=args.robot_shadow, unknown_depth=args.unknown_depth,
                         robot_in_view=args.robot_in_view, **camera_options(args))
    sensed = cloud_problem(truth, cloud)
    build_s = time.perf_counter() - t
    primitive, primitive_cpu = timed_plan(truth, args.repeat, args.options)
    result, cloud_cpu = timed_plan(sensed, args.repeat, args.options)
    check = scopt.validate(truth, result.positions)
    return {
        "scenario": scenario, "problem": scene.stem, "points": len(cloud.points), "boxes": len(cloud.boxes()),
        "cloud_build_s": build_s, "cloud_success": result.success, "cloud_time_s": result.metrics["planning_time_s"],
        "cloud_cpu_s": cloud_cpu, "cloud_qp_solves": result.metrics.get("qp_solves_all_attempts", 0),
        "cloud_attempts": result.metrics.get("attempts", 0), "cloud_exact_calls": result.metrics.get("exact_distance_calls", 0),
        "true_valid": bool(result.success and check.valid), "true_min_distance_m": check.min_distance,
        "false_success": bool(result.success and check.min_distance < -args.resolution),
        "primitive_success": primitive.success, "primitive_time_s": primitive.metrics["planning_time_s"],
        "primitive_cpu_s": primitive_cpu, "primitive_qp_solves": primitive.metrics.get("qp_solves_all_attempts", 0),
        "primitive_attempts": primitive.metrics.get("attempts", 0),
    }


def speed_check(args) -> int:
    """100,000-point clouds (the cameras' obstacle points, drawn from a 4 mm thinning, and the
    unknown fill of the scan), each planned against its primitives and against the cloud: by
    default box_panda/0001 (the box, where no camera sees in: the hard case); `--scenarios`
    and `--ids` choose others, e.g. `--scenarios all` for problem 0001 of every scenario."""
    ids = set(args.ids.split(",")) if args.ids else {"0001"}
    wanted = args.scenarios or "box_panda"
    problems = find_problems(args.data, ids=ids)
    if wanted != "all":
        problems = _in_scenarios(problems, wanted)
    ratios, cpu_ratios = [], []
    for scenario, scene, request in problems:
        truth = load_scene(scene, request=request)
        cloud = sensed_cloud(truth, args.resolution, spacing=0.004, shadow=args.shadow, unseen=args.unseen,
                             fit=args.fit, unknown=args.unknown, robot_shadow=args.robot_shadow, sample=100_000,
                             unknown_depth=args.unknown_depth, robot_in_view=args.robot_in_view,
                             **camera_options(args))
        sensed = cloud_problem(truth, cloud)
        primitive, primitive_cpu = timed_plan(truth, args.repeat, args.options)
        result, cloud_cpu = timed_plan(sensed, args.repeat, args.options)
        ratio = result.metrics["planning_time_s"] / primitive.metrics["planning_time_s"]
        ratios.append(ratio)
        cpu_ratios.append(cloud_cpu / primitive_cpu)
        valid = result.success and scopt.validate(truth, result.positions).valid
        print(f"{scenario}/{scene.stem}: 100000 camera points ({len(cloud.points)} with the unknown fill), "
              f"{len(cloud.boxes())} boxes; primitives "
              f"{primitive.metrics['planning_time_s']:.2f} s ({primitive.success}), cloud "
              f"{result.metrics['planning_time_s']:.2f} s ({result.success}, "
              f"{'valid' if valid else 'not valid'} against the primitives), ratio {ratio:.2f} (target <= 3); "
              f"CPU {primitive_cpu:.2f} s and {cloud_cpu:.2f} s, ratio {cloud_cpu / primitive_cpu:.2f}; "
              f"QP solves {primitive.metrics.get('qp_solves_all_attempts')} and "
              f"{result.metrics.get('qp_solves_all_attempts')}", flush=True)
    if len(ratios) > 1:
        print(f"{len(ratios)} problems: median ratio {np.median(ratios):.2f} wall, {np.median(cpu_ratios):.2f} CPU "
              f"(range {min(cpu_ratios):.2f}-{max(cpu_ratios):.2f} CPU)")
    return 0


def octree_check(args) -> int:
    """fcl.OcTree against the merged boxes: distance queries of the Panda's bodies at 30
    configurations around the start of box_panda/0001, against that problem's cloud (the
    boxes through the world's nearest-box query)."""
    import fcl

    from scopt.octomap import encode_octree
    from scopt.point_cloud import voxel_cells

    problems = find_problems(args.data, ids={"0001"})
    scenario, scene, request = next(p for p in problems if p[0].startswith("box"))
    truth = load_scene(scene, request=request)
    cloud = sensed_cloud(truth, args.resolution, fit="cells")
    cells, _ = voxel_cells(cloud.points, args.resolution)
    t = time.perf_counter()
    tree = fcl.OcTree(args.resolution, data=np.frombuffer(encode_octree(cells), np.int8).tolist())
    build_s = time.perf_counter() - t
    tree_object = fcl.CollisionObject(tree, fcl.Transform())
    world = truth.world.with_obstacles([cloud])
    request_fcl = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    q = truth.start + np.random.default_rng(0).normal(0, 0.3, (30, len(truth.start)))
    poses = world.body_poses(truth.robot.kinematics(q).frames)
    bodies = [fcl.CollisionObject(b.shape.to_fcl(), fcl.Transform()) for b in truth.robot.collision_bodies]
    t = time.perf_counter()
    for m in range(len(q)):
        for b, body in enumerate(bodies):
            body.setRotation(poses[m, b, :3, :3])
            body.setTranslation(poses[m, b, :3, 3])
            fcl.distance(body, tree_object, request_fcl, fcl.DistanceResult())
    tree_ms = 1000 * (time.perf_counter() - t) / (len(q) * len(bodies))
    t = time.perf_counter()
    pairs = world.distances(q, query_distance=0.05, self_collision=False)
    boxes_ms = 1000 * (time.perf_counter() - t) / (len(q) * len(bodies))
    print(f"{scenario}/{scene.stem}: {len(cloud.points)} points, {len(cells)} cells, {len(world.obstacles)} boxes; "
          f"octree built in {build_s:.2f} s")
    print(f"fcl.OcTree: {tree_ms:.3f} ms per body query (nearest cell only; -1 and no normal when penetrating)")
    print(f"boxes     : {boxes_ms:.3f} ms per body query (the nearest box within 5 cm: {len(pairs)} rows, exact depth)")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    parser.add_argument("--limit", type=int, default=None, help="first N problems of each scenario")
    parser.add_argument("--ids", default=None, help="only these problem numbers, comma-separated")
    parser.add_argument("--scenarios", default=None, help="only these scenarios (folder names), comma-separated, "
                                                          "in this order (with --speed-check: 'all' for every one)")
    parser.add_argument("--resolution", type=float, default=0.01)
    parser.add_argument("--noise", type=float, default=0.0, help="depth noise, standard deviation, m")
    parser.add_argument("--fit", default="cells", choices=("points", "cells"))
    parser.add_argument("--shadow", type=float, default=0.0, help="occupied depth behind each seen point, m")
    parser.add_argument("--unseen", type=float, default=None,
                        help="unobserved space within this of an obstacle cell is occupied, m (default: one cell, the "
                             "resolution; 0: unobserved space is free)")
    parser.add_argument("--unknown", default="occupied", choices=UNKNOWN_RULES,
                        help="unobserved space: occupied inside the seen obstacles' extent (default), occupied next "
                             "to an obstacle cell only (--unseen sets how near), or free")
    parser.add_argument("--robot-shadow", default="occupied", choices=ROBOT_SHADOW_RULES,
                        help="with --unknown occupied: the space the robot hides from the cameras")
    parser.add_argument("--unknown-depth", type=float, default=None,
                        help="with --unknown occupied: only the unknown space this deep behind a seen obstacle point, m "
                             "(default: all of it inside the seen obstacles' extent)")
    parser.add_argument("--robot-in-view", action="store_true",
                        help="the cameras also see the robot at its start (then self-filtered), which hides what is "
                             "behind it (default: the obstacles only, a map made with the robot out of the way)")
    parser.add_argument("--camera-distance", type=float, default=CAMERA_DISTANCE, help="cameras' horizontal distance from "
                                                                           "where they look, m")
    parser.add_argument("--elevation", type=lambda v: tuple(float(x) for x in v.split(",")), default=(1.3, 0.3, 1.3),
                        help="the arc cameras' heights above where they look, m, comma-separated, one per camera")
    parser.add_argument("--wrist", type=float, default=None,
                        help="a wrist camera this far (m) back from the tool at the goal along its approach axis")
    parser.add_argument("--fov", type=float, default=D435_FOV, help="the cameras' horizontal field of view, degrees")
    parser.add_argument("--pixels", type=lambda v: tuple(int(x) for x in v.split("x")), default=D435_PIXELS,
                        help="the cameras' image size, WIDTHxHEIGHT")
    parser.add_argument("--spread", type=float, default=100.0, help="the cameras' arc, degrees")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--repeat", type=int, default=1,
                        help="plan each problem this many times and keep the least time (plans are deterministic)")
    parser.add_argument("--speed-check", action="store_true", help="the 100,000-point check only")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="planner options for both plans (as scopt plan --set)")
    parser.add_argument("--octree-check", action="store_true", help="fcl.OcTree against the boxes, per query")
    args = parser.parse_args(argv)
    args.options = parse_option_assignments(args.set)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    if args.speed_check:
        return speed_check(args)
    if args.octree_check:
        return octree_check(args)
    ids = set(args.ids.split(",")) if args.ids else None
    rows = []
    problems = find_problems(args.data, args.limit, ids)
    if args.scenarios:
        problems = _in_scenarios(problems, args.scenarios)
    for scenario, scene, request in problems:
        r = run_problem(scenario, scene, request, args)
        rows.append(r)
        print(f"{scenario:24s} {scene.stem:10s} {r['points']:7d} pts {r['boxes']:5d} boxes  cloud "
              f"{'ok  ' if r['cloud_success'] else 'FAIL'} {r['cloud_time_s']:7.2f} s  truth "
              f"{'valid' if r['true_valid'] else 'INVALID'} {1000 * r['true_min_distance_m']:6.1f} mm  primitives "
              f"{'ok  ' if r['primitive_success'] else 'FAIL'} {r['primitive_time_s']:6.2f} s"
              + ("  FALSE SUCCESS" if r["false_success"] else ""), flush=True)
        if args.json:  # after every problem: a long run stopped early keeps what it measured
            args.json.write_text(json.dumps(rows, indent=1))
    n = len(rows)
    valid = sum(r["true_valid"] for r in rows)
    t_cloud = np.median([r["cloud_time_s"] for r in rows])
    t_prim = np.median([r["primitive_time_s"] for r in rows])
    print(f"\n{n} problems: valid against the true primitives {valid}/{n} ({100 * valid / n:.0f} %), "
          f"false successes {sum(r['false_success'] for r in rows)}, primitives succeeded "
          f"{sum(r['primitive_success'] for r in rows)}/{n}")
    print(f"median planning time: cloud {t_cloud:.2f} s, primitives {t_prim:.2f} s, ratio {t_cloud / t_prim:.2f} "
          f"(target <= 3); median boxes {np.median([r['boxes'] for r in rows]):.0f}, points "
          f"{np.median([r['points'] for r in rows]):.0f}")
    c_cloud = np.median([r["cloud_cpu_s"] for r in rows])
    c_prim = np.median([r["primitive_cpu_s"] for r in rows])
    ratios = np.array([r["cloud_cpu_s"] / r["primitive_cpu_s"] for r in rows])
    print(f"median CPU time (this process; robust to other load): cloud {c_cloud:.2f} s, primitives {c_prim:.2f} s, "
          f"ratio {c_cloud / c_prim:.2f}; per-problem CPU ratio median {np.median(ratios):.2f}, p90 "
          f"{np.percentile(ratios, 90):.2f}; QP solves median cloud {np.median([r['cloud_qp_solves'] for r in rows]):.0f}, "
          f"primitives {np.median([r['primitive_qp_solves'] for r in rows]):.0f}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
