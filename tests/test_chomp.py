"""CHOMP (scopt/optimizers/chomp.py): the covariant step, the exact gradient of its objective, the log
barrier, and plans on the lesson's scenes and a Panda scene.

Gradient checks use polytopes (boxes): FCL's signed distance for curved shapes (spheres,
cylinders, capsules) comes from GJK/EPA with errors of 1e-6 to 1e-4 m, so its finite
differences do not match n^T J to 1e-5; for boxes it is exact to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest

import scopt
from conftest import SCENES, shared_data
from scopt import Box, CollisionWorld, Cylinder, Obstacle, Problem
from scopt.optimizers.chomp import (BARRIER_SWITCH, ChompObjective, CovariantMetric, clearance_cost, covariant_step,
                         distance_gradients, initial_trajectory, run_chomp)
from scopt.options import PlannerOptions
from scopt.planner import plan, resolve_options, straight_line
from scopt.scenes import load_scene
from scopt.terms import SmoothnessCost, reduced_smoothness

# ----------------------------------------------------------------- robots written for the tests

PLANAR2R = """<?xml version="1.0"?>
<robot name="planar2r">
  <link name="base"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="tool"><collision><geometry>{tool}</geometry></collision></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="2" effort="1"/></joint>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.7 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.141592653589793" upper="3.141592653589793" velocity="2" effort="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/><origin xyz="0.7 0 0"/></joint>
</robot>
"""

POINT2D = """<?xml version="1.0"?>
<robot name="point2d">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="point"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="slider_x"/><axis xyz="1 0 0"/>
    <limit lower="{lower_x}" upper="2" velocity="1" effort="1"/></joint>
  <joint name="y" type="prismatic"><parent link="slider_x"/><child link="point"/><axis xyz="0 1 0"/>
    <limit lower="{lower_y}" upper="2" velocity="1" effort="1"/></joint>
</robot>
"""

PLANAR3R_BOXES = """<?xml version="1.0"?>
<robot name="planar3r">
  <link name="base"/>
  <link name="link1">{link_box}</link>
  <link name="link2">{link_box}</link>
  <link name="link3">{link_box}</link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" velocity="1" effort="1"/></joint>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" velocity="1" effort="1"/></joint>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" velocity="1" effort="1"/></joint>
</robot>
"""

LINK_BOX = '<collision><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.04 0.04"/></geometry></collision>'
ROTATED_30_DEG_Z = (0.0, 0.0, 0.25881904510252074, 0.9659258262890683)


def _write(tmp_path, name, text):
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


def lesson_problem(tmp_path, scene: str) -> Problem:
    """A lesson scene file with the shipped robot, or with the test's URDF while the shipped
    robots are not there yet (same joints, link lengths and 1 cm sphere)."""
    robot = {"lesson_2r": "planar2r", "lesson_point": "point2d"}[scene]
    if robot in scopt.shipped_robots():
        return load_scene(SCENES / f"{scene}.yaml")
    if robot == "planar2r":
        text = PLANAR2R.format(tool='<sphere radius="0.01"/>')
    else:
        text = POINT2D.format(lower_x=-2, lower_y=-2)
    return load_scene(SCENES / f"{scene}.yaml", urdf=_write(tmp_path, robot, text))


def box_2r_problem(tmp_path) -> Problem:
    """The lesson's 2R arm with a 2 cm cube as tool near a box (rotated 30 deg) at (0.5, 0)."""
    robot = scopt.load_robot(_write(tmp_path, "planar2r_box", PLANAR2R.format(tool='<box size="0.02 0.02 0.02"/>')))
    block = Obstacle.at("block", Box((0.4, 0.4, 0.5)), position=(0.5, 0.0, 0.0), quaternion_xyzw=ROTATED_30_DEG_Z)
    world = CollisionWorld(robot, [block])
    return Problem(robot, world, np.array([-0.5, 1.0]), np.array([1.0, -0.5]))


def bent_2r_path(problem, waypoints=41):
    """The straight line bent towards the block: a dozen waypoints within the cost's reach."""
    Q = straight_line(problem.start, problem.goal, waypoints)
    N = waypoints - 1
    Q[1:-1] += np.sin(np.pi * np.arange(1, N) / N)[:, None] * np.array([-1.4, 1.7])
    return Q


