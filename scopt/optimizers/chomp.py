"""CHOMP: the lesson's covariant gradient optimizer (Ratliff et al. 2009; Zucker et al. 2013).

The trajectory Q (N+1, n) has fixed endpoints; the decision variables are the internal
waypoints X = Q[1:-1], (N-1, n), rad (m for prismatic joints). The objective is

    U(Q) = f_smooth(Q) + lambda_c * F_obs(Q)

- f_smooth: the planner's finite-difference smoothness cost (`terms.smoothness_value`,
  weights velocity / acceleration / jerk of `PlannerOptions`), a convex quadratic in X
  with Hessian A (x) I_n, A = `reduced_smoothness(...)[0]`, (N-1, N-1), banded.
- F_obs, m^3: a sum over checked states j and every pair p (robot-world and robot-robot)
  closer than the query distance delta + eps of  c(d_jp) * s_jp, with
    c(d) = 1/2 (eps - (d - delta))^2   the lesson's hinge phi on obstacles inflated by the
                                       safety margin delta (lesson sec. 3 and 6), or with
                                       `chomp_barrier` the lesson's log barrier
    c(d) = -log((d - delta) / eps)     for d > delta (shifted to vanish at delta + eps),
                                       continued below delta + eps/10 by its quadratic
                                       Taylor expansion (see `clearance_cost`),
  and s_jp CHOMP's workspace speed weight (Zucker et al. 2013): the arc-length
  element ||x_{j+1} - x_{j-1}|| / 2, m, of a link-fixed point x of the robot body (the
  mean of both bodies' for a self pair), which makes F_obs ~ integral c ds: independent of
  the timing and of N.
- The checked states are the waypoints and `chomp_subdivisions - 1` evenly interpolated
  states on each segment (`ChompObjective.checked_states`); the gradient reaches the
  waypoints through the interpolation weights. With waypoints alone (subdivisions = 1)
  two waypoints may straddle a thin board and every checked state look clear.

The body point whose speed is measured is the centre of the collision body's bounding
sphere, a material point of the link (CHOMP itself covers the robot by spheres and uses
their centres as body points). The witness point of the closest pair is *not* link-fixed:
it slides over the body's surface as q_j changes, so its speed would make F_obs depend on
q_j in a way FCL gives no derivative for. With the sphere centre F_obs is a plain function
of the waypoints and `ChompObjective.evaluate` returns its exact gradient (the chain rule
through d(q_j) and through the speed's dependence on q_{j-1} and q_{j+1}). That discrete
gradient is what CHOMP's functional gradient ||x'|| J^T [(I - x^ x^T) grad c - c kappa]
(x^ = x' / ||x'||, kappa the curvature vector) approximates for fine waypoints. The
distance gradient is exact too: d d / d q = n^T J(p_robot) (minus n^T J(p_other) for a
self pair), the witness points held fixed in their links (envelope theorem).

The update is the covariant (natural) gradient step of the lesson, sec. 5:

    X <- clip(X - alpha A^{-1} grad_X U, q_min, q_max),   q_0, q_N reset,

A^{-1} applied to every joint at once through one banded Cholesky factor
(`CovariantMetric`), O(N n) per step. alpha comes from backtracking on U (projected
Armijo rule, `_line_search`), starting at min(chomp_step, twice the last accepted step):
alpha = 1 moves straight to the minimizer of f_smooth's quadratic model, and the step is
also shortened so that no joint moves more than `chomp_max_joint_step` per iteration.

Symmetric saddles: on the lesson's point-robot scene the straight line runs through the
disc's centre, where every distance gradient is parallel to the path and the covariant
step has no sideways component. `scopt.plan` therefore adds a tiny deterministic bump,
amplitude `init_perturbation` (rad or m) along a unit direction drawn from
`numpy.random.default_rng(opts.seed)`, to every initialization, once, for every optimizer
(`scopt.initialization.with_tie_break`); the saddle is unstable, so the descent grows this
bump into a detour on one side.

Pose goals (`scopt.PoseGoal`): CHOMP keeps both endpoints fixed (`free_goal` is False), so
`scopt.plan` fixes the last waypoint at the first IK solution of the pose (collision-free,
in limits, nearest the start; `scopt.ik`) and plans to it as a joint goal; the Result is
validated against the pose and says so in metrics["pose_goal_mode"] ("last waypoint fixed
at IK solution 1"). Path constraints reach CHOMP like any other row term (squared hinge).

Stopping: 'converged' when U fell by less than `chomp_tolerance` (relative) over the last
`chomp_window` iterations, or no step lowers it, and every checked state clears the
safety margin (relaxed next to an endpoint that is itself closer, as the SCP optimizer
does); 'infeasible' when U stalls like that with a state still too close (the caller's
restarts take over); 'max_iterations' after `chomp_iterations`; 'time_limit' at the
deadline. `scopt.plan` validates the path densely afterwards.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded

from ..errors import ModelError
from ..options import PlannerOptions
from ..terms import (CollisionPenalty, EqualityPenalty, SmoothnessCost, TermSet, TrajectoryLayout, default_terms, distance_gradients,
                     reduced_smoothness)
from .base import Optimizer, OptimizerOutcome, register

#: sufficient-decrease constant of the projected Armijo rule
_ARMIJO = 1e-4
#: a joint this close to a limit (rad or m) counts as at the limit
_AT_LIMIT = 1e-9


# --------------------------------------------------------------------------- the metric


class CovariantMetric:
    """The smoothness metric A (N-1, N-1) of one joint, its coupling to the endpoints and its
    banded Cholesky factor.

    num_waypoints: N + 1 (including start and goal); weights: {order: weight} for the
    finite-difference orders 1 (velocity), 2 (acceleration), 3 (jerk). The smoothness cost
    of a trajectory Q (N+1, n) is 1/2 tr(X^T A X) + tr(X^T B E) + const with X = Q[1:-1] and
    E = Q[[0, N]], so its gradient is A X + B E. A is stored in LAPACK upper banded form
    (bandwidth = the highest weighted order) and never formed densely.
    """

    def __init__(self, num_waypoints: int, weights: dict):
        if num_waypoints < 3:
            raise ModelError(f"CHOMP needs at least 3 waypoints, got {num_waypoints}")
        if not any(weights.get(o, 0.0) > 0 for o in (1, 2)):
            raise ModelError("CHOMP needs a positive velocity or acceleration weight (the metric must be definite)")
        H_int, _ = reduced_smoothness(num_waypoints, weights)
        m = H_int.shape[0]
        orders = [o for o, w in weights.items() if w]
        self.bandwidth = min(max(orders), m - 1)
        self.banded = _upper_banded(H_int, self.bandwidth)  # (bandwidth + 1, N-1)
        self.factor = cholesky_banded(self.banded, lower=False)
        self.matrix = H_int.tocsr()  # sparse (N-1, N-1), for products

    def solve(self, gradient: np.ndarray, fixed: np.ndarray | None = None) -> np.ndarray:
        """A^{-1} G for G (N-1, n): every joint's column at once, O(N n).

        fixed: optional mask (N-1, n) of entries held still (a joint at its limit that the
        gradient pushes outwards). Their rows of the result are 0 and a joint's free rows
        solve its metric restricted to them, A_FF d_F = G_F (still banded: one extra banded
        factorization, O(N), per joint with a fixed entry). This is Bertsekas' projected
        Newton scaling; A^{-1} of the full metric would spread the push of a blocked entry
        onto its neighbours and the clipped step need not descend.
        """
        out = cho_solve_banded((self.factor, False), gradient, check_finite=False)
        if fixed is None or not np.any(fixed):
            return out
        for j in np.nonzero(fixed.any(axis=0))[0]:
            free = np.nonzero(~fixed[:, j])[0]
            out[:, j] = 0.0
            if len(free):
                # removing rows and columns of a banded matrix keeps it banded
                banded = _upper_banded(self.matrix[free][:, free], min(self.bandwidth, len(free) - 1))
                out[free, j] = cho_solve_banded((cholesky_banded(banded, lower=False), False), gradient[free, j],
                                                check_finite=False)
        return out


def _upper_banded(matrix, bandwidth: int) -> np.ndarray:
    """LAPACK upper banded storage (bandwidth + 1, m) of a symmetric sparse (m, m) matrix:
    row bandwidth - o holds the o-th superdiagonal, right-aligned."""
    banded = np.zeros((bandwidth + 1, matrix.shape[0]))
    for o in range(bandwidth + 1):
        banded[bandwidth - o, o:] = matrix.diagonal(o)
    return banded


# --------------------------------------------------------------------------- clearance cost


#: the barrier is continued below margin + BARRIER_SWITCH * eps by its second-order Taylor
#: quadratic (see `clearance_cost`)
BARRIER_SWITCH = 0.1


def clearance_cost(distance, epsilon: float, margin: float, barrier: bool = False):
    """Penalty c(d) and slope dc/dd of signed distances d (P,), m.

    Hinge: c = 1/2 (eps - (d - margin))^2 for d < margin + eps, else 0 (the lesson's phi on
    obstacles inflated by the margin). Barrier: c = -log((d - margin) / eps) for
    margin + tau < d < margin + eps (slope -1 / (d - margin), lesson Problem 4), 0 beyond,
    and for d <= margin + tau (tau = BARRIER_SWITCH * eps) the quadratic with the barrier's
    value, slope and curvature at margin + tau: a hinge-shaped penalty that keeps growing
    into the obstacle. A plain hinge below the margin would be cheaper than the barrier
    just above it, so the cost would *rise* as a point leaves the obstacle and no descent
    method could get it out; with the continuation c is decreasing everywhere and C^2
    below margin + eps (where its slope jumps from -1 / eps to 0; the hinge is C^1 there).
    """
    d = np.asarray(distance, dtype=float)
    gap = epsilon - (d - margin)  # > 0 inside the zone where the cost acts
    active = gap > 0
    if not barrier:
        return np.where(active, 0.5 * gap * gap, 0.0), np.where(active, -gap, 0.0)
    tau = BARRIER_SWITCH * epsilon
    clear = active & (d > margin + tau)
    excess = np.where(clear, d - margin, 1.0)
    u = d - (margin + tau)  # <= 0 where the quadratic applies
    quad_value = -np.log(tau / epsilon) - u / tau + 0.5 * (u / tau) ** 2
    quad_slope = -1.0 / tau + u / tau**2
    value = np.where(clear, -np.log(excess / epsilon), np.where(active, quad_value, 0.0))
    slope = np.where(clear, -1.0 / excess, np.where(active, quad_slope, 0.0))
    return value, slope


# --------------------------------------------------------------------------- the objective


@dataclass
class ChompEvaluation:
    """U and its parts at one trajectory.

    total = smoothness + weight * (obstacle + penalty): smoothness is the sum of the quadratic
    cost terms (the smoothness cost and any other), obstacle = F_obs (m^3), penalty the
    squared-hinge penalty 1/2 sum max(0, h)^2 of any other constraint terms; gradient: d
    total / d X, (N-1, n), or None; contacts: the P pairs within the query distance at the
    internal checked states (config = index into `ChompObjective.checked_states`, R[s k] =
    Q[k]); min_distance: the smallest of their distances, m (inf when no pair is within the
    query distance); violation: max(0, required - d) per pair, m, then the other terms' rows.
    """

    total: float
    smoothness: float
    obstacle: float
    gradient: np.ndarray | None
    contacts: object
    min_distance: float
    violation: np.ndarray
    penalty: float = 0.0

    @property
    def violation_sum(self) -> float:
        return float(self.violation.sum())

    @property
    def violation_max(self) -> float:
        return float(self.violation.max(initial=0.0))


class ChompObjective:
    """U(Q) = f_smooth + lambda_c F_obs of a `Problem` under `PlannerOptions` (see the module doc).

    terms: the problem's `TermSet` (default: `scopt.terms.default_terms`). CHOMP takes its
    metric from the `SmoothnessCost`, its obstacle cost from the `CollisionPenalty`'s world
    and endpoint rule, adds every other quadratic cost as it is and every other constraint
    term (hinge, equality or linear rows) as lambda_c/2 times its squared violation.
    """

    def __init__(self, problem, opts: PlannerOptions, terms: TermSet | None = None):
        if terms is None:
            terms = TermSet.of(default_terms(problem, opts))
            terms.setup(_layout(problem, opts))
        self.problem, self.robot = problem, problem.robot
        smoothness = terms.find(SmoothnessCost)
        if smoothness is None:
            raise ModelError("CHOMP needs a SmoothnessCost term: its metric is the smoothness Hessian")
        self.smoothness = smoothness
        self.weights = dict(smoothness.weights)
        self.extra_costs = [t for t in terms.costs if t is not smoothness]
        collision = terms.find(CollisionPenalty)
        self.collision = collision
        self.extra_rows = [t for t in [*terms.penalties, *terms.equalities] if t is not collision]
        self.extra_linear = list(terms.constraints)
        self.metric = CovariantMetric(opts.waypoints, self.weights)
        self.obstacle_weight = float(opts.chomp_obstacle_weight)
        self.epsilon = float(opts.chomp_epsilon)
        self.barrier = bool(opts.chomp_barrier)
        if collision is not None:
            self.world, self.margin = collision.world, collision.margin
            self.self_collision, self.requirement = collision.self_collision, collision.requirement
        else:
            self.world, self.margin, self.self_collision, self.requirement = problem.world, float(opts.safety_margin), \
                False, None
        self.query_distance = self.margin + self.epsilon
        bodies = self.robot.collision_bodies
        self._link_of = np.array([b.link_index for b in bodies], dtype=int)
        self._centre_local = np.array([b.sphere_center for b in bodies], dtype=float).reshape(-1, 3)
        self.num_waypoints = opts.waypoints
        self.subdivisions = int(opts.chomp_subdivisions)

    def required_clearance(self, contacts) -> np.ndarray:
        """Clearance (P,) each pair of `contacts` (config = index of the checked state) must
        reach, m: the margin, relaxed next to an endpoint (`EndpointClearance`)."""
        return self.requirement.required(contacts, contacts.config / self.subdivisions)

    def checked_states(self, positions: np.ndarray) -> np.ndarray:
        """The states R (s N + 1, n) where the obstacle cost is evaluated: every waypoint of
        Q (N+1, n) and s - 1 evenly spaced states on each segment (s = `subdivisions`);
        R[s k] = Q[k]."""
        s = self.subdivisions
        if s == 1:
            return positions
        t = (np.arange(s) / s)[None, :, None]
        inner = (1 - t) * positions[:-1, None, :] + t * positions[1:, None, :]  # (N, s, n)
        return np.vstack([inner.reshape(-1, positions.shape[1]), positions[-1:]])

    def _to_waypoints(self, gradient_states: np.ndarray) -> np.ndarray:
        """Chain rule through `checked_states`: d/dR (sN+1, n) -> d/dQ (N+1, n)."""
        s = self.subdivisions
        if s == 1:
            return gradient_states
        n = gradient_states.shape[1]
        inner = gradient_states[:-1].reshape(-1, s, n)  # (N, s, n)
        t = (np.arange(s) / s)[None, :, None]
        G = np.zeros((inner.shape[0] + 1, n))
        G[:-1] += np.sum((1 - t) * inner, axis=1)
        G[1:] += np.sum(t * inner, axis=1)
        G[-1] += gradient_states[-1]
        return G

    def body_centres(self, frames: np.ndarray) -> np.ndarray:
        """World positions (M, B, 3) of every collision body's bounding-sphere centre, m."""
        poses = self.world.body_poses(frames)
        return np.einsum("mbij,bj->mbi", poses[..., :3, :3], self._centre_local) + poses[..., :3, 3]

    def evaluate(self, positions: np.ndarray, gradient: bool = True, timings: dict | None = None) -> ChompEvaluation:
        """U, its parts and (optionally) d U / d X at a trajectory Q (N+1, n).

        `timings['collision_s']` (when given) accumulates the time of the obstacle term
        (kinematics, distance queries and Jacobians).
        """
        Q = np.asarray(positions, dtype=float)
        t0 = time.perf_counter()
        if self.collision is not None:
            obstacle, g_obs, contacts, violation = self._obstacle(Q, gradient)
        else:
            from ..collision import ContactSet

            obstacle, g_obs, contacts, violation = 0.0, np.zeros_like(Q[1:-1]), ContactSet.empty(), np.zeros(0)
        if timings is not None:
            timings["collision_s"] = timings.get("collision_s", 0.0) + time.perf_counter() - t0
        smooth = self.smoothness.value(Q) + sum(t.value(Q) for t in self.extra_costs)
        penalty, g_pen, extra_violation = self._other_rows(Q, gradient)
        total = smooth + self.obstacle_weight * (obstacle + penalty)
        grad = None
        if gradient:
            grad = self.smoothness.gradient(Q).reshape(Q[1:-1].shape) + self.obstacle_weight * (g_obs + g_pen)
            for t in self.extra_costs:
                grad = grad + t.gradient(Q).reshape(grad.shape)
        min_d = float(contacts.distance.min()) if len(contacts) else np.inf
        return ChompEvaluation(total, smooth, obstacle, grad, contacts, min_d,
                               np.concatenate([violation, extra_violation]), penalty)

    def _other_rows(self, Q, gradient):
        """1/2 sum max(0, h)^2 (|e|^2 for equalities) of the non-collision constraint terms, its
        gradient (N-1, n) and the rows' violations."""
        value, grad, violations = 0.0, np.zeros_like(Q[1:-1]), []
        x = Q[1:-1].reshape(-1)
        for term in self.extra_rows:
            lin = term.linearize(Q)
            h = lin.A @ x + lin.b
            r = h if isinstance(term, EqualityPenalty) else np.maximum(0.0, h)
            value += 0.5 * float(r @ r)
            violations.append(np.abs(r))
            if gradient:
                grad += (lin.A.T @ r).reshape(grad.shape)
        for term in self.extra_linear:
            G, hb = term.rows()
            r = np.maximum(0.0, G @ x - hb)
            value += 0.5 * float(r @ r)
            violations.append(r)
            if gradient:
                grad += (G.T @ r).reshape(grad.shape)
        return value, grad, (np.concatenate(violations) if violations else np.zeros(0))

    def _obstacle(self, Q, gradient):
        """F_obs (m^3), its gradient (N-1, n) or None, the contacts (config = index of the
        checked state) and their violations (m)."""
        R = self.checked_states(Q)
        M, n = R.shape
        kin = self.robot.kinematics(R)
        contacts = self.world.distances_from_frames(kin.frames[1:-1], self.query_distance,
                                                    world=True, self_collision=self.self_collision,
                                                    exact_at=self.margin)
        contacts.config = contacts.config + 1  # index into R
        violation = np.maximum(0.0, self.required_clearance(contacts) - contacts.distance)
        if not len(contacts):
            return 0.0, (np.zeros((Q.shape[0] - 2, n)) if gradient else None), contacts, violation
        k = contacts.config
        a, b = contacts.body, contacts.other_body
        selfp = b >= 0
        cost, slope = clearance_cost(contacts.distance, self.epsilon, self.margin, self.barrier)
        centres = self.body_centres(kin.frames)  # (M, B, 3)
        # Speed weight: arc-length element of each body's centre, m per checked step.
        va = 0.5 * (centres[k + 1, a] - centres[k - 1, a])
        sa = np.linalg.norm(va, axis=1)
        bb = np.where(selfp, b, a)
        vb = 0.5 * (centres[k + 1, bb] - centres[k - 1, bb])
        sb = np.linalg.norm(vb, axis=1)
        share = np.where(selfp, 0.5, 1.0)  # weight of each body's speed in s
        speed = np.where(selfp, 0.5 * (sa + sb), sa)
        value = float(np.sum(cost * speed))
        if not gradient:
            return value, None, contacts, violation
        G = np.zeros((M, n))
        gd = distance_gradients(kin, k, contacts, self._link_of)
        np.add.at(G, k, (slope * speed)[:, None] * gd)
        self._add_speed_gradient(G, kin, k, a, va, sa, cost * share, centres)
        if np.any(selfp):
            sel = np.nonzero(selfp)[0]
            self._add_speed_gradient(G, kin, k[sel], b[sel], vb[sel], sb[sel], (cost * share)[sel], centres)
        return value, self._to_waypoints(G)[1:-1], contacts, violation

    def _add_speed_gradient(self, G, kin, k, body, v, s, weight, centres):
        """Add weight * d s / d q_{k+-1} for s = ||c(q_{k+1}) - c(q_{k-1})|| / 2 into G (M, n)."""
        moving = s > 1e-12
        if not np.any(moving):
            return
        k, body, v, s, weight = k[moving], body[moving], v[moving], s[moving], weight[moving]
        unit = v / s[:, None]
        links = self._link_of[body]
        for step, sign in ((1, 0.5), (-1, -0.5)):
            rows = k + step
            J = kin.point_jacobians(rows, links, centres[rows, body])  # (P, 3, n)
            np.add.at(G, rows, (sign * weight)[:, None] * np.einsum("pc,pcn->pn", unit, J))


