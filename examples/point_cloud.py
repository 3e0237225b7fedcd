"""Plan around what a depth camera saw, then check the plan against the real objects.

    python examples/point_cloud.py [--noise 0.002]

The cluttered table of scenes/panda_tabletop.yaml is seen by three simulated depth cameras
(ray casting against its boxes, cylinders and sphere, and against the robot at its start);
the points become a `scopt.PointCloud` (1 cm cells merged into boxes), the robot's own
points are filtered out, and the plan is made against the cloud alone. The dense check
then certifies it against the cloud and, separately, against the true primitives.
Lengths in m.
"""

import argparse
import time
from pathlib import Path

import scopt
from scopt.sensors import cameras_around, simulate_cloud, thin_cloud

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--noise", type=float, default=0.0, help="depth noise, standard deviation, m")
    args = parser.parse_args()
    truth = scopt.load_scene(SCENES / "panda_tabletop.yaml")
    robot = truth.robot

    # What the cameras see: the obstacles and the robot itself at the start.
    frames = robot.kinematics(truth.start[None]).frames[0]
    seen = [(o.shape, o.pose) for o in truth.world.obstacles]
    seen += [(b.shape, frames[b.link_index] @ b.origin) for b in robot.collision_bodies]
    table = next(o for o in truth.world.obstacles if o.name == "table")
    cameras = cameras_around(table.pose[:3, 3], 3, width=400, height=300)
    points = thin_cloud(simulate_cloud(seen, cameras, noise=args.noise, seed=0), 0.005)

    cloud = scopt.PointCloud(points, resolution=0.01, name="sensed").without_robot(robot, truth.start, padding=0.03)
    print(f"{len(points)} points seen, {len(cloud.points)} after the self filter, {len(cloud.boxes())} boxes")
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
