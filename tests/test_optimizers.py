"""Optimizers: the registry, the SCP loop on small problems with known optima, and terms
defined outside the package planned through both optimizers."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

import scopt
from scopt.optimizers import Optimizer, OptimizerOutcome, get_optimizer, optimizer_names, register
from scopt.optimizers.scp import SCP
from scopt.options import PlannerOptions
from scopt.terms import (HingePenalty, Linearization, QuadraticCost, Quadratic, SmoothnessCost, TermSet,
                         TrajectoryLayout)

M = 12  # waypoints of the small problems


def free_point_problem() -> scopt.Problem:
    """The lesson's point robot (x, y prismatic, m) with no obstacles, from (0, 0) to (1, 0)."""
    robot = scopt.load_robot("point2d")
    return scopt.Problem(robot, scopt.CollisionWorld(robot, []), np.zeros(2), np.array([1.0, 0.0]))


class JointCentering(QuadraticCost):
    """weight/2 sum_k ||q_k - centre||^2 over the free waypoints: a user's cost, outside scopt."""

    name = "centering"

    def __init__(self, centre, weight):
        self.centre, self.weight = np.asarray(centre, float), float(weight)

    def quadratic(self) -> Quadratic:
        m, n = self.layout.num_free, self.layout.dof
        H = self.weight * sp.identity(m * n, format="csc")
        g = -self.weight * np.tile(self.centre, m)
        return Quadratic(H, g, 0.5 * self.weight * m * float(self.centre @ self.centre))


class Floor(HingePenalty):
    """y_k >= height at the waypoints `at` (h = height - y_k <= 0): a user's constraint."""

    name = "floor"

    def __init__(self, at, height):
        self.at, self.height = list(at), float(height)

    def _A(self):
        rows = np.arange(len(self.at))
        cols = (np.array(self.at) - 1) * self.layout.dof + 1  # the y column of each waypoint
        return sp.csr_matrix((-np.ones(len(rows)), (rows, cols)), shape=(len(rows), self.layout.size))

    def residuals(self, trajectory):
        return self.height - np.asarray(trajectory)[self.at, 1]

    def linearize(self, trajectory):
        return Linearization(self._A(), np.full(len(self.at), self.height))


def _smoothness_quadratic(problem, opts):
    cost = SmoothnessCost(M, problem.robot.dof, problem.start, problem.goal, opts.velocity_weight,
                          opts.acceleration_weight, opts.jerk_weight)
    return cost.quadratic()


def test_scp_finds_the_constrained_optimum_of_a_small_qp():
    """Smoothness + a floor on two waypoints: the l1 penalty is exact, so SCP must land on the
    hard-constrained QP's solution (solved independently by clarabel). The cost is ~1e-2 here,
    so the stopping tolerances are tightened to see the optimum, not the default's 1e-4 stop."""
    problem = free_point_problem()
    opts = PlannerOptions(waypoints=M, restarts=0, init_perturbation=0.0, cost_tolerance=1e-12,
                          relative_cost_tolerance=1e-12, solver="clarabel", qp_regularization=0.0,
                          qp_regularization_final=0.0)
    layout = TrajectoryLayout(M, 2, problem.start, problem.goal)
    floor = Floor(at=[4, 7], height=0.2)
    terms = TermSet.of([SmoothnessCost(M, 2, problem.start, problem.goal), floor])
    terms.setup(layout)
    line = np.linspace(problem.start, problem.goal, M)
    outcome = SCP(problem, terms, opts).run(line, deadline=np.inf)
    assert outcome.status == "converged", outcome.message
    quad = _smoothness_quadratic(problem, opts)
    A = floor._A()
    expected = qpsolvers.solve_qp(quad.H, quad.g, A, -np.full(2, 0.2), solver="clarabel")
    np.testing.assert_allclose(outcome.positions[1:-1].ravel(), expected, atol=1e-5)
    assert outcome.violation_max <= opts.constraint_tolerance
    assert 1 <= outcome.qp_solves <= 20
    assert outcome.stationarity < 1e-3


def test_scp_unconstrained_is_the_straight_line_in_one_step():
    """Without a proximal term the first QP is the exact minimizer: one step to the line."""
    problem = free_point_problem()
    opts = PlannerOptions(waypoints=M, restarts=0, init_perturbation=0.0, solver="clarabel", qp_regularization=0.0,
                          qp_regularization_final=0.0, trust_region_initial=1.0)
    terms = TermSet.of([SmoothnessCost(M, 2, problem.start, problem.goal)])
    terms.setup(TrajectoryLayout(M, 2, problem.start, problem.goal))
    bent = np.linspace(problem.start, problem.goal, M)
    bent[1:-1, 1] += 0.1 * np.sin(np.linspace(0, np.pi, M))[1:-1]
    outcome = SCP(problem, terms, opts).run(bent, deadline=np.inf)
    assert outcome.status == "converged"
    np.testing.assert_allclose(outcome.positions, np.linspace(problem.start, problem.goal, M), atol=1e-6)
    assert outcome.iterations == 1


