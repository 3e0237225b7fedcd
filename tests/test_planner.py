"""The SCP planner end to end: the lesson's problems, a Panda shelf, solver swap, failure statuses."""

import json

import numpy as np
import pytest
from scipy.optimize import minimize

import scopt
from scopt import Box, CollisionWorld, Obstacle, Problem
from scopt.scenes import load_scene
from scopt.terms import smoothness_value
from conftest import SCENES

CENTRE, RADIUS, TOOL_RADIUS, CLEARANCE = np.array([0.5, 0.0]), 0.25, 0.01, 0.05


def tool_xy(q):
    """End-effector position of the lesson's 2R arm (links 0.7 m), q (..., 2)."""
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    return np.stack([0.7 * np.cos(q1) + 0.7 * np.cos(q12), 0.7 * np.sin(q1) + 0.7 * np.sin(q12)], axis=-1)


def slsqp_reference(start, goal, waypoints, init, centre=CENTRE, radius=RADIUS):
    """The same discretized problem solved by scipy's SLSQP: min acceleration cost s.t. the
    tool sphere keeps CLEARANCE from the disc at every internal waypoint."""
    n = 2

    def unpack(x):
        return np.vstack([start, x.reshape(-1, n), goal])

    def cost(x):
        return smoothness_value(unpack(x), {2: 1.0})

    def clearance(x):
        p = tool_xy(x.reshape(-1, n))
        return np.linalg.norm(p - centre, axis=1) - radius - TOOL_RADIUS - CLEARANCE

    res = minimize(cost, init[1:-1].ravel(), method="SLSQP", constraints=[{"type": "ineq", "fun": clearance}],
                   options={"maxiter": 500, "ftol": 1e-12})
    assert res.success, res.message
    return res.fun, unpack(res.x)


@pytest.fixture(scope="module")
def lesson_2r():
    return load_scene(SCENES / "lesson_2r.yaml")


def test_lesson_2r_is_valid_and_matches_slsqp(lesson_2r):
    result = scopt.plan(lesson_2r, swept_collision=False)  # the same discrete problem SLSQP solves
    assert result.success and result.status == "converged"
    p = tool_xy(result.positions)
    assert np.min(np.linalg.norm(p - CENTRE, axis=1) - RADIUS - TOOL_RADIUS) >= CLEARANCE - 1e-4
    init = np.linspace(lesson_2r.start, lesson_2r.goal, result.positions.shape[0])
    ref_cost, _ = slsqp_reference(lesson_2r.start, lesson_2r.goal, result.positions.shape[0], init)
    # the straight line is already optimal here (cost 0); the seeded 1e-3 rad tie-breaking bump
    # leaves ~1e-10 of it, hence the absolute floor
    assert result.metrics["smoothness_cost"] == pytest.approx(ref_cost, rel=0.01, abs=1e-8)
    assert result.metrics["kkt_residual"] < 1e-3


def test_2r_detour_cost_matches_slsqp(lesson_2r):
    # The lesson's arm and tool, with the disc moved into the tool's straight path (the
    # lesson's own disc is never near the tool), so the clearance constraints are active.
    robot = lesson_2r.robot
    centre, radius = np.array([1.43, 0.54]), 0.12
    world = CollisionWorld(robot, [Obstacle.at("disc", scopt.Cylinder(radius, 0.5), position=(*centre, 0.0))],
                           links=["tool"])
    problem = Problem(robot, world, lesson_2r.start, lesson_2r.goal)
    # Discrete constraints only, as SLSQP has them (so the dense check may find the tool cutting
    # a corner between waypoints: that is what the swept constraints are for).
    # The detour is tiny (its raw acceleration cost is ~5e-6), so the cost is weighted up to
    # stand well above penalty x FCL's distance noise in the l1 merit; the argmin is the same.
    weight = 1000.0
    result = scopt.plan(problem, waypoints=41, safety_margin=CLEARANCE, swept_collision=False, restarts=0,
                        acceleration_weight=weight, cost_tolerance=1e-8, relative_cost_tolerance=1e-8)
    assert result.status == "converged"
    p = tool_xy(result.positions)
    assert np.min(np.linalg.norm(p - centre, axis=1) - radius - TOOL_RADIUS) >= CLEARANCE - 1e-4
    init = np.linspace(problem.start, problem.goal, 41)
    straight_clearance = np.linalg.norm(tool_xy(init) - centre, axis=1) - radius - TOOL_RADIUS
    assert straight_clearance.min() < CLEARANCE - 0.03  # the straight line is too close: constraints active
    ref_cost, _ = slsqp_reference(problem.start, problem.goal, 41, init, centre, radius)
    assert result.metrics["smoothness_cost"] / weight == pytest.approx(ref_cost, rel=0.01)