def central_differences(objective, Q, h):
    """d U / d X (N-1, n) by central differences of ChompObjective.evaluate(...).total."""
    grad = np.zeros((len(Q) - 2, Q.shape[1]))
    for k in range(1, len(Q) - 1):
        for j in range(Q.shape[1]):
            plus, minus = Q.copy(), Q.copy()
            plus[k, j] += h
            minus[k, j] -= h
            grad[k - 1, j] = (objective.evaluate(plus, gradient=False).total
                              - objective.evaluate(minus, gradient=False).total) / (2 * h)
    return grad


# ----------------------------------------------------------------- the metric and the covariant step


@pytest.mark.parametrize("weights", [{1: 0.0, 2: 1.0, 3: 0.0}, {1: 0.5, 2: 1.0, 3: 0.2}, {1: 1.0, 2: 0.0, 3: 0.0}])
def test_covariant_step_equals_dense_solve(weights):
    M, n = 31, 7
    metric = CovariantMetric(M, weights)
    H_int = reduced_smoothness(M, weights)[0].toarray()
    assert metric.banded.shape == (max(o for o, w in weights.items() if w) + 1, M - 2)  # banded storage only
    G = np.random.default_rng(1).normal(size=(M - 2, n))
    step = covariant_step(metric, G)
    dense = np.linalg.solve(H_int, G)
    assert np.abs(step - dense).max() <= 1e-10 * np.abs(dense).max()


def test_covariant_step_with_entries_at_a_limit_solves_the_reduced_metric():
    M, n = 25, 3
    weights = {1: 0.0, 2: 1.0, 3: 0.0}
    metric = CovariantMetric(M, weights)
    H_int = reduced_smoothness(M, weights)[0].toarray()
    rng = np.random.default_rng(5)
    G = rng.normal(size=(M - 2, n))
    X = np.zeros((M - 2, n))
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    X[4:9, 0] = -1.0  # joint 0 at its lower limit on waypoints 5..9
    X[10:12, 2] = 1.0  # joint 2 at its upper limit on waypoints 11, 12
    G[4:9, 0] = np.abs(G[4:9, 0])  # pushing out of the box ...
    G[10, 2] = -abs(G[10, 2])
    G[11, 2] = abs(G[11, 2])  # ... except here: free to move inwards
    step = covariant_step(metric, G, X, lower, upper)
    fixed = np.zeros_like(X, bool)
    fixed[4:9, 0] = True
    fixed[10, 2] = True
    for j in range(n):
        free = ~fixed[:, j]
        dense = np.zeros(M - 2)
        dense[free] = np.linalg.solve(H_int[np.ix_(free, free)], G[free, j])
        assert np.abs(step[:, j] - dense).max() <= 1e-10 * np.abs(dense).max()
    assert np.sum(G * step) > 0  # a descent direction


def test_metric_is_the_smoothness_hessian():
    """A (x) I_n is the Hessian of the SCP's smoothness term: both optimizers see one cost."""
    M, n = 20, 3
    rng = np.random.default_rng(2)
    Q = rng.normal(size=(M, n))
    metric = CovariantMetric(M, {1: 0.3, 2: 1.0, 3: 0.1})
    H = SmoothnessCost(M, n, Q[0], Q[-1], velocity=0.3, acceleration=1.0, jerk=0.1).quadratic().H
    assert np.allclose(np.kron(metric.matrix.toarray(), np.eye(n)), H.toarray(), atol=1e-12)


def test_metric_needs_a_definite_smoothness_cost():
    with pytest.raises(ValueError, match="velocity or acceleration"):
        CovariantMetric(10, {1: 0.0, 2: 0.0, 3: 1.0})


# ----------------------------------------------------------------- gradients against finite differences