@pytest.mark.parametrize("optimizer", ["scp", "chomp"])
def test_a_cost_defined_outside_the_package_plans_through_both_optimizers(optimizer):
    """Smoothness plus a joint-centering cost towards (0.5, 0.6): the optimum solves one linear
    system; both optimizers reach it and report the new term under its own name."""
    problem = free_point_problem()
    centre, weight = np.array([0.5, 0.6]), 0.05
    result = scopt.plan(problem, optimizer=optimizer, terms=[JointCentering(centre, weight)], waypoints=M,
                        solver="clarabel", cost_tolerance=1e-12, relative_cost_tolerance=1e-12, qp_regularization=0.0,
                        qp_regularization_final=0.0, chomp_tolerance=1e-9)
    assert result.success, result.message
    opts = PlannerOptions(waypoints=M)
    quad = _smoothness_quadratic(problem, opts)
    m = M - 2
    H = quad.H + weight * sp.identity(2 * m)
    expected = sp.linalg.spsolve(H.tocsc(), -(quad.g - weight * np.tile(centre, m)))
    tolerance = 1e-5 if optimizer == "scp" else 2e-3
    np.testing.assert_allclose(result.positions[1:-1].ravel(), expected, atol=tolerance)
    assert result.positions[1:-1, 1].max() > 0.1  # pulled off the straight line
    costs = result.metrics["costs"]
    assert set(costs) == {"smoothness", "collision", "centering"}
    x = result.positions[1:-1].ravel()
    assert costs["centering"] == pytest.approx(0.5 * weight * np.sum((x - np.tile(centre, m)) ** 2), rel=1e-9)


def test_a_constraint_defined_outside_the_package_holds_through_plan():
    problem = free_point_problem()
    result = scopt.plan(problem, terms=[Floor(at=[3, 8], height=0.15)], waypoints=M)
    assert result.success and result.status == "converged", result.message
    assert result.positions[[3, 8], 1].min() >= 0.15 - 1e-4
    assert result.metrics["costs"]["floor"] <= 1e-4


def test_terms_are_checked():
    with pytest.raises(scopt.ScoptError, match="QuadraticCost"):
        scopt.plan(free_point_problem(), terms=["centering"])
    with pytest.raises(scopt.ScoptError, match="built for"):
        scopt.plan(free_point_problem(), terms=[SmoothnessCost(7, 2, np.zeros(2), np.ones(2))], waypoints=M)


def test_registry_lists_the_builtins_and_takes_a_new_optimizer():
    assert optimizer_names()[:2] == ["scp", "chomp"]
    assert get_optimizer("scp").uses_qp_solver and not get_optimizer("chomp").uses_qp_solver
    with pytest.raises(scopt.OptionError, match="one of scp, chomp"):
        get_optimizer("rrt")
    with pytest.raises(scopt.OptionError, match="optimizer"):
        scopt.plan(free_point_problem(), optimizer="rrt")

    @register
    class StraightLine(Optimizer):
        """Returns its initialization: the smallest optimizer there is."""

        name = "test_identity"

        def run(self, initial, deadline, max_work=None):
            return OptimizerOutcome(np.array(initial), "converged", "as given", 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0)

    try:
        result = scopt.plan(free_point_problem(), optimizer="test_identity", waypoints=M, init_perturbation=0.0)
        assert result.success and result.metrics["optimizer"] == "test_identity"
        np.testing.assert_allclose(result.positions, np.linspace([0, 0], [1, 0], M))
    finally:
        from scopt.optimizers import base

        base._REGISTRY.pop("test_identity")