def test_lesson_2r_with_swept_constraints_keeps_the_clearance(lesson_2r):
    result = scopt.plan(lesson_2r)
    assert result.success
    assert result.metrics["min_distance_m"] >= CLEARANCE - 1e-3  # dense check, 0.01 rad steps


def test_lesson_point_robot_breaks_the_symmetric_saddle():
    problem = load_scene(SCENES / "lesson_point.yaml")
    # the straight line runs through the disc's centre: every normal is along the line
    assert problem.start[1] == problem.goal[1] == CENTRE[1] and problem.start[0] < CENTRE[0] < problem.goal[0]
    result = scopt.plan(problem)
    assert result.success
    assert result.metrics["min_distance_m"] >= CLEARANCE - 1e-3


def test_planar_2r_with_every_link_checked():
    problem = load_scene(SCENES / "planar2r_links.yaml")
    straight = np.linspace(problem.start, problem.goal, 41)
    assert not scopt.validate(problem, straight).valid  # the straight line is not an answer
    result = scopt.plan(problem)
    assert result.success, result.message
    assert scopt.validate(problem, result.positions).valid


@pytest.fixture(scope="module")
def panda_shelf():
    return load_scene(SCENES / "panda_shelf.yaml")


@pytest.fixture(scope="module")
def panda_shelf_result(panda_shelf):
    return scopt.plan(panda_shelf)


def test_panda_shelf_is_valid_with_the_margin(panda_shelf, panda_shelf_result):
    result = panda_shelf_result
    assert result.success, result.message
    margin = result.metrics["safety_margin_m"]
    assert result.metrics["min_distance_m"] >= margin - 1e-3
    report = scopt.validate(panda_shelf, result.positions, resolution=0.005)
    assert report.valid and report.min_distance >= margin - 1e-3
    assert np.allclose(result.positions[0], panda_shelf.start) and np.allclose(result.positions[-1], panda_shelf.goal)


