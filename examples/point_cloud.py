"""Plan around what a depth camera saw, then check the plan against the real objects.

    python examples/point_cloud.py [--noise 0.002] [--unknown free]

The cluttered table of scenes/panda_tabletop.yaml is seen by three simulated depth cameras
(RealSense D435s in their 848 x 480 depth mode; ray casting against its boxes, cylinders
and sphere, and against the robot at its start); the points become a `scopt.PointCloud`
(1 cm cells merged into boxes), the robot's own points are filtered out, and the plan is
made against the cloud alone. What no camera saw
inside the extent of the seen obstacles counts as occupied (`scopt.sensors.unknown_points`;
`--unknown free` leaves it free, as MoveIt does), except where the robot stands at the
start and the goal. The dense check then certifies the plan against the cloud and,
separately, against the true primitives. Lengths in m.
"""

import argparse
import time
from pathlib import Path

import scopt
import numpy as np

from scopt.point_cloud import robot_mask
from scopt.sensors import REALSENSE_D435, cameras_around, simulate_scan, thin_cloud, unknown_points

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--noise", type=float, default=0.0, help="depth noise, standard deviation, m")
    parser.add_argument("--unknown", choices=("occupied", "free"), default="occupied",
                        help="what no camera saw, inside the extent of what they saw")
    args = parser.parse_args()
    truth = scopt.load_scene(SCENES / "panda_tabletop.yaml")
    robot = truth.robot

    # What the cameras see: the obstacles and the robot itself at the start.
    frames = robot.kinematics(truth.start[None]).frames[0]
    seen = [(o.shape, o.pose) for o in truth.world.obstacles]
    seen += [(b.shape, frames[b.link_index] @ b.origin) for b in robot.collision_bodies]
    table = next(o for o in truth.world.obstacles if o.name == "table")
    cameras = cameras_around(table.pose[:3, 3], 3, **REALSENSE_D435)  # 848 x 480 pixels, 87 degrees
    scan = simulate_scan(seen, cameras, noise=args.noise, seed=0)  # every pixel's ray, returned or not
    points = thin_cloud(scan.hits, 0.005)
    padding = 0.03
    if args.unknown == "occupied":
        on_robot = np.zeros(len(scan.points), bool)  # the robot's own rays carve free space and occupy nothing
        on_robot[scan.returned] = robot_mask(robot, truth.start, scan.hits, padding)
        cells = np.floor(scan.points[scan.returned & ~on_robot] / 0.01)
        bounds = np.stack([cells.min(axis=0) - 1, cells.max(axis=0) + 2]) * 0.01
        fill = unknown_points(scan.points, scan.origins, 0.01, bounds, occupied=~on_robot, returned=scan.returned)
        fill = fill[~robot_mask(robot, truth.goal, fill, padding)]  # the task says the robot stands there
        print(f"{len(fill)} unknown cells counted as occupied")
        points = np.concatenate([points, fill])

    cloud = scopt.PointCloud(points, resolution=0.01, name="sensed").without_robot(robot, truth.start, padding=padding)
    print(f"{len(points)} points, {len(cloud.points)} after the self filter, {len(cloud.boxes())} boxes")
    sensed = scopt.Problem(robot, truth.world.with_obstacles([cloud]), truth.start, truth.goal, name="sensed table")

    t = time.perf_counter()
    result = scopt.plan(sensed)
    print(f"plan against the cloud: {'valid' if result.success else 'FAILED (' + result.status + ')'} "
          f"in {time.perf_counter() - t:.1f} s, clearance {1000 * result.metrics['min_distance_m']:.1f} mm")
    check = scopt.validate(truth, result.positions)
    print(f"the same path against the true primitives: {'valid' if check.valid else 'INVALID'}, "
          f"clearance {1000 * check.min_distance:.1f} mm ({check.min_distance_pair})")


if __name__ == "__main__":
    main()