def test_trust_region_shrinks_past_boxes_that_contain_the_rejected_step():
    """A box that still contains the rejected step has the same QP optimum (the QP is strictly
    convex, only the box changes), so the shrink goes on until the step is outside it."""
    from scopt.optimizers.scp import _shrunk_trust_region

    problem = free_point_problem()
    opts = PlannerOptions(waypoints=M, restarts=0, init_perturbation=0.0, solver="clarabel")
    layout = TrajectoryLayout(M, 2, problem.start, problem.goal)
    terms = TermSet.of([SmoothnessCost(M, 2, problem.start, problem.goal), Floor(at=[4, 7], height=0.2)])
    terms.setup(layout)
    scp = SCP(problem, terms, opts)
    scp.timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}  # as `run` starts them
    it = scp.evaluate(np.linspace(problem.start, problem.goal, M))
    sub = scp.convexify(it, 20.0, opts.qp_regularization, 1.0)
    wide = scp.solve(sub, 1.0).z[:scp.nx]
    step = float(np.abs(wide - sub.x0).max())
    assert 0.01 < step < 0.9
    same = scp.solve(sub, 1.01 * step).z[:scp.nx]  # the box still contains the step: same optimum
    np.testing.assert_allclose(same, wide, atol=1e-7)
    tight = scp.solve(sub, 0.5 * step).z[:scp.nx]  # a box without it: a different step
    assert np.abs(tight - wide).max() > 0.1 * step
    delta = _shrunk_trust_region(1.0, step, 0.3, 1e-4)
    assert delta <= step < delta / 0.3  # the first box of the sequence 0.3, 0.09, ... inside the step
    assert _shrunk_trust_region(1.0, 0.5, 0.3, 1e-4) == pytest.approx(0.3)  # a step outside 0.3: one shrink


class DiscClearance(HingePenalty):
    """|q_k - centre| >= radius at every free waypoint (h = radius - |q_k - centre| <= 0), rows
    reported only within `reach` of the disc: like the collision term, which linearizes only
    the contacts within its query distance."""

    name = "disc"

    def __init__(self, centre, radius, reach):
        self.centre, self.radius, self.reach = np.asarray(centre, float), float(radius), float(reach)

    def _near(self, trajectory):
        q = np.asarray(trajectory)[1:-1]
        gap = np.linalg.norm(q - self.centre, axis=1)
        return q, gap, np.nonzero(gap < self.radius + self.reach)[0]

    def residuals(self, trajectory):
        _, gap, near = self._near(trajectory)
        return self.radius - gap[near]

    def linearize(self, trajectory):
        q, gap, near = self._near(trajectory)
        n = (q[near] - self.centre) / gap[near, None]  # outward unit normals
        cols = (near[:, None] * self.layout.dof + np.arange(self.layout.dof)).ravel()
        A = sp.csr_matrix((-n.ravel(), (np.repeat(np.arange(len(near)), self.layout.dof), cols)),
                          shape=(len(near), self.layout.size))
        return Linearization(A, self.radius - gap[near] + np.einsum("ij,ij->i", n, q[near]))


def _disc_problem(centre):
    """The point robot with smoothness and a 0.2 m disc at `centre` whose rows reach 2 cm: (problem, options, disc, SCP)."""
    problem = free_point_problem()
    opts = PlannerOptions(waypoints=M, restarts=0, init_perturbation=0.0, solver="clarabel")
    disc = DiscClearance(centre=centre, radius=0.2, reach=0.02)
    terms = TermSet.of([SmoothnessCost(M, 2, problem.start, problem.goal), disc])
    terms.setup(TrajectoryLayout(M, 2, problem.start, problem.goal))
    return problem, opts, disc, SCP(problem, terms, opts)


def test_a_rejected_steps_violations_become_cuts_that_hold_at_the_iterate():
    """The rows violated at a rejected candidate, linearized there, join the QP: they are
    satisfied at the iterate (no violation it does not have) and violated at the candidate."""
    problem, opts, disc, scp = _disc_problem(centre=(0.5, 0.3))
    scp.timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}
    line = np.linspace(problem.start, problem.goal, M)  # 0.1 m below the disc: no rows at all
    it = scp.evaluate(line)
    sub = scp.convexify(it, 20.0, opts.qp_regularization, 1.0)
    assert sub.mh == 0
    through = line.copy()
    through[1:-1, 1] += 0.3 * np.sin(np.linspace(0, np.pi, M))[1:-1]  # bulges through the disc
    candidate = scp.evaluate(through)
    assert candidate.violation > 0.1
    cut = scp._with_cuts(sub, candidate)
    assert cut is not None and cut.mh == len(disc.residuals(through)[disc.residuals(through) > 0])
    assert cut.model_violation(it.x) == 0.0  # the iterate is feasible, and so in the model
    # At the candidate the cuts carry its violation, less what they were lowered by to hold
    # at the iterate (h is concave here: its tangents lie above it).
    assert 0.1 < cut.model_violation(candidate.x) <= candidate.violation + 1e-12
    assert scp._with_cuts(sub, it) is None  # nothing violated: no cut


