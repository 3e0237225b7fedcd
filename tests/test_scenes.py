"""Scene loading: the shipped scenes, the MoveIt import, and one-line errors for bad input."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest
import yaml

import scopt

from conftest import SCENES, shared_data, shared_data_dir
from scopt import Box, Capsule, ConvexMesh, Cylinder, Problem, SceneError, Sphere, validate
from scopt.collision import CollisionWorld
from scopt.scenes import load_scene

SHIPPED_SCENES = ["lesson_2r", "lesson_point", "planar2r_links", "panda_shelf"]


def straight_line(problem, n=101):
    return np.linspace(problem.start, problem.goal, n)


def min_distance(problem, q):
    contacts = problem.world.distances(q, query_distance=np.inf)
    return float(contacts.distance.min()) if len(contacts) else np.inf


# =========================================================================== shipped scenes


@pytest.mark.parametrize("name", SHIPPED_SCENES)
def test_shipped_scene_loads_with_valid_endpoints(name):
    problem = load_scene(SCENES / f"{name}.yaml")
    assert isinstance(problem, Problem)
    assert problem.name == name
    assert problem.start.shape == problem.goal.shape == (problem.robot.dof,)
    for q in (problem.start, problem.goal):
        assert problem.robot.within_limits(q)
        assert min_distance(problem, q) > 0
    text = (SCENES / f"{name}.yaml").read_text()
    assert text.startswith("#"), "each scene starts with a comment saying what it is"


def test_lesson_2r():
    p = load_scene(SCENES / "lesson_2r.yaml")
    assert p.robot.name == "planar2r" and p.robot.dof == 2
    assert p.world.links == ["tool"]
    np.testing.assert_allclose(p.start, [-0.5, 1.0])
    np.testing.assert_allclose(p.goal, [1.0, -0.5])
    (disc,) = p.world.obstacles
    assert isinstance(disc.shape, Cylinder) and disc.shape.radius == 0.25
    np.testing.assert_allclose(disc.pose[:3, 3], [0.5, 0, 0])
    assert p.options == {"waypoints": 41, "safety_margin": 0.05}


def test_lesson_point_straight_line_collides():
    p = load_scene(SCENES / "lesson_point.yaml")
    assert p.robot.name == "point2d" and p.world.links == ["point"]
    np.testing.assert_allclose(p.start, [-0.5, 0.0])
    np.testing.assert_allclose(p.goal, [1.0, 0.0])
    assert p.options == {"waypoints": 41, "safety_margin": 0.05}
    report = validate(p, straight_line(p))
    assert not report.collision_free


def test_planar2r_links_straight_line_hits_a_link_not_the_tool():
    p = load_scene(SCENES / "planar2r_links.yaml")
    assert set(p.world.links) == set(p.robot.collision_links)
    assert len(p.world.links) >= 3
    line = straight_line(p)
    report = validate(p, line)
    assert not report.collision_free
    assert "tool" not in report.first_collision["pair"]
    # The tool alone stays clear: a tool-only check (the lesson's) misses this collision.
    tool_only = Problem(p.robot, CollisionWorld(p.robot, p.world.obstacles, links=["tool"]), p.start, p.goal)
    assert validate(tool_only, line).collision_free


def test_panda_shelf():
    p = load_scene(SCENES / "panda_shelf.yaml")
    assert p.robot.name == "panda" and p.robot.dof == 7
    ready = p.robot.group_states["ready"]
    np.testing.assert_allclose(p.start, [ready[j] for j in p.robot.joint_names])
    assert len(p.world.obstacles) == 7 and all(isinstance(o.shape, Box) for o in p.world.obstacles)
    for q in (p.start, p.goal):
        assert min_distance(p, q) >= 0.01  # at least 1 cm of clearance, world and self
    # The hand is inside the shelf (past its front edge at x = 0.55) at the goal.
    hand = p.robot.link_position(p.goal, "panda_hand")
    assert 0.55 < hand[0] < 0.95 and 0.43 < hand[2] < 0.71
    assert not validate(p, straight_line(p)).collision_free


def test_readme_example_parses(tmp_path):
    """The complete example of scenes/README.md loads (with a mesh file made up for it)."""
    import trimesh

    text = (SCENES / "README.md").read_text()
    block = text.split("A complete example", 1)[1].split("```yaml", 1)[1].split("```", 1)[0]
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(100, 100, 100)).export(tmp_path / "meshes" / "box.stl")
    (tmp_path / "example.yaml").write_text(block)
    p = load_scene(tmp_path / "example.yaml")
    kinds = [type(o.shape) for o in p.world.obstacles]
    assert kinds == [Box, Sphere, Cylinder, Capsule, ConvexMesh]
    mesh = p.world.obstacles[-1].shape
    np.testing.assert_allclose(mesh.local_bounds(), [[-0.05] * 3, [0.05] * 3], atol=1e-9)
    assert p.world.links == ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
    assert p.options == {"waypoints": 32, "safety_margin": 0.01, "duration": None}


# =========================================================================== native format: features


def write(tmp_path, text, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


POINT = """\
robot: point2d
start: [-0.5, 0]
goal: [1, 0]
"""


def test_configuration_forms_and_obstacle_pose(tmp_path):
    path = write(tmp_path, """\