# --------------------------------------------------------------------------- the optimizer


def initial_trajectory(problem, init: np.ndarray, opts: PlannerOptions, tie_break: bool = True) -> np.ndarray:
    """The initialization (N+1, n) with exact endpoints, every waypoint clipped into the joint
    limits and, with `tie_break`, the planner's seeded saddle-breaking bump added
    (`scopt.initialization.with_tie_break`; `scopt.plan` adds it itself, once, for every
    optimizer)."""
    from ..initialization import with_tie_break

    robot = problem.robot
    Q = np.array(init, dtype=float)
    if Q.ndim != 2 or Q.shape != (opts.waypoints, robot.dof):
        raise ModelError(f"initial trajectory must be ({opts.waypoints}, {robot.dof}), got {Q.shape}")
    if tie_break:
        Q = with_tie_break(Q, opts)
    Q[1:-1] = np.clip(Q[1:-1], robot.lower, robot.upper)
    Q[0], Q[-1] = problem.start, problem.goal
    return Q


def covariant_step(metric: CovariantMetric, gradient: np.ndarray, positions: np.ndarray | None = None,
                   lower=None, upper=None) -> np.ndarray:
    """The covariant direction A^{-1} grad U (N-1, n) (the lesson's H^{-1} grad J).

    With the internal waypoints X (N-1, n) and the joint limits (n,), entries at a limit
    whose gradient points out of the box are held still (see `CovariantMetric.solve`).
    """
    fixed = None
    if positions is not None:
        at_lower = (positions <= np.asarray(lower) + _AT_LIMIT) & (gradient > 0)
        at_upper = (positions >= np.asarray(upper) - _AT_LIMIT) & (gradient < 0)
        fixed = at_lower | at_upper
    return metric.solve(gradient, fixed)