def test_a_cut_that_would_not_cut_off_the_rejected_step_is_not_made():
    """Shifted to hold at the iterate, a violated row may still hold at the rejected step
    itself: the step then stays the augmented QP's optimum, so no cut is made (the SQP
    shrinks the box instead of solving the same QP again). An iterate inside the disc and a
    step outward that is still inside: no cut; the same step inward: cut."""
    problem, opts, disc, scp = _disc_problem(centre=(0.5, 0.3))
    scp.timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}
    line = np.linspace(problem.start, problem.goal, M)
    bump = np.sin(np.linspace(0, np.pi, M))[:, None] * np.array([0.0, 1.0])
    inside = line + 0.2 * bump  # the middle waypoints 0.1 m into the disc
    it = scp.evaluate(inside)
    assert it.violation > 0
    sub = scp.convexify(it, 20.0, opts.qp_regularization, 1.0)
    outward, inward = scp.evaluate(inside - 0.05 * bump), scp.evaluate(inside + 0.05 * bump)
    assert outward.violation > 0 and inward.violation > 0
    assert scp._with_cuts(sub, outward) is None
    cut = scp._with_cuts(sub, inward)
    assert cut is not None and cut.model_violation(inward.x) > sub.model_violation(inward.x)


def test_scp_steers_around_what_a_rejected_step_hit():
    """The disc is 0.1 m above the straight line and its rows reach 2 cm: the smoothing
    steps of a bent start swing into it unseen; the plan still ends clear of it."""
    problem, opts, disc, scp = _disc_problem(centre=(0.5, 0.25))
    start = np.linspace(problem.start, problem.goal, M)
    start[1:-1, 1] += 0.5 * np.sin(np.linspace(0, np.pi, M))[1:-1]  # over the disc
    added = []
    with_cuts = scp._with_cuts
    scp._with_cuts = lambda sub, candidate, lower=False: added.append(with_cuts(sub, candidate, lower)) or added[-1]
    outcome = scp.run(start, deadline=np.inf)
    assert outcome.status == "converged", outcome.message
    assert any(a is not None for a in added)  # a step was rejected for the disc, and cut
    gap = np.linalg.norm(outcome.positions[1:-1] - disc.centre, axis=1)
    assert gap.min() >= disc.radius - opts.constraint_tolerance


def test_a_penalty_increase_that_reduces_the_violation_goes_on():
    """Too small a penalty leaves an l1-exact violation that the next level removes: the floor is
    pulled up against a stiff smoothness cost, and a small first penalty gives way to it."""
    problem = free_point_problem()
    opts = PlannerOptions(waypoints=M, restarts=0, init_perturbation=0.0, solver="clarabel", penalty_initial=1e-4,
                          stuck_violation=1.0)
    terms = TermSet.of([SmoothnessCost(M, 2, problem.start, problem.goal), Floor(at=[4, 7], height=0.2)])
    terms.setup(TrajectoryLayout(M, 2, problem.start, problem.goal))
    outcome = SCP(problem, terms, opts).run(np.linspace(problem.start, problem.goal, M), deadline=np.inf)
    assert outcome.status == "converged", outcome.message
    assert outcome.penalty > opts.penalty_initial * opts.penalty_scale  # it took more than one increase
    assert outcome.violation_max <= opts.constraint_tolerance


def test_a_violation_that_does_not_fall_by_a_tenth_over_the_window_has_stalled():
    from scopt.optimizers.scp import _stalled

    # (QP solves, max violation m) after each convexification
    crawl = [(0, 0.045), (2, 0.081), (7, 0.053), (12, 0.055), (18, 0.040), (22, 0.040), (27, 0.0395), (33, 0.0391)]
    assert not _stalled(crawl[:5], 15, 0.02)  # 40 mm now against 81 mm 15 QPs before (at QP 2)
    assert _stalled(crawl, 15, 0.02)  # 39.1 mm against 40 mm at QP 18
    assert not _stalled(crawl, 0, 0.02)  # window 0: never
    assert not _stalled(crawl, 15, 0.05)  # below stuck_violation: the old rule's business
    assert not _stalled(crawl[:3], 15, 0.02)  # fewer QPs than the window
    falling = crawl[:-1] + [(33, 0.030)]  # down by a quarter since QP 18: still going
    assert not _stalled(falling, 15, 0.02)


def test_early_rejection_judges_a_step_on_the_rows_without_swept_hulls_first():
    """With early_rejection=always a step the waypoint rows already reject is rejected without
    the swept query, and the plan still converges clear of the obstacle; with the default
    rule a world of primitives plans exactly as with never."""
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "scenes" / "panda_narrow_passage.yaml"
    problem = scopt.load_scene(scene)
    early = scopt.plan(problem, early_rejection="always")
    steps = [row["step"] for row in early.log]
    assert "reject early" in steps  # judged without the swept hulls
    assert early.success and early.validation.valid and early.metrics["min_distance_m"] > 0
    default, never = scopt.plan(problem), scopt.plan(problem, early_rejection="never")
    np.testing.assert_array_equal(default.positions, never.positions)
    assert "reject early" not in [row["step"] for row in default.log]
