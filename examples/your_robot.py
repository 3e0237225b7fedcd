"""Plan for a robot that is not shipped with scopt: example-robot-data's UR5, from its own files.

    pip install example-robot-data
    python examples/your_robot.py [OUT.json]   (writes the trajectory only when OUT.json is given)

The UR5's URDF names its meshes `package://example-robot-data/robots/ur_description/...`;
`package_path` tells scopt where that package lives (the folder that holds the
`example-robot-data` folder). Loaded with and without its SRDF (disabled collision pairs),
then planned from "arm up" around a wall on a table to a pose over the table. Joint values
in rad, positions in m, quaternions (x, y, z, w).
"""

import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np

import scopt


def share_folder() -> Path:
    """The folder holding example-robot-data's package (cmeel installs it under site-packages)."""
    try:
        return Path(distribution("example-robot-data").locate_file("cmeel.prefix/share"))
    except PackageNotFoundError:
        sys.exit("example-robot-data is not installed: pip install example-robot-data")


def build_problem(srdf: bool = True) -> scopt.Problem:
    share = share_folder()
    ur = share / "example-robot-data" / "robots" / "ur_description"
    robot = scopt.load_robot(ur / "urdf" / "ur5_robot.urdf", srdf=ur / "srdf" / "ur5.srdf" if srdf else None,
                             package_path=[share], base_link="base_link", tip_link="ee_link")
    world = scopt.CollisionWorld(robot, [
        scopt.Obstacle.at("table", scopt.Box((1.6, 1.6, 0.04)), position=(0.3, 0.0, -0.05)),  # top 3 cm below the base
        scopt.Obstacle.at("wall", scopt.Box((0.04, 0.8, 0.5)), position=(0.45, 0.3, 0.22)),
    ])
    start = np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])      # the arm straight up
    goal = np.array([1.2, -0.6, 1.3, -2.2, -1.57, 0.0])       # the tool over the table, behind the wall
    return scopt.Problem(robot, world, start, goal, name="ur5_wall")


def main(out: str | None = None) -> int:
    ok = True
    for srdf in (False, True):
        problem = build_problem(srdf)
        pairs = len(problem.robot.self_collision_pairs())
        line = scopt.validate(problem, np.linspace(problem.start, problem.goal, 32))
        result = scopt.plan(problem)
        print(f"UR5 {'with' if srdf else 'without'} its SRDF ({pairs} self-collision link pairs checked): "
              f"straight line {'valid' if line.valid else 'INVALID'}; planned: {result.validation.summary()}; "
              f"{result.metrics['planning_time_s']:.2f} s")
        ok = ok and result.success
        if out is not None and srdf:
            result.to_json(out, overwrite=True)  # the file named on the command line
            print(f"wrote {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