def _layout(problem, opts) -> TrajectoryLayout:
    return TrajectoryLayout(opts.waypoints, problem.robot.dof, problem.start, problem.goal)


@register
class Chomp(Optimizer):
    """CHOMP's covariant gradient descent over the problem's terms (see the module doc)."""

    name = "chomp"
    uses_qp_solver = False
    work_option = "chomp_iterations"
    description = "CHOMP covariant gradient descent (banded smoothness metric, projection on the limits)"

    def __init__(self, problem, terms, options):
        super().__init__(problem, terms, options)
        self.objective = ChompObjective(problem, options, terms)

    def run(self, initial: np.ndarray, deadline: float, max_work: int | None = None) -> OptimizerOutcome:
        Q = initial_trajectory(self.problem, initial, self.options, tie_break=False)
        opts = self.options
        if max_work is not None and max_work < opts.chomp_iterations:
            opts = opts.updated(chomp_iterations=int(max_work))
        return _descend(self.objective, self.problem, Q, opts, deadline)


def run_chomp(problem, init: np.ndarray, opts: PlannerOptions, deadline: float) -> OptimizerOutcome:
    """CHOMP on the default terms from `init` (N+1, n) with the seeded tie-break bump added."""
    return _descend(ChompObjective(problem, opts), problem, initial_trajectory(problem, init, opts), opts, deadline)


