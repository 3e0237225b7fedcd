"""Continuous joints: goals taken modulo 2π to the equivalent nearest the start, within written limits."""

from __future__ import annotations

import numpy as np
import pytest

import scopt
from scopt.continuous import angle_difference, wrapped_goal

SPINNER = """<?xml version="1.0"?>
<robot name="spinner">
  <link name="base"/>
  <link name="arm"><collision><origin xyz="0.3 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <joint name="turn" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>{limit}</joint>
</robot>
"""


def spinner(tmp_path, limit=""):
    path = tmp_path / "spinner.urdf"
    path.write_text(SPINNER.format(limit=limit))
    return scopt.load_robot(path)


def problem(robot, start, goal):
    return scopt.Problem(robot, scopt.CollisionWorld(robot, []), np.array([start]), np.array([goal]))


def test_a_goal_of_six_radians_turns_minus_0_28(tmp_path):
    robot = spinner(tmp_path)
    assert wrapped_goal(robot, [0.0], [6.0])[0] == pytest.approx(6.0 - 2 * np.pi)
    result = scopt.plan(problem(robot, 0.0, 6.0), waypoints=8)
    assert result.success
    assert result.positions[-1, 0] == pytest.approx(6.0 - 2 * np.pi, abs=1e-6)
    assert np.max(np.abs(result.positions[:, 0])) < 0.3  # never turned the long way
    assert result.metrics["goal_given"] == [6.0]
    # validation of the plan against the literal goal: the same state
    assert scopt.validate(problem(robot, 0.0, 6.0), result.positions).valid
    literal = scopt.plan(problem(robot, 0.0, 6.0), waypoints=8, wrap_continuous_goal=False)
    assert literal.success and literal.positions[-1, 0] == pytest.approx(6.0)


def test_limits_written_on_a_continuous_joint_are_respected(tmp_path):
    robot = spinner(tmp_path, '<limit lower="-1.0" upper="4.0" velocity="1" effort="1"/>')
    assert (robot.lower[0], robot.upper[0]) == (-1.0, 4.0)
    # nearest equivalent of 3.5 from -0.5 is -2.78: outside the limits, so 3.5 itself
    assert wrapped_goal(robot, [-0.5], [3.5])[0] == pytest.approx(3.5)
    assert wrapped_goal(robot, [3.0], [-3.0])[0] == pytest.approx(-3.0 + 2 * np.pi)  # -3 itself is outside
    result = scopt.plan(problem(robot, -0.5, 3.5), waypoints=10)
    assert result.success and robot.within_limits(result.positions).all()
    with pytest.raises(scopt.SceneError, match="outside its limits"):
        scene = tmp_path / "s.yaml"
        scene.write_text("robot: {urdf: spinner.urdf}\nstart: [0]\ngoal: [5.0]\n")
        scopt.load_scene(scene)


def test_angle_difference_wraps_into_minus_pi_pi():
    d = angle_difference([6.0, -6.0, np.pi, 0.1], [0.0, 0.0, 0.0, 0.1 + 4 * np.pi])
    assert np.allclose(d, [6.0 - 2 * np.pi, -6.0 + 2 * np.pi, -np.pi, 0.0])