robot: planar2r
start: {joint2: 0.5, joint1: -0.25}
goal: [1, 1e-3]
self_collision: false
obstacles:
  - {name: b, type: box, size: [1, 2, 3], position: [2, 0, 0], orientation: [0, 0, 2, 2]}
""")
    p = load_scene(path)
    names = p.robot.joint_names
    np.testing.assert_allclose(p.start, [{"joint1": -0.25, "joint2": 0.5}[n] for n in names])
    np.testing.assert_allclose(p.goal, [1.0, 1e-3])
    R = p.world.obstacles[0].pose[:3, :3]
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)  # 90 deg about z, normalized
    assert len(p.world.self_pairs) == 0


def test_allowed_collisions_remove_pairs(tmp_path):
    base = POINT + "obstacles:\n  - {name: disc, type: sphere, radius: 0.1}\n"
    p = load_scene(write(tmp_path, base))
    assert len(p.world.world_pairs) == 1
    p = load_scene(write(tmp_path, base + "allowed_collisions: [[point, disc]]\n"))
    assert len(p.world.world_pairs) == 0


def test_urdf_override_and_relative_robot_paths(tmp_path):
    from scopt.urdf import ROBOTS_DIR

    urdf = (ROBOTS_DIR / "point2d" / "point2d.urdf").read_text()
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mine.urdf").write_text(urdf)
    p = load_scene(write(tmp_path, POINT.replace("robot: point2d", "robot: {urdf: robots/mine.urdf}")))
    assert p.robot.source.endswith("mine.urdf")
    p = load_scene(write(tmp_path, POINT.replace("robot: point2d", "robot: nonexistent")),
                   urdf=tmp_path / "robots" / "mine.urdf")
    assert p.robot.dof == 2


# =========================================================================== native format: errors


def scene_error(path, request=None, **kwargs) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(path, request, **kwargs)
    message = str(info.value)
    assert "\n" not in message, message
    assert str(path) in message or (request is not None and str(request) in message), message
    return message


BAD_SCENES = {
    # name: (scene text, field expected in the message, words expected in the message)
    "malformed_yaml": ("robot: point2d\nstart: [1, 2\ngoal: [0, 0]\n", None, "malformed YAML"),
    "not_a_mapping": ("- 1\n- 2\n", None, "mapping"),
    "duplicate_key": (POINT + "start: [0, 0]\n", None, "duplicate key 'start'"),
    "unknown_key": (POINT + "obstacle: []\n", "obstacle", "valid fields: name, description, robot"),
    "missing_goal": ("robot: point2d\nstart: [0, 0]\n", "goal", "missing"),
    "unknown_robot": (POINT.replace("point2d", "ur5"), "robot", "shipped robots: "),
    "wrong_joint_count": (POINT.replace("[1, 0]", "[1, 0, 0]"), "goal", "expected 2 joint values"),
    "nan": (POINT.replace("[1, 0]", "[.nan, 0]"), "goal[0]", "finite"),
    "inf_position": (POINT + "obstacles: [{name: a, type: sphere, radius: 1, position: [0, .inf, 0]}]\n",
                     "obstacles[0].position[1]", "finite"),
    "string_number": (POINT.replace("[1, 0]", "[one, 0]"), "goal[0]", "expected a number"),
    "outside_limits": (POINT.replace("[-0.5, 0]", "[-0.5, 99]"), "start[1]", "outside its limits"),
    "unknown_group_state": (POINT.replace("[-0.5, 0]", "home"), "start", "unknown group state 'home'"),
    "mapping_missing_joint": (POINT.replace("[1, 0]", "{x: 1}"), "goal", "missing joint values"),
    "mapping_unknown_joint": (POINT.replace("[1, 0]", "{x: 1, y: 0, z: 0}"), "goal.z", "not a joint"),
    "pose_goal_no_link": (POINT.replace("[1, 0]", "{pose: {position: [1, 0, 0]}}"), "goal.pose.link", "missing"),
    "pose_goal_unknown_link": (POINT.replace("[1, 0]", "{pose: {link: hand, position: [1, 0, 0]}}"), "goal.pose.link",
                               "unknown link 'hand'; links of point2d"),
    "pose_goal_short_position": (POINT.replace("[1, 0]", "{pose: {link: point, position: [1, 0]}}"),
                                 "goal.pose.position", "3 values"),
    "pose_goal_zero_quaternion": (POINT.replace("[1, 0]", "{pose: {link: point, position: [1, 0, 0], "
                                                          "orientation: [0, 0, 0, 0]}}"),
                                  "goal.pose.orientation", "non-zero"),
    "pose_goal_bad_axis": (POINT.replace("[1, 0]", "{pose: {link: point, position: [1, 0, 0], "
                                                   "orientation: [0, 0, 0, 1], free_axis: w}}"),
                           "goal.pose.free_axis", "x, y, z"),
    "pose_goal_tolerance": (POINT.replace("[1, 0]", "{pose: {link: point, position: [1, 0, 0]}, "
                                                    "tolerance: {position: -1}}"),
                            "goal.tolerance.position", "positive"),
    "pose_goal_unknown_key": (POINT.replace("[1, 0]", "{pose: {link: point, position: [1, 0, 0]}, weight: 1}"),
                              "goal.weight", "unknown field"),
    "pose_start": (POINT.replace("[-0.5, 0]", "{pose: {link: point, position: [1, 0, 0]}}"), "start.pose",
                   "only allowed for the goal"),
    "unknown_link": (POINT + "collision_links: [hand]\n", "collision_links[0]", "links with geometry: point"),
    "zero_quaternion": (POINT + "obstacles: [{name: a, type: box, size: [1, 1, 1], orientation: [0, 0, 0, 0]}]\n",
                        "obstacles[0].orientation", "non-zero"),
    "short_size": (POINT + "obstacles: [{name: a, type: box, size: [1, 1]}]\n", "obstacles[0].size", "3 values"),
    "negative_radius": (POINT + "obstacles: [{name: a, type: sphere, radius: -1}]\n", "obstacles[0].radius", "positive"),
    "unknown_type": (POINT + "obstacles: [{name: a, type: cone, radius: 1}]\n", "obstacles[0].type", "box, sphere"),
    "key_of_other_type": (POINT + "obstacles: [{name: a, type: sphere, radius: 1, size: [1, 1, 1]}]\n",
                          "obstacles[0].size", "unknown field"),
    "missing_dimension": (POINT + "obstacles: [{name: a, type: cylinder, radius: 1}]\n", "obstacles[0].length", "missing"),
    "duplicate_obstacle": (POINT + "obstacles: [{name: a, type: sphere, radius: 1}, {name: a, type: sphere, radius: 2}]\n",
                           "obstacles[1].name", "twice"),
    "missing_mesh": (POINT + "obstacles: [{name: m, type: mesh, file: nowhere.stl}]\n", "obstacles[0].file", "not found"),
    "unknown_allowed_name": (POINT + "allowed_collisions: [[point, wall]]\n", "allowed_collisions[0][1]", "unknown link or obstacle"),
    "self_collision_type": (POINT + "self_collision: yes please\n", "self_collision", "true or false"),
    "unknown_option": (POINT + "planner: {waypoint: 10}\n", "planner.waypoint", "unknown planner option"),
    "int_option_float": (POINT + "planner: {waypoints: 10.5}\n", "planner.waypoints", "integer"),
    "bool_option_int": (POINT + "planner: {verbose: 1}\n", "planner.verbose", "true or false"),
    "float_option_bool": (POINT + "planner: {safety_margin: true}\n", "planner.safety_margin", "number"),
    "str_option": (POINT + "planner: {solver: 3}\n", "planner.solver", "one of osqp"),
    "null_option": (POINT + "planner: {safety_margin: null}\n", "planner.safety_margin", "number"),
    "fixed_joint_in_group": (POINT + "fixed_joints: {x: 0}\n", "fixed_joints.x", "planning group"),
    "fixed_joint_unknown": (POINT + "fixed_joints: {elbow: 0}\n", "fixed_joints.elbow", "unknown joint"),
    "robot_mapping_both": (POINT.replace("robot: point2d", "robot: {name: point2d, urdf: a.urdf}"), "robot", "not both"),
    "missing_urdf": (POINT.replace("robot: point2d", "robot: {urdf: nowhere.urdf}"), "robot.urdf", "not found"),
    "moveit_scene_alone": ("robot_model_name: panda\nworld: {}\n", None, "MotionPlanRequest"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_gives_one_line_error_naming_file_and_field(tmp_path, case):
    text, field, words = BAD_SCENES[case]
    path = write(tmp_path, text)
    message = scene_error(path)
    if field is not None:
        assert f"{path}: {field}: " in message, message
    assert words in message, message


def test_missing_and_empty_files(tmp_path):
    assert "not found" in scene_error(tmp_path / "nope.yaml")
    assert "empty" in scene_error(write(tmp_path, ""))


def test_unreadable_mesh(tmp_path):
    (tmp_path / "junk.stl").write_bytes(b"this is not a mesh")
    message = scene_error(write(tmp_path, POINT + "obstacles: [{name: m, type: mesh, file: junk.stl}]\n"))
    assert "obstacles[0].file" in message and "junk.stl" in message


def test_flat_mesh(tmp_path):
    import trimesh

    trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], faces=[[0, 1, 2], [1, 3, 2]]).export(
        tmp_path / "flat.stl")
    message = scene_error(write(tmp_path, POINT + "obstacles: [{name: m, type: mesh, file: flat.stl}]\n"))
    assert "obstacles[0].file" in message and "convex" in message


def test_goal_outside_limits_names_joint_value_and_limits(tmp_path):
    message = scene_error(write(tmp_path, "robot: planar2r\nstart: [0, 0]\ngoal: [0, 7]\n"))
    assert re.search(r"goal\[1\]: joint joint2 = 7 is outside its limits \[-?[\d.]+, [\d.]+\]", message), message


# =========================================================================== MoveIt: every MotionBenchMaker problem


def mbm_pairs():
    root = shared_data("mbm-dev")
    pairs = []
    for scene in sorted(root.glob("*/scene*.yaml")):
        request = scene.with_name(scene.name.replace("scene", "request"))
        pairs.append((scene, request))
    return pairs


def test_moveit_import_of_every_mbm_problem():
    pairs = mbm_pairs()
    assert len(pairs) == 70
    for scene_path, request_path in pairs:
        scene = yaml.safe_load(scene_path.read_text())
        request = yaml.safe_load(request_path.read_text())
        p = load_scene(scene_path, request_path)
        assert p.name == f"{scene_path.parent.name}/{scene_path.stem}"
        assert p.robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
        js = request["start_state"]["joint_state"]
        start = dict(zip(js["name"], js["position"]))
        np.testing.assert_allclose(p.start, [start[j] for j in p.robot.joint_names])
        goal = {c["joint_name"]: c["position"] for c in request["goal_constraints"][0]["joint_constraints"]}
        assert len(goal) == 7
        np.testing.assert_allclose(p.goal, [goal[j] for j in p.robot.joint_names])
        primitives = sum(len(o["primitives"]) for o in scene["world"]["collision_objects"])
        assert len(p.world.obstacles) == primitives
        assert {o.name for o in p.world.obstacles} == {o["id"] for o in scene["world"]["collision_objects"]}


def test_moveit_import_places_obstacles_right():
    """With the dataset's own Panda (real meshes) every start and goal is collision-free, as
    measured for these files; this catches wrong poses, cylinder dimension order or ACM use."""
    urdf, srdf = shared_data("panda", "panda.urdf"), shared_data("panda", "panda.srdf")
    for scene_path, request_path in mbm_pairs():
        p = load_scene(scene_path, request_path, urdf=urdf, srdf=srdf)
        d = p.world.distances(np.stack([p.start, p.goal]), query_distance=0.0)
        assert len(d) == 0, (p.name, [p.world.describe_pair(d, i) for i in range(len(d))])


def test_moveit_import_with_explicit_urdf_and_srdf():
    scene, request = mbm_pairs()[0]
    urdf, srdf = shared_data("panda", "panda.urdf"), shared_data("panda", "panda.srdf")
    p = load_scene(scene, request, urdf=urdf, srdf=srdf)
    assert p.robot.source == str(urdf)
    shipped = load_scene(scene, request)
    np.testing.assert_allclose(p.start, shipped.start)
    np.testing.assert_allclose(p.goal, shipped.goal)


# =========================================================================== MoveIt: synthetic files

MOVEIT_SCENE = {
    "robot_model_name": "panda",
    "fixed_frame_transforms": [{"transform": {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1]},
                                "child_frame_id": "world"}],
    "world": {"collision_objects": [
        {"id": "table", "primitives": [{"type": "box", "dimensions": [1, 1, 0.1]}],
         "primitive_poses": [{"position": [0.6, 0, -0.2], "orientation": [0, 0, 0, 1]}]},
        {"id": "can", "pose": {"position": {"x": 0.5, "y": 0.3, "z": 0.1}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
         "primitives": [{"type": "cylinder", "dimensions": [0.2, 0.03]}, {"type": 2, "dimensions": [0.02]}],
         "primitive_poses": [{"position": [0, 0, 0], "orientation": [0, 0, 0, 1]},
                             {"position": [0, 0, 0.15], "orientation": [0, 0, 0, 1]}],
         "meshes": [{"vertices": [{"x": 0, "y": 0, "z": 0}, [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]],
                     "triangles": [{"vertex_indices": [0, 1, 2]}, {"vertex_indices": [0, 1, 3]}]}],
         "mesh_poses": [{"position": [0, 0, 0.3], "orientation": [0, 0, 0, 1]}]},
    ]},
    "allowed_collision_matrix": {"entry_names": ["panda_hand", "can"],
                                 "entry_values": [[False, True], [True, False]]},
}
MOVEIT_REQUEST = {
    "group_name": "panda_arm",
    "start_state": {"joint_state": {
        "name": [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"],
        "position": [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.065, 0.065]}},
    "goal_constraints": [{"joint_constraints": [{"joint_name": f"panda_joint{i}", "position": v}
                                                for i, v in zip(range(1, 8), [0.5, 0, 0, -1.5, 0, 1.5, 0.785])]}],
}


def moveit_files(tmp_path, scene=None, request=None):
    s, r = tmp_path / "scene0001.yaml", tmp_path / "request0001.yaml"
    s.write_text(yaml.safe_dump(scene if scene is not None else MOVEIT_SCENE))
    r.write_text(yaml.safe_dump(request if request is not None else MOVEIT_REQUEST))
    return s, r


def test_moveit_synthetic_object_pose_meshes_and_acm(tmp_path):
    s, r = moveit_files(tmp_path)
    p = load_scene(s, r)
    names = [o.name for o in p.world.obstacles]
    assert names == ["table", "can", "can/1", "can/2"]
    np.testing.assert_allclose(p.world.obstacles[2].pose[:3, 3], [0.5, 0.3, 0.25])  # object pose @ primitive pose
    np.testing.assert_allclose(p.world.obstacles[3].pose[:3, 3], [0.5, 0.3, 0.4])
    assert isinstance(p.world.obstacles[1].shape, Cylinder) and p.world.obstacles[1].shape.length == 0.2
    assert isinstance(p.world.obstacles[3].shape, ConvexMesh)
    pairs = {(p.robot.collision_bodies[b].link, p.world.obstacles[o].name) for b, o in p.world.world_pairs}
    assert not any(link == "panda_hand" and obs.startswith("can") for link, obs in pairs)  # the ACM allows them
    assert ("panda_hand", "table") in pairs and ("panda_link7", "can/2") in pairs
    assert p.name == f"{tmp_path.name}/scene0001"


def _modified(base, path, value):
    import copy

    data = copy.deepcopy(base)
    cur = data
    for key in path[:-1]:
        cur = cur[key]
    if value is _DELETE:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return data


_DELETE = object()
_OBJ = ("world", "collision_objects", 0)

BAD_MOVEIT = {
    # name: (which file, path into it, new value, field expected, words expected)
    "unknown_robot": ("scene", ("robot_model_name",), "fetch", "robot_model_name", "shipped robots"),
    "cone": ("scene", _OBJ + ("primitives", 0, "type"), "cone", "world.collision_objects[0].primitives[0].type", "cone"),
    "box_dims": ("scene", _OBJ + ("primitives", 0, "dimensions"), [1, 1], "world.collision_objects[0].primitives[0].dimensions", "3 values"),
    "pose_count": ("scene", _OBJ + ("primitive_poses",), [], "world.collision_objects[0].primitive_poses", "1 pose(s)"),
    "nan_position": ("scene", _OBJ + ("primitive_poses", 0, "position"), [0, float("nan"), 0],
                     "world.collision_objects[0].primitive_poses[0].position[1]", "finite"),
    "zero_quaternion": ("scene", _OBJ + ("primitive_poses", 0, "orientation"), [0, 0, 0, 0],
                        "world.collision_objects[0].primitive_poses[0].orientation", "non-zero"),
    "moved_world": ("scene", ("fixed_frame_transforms", 0, "transform", "translation"), [1, 0, 0],
                    "fixed_frame_transforms[0].transform", "not supported"),
    "acm_size": ("scene", ("allowed_collision_matrix", "entry_values"), [[False]], "allowed_collision_matrix.entry_values", "2 values"),
    "group": ("request", ("group_name",), "manipulator", "group_name", "groups of panda: panda_arm"),
    "start_missing_group_joint": ("request", ("start_state", "joint_state", "name", 3), "l_wheel_joint",
                                  "start_state.joint_state.name", "missing planning-group joints panda_joint4"),
    "start_count": ("request", ("start_state", "joint_state", "position"), [0, 0], "start_state.joint_state.position", "9 positions"),
    "start_limits": ("request", ("start_state", "joint_state", "position", 3), 1.0, "start_state.joint_state.position[3]",
                     "joint panda_joint4 = 1 is outside its limits [-3.1416, 0.0873]"),
    "goal_missing_joint": ("request", ("goal_constraints", 0, "joint_constraints", 6), _DELETE,
                           "goal_constraints[0].joint_constraints", "missing planning-group joints panda_joint7"),
    "goal_value": ("request", ("goal_constraints", 0, "joint_constraints", 3, "position"), "x",
                   "goal_constraints[0].joint_constraints[3].position", "expected a number"),
    "goal_limits": ("request", ("goal_constraints", 0, "joint_constraints", 3, "position"), 0.5,
                    "goal_constraints[0].joint_constraints[3].position", "outside its limits"),
    "pose_and_joint_goal": ("request", ("goal_constraints", 0, "position_constraints"), [{"link_name": "panda_hand"}],
                            "goal_constraints[0].joint_constraints", "not both"),
    "no_goal": ("request", ("goal_constraints",), [], "goal_constraints", "at least one"),
}


@pytest.mark.parametrize("case", sorted(BAD_MOVEIT))
def test_bad_moveit_input_gives_one_line_error(tmp_path, case):
    which, path, value, field, words = BAD_MOVEIT[case]
    scene = _modified(MOVEIT_SCENE, path, value) if which == "scene" else MOVEIT_SCENE
    request = _modified(MOVEIT_REQUEST, path, value) if which == "request" else MOVEIT_REQUEST
    s, r = moveit_files(tmp_path, scene, request)
    message = scene_error(s, r)
    named = s if which == "scene" else r
    assert f"{named}: {field}: " in message, message
    assert words in message, message


def test_moveit_joints_the_robot_lacks_are_ignored_with_a_warning(tmp_path):
    request = copy.deepcopy(MOVEIT_REQUEST)  # a request for a mobile manipulator whose URDF was trimmed
    request["start_state"]["joint_state"]["name"] += ["l_wheel_joint", "r_wheel_joint"]
    request["start_state"]["joint_state"]["position"] += [12.5, -3.0]
    request["goal_constraints"][0]["joint_constraints"].append({"joint_name": "l_wheel_joint", "position": 1.0})
    s, r = moveit_files(tmp_path, request=request)
    with pytest.warns(scopt.RobotModelWarning) as caught:
        problem = load_scene(s, r)
    messages = [str(w.message) for w in caught]
    assert any(f"{r}: start_state.joint_state.name: ignored 2 joint(s)" in m and "l_wheel_joint, r_wheel_joint" in m
               for m in messages), messages
    assert any("goal_constraints[0].joint_constraints: ignored 1 joint(s)" in m for m in messages), messages
    assert problem.start.tolist() == [0, -0.785, 0, -2.356, 0, 1.571, 0.785]


def test_moveit_malformed_request(tmp_path):
    s, r = moveit_files(tmp_path)
    r.write_text("start_state: {joint_state: [\n")
    message = scene_error(s, r)
    assert str(r) in message and "malformed YAML" in message


# =========================================================================== joints outside the planning group

TREE_SRDF = """<?xml version="1.0"?>
<robot name="tree">
  <group name="arms"><joint name="shoulder_l"/><joint name="shoulder_r"/></group>
  <group name="all"><joint name="waist"/><joint name="shoulder_l"/><joint name="shoulder_r"/><joint name="slider"/></group>
  <group_state name="home" group="arms"><joint name="shoulder_l" value="0.1"/><joint name="shoulder_r" value="-0.1"/></group_state>