@pytest.mark.parametrize("subdivisions", [1, 2])
def test_objective_gradient_matches_finite_differences(tmp_path, subdivisions):
    problem = box_2r_problem(tmp_path)
    opts = PlannerOptions(waypoints=41, safety_margin=0.05, chomp_subdivisions=subdivisions)
    objective = ChompObjective(problem, opts)
    Q = bent_2r_path(problem)
    ev = objective.evaluate(Q)
    within = ev.contacts.distance < objective.query_distance
    assert np.count_nonzero(within) >= 10 * subdivisions  # the obstacle term is active on many states
    assert ev.obstacle > 0 and ev.smoothness > 0
    fd = central_differences(objective, Q, h=1e-5)
    np.testing.assert_allclose(ev.gradient, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


@pytest.mark.parametrize("barrier", [False, True])
def test_gradient_with_self_pairs_and_penetration_matches_finite_differences(tmp_path, barrier):
    """A folded planar 3R arm: link1-link3 self pairs and a block that link3 penetrates."""
    robot = scopt.load_robot(_write(tmp_path, "planar3r", PLANAR3R_BOXES.format(link_box=LINK_BOX)))
    block = Obstacle.at("block", Box((0.3, 0.3, 0.3)), position=(0.3, 0.62, 0.0), quaternion_xyzw=ROTATED_30_DEG_Z)
    problem = Problem(robot, CollisionWorld(robot, [block]), np.array([0.2, 2.0, 2.0]), np.array([0.6, 2.4, 1.6]))
    opts = PlannerOptions(waypoints=12, safety_margin=0.02, chomp_barrier=barrier, chomp_subdivisions=1)
    objective = ChompObjective(problem, opts)
    Q = straight_line(problem.start, problem.goal, 12)
    ev = objective.evaluate(Q)
    c = ev.contacts
    assert np.count_nonzero(c.other_body >= 0) >= 4  # self pairs
    assert np.any(c.distance < 0) and np.any((c.distance > opts.safety_margin) & (c.obstacle >= 0))
    fd = central_differences(objective, Q, h=1e-6)
    np.testing.assert_allclose(ev.gradient, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_log_barrier_gradient_formula(tmp_path):
    """Lesson Problem 4: grad -log(d(q) - delta) = -1 / (d - delta) J^T n, per pair and waypoint."""
    problem = box_2r_problem(tmp_path)
    world, robot = problem.world, problem.robot
    delta, eps = 0.01, 0.2
    link_of = np.array([b.link_index for b in robot.collision_bodies])
    Q = bent_2r_path(problem, 21)[5:16]
    contacts = world.distances(Q, query_distance=delta + eps)
    assert len(contacts) >= 5 and np.all(contacts.distance > delta)
    _, slope = clearance_cost(contacts.distance, eps, delta, barrier=True)
    assert np.allclose(slope, -1.0 / (contacts.distance - delta))
    analytic = slope[:, None] * distance_gradients(robot.kinematics(Q), contacts.config, contacts, link_of)
    h = 1e-6
    for i in range(len(contacts)):
        q = Q[contacts.config[i]]
        fd = np.zeros(robot.dof)
        for j in range(robot.dof):
            step = np.zeros(robot.dof)
            step[j] = h
            d_plus = world.distances(q + step, query_distance=1.0).distance.min()
            d_minus = world.distances(q - step, query_distance=1.0).distance.min()
            fd[j] = (-np.log(d_plus - delta) + np.log(d_minus - delta)) / (2 * h)
        np.testing.assert_allclose(analytic[i], fd, rtol=1e-5, atol=1e-8)


def test_clearance_costs_are_continuous_and_decreasing():
    eps, delta = 0.05, 0.01
    d = np.linspace(-0.1, 0.1, 20001)
    for barrier in (False, True):
        value, slope = clearance_cost(d, eps, delta, barrier)
        assert np.all(value >= 0) and np.all(value[d >= delta + eps] == 0)
        assert np.all(np.diff(value) <= 1e-12)  # never cheaper to move into the obstacle
        assert np.abs(np.diff(value)).max() <= 1.01 * np.abs(slope).max() * (d[1] - d[0])  # no jumps
        assert np.allclose(np.gradient(value, d)[1:-1], slope[1:-1], atol=2e-2 * np.abs(slope).max())
    # the barrier meets its quadratic continuation with equal value and slope
    switch = delta + BARRIER_SWITCH * eps
    v, s = clearance_cost(np.array([switch - 1e-9, switch + 1e-9]), eps, delta, barrier=True)
    assert v[0] == pytest.approx(v[1], abs=1e-6) and s[0] == pytest.approx(s[1], rel=1e-6)


# ----------------------------------------------------------------- the optimizer


def test_initialization_keeps_endpoints_and_limits_and_is_seeded(tmp_path):
    problem = lesson_problem(tmp_path, "lesson_point")
    opts = resolve_options(problem, {})
    line = straight_line(problem.start, problem.goal, opts.waypoints)
    Q = initial_trajectory(problem, line, opts)
    assert np.array_equal(Q[0], problem.start) and np.array_equal(Q[-1], problem.goal)
    bump = np.abs(Q - line).max()
    assert 0 < bump <= opts.init_perturbation + 1e-15
    assert np.array_equal(Q, initial_trajectory(problem, line, opts))  # deterministic
    assert not np.array_equal(Q, initial_trajectory(problem, line, opts.updated(seed=1)))


def test_lesson_2r_scene_ends_clear_by_eps(tmp_path):
    problem = lesson_problem(tmp_path, "lesson_2r")
    result = plan(problem, optimizer="chomp")
    assert result.success and result.status == "converged", result.message
    # dense check (0.01 rad steps): clearance >= eps = 0.05 m, less 1 mm for the discretization
    assert result.metrics["min_distance_m"] >= 0.05 - 1e-3
    assert result.metrics["qp_solves"] == 0


def test_2r_tool_bends_round_a_post_on_its_straight_path(tmp_path):
    """The lesson's 2R scene has a clear straight line; here a post (radius 0.1 m) sits just
    outside the tool's straight path, which runs 45-50 mm deep into it."""
    base = lesson_problem(tmp_path, "lesson_2r")
    post = Obstacle.at("post", Cylinder(0.1, 0.5), position=(1.35, 0.53, 0.0))
    world = CollisionWorld(base.robot, [post], links=["tool"])
    problem = Problem(base.robot, world, base.start, base.goal, options=dict(base.options))
    line = straight_line(problem.start, problem.goal, 41)
    assert world.distances(line, query_distance=0.0).distance.min() < -0.045
    result = plan(problem, optimizer="chomp", restarts=0)
    assert result.success and result.status == "converged", result.message
    assert result.metrics["min_distance_m"] >= 0.05 - 1e-3  # dense check, as above


def test_lesson_point_scene_escapes_the_symmetric_saddle(tmp_path):
    problem = lesson_problem(tmp_path, "lesson_point")
    result = plan(problem, optimizer="chomp", restarts=0)  # from the straight line alone
    assert result.success and result.status == "converged", result.message
    assert result.metrics["initialization"] == "straight line"
    assert result.metrics["min_distance_m"] >= 0.05 - 1e-3  # dense check, as above
    assert np.abs(result.positions[:, 1]).max() > 0.3  # it went round the disc (radius 0.25 + 1 cm point)
    assert np.array_equal(result.positions[0], problem.start) and np.array_equal(result.positions[-1], problem.goal)


def test_the_seeded_bump_decides_the_side_of_the_detour(tmp_path):
    problem = lesson_problem(tmp_path, "lesson_point")
    sides = []
    for seed in (0, 1):
        opts = resolve_options(problem, {"seed": seed})
        line = straight_line(problem.start, problem.goal, opts.waypoints)
        bump_side = np.sign(np.sum(initial_trajectory(problem, line, opts)[:, 1]))
        outcome = run_chomp(problem, line, opts, deadline=np.inf)
        assert outcome.status == "converged", outcome.message
        detour_side = np.sign(np.sum(outcome.positions[:, 1]))
        assert detour_side == bump_side and np.abs(outcome.positions[:, 1]).max() > 0.3
        sides.append(detour_side)
    assert sides[0] != sides[1]


def _limited_point_problem(tmp_path, lower_y=-2.0, upper_y=2.0) -> Problem:
    """The lesson's point scene with other limits on y (m)."""
    text = POINT2D.replace('<limit lower="{lower_y}" upper="2"', f'<limit lower="{lower_y}" upper="{upper_y}"')
    robot = scopt.load_robot(_write(tmp_path, "point2d_limited", text.format(lower_x=-2)))
    base = lesson_problem(tmp_path, "lesson_point")
    world = CollisionWorld(robot, base.world.obstacles)
    return Problem(robot, world, base.start, base.goal, options=dict(base.options))


def test_joint_limits_are_enforced_by_projection(tmp_path):
    """y <= 0.34: the detour above the disc (clearance 0.05 needs y >= 0.31) runs along the limit."""
    problem = _limited_point_problem(tmp_path, upper_y=0.34)
    assert problem.robot.upper[1] == 0.34
    opts = resolve_options(problem, {"seed": 1})  # this seed bumps the path upwards
    line = straight_line(problem.start, problem.goal, opts.waypoints)
    outcome = run_chomp(problem, line, opts, deadline=np.inf)
    assert outcome.status == "converged", outcome.message
    assert problem.robot.within_limits(outcome.positions, tolerance=0.0).all()
    assert np.count_nonzero(outcome.positions[:, 1] == 0.34) >= 3  # projected onto the limit
    assert outcome.violation_max == 0.0
    assert outcome.kkt_residual < 0.01  # close to a KKT point of the box-constrained problem


def test_a_joint_limit_local_minimum_is_reported_infeasible(tmp_path):
    """y >= -0.02 and a bump downwards: the limit holds the points inside the disc, a true
    local minimum; run_chomp says so, and plan()'s restarts find the way round."""
    problem = _limited_point_problem(tmp_path, lower_y=-0.02)
    opts = resolve_options(problem, {"seed": 0})
    line = straight_line(problem.start, problem.goal, opts.waypoints)
    assert np.sum(initial_trajectory(problem, line, opts)[:, 1]) < 0  # this seed bumps the path down
    outcome = run_chomp(problem, line, opts, deadline=np.inf)
    assert outcome.status == "infeasible" and outcome.violation_max > 0.2
    result = plan(problem, optimizer="chomp", seed=0)
    assert result.success and result.metrics["initialization"] != "straight line"


def test_outcome_fields_and_log(tmp_path, capsys):
    problem = lesson_problem(tmp_path, "lesson_point")
    opts = resolve_options(problem, {"chomp_iterations": 25, "verbose": True})
    init = straight_line(problem.start, problem.goal, opts.waypoints)
    outcome = run_chomp(problem, init, opts, deadline=np.inf)
    assert outcome.status == "max_iterations" and outcome.iterations == 25
    assert outcome.qp_solves == 0 and outcome.penalty == opts.chomp_obstacle_weight
    assert len(outcome.log) == 26 and outcome.log[0]["iteration"] == 0
    row = outcome.log[-1]
    assert {"iteration", "cost", "smoothness", "obstacle", "step", "min_distance"} <= set(row)
    costs = [r["cost"] for r in outcome.log]
    assert all(b <= a for a, b in zip(costs, costs[1:]))  # a descent method
    assert costs[-1] < 1e-3 * costs[0]
    assert outcome.cost == pytest.approx(row["smoothness"])
    assert set(outcome.timings) == {"collision_s", "qp_build_s", "qp_solve_s", "total_s"}
    assert 0 < outcome.timings["collision_s"] <= outcome.timings["total_s"]
    assert np.isfinite(outcome.kkt_residual) and outcome.violation_sum >= outcome.violation_max >= 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].split()[:4] == ["it", "U", "smooth", "obstacle"]
    assert [line.split()[0] for line in printed[1:]] == ["0", "10", "20", "25"]


def test_deadline_stops_the_loop(tmp_path):
    problem = lesson_problem(tmp_path, "lesson_point")
    opts = resolve_options(problem, {})
    init = straight_line(problem.start, problem.goal, opts.waypoints)
    outcome = run_chomp(problem, init, opts, deadline=0.0)
    assert outcome.status == "time_limit" and outcome.iterations == 0


# ----------------------------------------------------------------- Panda


def _panda_shelf() -> Problem:
    if "panda" in scopt.shipped_robots():
        return load_scene(SCENES / "panda_shelf.yaml")
    folder = shared_data("panda")  # skips when the shared Panda description is absent
    return load_scene(SCENES / "panda_shelf.yaml", urdf=folder / "panda.urdf", srdf=folder / "panda.srdf")


def test_panda_shelf_is_solved(tmp_path):
    problem = _panda_shelf()
    straight = scopt.validate(problem, straight_line(problem.start, problem.goal, 32))
    assert not straight.valid  # the straight line hits the shelf
    result = plan(problem, optimizer="chomp", time_limit=20)
    assert result.success, result.message
    assert result.validation.within_limits and result.metrics["min_distance_m"] > 0