def _descend(objective: "ChompObjective", problem, Q: np.ndarray, opts: PlannerOptions,
             deadline: float) -> OptimizerOutcome:
    """Minimize U from Q (N+1, n) by covariant gradient steps; see the module docstring.

    deadline: a time.perf_counter() value. Returns an `OptimizerOutcome` with qp_solves = 0,
    penalty = lambda_c, cost = the quadratic costs at the end, violation_sum / violation_max =
    sum / largest max(0, required - d) over the checked states (m), stationarity =
    ||projected grad U||_inf and one log row per iteration (iteration 0: the start).
    """
    t_start = time.perf_counter()
    timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}
    robot = problem.robot
    lower, upper = robot.lower, robot.upper
    ev = objective.evaluate(Q, timings=timings)
    history = [ev.total]
    log = [_row(0, ev, 0.0, 0.0)]
    if opts.verbose:
        _print_row(log[-1], header=True)
    alpha = float(opts.chomp_step)  # last accepted step
    status, message = None, ""
    iterations = 0
    while status is None:
        if iterations >= opts.chomp_iterations:
            status, message = "max_iterations", f"{iterations} CHOMP iterations without convergence"
            break
        if time.perf_counter() > deadline:
            status, message = "time_limit", (f"the wall-time safety limit ({opts.time_limit:g} s) was reached: "
                                             "this answer depends on the machine's load")
            break
        iterations += 1
        direction = covariant_step(objective.metric, ev.gradient, Q[1:-1], lower, upper)
        accepted = _line_search(objective, Q, ev, direction, alpha, lower, upper, opts, timings)
        moved = 0.0
        if accepted is not None:
            Q_new, ev, alpha = accepted
            moved = float(np.abs(Q_new - Q).max())
            Q = Q_new
        history.append(ev.total)
        log.append(_row(iterations, ev, alpha if accepted else 0.0, moved))
        if opts.verbose and iterations % 10 == 0:
            _print_row(log[-1])
        window = opts.chomp_window
        if accepted is None:
            reason = f"no step along the covariant direction lowers U ({opts.chomp_backtracks} halvings)"
        elif len(history) > window and (history[-1 - window] - ev.total) <= opts.chomp_tolerance * abs(
                history[-1 - window]):
            reason = f"U fell by less than {opts.chomp_tolerance:g} (relative) over {window} iterations"
        else:
            continue
        if ev.violation_max <= opts.constraint_tolerance:
            status = "converged"
            message = f"{reason}; every checked state clears the {objective.margin * 1000:.1f} mm margin"
        else:
            status, message = "infeasible", (f"stalled in a local minimum ({reason}) with states within the margin "
                                             f"by up to {ev.violation_max * 1000:.2f} mm")
    if opts.verbose and log[-1]["iteration"] % 10 != 0:
        _print_row(log[-1])
    X = Q[1:-1]
    projected = X - np.clip(X - ev.gradient, lower, upper)
    timings["total_s"] = time.perf_counter() - t_start
    return OptimizerOutcome(Q, status, message, iterations, 0, objective.obstacle_weight, ev.smoothness,
                      ev.violation_sum, ev.violation_max, float(np.abs(projected).max(initial=0.0)), log, timings)