</robot>
"""


def tree_robot(tmp_path):
    from robots_for_tests import write_tree

    urdf = write_tree(tmp_path)
    srdf = tmp_path / "tree.srdf"
    srdf.write_text(TREE_SRDF)
    return urdf, srdf


def test_fixed_joints_and_group(tmp_path):
    tree_robot(tmp_path)
    text = """\
robot: {urdf: tree.urdf, srdf: tree.srdf, group: arms}
fixed_joints: {waist: 0.3, slider: 0.1}
start: home
goal: {shoulder_l: 1, shoulder_r: 0}
"""
    p = load_scene(write(tmp_path, text))
    assert p.robot.joint_names == ["shoulder_l", "shoulder_r"]
    assert p.robot.fixed_positions == {"waist": 0.3, "slider": 0.1}
    np.testing.assert_allclose(p.start, [0.1, -0.1])
    message = scene_error(write(tmp_path, text.replace("slider: 0.1", "follower: 0.1")))
    assert "fixed_joints.follower" in message and "mimics shoulder_l" in message
    message = scene_error(write(tmp_path, text.replace("slider: 0.1", "tip_l: 0.1")))
    assert "fixed_joints.tip_l" in message and "fixed joint" in message
    message = scene_error(write(tmp_path, text.replace("slider: 0.1", "slider: 0.5")))
    assert "fixed_joints.slider" in message and "outside its limits [0, 0.3]" in message
    message = scene_error(write(tmp_path, text.replace("group: arms", "group: legs")))
    assert "robot.group" in message and "groups of tree: arms, all" in message
    p = load_scene(write(tmp_path, text.replace("group: arms", "group: all").replace("fixed_joints: {waist: 0.3, slider: 0.1}\n", "")
                         .replace("start: home", "start: [0, 0, 0, 0]")
                         .replace("goal: {shoulder_l: 1, shoulder_r: 0}", "goal: [1, 1, 1, 0.2]")))
    assert p.robot.dof == 4


def test_moveit_start_state_holds_other_joints_and_ignores_fixed_ones(tmp_path):
    urdf, srdf = tree_robot(tmp_path)
    scene = {"robot_model_name": "tree", "world": {"collision_objects": []}}
    request = {
        "group_name": "arms",
        "start_state": {"joint_state": {"name": ["waist", "shoulder_l", "tip_l", "shoulder_r", "follower", "slider"],
                                        "position": [0.25, 0.5, 9.0, -0.5, 9.0, 0.2]}},
        "goal_constraints": [{"joint_constraints": [{"joint_name": "shoulder_r", "position": 1},
                                                    {"joint_name": "shoulder_l", "position": 0},
                                                    {"joint_name": "slider", "position": 0.2}]}],
    }
    s, r = moveit_files(tmp_path, scene, request)
    p = load_scene(s, r, urdf=urdf, srdf=srdf)
    np.testing.assert_allclose(p.start, [0.5, -0.5])
    np.testing.assert_allclose(p.goal, [0.0, 1.0])
    assert p.robot.fixed_positions == {"waist": 0.25, "slider": 0.2}
    assert len(p.world.obstacles) == 0
    # the goal may not move a joint outside the group
    request["goal_constraints"][0]["joint_constraints"][2]["position"] = 0.1
    s, r = moveit_files(tmp_path, scene, request)
    message = scene_error(s, r, urdf=urdf, srdf=srdf)
    assert "goal_constraints[0].joint_constraints[2].position" in message and "slider" in message
    # without urdf=, an unknown robot_model_name lists the shipped robots
    assert "robot_model_name" in scene_error(s, r)


def test_every_mbm_start_and_goal_is_collision_free_with_the_shipped_panda():
    """The shipped model is tight enough for the MotionBenchMaker grasps (2.7 mm to 3 cm)."""
    closest = np.inf
    for scene_path, request_path in mbm_pairs():
        p = load_scene(scene_path, request_path)  # robot_model_name: panda -> the shipped model
        assert p.robot.source.endswith("scopt/robots/panda/panda.urdf")
        d = p.world.distances(np.stack([p.start, p.goal]), query_distance=0.05)
        assert len(d) == 0 or d.distance.min() > 0, (p.name, [p.world.describe_pair(d, i) for i in range(len(d))])
        if len(d):
            closest = min(closest, float(d.distance.min()))
    assert closest < 0.01  # some goals really are grasps within a centimetre of the object


def test_shipped_panda_does_not_stick_out_of_the_real_meshes():
    """Every shipped convex piece lies within 1 mm of the source collision mesh's hull.

    (The exact check against the non-convex link6 soup is tools/convert_panda.py's; here we
    check the weaker, cheap property on every link: no shipped vertex is more than 1 mm
    outside the convex hull of the source mesh.)"""
    import trimesh
    from scipy.spatial import ConvexHull

    import scopt

    source = shared_data("panda", "meshes", "collision")
    panda = scopt.load_robot("panda")
    mesh_of = {"panda_link%d" % i: f"link{i}.obj" for i in range(8)}
    mesh_of.update({"panda_hand": "hand.obj", "panda_leftfinger": "finger.obj", "panda_rightfinger": "finger.obj"})
    for body in panda.collision_bodies:
        original = trimesh.load(source / mesh_of[body.link], force="mesh")
        planes = ConvexHull(np.asarray(original.vertices)).equations  # (F, 4), outward unit normals
        # shipped vertices in the source mesh's frame (the collision origin is the same in both URDFs)
        verts = body.shape.vertices
        outside = (verts @ planes[:, :3].T + planes[:, 3]).max(axis=1)  # > 0: outside the hull, m
        assert outside.max() < 1e-3, (body.link, float(outside.max()))


def test_libyaml_and_python_readers_agree_on_every_scene_file(tmp_path):
    """`read_yaml` reads through libyaml when it can: the same data as the pure-Python loader
    on every shipped scene and every mbm-dev file (when present), the YAML 1.2 floats
    included; and what libyaml's path cannot check (nesting, duplicate keys) falls back to
    the Python loader's one-line errors."""
    from scopt.scenes import fields

    if fields._FastLoader is None:
        pytest.skip("PyYAML was built without libyaml: only the Python loader runs")
    files = sorted(SCENES.glob("*.yaml"))
    root = shared_data_dir()
    if root is not None and (root / "mbm-dev").is_dir():
        files += sorted((root / "mbm-dev").glob("*/*.yaml"))[:40]
    for path in files:
        text = path.read_text()
        fast = fields._fast_load(text)
        assert fast is not None, path
        assert fast[0] == yaml.load(text, Loader=fields._Loader), path  # noqa: S506
    text = "a: 1e-3\nb: [1E+2, -2e5]\n"
    assert fields._fast_load(text)[0] == {"a": 0.001, "b": [100.0, -200000.0]}
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert fields._fast_load(deep.read_text()) is None  # refused before libyaml's recursive composer
    with pytest.raises(SceneError, match="nested more than 32"):
        fields.read_yaml(deep, "scene")
    twice = tmp_path / "twice.yaml"
    twice.write_text("a: 1\na: 2\n")
    with pytest.raises(SceneError, match="duplicate key 'a'"):
        fields.read_yaml(twice, "scene")
