"""Pose goals: PoseGoal inputs, the pose residual's Jacobian against finite differences, the
free-goal layout of the terms, scenes with pose goals and plans that reach the pose.
Units: m, rad; quaternions (x, y, z, w)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

import scopt
from conftest import SCENES, shared_data
from scopt.errors import ModelError, UnknownNameError
from scopt.goals import PoseGoal, exp_rotation, matrix_to_quaternion, pose_errors, pose_of
from scopt.terms import (CollisionPenalty, PoseGoalTerm, SmoothnessCost, TrajectoryLayout, VelocityLimits,
                         smoothness_value)
from test_cli_plan import needs_panda


@pytest.fixture(scope="module")
def panda():
    needs_panda()
    return scopt.load_robot("panda")


def random_goal(rng, free_axis=None, offset=(0.0, 0.0, 0.1)):
    quat = matrix_to_quaternion(exp_rotation(rng.normal(size=3)))
    return PoseGoal("panda_hand", [0.5, 0.1, 0.4], quat, offset=offset, free_axis=free_axis)


# --------------------------------------------------------------------------- inputs


@pytest.mark.parametrize("kwargs, words", [
    ({"position": [0, 0]}, "position: expected 3 numbers"),
    ({"position": [0, np.nan, 0]}, "position: expected finite"),
    ({"quaternion_xyzw": [0, 0, 0, 0]}, "quaternion_xyzw"),
    ({"quaternion_xyzw": [0, 0, 1]}, "quaternion_xyzw: expected 4 numbers"),
    ({"position_tolerance": 0}, "position_tolerance"),
    ({"orientation_tolerance": np.inf}, "orientation_tolerance"),
    ({"offset": "abc"}, "offset"),
    ({"free_axis": "w", "quaternion_xyzw": [0, 0, 0, 1]}, "free_axis"),
    ({"free_axis": "z"}, "free_axis: needs a quaternion"),
])
def test_pose_goal_refuses_bad_inputs_naming_the_field(kwargs, words):
    args = {"link": "panda_hand", "position": [0.5, 0, 0.5], **kwargs}
    with pytest.raises(ModelError, match=words):
        PoseGoal(**args)


def test_pose_goal_normalizes_the_quaternion_and_checks_the_link(panda):
    g = PoseGoal("panda_hand", [0.5, 0, 0.5], [0, 0, 0, 2.0])
    np.testing.assert_allclose(g.quaternion_xyzw, [0, 0, 0, 1])
    with pytest.raises(UnknownNameError, match="unknown link 'hand'"):
        PoseGoal("hand", [0.5, 0, 0.5]).check(panda)
    with pytest.raises(ModelError, match="does not move"):
        PoseGoal("panda_link0", [0, 0, 0]).check(panda)
    world = scopt.CollisionWorld(panda, [])
    with pytest.raises(UnknownNameError):
        scopt.Problem(panda, world, np.zeros(7), PoseGoal("hand", [0.5, 0, 0.5]))


# --------------------------------------------------------------------------- the residual's Jacobian


@pytest.mark.parametrize("free_axis, with_orientation", [(None, True), ("x", True), ("z", True), (None, False)])
def test_pose_residual_jacobian_matches_finite_differences(panda, free_axis, with_orientation):
    rng = np.random.default_rng(3)
    goal = random_goal(rng, free_axis)
    if not with_orientation:
        goal = PoseGoal("panda_hand", goal.position, offset=goal.offset)
    term = PoseGoalTerm(panda, goal)
    M = 6
    term.setup(TrajectoryLayout(M, 7, np.zeros(7), None, free_goal=True))
    traj = rng.uniform(panda.lower, panda.upper, size=(M, 7)) * 0.8
    lin = term.linearize(traj)
    x0 = term.layout.vector(traj)
    np.testing.assert_allclose(lin.A @ x0 + lin.b, term.residuals(traj), atol=1e-12)
    A = lin.A.toarray()
    assert np.all(A[:, :-7] == 0)  # only the last waypoint
    h = 1e-6
    for j in range(7):
        plus, minus = traj.copy(), traj.copy()
        plus[-1, j] += h
        minus[-1, j] -= h
        fd = (term.residuals(plus) - term.residuals(minus)) / (2 * h)
        np.testing.assert_allclose(A[:, -7 + j], fd, atol=1e-6)
    assert A.shape[0] == 2 * (3 + goal.orientation_rows)


def test_orientation_error_is_the_angle_of_the_relative_rotation(panda):
    rng = np.random.default_rng(5)
    q = rng.uniform(panda.lower, panda.upper) * 0.7
    p, quat = pose_of(panda, q, "panda_hand")
    R = scopt.geometry.quaternion_to_matrix(quat)
    turn = exp_rotation(np.array([0.0, 0.0, 0.3]))  # 0.3 rad about the hand's z axis
    goal = PoseGoal("panda_hand", p, matrix_to_quaternion(R @ turn))
    pos, rot = goal.errors(panda, q)
    assert pos[0] < 1e-12 and rot[0] == pytest.approx(0.3, abs=1e-9)
    free = PoseGoal("panda_hand", p, matrix_to_quaternion(R @ turn), free_axis="z")
    assert free.errors(panda, q)[1][0] < 1e-9  # rotation about the free axis does not count
    tilt = PoseGoal("panda_hand", p, matrix_to_quaternion(R @ exp_rotation([0.2, 0, 0])), free_axis="z")
    assert tilt.errors(panda, q)[1][0] == pytest.approx(0.2, abs=1e-9)
    T = panda.forward_kinematics(q)[panda.link_index("panda_hand")]
    assert pose_errors(goal, T).shape == (1, 6) and pose_errors(free, T).shape == (1, 5)


# --------------------------------------------------------------------------- the free-goal layout


def test_layout_with_a_free_goal_stacks_waypoints_1_to_N():
    start = np.array([0.0, 1.0])
    layout = TrajectoryLayout(5, 2, start, None, free_goal=True)
    assert layout.num_free == 4 and layout.size == 8
    traj = np.arange(10.0).reshape(5, 2)
    traj[0] = start
    np.testing.assert_array_equal(layout.vector(traj), traj[1:].ravel())
    np.testing.assert_array_equal(layout.trajectory(layout.vector(traj)), traj)
    assert list(layout.is_free([0, 1, 4])) == [False, True, True]
    np.testing.assert_array_equal(layout.columns(np.array([4])), [[6, 7]])
    fixed = TrajectoryLayout(5, 2, start, np.ones(2))
    assert fixed.num_free == 3 and fixed.size == 6 and not fixed.is_free([4])[0]


def test_smoothness_and_velocity_limits_with_a_free_goal():
    rng = np.random.default_rng(0)
    M, n = 9, 3
    start = rng.normal(size=n)
    cost = SmoothnessCost(M, n, start, None, velocity=0.3, acceleration=1.0, jerk=0.2)
    cost.setup(TrajectoryLayout(M, n, start, None, free_goal=True))
    traj = np.vstack([start, rng.normal(size=(M - 1, n))])
    assert cost.value(traj) == pytest.approx(smoothness_value(traj, cost.weights))
    q = cost.quadratic()
    x = traj[1:].ravel()
    assert 0.5 * x @ (q.H @ x) + q.g @ x + q.c == pytest.approx(smoothness_value(traj, cost.weights))
    assert np.linalg.eigvalsh(q.H.toarray()).min() > 1e-10  # still definite: the start anchors it
    vl = VelocityLimits(M, n, start, None, max_step=0.5)
    G, h = vl.rows()
    steps = np.abs(np.diff(traj, axis=0)).ravel()
    np.testing.assert_allclose(np.maximum(0, G @ x - h).max(), max(0.0, steps.max() - 0.5), atol=1e-12)
    with pytest.raises(ModelError, match="free"):
        cost.setup(TrajectoryLayout(M, n, start, np.zeros(n)))


def test_collision_linearization_reaches_the_free_last_waypoint(panda):
    world = scopt.CollisionWorld(panda, [scopt.Obstacle.at("box", scopt.Box((0.2, 0.2, 0.2)), position=(0.45, 0, 0.35))])
    ready = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    M = 5
    term = CollisionPenalty(world, ready, None, M, margin=0.05, buffer=0.1, free_goal=True)
    term.setup(TrajectoryLayout(M, 7, ready, None, free_goal=True))
    hand_low = ready.copy()
    hand_low[1], hand_low[3] = 0.6, -1.6
    traj = np.linspace(ready, hand_low, M)
    lin = term.linearize(traj)
    assert lin.A.shape[1] == 7 * (M - 1)
    last = lin.A.toarray()[:, -7:]
    assert np.abs(last).max() > 0  # rows of the last waypoint reach its columns
    np.testing.assert_allclose(lin.A @ term.layout.vector(traj) + lin.b, term.residuals(traj), atol=1e-12)


# --------------------------------------------------------------------------- plans


def test_planar_position_goal_may_end_on_another_ik_branch():
    problem = scopt.load_scene(SCENES / "planar2r_links.yaml")
    tool, _ = pose_of(problem.robot, problem.goal, "tool")
    posed = problem.with_goal(PoseGoal("tool", tool))
    result = scopt.plan(posed)
    assert result.success, result.message
    m = result.metrics
    assert m["goal_position_error_m"] <= 1e-3 and m["goal_orientation_error_rad"] == 0.0
    np.testing.assert_allclose(problem.robot.link_position(result.positions[-1], "tool"), tool, atol=1e-3)
    np.testing.assert_array_equal(result.positions[0], problem.start)
    assert scopt.validate(posed, result.positions).valid
    assert "IK solution" in m["initialization"] and m["pose_goal_mode"] == "free last waypoint"
    # the validation refuses a trajectory that stops short of the pose
    short = result.positions.copy()
    short[-1] = short[-2]
    report = scopt.validate(posed, short)
    assert not report.endpoints_match and "final pose off by" in report.summary()
    json_text = result.to_json()
    assert "goal_position_error_m" in json_text


def test_panda_pose_shelf_plan_is_valid_and_reaches_the_pose(panda):
    problem = scopt.load_scene(SCENES / "panda_pose_shelf.yaml")
    goal = problem.pose_goal
    assert goal.link == "panda_hand" and goal.position_tolerance == 0.001 and goal.orientation_tolerance == 0.01
    result = scopt.plan(problem)
    assert result.success, result.message
    assert scopt.validate(problem, result.positions, resolution=0.005).valid
    pos, rot = goal.errors(problem.robot, result.positions[-1])
    assert pos[0] <= 1e-3 and rot[0] <= 0.01
    assert result.metrics["goal_position_error_m"] == pytest.approx(pos[0])
    np.testing.assert_array_equal(result.positions[0], problem.start)


def test_chomp_fixes_the_last_waypoint_at_an_ik_solution():
    problem = scopt.load_scene(SCENES / "lesson_2r.yaml")  # CHOMP fails planar2r_links with a joint goal too
    tool, _ = pose_of(problem.robot, problem.goal, "tool")
    result = scopt.plan(problem.with_goal(PoseGoal("tool", tool)), optimizer="chomp")
    assert result.metrics["pose_goal_mode"] == "last waypoint fixed at IK solution 1"
    assert result.success, result.message
    assert result.metrics["goal_position_error_m"] < 1e-4  # the IK solution's own accuracy


def test_unreachable_pose_is_refused_before_optimizing():
    problem = scopt.load_scene(SCENES / "planar2r_links.yaml")
    result = scopt.plan(problem.with_goal(PoseGoal("tool", [3.0, 0.0, 0.0])))
    assert not result.success and result.status == "infeasible"
    assert "no IK solution inside the joint limits" in result.message


# --------------------------------------------------------------------------- MoveIt requests


def _pose_request(request_path, region, orientation=True):
    data = yaml.safe_load(request_path.read_text())
    problem_goal = {c["joint_name"]: c["position"] for c in data["goal_constraints"][0]["joint_constraints"]}
    constraint = {"position_constraints": [{
        "link_name": "panda_hand", "header": {"frame_id": "panda_link0"},
        "target_point_offset": {"x": 0.0, "y": 0.0, "z": 0.0},
        "constraint_region": {"primitives": [region],
                              "primitive_poses": [{"position": [0.5, 0.1, 0.4], "orientation": [0, 0, 0, 1]}]},
        "weight": 1.0}]}
    if orientation:
        constraint["orientation_constraints"] = [{
            "link_name": "panda_hand", "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
            "absolute_x_axis_tolerance": 0.02, "absolute_y_axis_tolerance": 0.01,
            "absolute_z_axis_tolerance": 3.2, "weight": 1.0}]
    out = copy.deepcopy(data)
    out["goal_constraints"] = [constraint]
    return out, problem_goal


def test_moveit_position_and_orientation_constraints_become_a_pose_goal(tmp_path):
    folder = shared_data("mbm-dev", "box_panda")
    request, _ = _pose_request(folder / "request0001.yaml", {"type": "box", "dimensions": [0.004, 0.002, 0.01]})
    path = tmp_path / "request.yaml"
    path.write_text(yaml.safe_dump(request))
    problem = scopt.load_scene(folder / "scene0001.yaml", request=path)
    g = problem.pose_goal
    np.testing.assert_allclose(g.position, [0.5, 0.1, 0.4])
    np.testing.assert_allclose(g.quaternion_xyzw, [1, 0, 0, 0])
    assert g.position_tolerance == pytest.approx(0.001)  # the box's inscribed ball
    assert g.orientation_tolerance == pytest.approx(0.01) and g.free_axis == "z"
    request, _ = _pose_request(folder / "request0001.yaml", {"type": 2, "dimensions": [0.003]}, orientation=False)
    path.write_text(yaml.safe_dump(request))
    g = scopt.load_scene(folder / "scene0001.yaml", request=path).pose_goal
    assert g.quaternion_xyzw is None and g.position_tolerance == pytest.approx(0.003)


@pytest.mark.parametrize("change, field, words", [
    (lambda c: c["position_constraints"][0].update(link_name="hand"), "position_constraints[0].link_name",
     "unknown link"),
    (lambda c: c["position_constraints"][0]["constraint_region"]["primitives"][0].update(type="cylinder"),
     "position_constraints[0].constraint_region.primitives[0].type", "box or sphere"),
    (lambda c: c["position_constraints"][0]["constraint_region"].update(primitive_poses=[]),
     "position_constraints[0].constraint_region.primitive_poses", "expected one pose"),
    (lambda c: c["orientation_constraints"][0].update(link_name="panda_link7"),
     "orientation_constraints[0].link_name", "panda_hand"),
    (lambda c: c["orientation_constraints"][0].update(orientation=[0, 0, 0, 0]),
     "orientation_constraints[0].orientation", "non-zero"),
    (lambda c: c.pop("position_constraints"), "position_constraints", "alone"),
    (lambda c: c["position_constraints"][0].update(header={"frame_id": "camera"}),
     "position_constraints[0].header.frame_id", "planning frame"),
])
def test_bad_moveit_pose_constraints_give_one_line_errors(tmp_path, change, field, words):
    folder = shared_data("mbm-dev", "box_panda")
    request, _ = _pose_request(folder / "request0001.yaml", {"type": "box", "dimensions": [0.002, 0.002, 0.002]})
    change(request["goal_constraints"][0])
    path = tmp_path / "request.yaml"
    path.write_text(yaml.safe_dump(request))
    with pytest.raises(scopt.SceneError) as err:
        scopt.load_scene(folder / "scene0001.yaml", request=path)
    message = str(err.value)
    assert "\n" not in message and f"goal_constraints[0].{field}: " in message and words in message, message


# --------------------------------------------------------------------------- the command line


def test_cli_inspect_plan_and_check_a_pose_goal_scene(tmp_path, capsys, panda):
    from scopt.cli import main

    scene = SCENES / "panda_pose_shelf.yaml"
    assert main(["inspect", str(scene)]) == 0
    out = capsys.readouterr().out
    assert "goal: pose of panda_hand" in out and "collision-free IK solution(s)" in out
    unreachable = tmp_path / "far.yaml"
    unreachable.write_text(scene.read_text().replace("position: [0.7159, 0.0999, 0.5726]", "position: [2.0, 0.0, 0.5]"))
    assert main(["inspect", str(unreachable)]) == 1
    assert "no collision-free IK solution" in capsys.readouterr().out
    traj = tmp_path / "out.json"
    assert main(["plan", str(scene), "--out", str(traj)]) == 0
    assert "final pose off by" in capsys.readouterr().out
    assert main(["check", str(scene), str(traj)]) == 0


# --------------------------------------------------------------------------- path constraints


def test_path_orientation_linearization_matches_finite_differences(panda):
    from scopt.terms import PathOrientationTerm

    rng = np.random.default_rng(8)
    for axis, free_goal in ((None, False), ("z", True)):
        c = scopt.OrientationConstraint("panda_hand", matrix_to_quaternion(exp_rotation(rng.normal(size=3))), 0.1, axis)
        term = PathOrientationTerm(panda, c)
        M = 5
        traj = rng.uniform(panda.lower, panda.upper, size=(M, 7)) * 0.8
        term.setup(TrajectoryLayout(M, 7, traj[0], None if free_goal else traj[-1], free_goal=free_goal))
        lin = term.linearize(traj)
        x0 = term.layout.vector(traj)
        np.testing.assert_allclose(lin.A @ x0 + lin.b, term.residuals(traj), atol=1e-12)
        h = 1e-6
        A = lin.A.toarray()
        for col in range(0, len(x0), 3):
            xp, xm = x0.copy(), x0.copy()
            xp[col] += h
            xm[col] -= h
            fd = (term.residuals(term.layout.trajectory(xp)) - term.residuals(term.layout.trajectory(xm))) / (2 * h)
            np.testing.assert_allclose(A[:, col], fd, atol=1e-6)


def test_upright_cup_scene_keeps_the_hand_vertical(panda):
    from scopt.validate import interpolate

    problem = scopt.load_scene(SCENES / "panda_upright_cup.yaml")
    (c,) = problem.path_constraints
    assert c.link == "panda_hand" and c.axis == "z" and c.tolerance == 0.1
    result = scopt.plan(problem)
    assert result.success, result.message
    assert result.metrics["path_constraint_violation"] == 0.0
    assert c.errors(panda, interpolate(result.positions, 0.005)[0]).max() <= 0.1
    # the same trajectory without the hand held upright is not valid for the problem
    free = scopt.Problem(problem.robot, problem.world, problem.start, problem.goal)
    tilted = scopt.plan(free)
    report = scopt.validate(problem, tilted.positions)
    assert tilted.success and not report.valid and "path constraint 0 violated" in report.summary()


def test_path_constraints_in_scene_files(tmp_path):
    base = (SCENES / "panda_upright_cup.yaml").read_text()
    bad = {
        "type: orientation,": ("type: position,", "path_constraints[0].type", "expected one of orientation, box"),
        "link: panda_hand, orientation": ("link: hand, orientation", "path_constraints[0].link", "unknown link"),
        "tolerance: 0.1,": ("tolerance: 0,", "path_constraints[0].tolerance", "positive"),
        "axis: z}": ("axis: q}", "path_constraints[0].axis", "x, y, z"),
    }
    for old, (new, field, words) in bad.items():
        path = tmp_path / "bad.yaml"
        path.write_text(base.replace(old, new))
        with pytest.raises(scopt.SceneError) as err:
            scopt.load_scene(path)
        assert f"{field}: " in str(err.value) and words in str(err.value), str(err.value)


def test_moveit_path_orientation_constraints(tmp_path):
    folder = shared_data("mbm-dev", "box_panda")
    data = yaml.safe_load((folder / "request0001.yaml").read_text())
    data["path_constraints"] = {"orientation_constraints": [{
        "link_name": "panda_hand", "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
        "absolute_x_axis_tolerance": 0.2, "absolute_y_axis_tolerance": 0.1, "absolute_z_axis_tolerance": 6.3}]}
    path = tmp_path / "request.yaml"
    path.write_text(yaml.safe_dump(data))
    (c,) = scopt.load_scene(folder / "scene0001.yaml", request=path).path_constraints
    assert c.axis == "z" and c.tolerance == pytest.approx(0.1)
    data["path_constraints"] = {"position_constraints": [{"link_name": "panda_hand"}]}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(scopt.SceneError, match="path_constraints.position_constraints: only orientation"):
        scopt.load_scene(folder / "scene0001.yaml", request=path)


def test_path_position_linearization_matches_finite_differences(panda):
    from scopt.terms import PathPositionTerm

    rng = np.random.default_rng(9)
    M = 5
    traj = rng.uniform(panda.lower, panda.upper, size=(M, 7)) * 0.8
    for c in (scopt.PositionConstraint.box("panda_hand", [0.4, 0, 0.5], [0.2, 0.3, 0.4], [0.1, 0.2, 0.0, 1.0]),
              scopt.PositionConstraint.line("panda_hand", [0.4, 0, 0.5], [1, 1, 0], 0.01, offset=(0, 0, 0.1)),
              scopt.PositionConstraint.plane("panda_link7", [0, 0, 0.3], [0, 0, 1], 0.002)):
        term = PathPositionTerm(panda, c)
        term.setup(TrajectoryLayout(M, 7, traj[0], traj[-1]))
        lin = term.linearize(traj)
        x0 = term.layout.vector(traj)
        np.testing.assert_allclose(lin.A @ x0 + lin.b, term.residuals(traj), atol=1e-12)
        h = 1e-6
        A = lin.A.toarray()
        for col in range(0, len(x0), 2):
            xp, xm = x0.copy(), x0.copy()
            xp[col] += h
            xm[col] -= h
            fd = (term.residuals(term.layout.trajectory(xp)) - term.residuals(term.layout.trajectory(xm))) / (2 * h)
            np.testing.assert_allclose(A[:, col], fd, atol=1e-6)


def test_hand_kept_on_a_line_and_in_a_box(panda):
    from scopt.validate import interpolate

    world = scopt.CollisionWorld(panda, [])
    start = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    goal = np.array([0.256, -0.233, 0.579, -2.4, 0.157, 2.197, 1.516])  # hand 0.35 m along y, 0.2 m down
    p0 = panda.link_position(start, "panda_hand")
    p1 = panda.link_position(goal, "panda_hand")
    line = scopt.PositionConstraint.line("panda_hand", p0, p1 - p0, tolerance=0.005)
    problem = scopt.Problem(panda, world, start, goal, path_constraints=[line])
    assert not scopt.validate(problem, np.linspace(start, goal, 30)).valid  # the joint-space line bends away
    result = scopt.plan(problem)
    assert result.success, result.message
    assert line.excess(panda, interpolate(result.positions, 0.005)[0]).max() <= 0
    box = scopt.PositionConstraint.box("panda_hand", 0.5 * (p0 + p1), np.abs(p1 - p0) + 0.05)
    result = scopt.plan(scopt.Problem(panda, world, start, goal, path_constraints=[box]))
    assert result.success and box.excess(panda, interpolate(result.positions, 0.005)[0]).max() <= 0


def test_position_path_constraints_in_native_scenes(tmp_path):
    base = (SCENES / "panda_upright_cup.yaml").read_text()
    extra = ("  - {type: plane, link: panda_hand, position: [0, 0, 0.3], normal: [0, 0, 1], tolerance: 0.01}\n"
             "  - {type: box, link: panda_hand, position: [0.5, 0, 0.3], size: [0.4, 1.0, 0.3]}\n")
    path = tmp_path / "s.yaml"
    path.write_text(base.replace("axis: z}\n", "axis: z}\n" + extra))
    kinds = [getattr(c, "kind", "orientation") for c in scopt.load_scene(path).path_constraints]
    assert kinds == ["orientation", "plane", "box"]
    path.write_text(base.replace("axis: z}\n", "axis: z}\n  - {type: line, link: panda_hand, position: [0, 0, 0]}\n"))
    with pytest.raises(scopt.SceneError, match=r"path_constraints\[1\].direction: missing"):
        scopt.load_scene(path)
    path.write_text(base.replace("axis: z}\n", "axis: z}\n  - {type: cone, link: panda_hand}\n"))
    with pytest.raises(scopt.SceneError, match="expected one of orientation, box, line, plane"):
        scopt.load_scene(path)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 1.0, 3.0, np.pi - 1e-7, np.pi])
def test_rotation_log_inverts_exp_up_to_pi(angle):
    from scopt.goals import rotation_log

    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    R = exp_rotation(axis * angle)
    w = rotation_log(R)
    np.testing.assert_allclose(exp_rotation(w), R, atol=1e-7)
    np.testing.assert_allclose(rotation_log(R[None])[0], w)
    assert np.linalg.norm(w) == pytest.approx(angle, abs=1e-7)