def _line_search(objective, Q, ev, direction, alpha, lower, upper, opts, timings):
    """Backtracking on U along the projected covariant direction: (Q_new, evaluation, step) or None.

    The first trial step is min(chomp_step, 2 alpha), shortened so no joint moves more than
    chomp_max_joint_step; a trial is accepted by the projected Armijo rule
    U(new) <= U - 1e-4 * grad U . (X - X_new) and, with the barrier, only if no pair that
    was clear of the margin crossed it; otherwise the step is halved.
    """
    largest = float(np.abs(direction).max(initial=0.0))
    if largest == 0.0:
        return None
    trial = min(float(opts.chomp_step), 2.0 * alpha, opts.chomp_max_joint_step / largest)
    for _ in range(opts.chomp_backtracks + 1):
        Q_new = Q.copy()
        Q_new[1:-1] = np.clip(Q[1:-1] - trial * direction, lower, upper)
        decrease = float(np.sum(ev.gradient * (Q[1:-1] - Q_new[1:-1])))  # first-order model decrease
        if decrease <= 0:
            return None
        ev_new = objective.evaluate(Q_new, timings=timings)
        if ev_new.total <= ev.total - _ARMIJO * decrease and not _crosses_margin(objective, ev, ev_new):
            return Q_new, ev_new, trial
        trial *= 0.5
    return None


