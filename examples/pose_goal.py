"""Plan to a hand pose built in code: the optimizer picks the arm configuration.

    python examples/pose_goal.py [OUT.json]   (writes the trajectory only when OUT.json is given)

The shipped Panda starts at the SRDF's "ready" state; the goal is a pose of the point
between the fingertips (10.34 cm along panda_hand's z axis) just above a table, pointing
straight down, beyond a divider. Rotation about the hand's z axis is left free (a symmetric
grasp), so only the tilt of that axis counts. Positions in m (world = the Panda's base
frame), quaternions (x, y, z, w), ROS order, tolerances in m and rad.
"""

import sys

import numpy as np

import scopt


def build_problem() -> scopt.Problem:
    panda = scopt.load_robot("panda")
    world = scopt.CollisionWorld(panda, [
        scopt.Obstacle.at("table", scopt.Box((0.60, 1.00, 0.04)), position=(0.65, 0.0, 0.10)),
        scopt.Obstacle.at("divider", scopt.Box((0.30, 0.04, 0.26)), position=(0.55, -0.16, 0.25)),
    ])
    start = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    goal = scopt.PoseGoal(
        "panda_hand",
        position=(0.55, -0.33, 0.22),          # m, world frame
        quaternion_xyzw=(1.0, 0.0, 0.0, 0.0),  # hand z axis pointing down
        position_tolerance=0.001,              # m
        orientation_tolerance=0.01,            # rad
        offset=(0.0, 0.0, 0.1034),             # m, between the fingertips, in the hand frame
        free_axis="z",                         # any rotation about the hand's z axis
    )
    return scopt.Problem(panda, world, start, goal, name="pose_goal")


def main(out: str | None = None) -> int:
    problem = build_problem()
    print(f"goal: {problem.pose_goal.describe()}")
    result = scopt.plan(problem, waypoints=24, safety_margin=0.01)
    m = result.metrics
    print(f"planned: {result.validation.summary()}")
    print(f"  {result.status}: {m['iterations']} iterations, {m['planning_time_s']:.2f} s, "
          f"initialization: {m['initialization']}")
    print(f"  final pose error: {m['goal_position_error_m'] * 1000:.3f} mm, {m['goal_orientation_error_rad']:.4f} rad")
    print(f"  final configuration (rad): {np.round(result.positions[-1], 3).tolist()}")
    if out is not None:
        result.to_json(out, overwrite=True)  # the file named on the command line
        print(f"wrote {out}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
