"""IK for pose goals: damped least squares reaches random reachable Panda poses; solutions
are inside the limits, collision-free when a world is given, distinct and deterministic.
Units: m, rad; quaternions (x, y, z, w)."""

from __future__ import annotations

import numpy as np
import pytest

import scopt
from scopt.goals import PoseGoal, exp_rotation, pose_of
from scopt.ik import IK_TOLERANCE_FRACTION, dls_ik, ik_seeds, solve_ik
from test_cli_plan import needs_panda


@pytest.fixture(scope="module")
def panda():
    needs_panda()
    return scopt.load_robot("panda")


def ready(robot):
    return np.array([robot.group_states["ready"][j] for j in robot.joint_names])


@pytest.mark.parametrize("kind", ["full", "free_z", "position"])
def test_dls_reaches_random_reachable_panda_poses(panda, kind):
    rng = np.random.default_rng(11)
    seeds = ik_seeds(panda, ready(panda), 24, seed=0)
    for _ in range(8):
        target = rng.uniform(panda.lower, panda.upper) * 0.9
        p, quat = pose_of(panda, target, "panda_hand", offset=(0, 0, 0.1))
        if kind == "full":
            goal = PoseGoal("panda_hand", p, quat, offset=(0, 0, 0.1))
        elif kind == "free_z":
            goal = PoseGoal("panda_hand", p, quat, offset=(0, 0, 0.1), free_axis="z")
        else:
            goal = PoseGoal("panda_hand", p, offset=(0, 0, 0.1))
        Q, ok = dls_ik(panda, goal, seeds)
        assert ok.any()
        pos, rot = goal.errors(panda, Q[ok])
        assert pos.max() <= IK_TOLERANCE_FRACTION * goal.position_tolerance
        assert rot.max() <= IK_TOLERANCE_FRACTION * goal.orientation_tolerance
        assert panda.within_limits(Q).all()


def test_free_axis_solutions_may_turn_about_the_axis(panda):
    q = ready(panda)
    p, quat = pose_of(panda, q, "panda_hand")
    R = scopt.geometry.quaternion_to_matrix(quat) @ exp_rotation([0, 0, 1.0])  # 1 rad about the hand's z
    from scopt.goals import matrix_to_quaternion

    goal = PoseGoal("panda_hand", p, matrix_to_quaternion(R), free_axis="z")
    Q, ok = dls_ik(panda, goal, q[None])
    assert ok[0] and np.abs(Q[0] - q).max() < 1e-6  # already there: rotation about z is free


def test_solve_ik_keeps_collision_free_distinct_solutions_in_seed_order(panda):
    target = np.array([0.3, 0.4, -0.2, -1.9, 0.2, 2.0, 0.5])
    p, quat = pose_of(panda, target, "panda_hand")
    goal = PoseGoal("panda_hand", p, quat)
    seeds = ik_seeds(panda, ready(panda), 24, seed=0)
    free = solve_ik(panda, goal, seeds)
    assert len(free) >= 2
    for i, a in enumerate(free):
        for b in free[i + 1:]:
            assert np.abs(a - b).max() > 0.1
    again = solve_ik(panda, goal, seeds)
    np.testing.assert_array_equal(np.array(free), np.array(again))  # deterministic
    # an obstacle on the elbow of some solutions removes them
    elbows = [panda.link_position(q, "panda_link4") for q in free]
    world = scopt.CollisionWorld(panda, [scopt.Obstacle.at("ball", scopt.Sphere(0.08), position=elbows[0])])
    blocked = solve_ik(panda, goal, seeds, world=world)
    assert all(world.is_collision_free(q)[0] for q in blocked)
    assert not any(np.abs(q - free[0]).max() < 1e-9 for q in blocked)
    np.testing.assert_array_equal(np.array(solve_ik(panda, goal, seeds, max_solutions=1)), np.array(free[:1]))


def test_ik_seeds_are_deterministic_and_start_with_the_start(panda):
    start = ready(panda) + 0.1
    a, b = ik_seeds(panda, start, 10, seed=4), ik_seeds(panda, start, 10, seed=4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[0], start)
    np.testing.assert_array_equal(a[1], ready(panda))
    assert panda.within_limits(a).all() and a.shape == (10, 7)