def test_result_json_layout(panda_shelf_result, tmp_path):
    path = tmp_path / "traj.json"
    panda_shelf_result.to_json(path)
    data = json.loads(path.read_text())
    assert data["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert np.array(data["positions"]).shape == panda_shelf_result.positions.shape
    assert data["success"] is True and data["status"] == "converged"
    for key in ("planning_time_s", "iterations", "qp_solves", "kkt_residual", "min_distance_m", "timings"):
        assert key in data["metrics"]
    assert {"collision_s", "qp_build_s", "qp_solve_s", "other_s"} <= set(data["metrics"]["timings"])


def test_timings_split_collision_into_its_queries_and_add_up(panda_shelf_result):
    # discrete_s and swept_s are parts of collision_s (the queries; the rest is linearizing);
    # the top-level parts add up to the planning time, other_s being what is left.
    m = panda_shelf_result.metrics
    t = m["timings"]
    assert t["discrete_s"] > 0 and t["swept_s"] > 0
    assert t["discrete_s"] + t["swept_s"] <= t["collision_s"]
    top = sum(v for k, v in t.items() if k not in ("discrete_s", "swept_s"))
    assert top == pytest.approx(m["planning_time_s"], rel=1e-6) or t["other_s"] == 0.0


@pytest.mark.parametrize("scene", ["lesson_2r.yaml", "lesson_point.yaml", "planar2r_links.yaml", "panda_shelf.yaml"])
def test_osqp_and_clarabel_agree(scene):
    problem = load_scene(SCENES / scene)
    # planar2r_links needs a detour restart, and which detour converges depends on 1e-7
    # differences between the solvers' steps: one step's true/model ratio sat at 0.099 with
    # OSQP 1.1.3 and 0.19 with Clarabel (accept_ratio 0.1), so OSQP lost all nine default
    # initializations there while an older environment's OSQP kept one. Both get the same
    # larger restart budget, and only validity is compared.
    options = {"restarts": 16} if scene == "planar2r_links.yaml" else {}
    a = scopt.plan(problem, solver="osqp", **options)
    b = scopt.plan(problem, solver="clarabel", **options)
    assert a.success and b.success
    if scene == "planar2r_links.yaml":
        return
    assert a.metrics["initialization"] == b.metrics["initialization"]
    # The solvers stop the SQP at slightly different points of a flat optimum (the cost of
    # panda_shelf is ~1e-4, the stopping tolerance on the model improvement 1e-4): the same
    # path to a few hundredths of a radian, and the same cost to 5 % or a tenth of that
    # stopping tolerance (lesson_point's ~6e-5 differed by 4e-6 in one environment).
    assert np.max(np.abs(a.positions - b.positions)) < 0.1
    assert a.metrics["smoothness_cost"] == pytest.approx(b.metrics["smoothness_cost"], rel=0.05, abs=1e-5)


def test_goal_in_collision_is_infeasible_and_names_the_pair():
    panda = scopt.load_robot("panda")
    ready = np.array([panda.group_states["ready"][j] for j in panda.joint_names])
    goal = ready.copy()
    goal[0] = 0.6
    hand = panda.link_position(goal, "panda_hand")
    world = CollisionWorld(panda, [Obstacle.at("crate", Box((0.1, 0.1, 0.1)), position=hand)])
    result = scopt.plan(Problem(panda, world, ready, goal))
    assert result.status == "infeasible" and not result.success
    assert "goal" in result.message and "crate" in result.message and "panda_hand" in result.message


def test_unknown_solver_and_option_are_clear_errors(lesson_2r):
    with pytest.raises(scopt.OptionError, match="one of osqp"):
        scopt.plan(lesson_2r, solver="gurobi")
    with pytest.raises(scopt.OptionError, match="valid options"):
        scopt.plan(lesson_2r, safety_marign=0.1)


def test_budgets_give_their_status(panda_shelf):
    """A budget that binds names itself unless the path is valid anyway ('feasible'): status
    and success never disagree."""
    result = scopt.plan(panda_shelf, max_iterations=2, restarts=0)
    assert (result.status, result.success) in {("max_iterations", False), ("feasible", True)}
    assert "max_iterations" in result.message
    result = scopt.plan(panda_shelf, time_limit=1e-3, restarts=0)
    assert result.status in ("time_limit", "feasible") and "wall-time safety limit" in result.message
    assert result.success == (result.status == "feasible")


def test_the_work_budget_ends_restarts_deterministically():
    """A wall across the whole workspace of the point robot: every attempt fails, and the work
    budget (2 x 3 QP solves) ends the restarts after two attempts, whatever the machine's speed."""
    robot = scopt.load_robot("point2d")
    wall = Obstacle.at("wall", Box((0.1, 10.0, 1.0)), position=(0.5, 0.0, 0.0))
    problem = Problem(robot, CollisionWorld(robot, [wall]), np.zeros(2), np.array([1.0, 0.0]))
    result = scopt.plan(problem, max_iterations=3, work_budget=2.0)
    assert not result.success and result.status != "feasible"
    assert result.metrics["work"] <= result.metrics["work_budget"] == 6
    assert 2 <= result.metrics["attempts"] < 9  # the budget, not the restart count (8 + 1), ended it
    again = scopt.plan(problem, max_iterations=3, work_budget=2.0)
    assert np.array_equal(again.positions, result.positions) and again.metrics["attempts"] == result.metrics["attempts"]


def test_velocity_limits_hold(lesson_2r):
    result = scopt.plan(lesson_2r, velocity_limits=True, duration=1.0)
    assert result.success
    dt = 1.0 / (result.positions.shape[0] - 1)
    steps = np.abs(np.diff(result.positions, axis=0))
    assert np.all(steps <= lesson_2r.robot.velocity_limits * dt + 1e-6)


BASE_ON_TABLE = """<?xml version="1.0"?>
<robot name="base_on_table">
  <link name="base"><collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="column"><collision><origin xyz="0 0 0.15"/><geometry><box size="0.05 0.05 0.3"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="column"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="pitch" type="revolute"><parent link="column"/><child link="arm"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


def base_on_table_problem(tmp_path, obstacles=(), goal=(1.0, 0.3)):
    from scopt.collision import CollisionWorld, Obstacle
    from scopt.geometry import Box

    (tmp_path / "robot.urdf").write_text(BASE_ON_TABLE)
    robot = scopt.load_robot(tmp_path / "robot.urdf")
    table = Obstacle.at("table", Box((1.0, 1.0, 0.1)), (0.0, 0.0, -0.048))  # its top 2 mm inside the base
    world = CollisionWorld(robot, [table, *obstacles])
    return scopt.Problem(robot, world, np.array([-1.0, 0.3]), np.array(goal, float))


def test_a_base_inside_its_table_plans_and_the_static_pair_is_reported(tmp_path):
    problem = base_on_table_problem(tmp_path)
    assert not any(problem.robot.collision_bodies[b].link == "base" for b, _ in problem.world.world_pairs)
    result = scopt.plan(problem)
    assert result.success, result.message
    (contact,) = result.metrics["static_contacts"]
    assert contact["pair"] == "base - table (static)" and contact["distance_m"] == pytest.approx(-0.002, abs=1e-4)
    assert any("static pairs" in w for w in result.metrics["warnings"])
    assert result.validation.static_contacts == [("base - table (static)", contact["distance_m"])]


def test_a_valid_path_inside_the_safety_margin_gets_a_warning(tmp_path):
    from scopt.collision import Obstacle
    from scopt.geometry import Box
    from scopt.planner import _report_notes
    from scopt.validate import validate

    # a post beside the arm at yaw 0 (the goal), 3 mm from its side
    post = Obstacle.at("post", Box((0.05, 0.05, 0.6)), (0.2, 0.025 + 0.003 + 0.025, 0.3))
    problem = base_on_table_problem(tmp_path, [post], goal=(0.0, 0.0))
    path = np.linspace(problem.start, problem.goal, 11)
    report = validate(problem, path)
    assert report.valid and 0 < report.min_distance < 0.01
    notes = _report_notes(report, safety_margin=0.01)
    assert notes["margin_shortfall_m"] == pytest.approx(0.01 - report.min_distance)
    assert "inside the safety margin" in notes["warnings"][0]
    assert "margin_shortfall_m" not in _report_notes(report, safety_margin=report.min_distance / 2)


def test_plans_are_the_same_bytes_in_fresh_processes():
    # Determinism across processes, not only within one: memory layout differs from process
    # to process, and a computation whose result depends on it (FCL's EPA breaking exact
    # ties on a planar scene did, after a kinematics change) makes plans differ run to run.
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = {**os.environ, "PYTHONPATH": str(Path(scopt.__file__).resolve().parents[1])}  # this scopt
    script = ("import hashlib, warnings, scopt; warnings.simplefilter('ignore'); "
              f"r = scopt.plan(scopt.load_scene({str(SCENES / 'planar2r_links.yaml')!r})); "
              "print(hashlib.sha1(r.positions.tobytes()).hexdigest(), r.success)")
    outputs = {subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                              env=env).stdout for _ in range(5)}
    assert len(outputs) == 1, outputs
    assert outputs.pop().split()[1] == "True"