def _crosses_margin(objective: ChompObjective, old: ChompEvaluation, new: ChompEvaluation) -> bool:
    """Barrier mode: True when a pair that was clear of the margin is at or inside it now.

    The barrier's job is strict feasibility: a state that has cleared the margin keeps it
    (its quadratic continuation is finite, so Armijo alone would allow the crossing)."""
    if not objective.barrier or not len(new.contacts):
        return False
    m = objective.margin
    inside_new = _keys(new.contacts, m)
    if not inside_new:
        return False
    return bool(inside_new - _keys(old.contacts, m))


def _keys(contacts, margin: float) -> set:
    """(waypoint, body, obstacle, other_body) of pairs at or inside `margin`, m."""
    sel = np.nonzero(contacts.distance <= margin)[0]
    return {(int(contacts.config[i]), int(contacts.body[i]), int(contacts.obstacle[i]), int(contacts.other_body[i]))
            for i in sel}


def _row(iteration: int, ev: ChompEvaluation, step: float, moved: float) -> dict:
    """One log row: U, f_smooth, F_obs (unweighted, m^3), the accepted step alpha (0: none),
    the largest joint motion of the step (rad or m), the smallest distance and violation (m)."""
    return {"iteration": iteration, "cost": ev.total, "smoothness": ev.smoothness, "obstacle": ev.obstacle,
            "step": step, "max_joint_step": moved, "min_distance": ev.min_distance,
            "max_violation": ev.violation_max}


def _print_row(row: dict, header: bool = False) -> None:
    if header:
        print(f"{'it':>5} {'U':>12} {'smooth':>11} {'obstacle':>11} {'alpha':>9} {'dq max':>9} "
              f"{'min d(mm)':>10} {'viol(mm)':>9}")
    d = row["min_distance"]
    d_text = f"{d * 1000:>10.2f}" if np.isfinite(d) else f"{'-':>10}"
    print(f"{row['iteration']:>5} {row['cost']:>12.6g} {row['smoothness']:>11.5g} {row['obstacle']:>11.5g} "
          f"{row['step']:>9.3g} {row['max_joint_step']:>9.3g} {d_text} {row['max_violation'] * 1000:>9.3f}")
