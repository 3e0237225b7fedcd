"""Build a planning problem in code - no scene file - and plan it.

    python examples/scene_in_code.py [OUT.json]   (writes the trajectory only when OUT.json is given)

The shipped Panda, a table with a divider and a post on it, the SRDF's "ready" state as the
start and, as the goal, a joint configuration with the hand pointing down on the far side
of the divider (the straight joint-space line drags the fingers through it). Positions in
m, quaternions (x, y, z, w), joint values in rad.
"""

import sys

import numpy as np

import scopt


def build_problem() -> scopt.Problem:
    panda = scopt.load_robot("panda")
    world = scopt.CollisionWorld(panda, [
        scopt.Obstacle.at("table", scopt.Box((0.60, 1.00, 0.04)), position=(0.65, 0.0, 0.10)),
        scopt.Obstacle.at("divider", scopt.Box((0.30, 0.04, 0.26)), position=(0.55, -0.16, 0.25)),
        scopt.Obstacle.at("post", scopt.Cylinder(0.03, 0.40), position=(0.60, 0.25, 0.32),
                          quaternion_xyzw=(0.0, 0.0, 0.0, 1.0)),
    ])
    start = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    goal = np.array([-0.767, 0.406, 0.246, -1.799, -0.099, 2.177, 0.785])  # hand at (0.55, -0.33, 0.22) m
    return scopt.Problem(panda, world, start, goal, name="scene_in_code")


def main(out: str | None = None) -> int:
    problem = build_problem()
    line = scopt.validate(problem, np.linspace(problem.start, problem.goal, 32))
    print(f"straight line: {line.summary()}")
    result = scopt.plan(problem, waypoints=24, safety_margin=0.01)
    print(f"planned: {result.validation.summary()}")
    m = result.metrics
    print(f"  {result.status}: {m['iterations']} iterations, {m['qp_solves']} QP solves, "
          f"{m['planning_time_s']:.2f} s, initialization: {m['initialization']}")
    if out is not None:
        result.to_json(out, overwrite=True)  # the file named on the command line
        print(f"wrote {out}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
