"""Planning groups from arguments and from SRDF groups as MoveIt reads them; held joints (scopt.groups)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from robots_for_tests import write_tree

import scopt
from scopt.errors import RobotModelError

# tree: base -waist(continuous)-> torso -shoulder_l-> left -tip_l(fixed)-> left_tip
#                                       -shoulder_r-> right -slider-> slide -follower(mimic shoulder_l)-> mimic_link

SRDF = """<robot name="tree">
  <group name="left_arm"><chain base_link="torso" tip_link="left_tip"/></group>
  <group name="right_arm"><link name="right"/><link name="slide"/></group>
  <group name="arms"><group name="left_arm"/><group name="right_arm"/></group>
  <group name="with_waist"><joint name="waist"/><group name="arms"/></group>
  <group name="broken"><joint name="elbow"/><link name="hand"/><chain base_link="base" tip_link="gripper"/>
    <group name="legs"/></group>
  <group name="ghost"><joint name="elbow"/></group>
  <group_state name="home" group="with_waist"><joint name="waist" value="0.5"/><joint name="slider" value="0.2"/>
    <joint name="shoulder_l" value="0.1"/></group_state>
  <group_state name="tucked" group="right_arm"><joint name="slider" value="0.05"/></group_state>
</robot>
"""


@pytest.fixture
def tree(tmp_path):
    urdf = write_tree(tmp_path)
    srdf = tmp_path / "tree.srdf"
    srdf.write_text(SRDF)
    return urdf, srdf


def test_srdf_chains_links_and_subgroups_as_moveit_reads_them(tree):
    urdf, srdf = tree
    with pytest.warns(scopt.RobotModelWarning) as caught:
        robot = scopt.load_robot(urdf, srdf=srdf)
    groups = robot.planning_groups
    assert groups["left_arm"] == ["shoulder_l"]  # the fixed tip_l and the chain ends add nothing movable
    assert groups["right_arm"] == ["shoulder_r", "slider"]  # a <link> brings its parent joint
    assert groups["arms"] == ["shoulder_l", "shoulder_r", "slider"]
    assert groups["with_waist"] == ["waist", "shoulder_l", "shoulder_r", "slider"]
    assert robot.joint_names == ["shoulder_l"]  # the first group with movable joints
    (broken,) = [str(w.message) for w in caught if "group[broken]" in str(w.message)]
    for name in ("joint 'elbow'", "link 'hand'", "chain base -> gripper (link 'gripper')", "subgroup 'legs'"):
        assert name in broken, broken
    with pytest.raises(RobotModelError, match="'ghost' .* no movable joints.*groups with movable joints: left_arm, "
                                              "right_arm, arms, with_waist"), pytest.warns(scopt.RobotModelWarning):
        scopt.load_robot(urdf, srdf=srdf, group="ghost")


def test_held_joints_take_the_default_state_then_zero_and_fixed_positions_win(tree):
    urdf, srdf = tree
    with pytest.warns(scopt.RobotModelWarning):
        arm = scopt.load_robot(urdf, srdf=srdf, group="right_arm")
    assert arm.fixed_positions == {"waist": 0.5, "shoulder_l": 0.1}  # the SRDF's "home" state
    with pytest.warns(scopt.RobotModelWarning):
        arm = scopt.load_robot(urdf, srdf=srdf, group="left_arm", default_state="tucked",
                               fixed_positions={"waist": -1.0})
    assert arm.fixed_positions == {"waist": -1.0, "shoulder_r": 0.0, "slider": 0.05}
    # the held values move the links: the slider's child sits 5 cm along its axis from slider = 0
    moved = arm.link_position(np.zeros(1), "slide")
    arm.set_fixed_positions({"slider": 0.0})
    assert np.linalg.norm(moved - arm.link_position(np.zeros(1), "slide")) == pytest.approx(0.05)


def test_group_from_a_chain_or_a_joint_list_without_an_srdf(tmp_path):
    urdf = write_tree(tmp_path)
    chain = scopt.load_robot(urdf, base_link="torso", tip_link="slide")
    assert chain.joint_names == ["shoulder_r", "slider"] and chain.fixed_positions == {"waist": 0.0, "shoulder_l": 0.0}
    assert scopt.load_robot(urdf, tip_link="left_tip").joint_names == ["waist", "shoulder_l"]  # from the root
    assert scopt.load_robot(urdf, joints=["slider", "waist"]).joint_names == ["slider", "waist"]
    for kwargs, words in [(dict(base_link="left", tip_link="slide"), "not a chain of tree: left is not above slide"),
                          (dict(base_link="torso", tip_link="hand"), "tip_link 'hand' is not a link of tree; links: base"),
                          (dict(base_link="torso"), "needs a tip_link"),
                          (dict(joints=["tip_l"]), "tip_l is a fixed joint"),
                          (dict(joints=["follower"]), "follower mimics shoulder_l"),
                          (dict(joints=["elbow"]), "unknown joint 'elbow'; movable joints of tree: waist"),
                          (dict(group="arms", joints=["waist"]), "one way: got group and joints"),
                          (dict(group="arms"), r"no SRDF groups \(no SRDF given; choose the joints with base_link"),
                          (dict(joints=["waist"], fixed_positions={"waist": 1.0}), "waist is in the planning group"),
                          (dict(joints=["waist"], fixed_positions={"slider": 0.5}),
                           r"slider, outside the planning group, is held at 0.5 from fixed_positions, outside its "
                           r"limits \[0, 0.3\]")]:
        with pytest.raises(RobotModelError) as info:
            scopt.load_robot(urdf, **kwargs)
        assert re.search(words, str(info.value)), (words, str(info.value))


def test_a_held_joint_whose_zero_is_outside_its_limits_sits_at_their_middle_as_in_moveit(tmp_path):
    urdf = write_tree(tmp_path)
    urdf.write_text(urdf.read_text().replace('lower="0" upper="0.3"', 'lower="0.1" upper="0.3"'))
    robot = scopt.load_robot(urdf, joints=["waist", "shoulder_l", "shoulder_r"])
    assert robot.fixed_positions["slider"] == pytest.approx(0.2)
    robot = scopt.load_robot(urdf, joints=["waist", "shoulder_l", "shoulder_r"], fixed_positions={"slider": 0.25})
    assert robot.fixed_positions["slider"] == 0.25
    with pytest.raises(RobotModelError, match=r"joint slider, outside the planning group, is held at 0.5 from "
                                              r"fixed_positions, outside its limits \[0.1, 0.3\]"):
        scopt.load_robot(urdf, joints=["waist", "shoulder_l", "shoulder_r"], fixed_positions={"slider": 0.5})


def test_native_scene_and_cli_choose_the_group(tmp_path, capsys):
    from scopt.cli import main

    write_tree(tmp_path)
    scene = tmp_path / "s.yaml"
    scene.write_text("robot: {urdf: tree.urdf, base_link: torso, tip_link: slide}\nstart: [0, 0]\ngoal: [0.5, 0.1]\n")
    problem = scopt.load_scene(scene)
    assert problem.robot.joint_names == ["shoulder_r", "slider"]
    scene.write_text("robot: {urdf: tree.urdf, joints: [waist]}\nstart: [0]\ngoal: [1]\n")
    assert scopt.load_scene(scene, fixed_positions={"slider": 0.1}).robot.fixed_positions["slider"] == 0.1
    assert main(["inspect", str(scene), "--base-link", "torso", "--tip-link", "slide"]) == 2  # start has 1 value
    assert "expected 2 joint values (shoulder_r, slider)" in capsys.readouterr().err
    scene.write_text("robot: {urdf: tree.urdf, joints: [waist, nope]}\nstart: [0, 0]\ngoal: [1, 0]\n")
    with pytest.raises(scopt.SceneError, match=r"s.yaml: robot.joints: joints: unknown joint 'nope'"):
        scopt.load_scene(scene)


def test_cli_fixed_and_joints_arguments_are_checked(tmp_path, capsys):
    from scopt.cli import main

    write_tree(tmp_path)
    scene = tmp_path / "s.yaml"
    scene.write_text("robot: {urdf: tree.urdf}\nstart: [0, 0, 0, 0]\ngoal: [0.5, 0, 0, 0.1]\n")
    assert main(["inspect", str(scene), "--fixed", "slider"]) == 2
    assert "--fixed slider: expected JOINT=VALUE" in capsys.readouterr().err
    assert main(["inspect", str(scene), "--joints", "waist,shoulder_l", "--fixed", "slider=0.4"]) == 2
    assert "slider, outside the planning group, is held at 0.4 from fixed_positions" in capsys.readouterr().err
    scene.write_text("robot: {urdf: tree.urdf}\nstart: [0, 0]\ngoal: [0.5, 0]\n")
    assert main(["inspect", str(scene), "--joints", "waist,shoulder_l", "--fixed", "slider=0.2"]) == 0
    out = capsys.readouterr().out
    assert "planning group: 2 joints" in out and "slider" in out
