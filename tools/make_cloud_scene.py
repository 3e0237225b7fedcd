"""Write scenes/cloud_tabletop.ply: what three simulated depth cameras see of panda_tabletop.yaml.

    python tools/make_cloud_scene.py

The cameras (`scopt.sensors.cameras_around`, 400 x 300 pixels, 60 degrees) stand on an arc
in front of the table, 1.6 m out and 0.8 m above its middle; they see the table, the objects
and the robot at the scene's start (the scene's self filter removes those points at load), all
thinned to one point per 8 mm cell (binary float32 PLY, a few hundred KB).
"""

from pathlib import Path

import numpy as np
import trimesh

import scopt
from scopt.sensors import cameras_around, simulate_cloud, thin_cloud

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    problem = scopt.load_scene(REPO / "scenes" / "panda_tabletop.yaml")
    frames = problem.robot.kinematics(problem.start[None]).frames[0]
    robot = [(b.shape, frames[b.link_index] @ b.origin) for b in problem.robot.collision_bodies]
    placed = [(o.shape, o.pose) for o in problem.world.obstacles]
    table = next(o for o in problem.world.obstacles if o.name == "table")
    cameras = cameras_around(table.pose[:3, 3], 3, width=400, height=300)
    points = thin_cloud(simulate_cloud(placed + robot, cameras, noise=0.0, seed=0), 0.008)
    out = REPO / "scenes" / "cloud_tabletop.ply"
    out.write_bytes(trimesh.PointCloud(points.astype(np.float32)).export(file_type="ply"))
    print(f"{out}: {len(points)} points, {out.stat().st_size / 1024:.0f} KB")


if __name__ == "__main__":
    main()
