"""The cases of the hostile-input issue, one test each: the contract's answer (docs/errors.md)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import scopt
from conftest import SCENES
from scopt.cli import main
from scopt.errors import ModelError, RobotModelError, SceneError

POINT = "robot: point2d\nstart: [0, 0]\ngoal: [1, 0]\n"


def error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("scopt: error: ") and "Traceback" not in err, err
    return lines[0]


def scene_with(tmp_path, obstacle: str, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(POINT + f"obstacles: [{obstacle}]\n")
    return path


def trajectory(tmp_path, text: str, name="t.json"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- quaternions


def test_quaternion_whose_norm_overflows_is_the_rotation_it_means():
    R = scopt.geometry.quaternion_to_matrix([1e200, 0, 0, 1e200])
    assert np.allclose(R, scopt.geometry.quaternion_to_matrix([1, 0, 0, 1]))
    R = scopt.geometry.quaternion_to_matrix([1e-12, 0, 0, 1e-12])  # tiny is not zero
    assert np.allclose(R, scopt.geometry.quaternion_to_matrix([1, 0, 0, 1]))
    with pytest.raises(ModelError, match="non-zero"):
        scopt.geometry.quaternion_to_matrix([0, 0, 0, 0])
    with pytest.raises(ModelError, match="finite"):
        scopt.geometry.quaternion_to_matrix([np.nan, 0, 0, 1])


def test_scene_quaternions_huge_and_tiny_load_without_warnings(tmp_path, capsys):
    for q in ("[1e200, 0, 0, 1e200]", "[1e-12, 0, 0, 1e-12]"):
        path = scene_with(tmp_path, f"{{name: b, type: box, size: [0.1, 0.1, 0.1], position: [0.5, 0.5, 0], orientation: {q}}}")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert main(["inspect", str(path)]) == 0
        assert capsys.readouterr().err == ""
    path = scene_with(tmp_path, "{name: b, type: box, size: [1, 1, 1], orientation: [0, 0, 0, 0]}")
    assert main(["inspect", str(path)]) == 2
    assert "obstacles[0].orientation" in error_line(capsys)


# --------------------------------------------------------------------------- limits


@pytest.mark.parametrize("obstacle, field, limit", [
    ("{name: b, type: sphere, radius: 1e300}", "obstacles[0].radius", "100 m"),
    ("{name: b, type: sphere, radius: 1000}", "obstacles[0].radius", "100 m"),
    ("{name: b, type: box, size: [1, 1, 101]}", "obstacles[0].size[2]", "100 m"),
    ("{name: b, type: box, size: [1, 1, 1], position: [1e308, 0, 0]}", "obstacles[0].position[0]", "1000 m"),
    ("{name: b, type: capsule, radius: 0.1, length: .inf}", "obstacles[0].length", "finite"),
])
def test_obstacle_sizes_and_positions_have_limits(tmp_path, capsys, obstacle, field, limit):
    path = scene_with(tmp_path, obstacle)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way
        assert main(["inspect", str(path)]) == 2
    line = error_line(capsys)
    assert str(path) in line and field in line and limit in line


def test_obstacles_built_in_code_are_checked():
    with pytest.raises(ModelError, match="finite"):
        scopt.Obstacle.at("a", scopt.Sphere(0.1), position=(np.nan, 0, 0))
    with pytest.raises(ModelError, match="1000 m"):
        scopt.Obstacle.at("a", scopt.Sphere(0.1), position=(1e308, 0, 0))
    with pytest.raises(ModelError, match="rigid"):
        scopt.Obstacle("a", scopt.Sphere(0.1), np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ModelError, match="rigid"):
        scopt.Obstacle("a", scopt.Sphere(0.1), np.diag([-1.0, 1, 1, 1]))  # a reflection
    with pytest.raises(ModelError, match="name"):
        scopt.Obstacle("", scopt.Sphere(0.1))
    with pytest.raises(ModelError, match="100"):
        scopt.Sphere(1e3)
    with pytest.raises(ModelError, match="100 m"):
        scopt.ConvexMesh.from_points(np.array([[0, 0, 0], [1e3, 0, 0], [0, 1, 0], [0, 0, 1.0]]))


def test_joint_values_have_a_limit_in_scenes_and_problems(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("robot: point2d\nstart: [0, 1e10]\ngoal: [1, 0]\n")
    assert main(["inspect", str(path)]) == 2
    assert "start[1]" in error_line(capsys)
    problem = scopt.load_scene(SCENES / "lesson_2r.yaml")
    with pytest.raises(scopt.PlanningError, match="1000"):
        scopt.Problem(problem.robot, problem.world, [1e6, 0], problem.goal)


# --------------------------------------------------------------------------- files


def test_deeply_nested_json_trajectory_is_one_line(tmp_path, capsys):
    traj = trajectory(tmp_path, '{"joint_names": ["x", "y"], "positions": ' + "[" * 100000 + "]" * 100000 + "}")
    assert main(["check", str(scene_with(tmp_path, "")), str(traj)]) == 2
    line = error_line(capsys)
    assert str(traj) in line and "32" in line


def test_large_joint_values_in_check_are_one_line(tmp_path, capsys):
    scene = scene_with(tmp_path, "")
    for value, words in [("1e10", "limit of 1000"), ("9" * 400, "finite"), ("9" * 5000, "4300 digits")]:
        traj = trajectory(tmp_path, '{"joint_names": ["x", "y"], "positions": [[0, 0], [' + value + ", 0], [1, 0]]}")
        assert main(["check", str(scene), str(traj)]) == 2
        line = error_line(capsys)
        assert str(traj) in line and words in line


def test_deep_and_self_referencing_yaml_is_one_line(tmp_path, capsys):
    for text, words in [(POINT + "description: " + "[" * 2000 + "]" * 2000 + "\n", "nested more than 32"),
                        (POINT + "description: &a [*a]\n", "nested more than 32"),
                        (POINT + "description: " + "9" * 5000 + "\n", "4300 digits"),
                        (POINT + "description: 2001-13-45\n", "month must be in 1..12")]:
        path = tmp_path / "s.yaml"
        path.write_text(text)
        assert main(["inspect", str(path)]) == 2
        line = error_line(capsys)
        assert str(path) in line and words in line


def test_garbage_stl_and_folder_meshes_say_what_they_are(tmp_path, capsys):
    (tmp_path / "garbage.stl").write_bytes(bytes(range(256)) * 8)
    (tmp_path / "folder.stl").mkdir()
    for name, words in [("garbage.stl", "not a valid STL file"), ("folder.stl", "is a folder")]:
        path = scene_with(tmp_path, f"{{name: m, type: mesh, file: {name}, position: [0.5, 0, 0]}}")
        assert main(["inspect", str(path)]) == 2
        line = error_line(capsys)
        assert f"obstacles[0].file: {tmp_path / name}" in line and words in line
        assert "charset" not in line and "not found" not in line


def moveit_pair(tmp_path, group=True):
    s, r = tmp_path / "s.yaml", tmp_path / "r.yaml"
    s.write_text("robot_model_name: point2d\nworld: {collision_objects: []}\n")
    r.write_text(("group_name: arm\n" if group else "")
                 + "start_state: {joint_state: {name: [x, y], position: [0, 0]}}\n"
                 "goal_constraints: [{joint_constraints: [{joint_name: x, position: 1}, {joint_name: y, position: 0}]}]\n")
    return ["--moveit-scene", str(s), "--moveit-request", str(r)]


def test_garbage_urdf_is_blamed_on_itself_not_the_request(tmp_path, capsys):
    urdf = tmp_path / "g.urdf"
    urdf.write_text("not xml <<<")
    assert main(["inspect", *moveit_pair(tmp_path), "--urdf", str(urdf)]) == 2
    line = error_line(capsys)
    assert line.startswith(f"scopt: error: {urdf}: ") and "group_name" not in line and "r.yaml" not in line


def test_srdf_group_with_a_bad_joint_warns_naming_the_joint(tmp_path):
    urdf = tmp_path / "p.urdf"
    urdf.write_text((scopt.urdf.ROBOTS_DIR / "point2d" / "point2d.urdf").read_text())
    srdf = tmp_path / "p.srdf"
    srdf.write_text('<robot name="point2d"><group name="arm"><joint name="x"/><joint name="elbow"/></group></robot>')
    with pytest.warns(scopt.RobotModelWarning, match=rf"{srdf}: group\[arm\]: .*joint 'elbow'"):
        robot = scopt.load_robot(urdf, srdf=srdf)
    assert robot.joint_names == ["x"] and robot.fixed_positions == {"y": 0.0}  # the rest of the group
    srdf.write_text('<robot name="point2d"><group name="hand"><link name="base"/></group>'
                    '<group name="arm"><joint name="x"/></group></robot>')
    robot = scopt.load_robot(urdf, srdf=srdf)
    assert robot.joint_names == ["x"]  # the first group with movable joints (the root link has no joint)
    with pytest.raises(RobotModelError, match="'hand' .* has no movable joints.*groups with movable joints: arm"):
        scopt.load_robot(urdf, srdf=srdf, group="hand")


def test_urdf_numbers_are_checked(tmp_path):
    text = (scopt.urdf.ROBOTS_DIR / "point2d" / "point2d.urdf").read_text()
    for old, new in [('upper="2.0" velocity="1.0"', 'upper="nan" velocity="1.0"'),
                     ('upper="2.0" velocity="1.0"', 'upper="2.0" velocity="-1"'),
                     ('<origin xyz="0 0 0" rpy="0 0 0"/>', '<origin xyz="1e300 0 0" rpy="0 0 0"/>')]:
        urdf = tmp_path / "bad.urdf"
        urdf.write_text(text.replace(old, new, 1))
        with pytest.raises(SceneError, match=str(urdf)):
            scopt.load_robot(urdf)


# --------------------------------------------------------------------------- the dense check


def test_the_dense_check_has_a_resolution_floor_and_a_state_limit():
    problem = scopt.load_scene(SCENES / "lesson_point.yaml")
    path = np.array([problem.start, problem.goal])
    for resolution in (0, -1, np.nan, 0.06):
        with pytest.raises(ModelError, match=r"\[0.0001, 0.05\]"):
            scopt.validate(problem, path, resolution=resolution)
    far = np.array([problem.start, [1e3, 0], problem.goal])
    with pytest.raises(ModelError, match="1000000"):
        scopt.validate(problem, far, resolution=1e-4)


def test_check_resolution_must_certify(tmp_path, capsys):
    scene = scene_with(tmp_path, "")
    traj = trajectory(tmp_path, json.dumps({"joint_names": ["x", "y"], "positions": [[0, 0], [1, 0]]}))
    for resolution in ("1e300", "0.06", "1e-5"):
        assert main(["check", str(scene), str(traj), "--resolution", resolution]) == 2
        assert "--resolution" in error_line(capsys)
    assert main(["check", str(scene), str(traj), "--resolution", "0.05"]) == 0


def test_view_must_be_finite(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    scene = scene_with(tmp_path, "")
    traj = trajectory(tmp_path, json.dumps({"joint_names": ["x", "y"], "positions": [[0, 0], [1, 0]]}))
    for view in ("nan,nan", "inf,0", "1e9,0"):
        assert main(["show", str(scene), str(traj), "--view", view, "--out", str(tmp_path / "v.png")]) == 2
        assert "--view" in error_line(capsys)
    assert not (tmp_path / "v.png").exists()


@pytest.mark.parametrize("argv", [["bench", "--repeats", "1000000000"], ["bench", "--workers", "100000"],
                                  ["inspect", "--pairs", "-5"]])
def test_counts_on_the_command_line_have_limits(tmp_path, capsys, argv):
    scene = scene_with(tmp_path, "")
    assert main([argv[0], str(scene), *argv[1:]]) == 2
    assert argv[1] in error_line(capsys)


def test_option_errors_stay_short(tmp_path, capsys):
    scene = scene_with(tmp_path, "")
    for assignment in ("max_iterations=1" + "0" * 5000, "x" * 5000 + "=1"):
        assert main(["plan", str(scene), "--set", assignment]) == 2
        line = error_line(capsys)
        assert "0" * 100 not in line and "x" * 100 not in line and "characters" in line


def test_integers_beyond_the_float_range_in_options(tmp_path, capsys):
    huge = "1" + "0" * 400
    scene = tmp_path / "s.yaml"
    scene.write_text(POINT + f"planner: {{waypoints: {huge}}}\n")
    assert main(["plan", str(scene)]) == 2
    assert "planner.waypoints" in error_line(capsys)
    plain = scene_with(tmp_path, "", name="plain.yaml")
    for argv, name in ((["--set", f"waypoints={huge}"], "waypoints"), (["--waypoints", huge], "waypoints"),
                       (["--seed", huge], "seed")):
        assert main(["plan", str(plain), *argv]) == 2
        assert name in error_line(capsys)


def test_set_solver_and_the_solver_flag_go_together(tmp_path, capsys):
    scene = scene_with(tmp_path, "")
    assert main(["plan", str(scene), "--set", "solver=osqp", "-q"]) == 0
    assert main(["plan", str(scene), "--set", "solver=osqp", "--solver", "clarabel", "-q"]) == 0
    assert main(["plan", str(scene), "--set", "solver=nonsense", "-q"]) == 2
    assert "solver" in error_line(capsys)
