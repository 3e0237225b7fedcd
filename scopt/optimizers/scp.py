"""SCP: the TrajOpt-style SQP loop with an l1 exact-penalty merit, box trust region and penalty increase.

Schulman et al., IJRR 2014, alg. 1. The loop knows only the term kinds of `scopt.terms`:

    merit(x) = sum of quadratic costs + mu * (sum_i max(0, h_i(x)) + sum_j |e_j(x)|)

Each convexification linearizes the hinge rows h and equality rows e once and assembles
one QP (`ConvexSubproblem`): the costs (plus a proximal term), one slack per row, the
hard linear rows; across trust-region retries only the box bounds change. A step is
accepted when the true merit improvement is a fair share of the model's (`accept_ratio`).
A rejected step's violated rows, linearized at the step, join the QP as cuts before the
box shrinks (`SCP._with_cuts`): most rejections are a path swung into a contact the
linearization at the iterate did not have. Where swept queries are the dear part (a point
cloud's world; option `early_rejection`), a step is first judged on the rows that need no
swept hulls, a lower bound on its merit: "reject early" in the iteration table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..csr import row_abs_sums, select_rows, stack_rows, with_slack_columns
from ..qp import CAREFUL_SETTINGS, QP, QPSolution, solve_qp
from .base import Optimizer, OptimizerOutcome, register

#: relative slack below which a step counts as strictly inside a trust region (the solver
#: puts a step on an active bound to about 1e-9 of it)
_INSIDE_TOLERANCE = 1e-6
#: rejected steps per convexification whose violated rows are added to its QP (`SCP._with_cuts`)
_MAX_CUTS = 2


def _hinge(v):
    return np.maximum(0.0, v)


@dataclass
class _Iterate:
    """A trajectory with its cost f and violations (hinge + |equality| sum, largest single one)."""

    trajectory: np.ndarray
    x: np.ndarray
    cost: float
    violation: float
    violation_max: float

    def merit(self, mu: float) -> float:
        return self.cost + mu * self.violation


class ConvexSubproblem:
    """The QP of one convexification: min model(x) s.t. linear rows, limits and a box |x - x0| <= delta.

    Variables z = (x, t, s_plus, s_minus): t >= A_h x + b_h, t >= 0 for the hinge rows; for
    the equality rows A_e x + b_e = s_plus - s_minus with s >= 0, so |.| <= s_plus + s_minus.
    The objective is the costs' quadratic, rho/2 ||x - x0||^2 and mu times the slacks.
    `Hx`, when given, is H + rho I already built (the optimizer keeps it per rho).
    """

    def __init__(self, H, g, rho, x0, hinge, equality, G_hard, h_hard, lower, upper, mu, Hx=None):
        nx = len(x0)
        mh, me = len(hinge.b), len(equality.b)
        self.nx, self.mh, self.me, self.x0 = nx, mh, me, x0
        self.rho, self.mu = rho, mu
        self.hinge, self.equality = hinge, equality
        ns = mh + 2 * me
        # Assembled as one set of (row, column, value) triplets: scipy's hstack/vstack of the
        # blocks cost more than the QP solve on small problems.
        Hx = sp.csc_matrix(H + rho * sp.identity(nx, format="csc")) if Hx is None else Hx
        P = sp.csc_matrix((Hx.data, Hx.indices, np.concatenate([Hx.indptr, np.full(ns, Hx.indptr[-1])])),
                          shape=(nx + ns, nx + ns))
        q = np.concatenate([g - rho * x0, np.full(ns, mu)])
        # Built row block by row block from the CSR rows (`scopt.csr`): scipy's hstack/vstack
        # and triplet constructors cost more than the QP solve on small problems.
        blocks, rhs = [], []
        if mh:
            blocks.append(with_slack_columns(hinge.A, [(nx, -1.0)], nx + ns))
            rhs.append(-hinge.b)
        if me:
            for sign in (1.0, -1.0):  # A_e x - s_plus + s_minus <= -b_e and its negation
                blocks.append(with_slack_columns(sp.csr_matrix(equality.A), [(nx + mh, -sign), (nx + mh + me, sign)],
                                                 nx + ns, sign))
                rhs.append(-sign * equality.b)
        if G_hard is not None:
            blocks.append(with_slack_columns(sp.csr_matrix(G_hard), [], nx + ns))
            rhs.append(h_hard)
        G = stack_rows(blocks, nx + ns).tocsc() if blocks else None
        self.P, self.q = P, q
        self.G = G
        self.h = np.concatenate(rhs) if rhs else None
        self.lower, self.upper = lower, upper
        self.ns = ns
        self._qp_shared: dict = {}  # what the solver call builds once for all trust regions

    def qp(self, delta: float) -> QP:
        """The QP for trust region `delta` (rad): only the bounds depend on it."""
        lb = np.concatenate([np.maximum(self.lower, self.x0 - delta), np.zeros(self.ns)])
        ub = np.concatenate([np.minimum(self.upper, self.x0 + delta), np.full(self.ns, np.inf)])
        return QP(self.P, self.q, self.G, self.h, lb, ub, self._qp_shared)

    def warm_start(self) -> np.ndarray:
        """z at x0 with the smallest feasible slacks."""
        parts = [self.x0]
        if self.mh:
            parts.append(_hinge(self.hinge.A @ self.x0 + self.hinge.b))
        if self.me:
            e = self.equality.A @ self.x0 + self.equality.b
            parts += [_hinge(e), _hinge(-e)]
        return np.concatenate(parts)

    def model_violation(self, x: np.ndarray) -> float:
        """The linearized violation at x: sum max(0, A_h x + b_h) + sum |A_e x + b_e|."""
        v = float(_hinge(self.hinge.A @ x + self.hinge.b).sum()) if self.mh else 0.0
        if self.me:
            v += float(np.abs(self.equality.A @ x + self.equality.b).sum())
        return v


def _shrunk_trust_region(delta: float, step: float, shrink: float, smallest: float) -> float:
    """The trust region after a rejected step of size `step` (inf-norm, rad) within `delta`.

    The box shrinks by `shrink`, and on while the rejected step still lies strictly inside
    it: the QP is strictly convex and only its box changes, so a box that contains its
    optimum has the same optimum, and solving it again would return the rejected step.
    """
    delta *= shrink
    while delta >= smallest and step < delta * (1.0 - _INSIDE_TOLERANCE):
        delta *= shrink
    return delta


@register
class SCP(Optimizer):
    """TrajOpt's sequential convex optimization over the problem's terms (see the module doc)."""

    name = "scp"
    uses_qp_solver = True
    free_goal = True
    description = "TrajOpt-style sequential convex programming (l1 penalty, trust region, sparse QPs)"

    def __init__(self, problem, terms, options):
        super().__init__(problem, terms, options)
        layout = getattr(terms, "layout", None)
        if layout is None:
            layout = terms.costs[0].layout if terms.costs else None
        if layout is None:
            from ..terms import TrajectoryLayout

            layout = TrajectoryLayout(options.waypoints, problem.robot.dof, problem.start, problem.goal)
        self.layout = layout  # with a pose goal the last waypoint is free too (free_goal)
        nx = layout.size
        H = sp.csc_matrix((nx, nx))
        g = np.zeros(nx)
        c = 0.0
        for term in terms.costs:
            quad = term.quadratic()
            H, g, c = H + quad.H, g + quad.g, c + quad.c
        self.H, self.g, self.c = sp.csc_matrix(H), g, c
        self._Hx: dict = {}  # rho -> H + rho I
        self.nx = nx
        self.lower = np.tile(problem.robot.lower, layout.num_free)
        self.upper = np.tile(problem.robot.upper, layout.num_free)
        self.G_hard, self.h_hard = None, None
        if terms.constraints:
            rows = [t.rows() for t in terms.constraints]
            self.G_hard = sp.vstack([r[0] for r in rows], format="csr")
            self.h_hard = np.concatenate([r[1] for r in rows])
        self.timings: dict = {}
        rule = options.early_rejection
        self._early_rejection = rule == "always" or (
            rule == "sensors" and getattr(getattr(problem, "world", None), "has_sensor_obstacles", False))

    # ------------------------------------------------------------------ the steps

    def cost(self, x: np.ndarray) -> float:
        """Sum of the quadratic costs at x."""
        return 0.5 * float(x @ (self.H @ x)) + float(self.g @ x) + self.c

    def evaluate(self, trajectory: np.ndarray, lower: bool = False) -> _Iterate:
        """Cost and true violations (FCL queries for the collision term) at a trajectory;
        `lower`: a lower bound on the violations, from the rows a penalty has without its
        expensive part (`CollisionPenalty.lower_residuals`: no swept hulls)."""
        t0 = time.perf_counter()
        res = [p.lower_residuals(trajectory) if lower and hasattr(p, "lower_residuals") else p.residuals(trajectory)
               for p in self.terms.penalties]
        eq = [e.residuals(trajectory) for e in self.terms.equalities]
        self.timings["collision_s"] += time.perf_counter() - t0
        hinge = _hinge(np.concatenate(res)) if res else np.zeros(0)
        absolute = np.abs(np.concatenate(eq)) if eq else np.zeros(0)
        x = self.layout.vector(trajectory)
        both = np.concatenate([hinge, absolute])
        return _Iterate(trajectory, x, self.cost(x), float(both.sum()), float(both.max(initial=0.0)))

    def convexify(self, it: _Iterate, mu: float, rho: float, delta: float = np.inf) -> ConvexSubproblem:
        """Linearize every row term at the iterate and assemble its QP (once per convexification).

        Hinge rows that cannot become positive anywhere in the trust region |x - x0|_inf <=
        delta (h0 + ||a||_1 delta < 0) are left out: their hinge is zero in the whole box, so
        the QP and its model are unchanged, only smaller. The box only shrinks until the next
        convexification, so the rows left out stay out of reach."""
        t0 = time.perf_counter()
        hinge = _stack([p.linearize(it.trajectory) for p in self.terms.penalties], self.nx)
        if len(hinge.b) and np.isfinite(delta):
            h0 = hinge.A @ it.x + hinge.b
            reach = row_abs_sums(hinge.A) * delta
            keep = np.nonzero(h0 + reach >= 0.0)[0]
            if len(keep) < len(hinge.b):
                hinge = type(hinge)(select_rows(hinge.A, keep), hinge.b[keep])
        equality = _stack([e.linearize(it.trajectory) for e in self.terms.equalities], self.nx)
        t1 = time.perf_counter()
        self.timings["collision_s"] += t1 - t0
        sub = ConvexSubproblem(self.H, self.g, rho, it.x, hinge, equality, self.G_hard, self.h_hard,
                               self.lower, self.upper, mu, Hx=self._regularized(rho))
        self.timings["qp_build_s"] += time.perf_counter() - t1
        return sub

    def _regularized(self, rho: float) -> sp.csc_matrix:
        """H + rho I (CSC), built once per rho (it takes two values in a run), not per convexification."""
        Hx = self._Hx.get(rho)
        if Hx is None:
            Hx = self._Hx[rho] = sp.csc_matrix(self.H + rho * sp.identity(self.H.shape[0], format="csc"))
        return Hx

    def _with_cuts(self, sub: ConvexSubproblem, candidate: _Iterate, lower: bool = False) -> ConvexSubproblem | None:
        """The subproblem plus the hinge rows violated at a rejected candidate, linearized there
        and shifted to hold at the iterate (cuts); None when the candidate violates none.

        A step is mostly rejected for a contact the linearization at the iterate did not have
        (the path swung into an obstacle beyond the query distance): shrinking the box finds
        a step short enough to miss it, one QP and one collision query per try; with the
        contact in the model, the QP steers around it in the same box. `lower`: the candidate
        was rejected on its `evaluate(lower=True)` rows, and only those are cuts."""
        t0 = time.perf_counter()
        cut = _stack([p.linearize(candidate.trajectory, discrete_only=True)
                      if lower and hasattr(p, "lower_residuals") else p.linearize(candidate.trajectory)
                      for p in self.terms.penalties], self.nx)
        t1 = time.perf_counter()
        self.timings["collision_s"] += t1 - t0
        if not len(cut.b):
            return None
        rows = np.nonzero(cut.A @ candidate.x + cut.b > self.options.constraint_tolerance)[0]
        if not len(rows):
            return None
        A, b = select_rows(cut.A, rows), cut.b[rows]
        b = b - np.maximum(0.0, A @ sub.x0 + b)  # no violation at the iterate that it does not have
        if not np.any(A @ candidate.x + b > self.options.constraint_tolerance):
            # Shifted to hold at the iterate, no row cuts the rejected step off: its hinges are
            # zero there, so the step stays the augmented QP's optimum (the objective only grew
            # elsewhere) and solving it would return the same step.
            return None
        hinge = type(sub.hinge)(stack_rows([sub.hinge.A, A], self.nx), np.concatenate([sub.hinge.b, b]))
        augmented = ConvexSubproblem(self.H, self.g, sub.rho, sub.x0, hinge, sub.equality, self.G_hard, self.h_hard,
                                     self.lower, self.upper, sub.mu, Hx=self._regularized(sub.rho))
        self.timings["qp_build_s"] += time.perf_counter() - t1
        return augmented

    def solve(self, sub: ConvexSubproblem, delta: float) -> QPSolution:
        """Solve the subproblem's QP; when the solver fails, ask the fallback solver once."""
        t0 = time.perf_counter()
        qp = sub.qp(delta)
        init = sub.warm_start()
        self.timings["qp_build_s"] += time.perf_counter() - t0
        sol = solve_qp(qp, self.options.solver, initvals=init)
        self.timings["qp_solve_s"] += sol.solve_time
        fallback = self.options.qp_fallback_solver
        if not sol.success and fallback and fallback != self.options.solver:
            # A first-order solver can stall on a badly conditioned QP: ask the
            # interior-point fallback, with its careful settings, before shrinking the trust region.
            sol = solve_qp(qp, fallback, initvals=init, careful=True)
            self.timings["qp_solve_s"] += sol.solve_time
            self.timings["qp_fallbacks"] = self.timings.get("qp_fallbacks", 0) + 1
        elif not sol.success and self.options.solver in CAREFUL_SETTINGS:
            sol = solve_qp(qp, self.options.solver, initvals=init, careful=True)
            self.timings["qp_solve_s"] += sol.solve_time
            self.timings["qp_fallbacks"] = self.timings.get("qp_fallbacks", 0) + 1
        sol.qp = qp
        return sol

    # ------------------------------------------------------------------ the loop

    def run(self, initial: np.ndarray, deadline: float, max_work: int | None = None) -> OptimizerOutcome:
        """Minimize the merit from `initial` (N+1, n), the start fixed (the goal too unless the
        layout's `free_goal`: a pose goal), until converged or a budget
        ends: `max_work` QP solves (default `max_iterations`) or the deadline."""
        opts = self.options
        self.max_qp_solves = opts.max_iterations if max_work is None else min(opts.max_iterations, int(max_work))
        t_start = time.perf_counter()
        self.timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}
        queries = [p.query_timings for p in self.terms.penalties if hasattr(p, "query_timings")]
        queried = [dict(q) for q in queries]  # collision_s split into the queries' parts, this run
        traj = np.array(initial, dtype=float)
        free = self.layout.free
        traj[free] = np.clip(traj[free], self.problem.robot.lower, self.problem.robot.upper)
        it = self.evaluate(traj)
        mu, delta = opts.penalty_initial, opts.trust_region_initial
        rho, rho_final = opts.qp_regularization, opts.qp_regularization_final
        log: list = []
        counts = {"iterations": 0, "qp_solves": 0}
        status, message, last = None, "", None

        def record(row):
            log.append(row)
            if opts.verbose:
                _print_row(row, header=len(log) == 1)

        held = [(0, it.violation_max)]  # (QP solves so far, max violation of the iterate then)
        while status is None:  # penalty loop
            converged_mu = False
            while not converged_mu and status is None:  # convexify
                sub = self.convexify(it, mu, rho, delta)
                step = self._trust_region(sub, it, mu, delta, deadline, counts, record)
                status, message, it, delta, converged_mu, sol = step
                last = sol or last
                held.append((counts["qp_solves"], it.violation_max))
                if status is None and _stalled(held, opts.stall_window, opts.stuck_violation):
                    status, message = "infeasible", (
                        f"stuck: constraints violated by {it.violation_max * 1000:.1f} mm, down by less than a "
                        f"tenth over the last {opts.stall_window} QP solves (stall_window)")
                if it.violation_max <= opts.constraint_tolerance and rho > rho_final:
                    # Proximal continuation, as soon as the path is feasible: the proximal term
                    # keeps the infeasible phase's steps stable, but it damps the flat,
                    # low-frequency modes of the smoothness cost that the rest is about.
                    rho, converged_mu = rho_final, False
            if status is not None:
                break
            if it.violation_max <= opts.constraint_tolerance:
                status, message = "converged", "converged with every constraint satisfied"
            elif it.violation_max > opts.stuck_violation:
                status, message = "infeasible", (f"stuck in a local minimum: constraints violated by "
                                                 f"{it.violation_max * 1000:.1f} mm after convergence at penalty {mu:g}")
            elif mu * opts.penalty_scale > opts.penalty_max:
                status, message = "infeasible", (f"constraints still violated by {it.violation_max * 1000:.2f} mm "
                                                 f"at the largest penalty")
            else:
                mu *= opts.penalty_scale
                delta = max(delta, opts.trust_region_initial * 0.5)

        kkt = self._stationarity(it.x, last) if last is not None else np.nan
        for now, then in zip(queries, queried):
            for key, value in now.items():
                self.timings[key] = self.timings.get(key, 0.0) + value - then[key]
        self.timings["total_s"] = time.perf_counter() - t_start
        return OptimizerOutcome(it.trajectory, status, message, counts["iterations"], counts["qp_solves"], mu,
                                it.cost, it.violation, it.violation_max, kkt, log, dict(self.timings),
                                work=counts["qp_solves"])

    def _trust_region(self, sub, it, mu, delta, deadline, counts, record):
        """Trust-region retries on one convexification.

        Returns (status or None, message, iterate, delta, converged_at_this_penalty, last good QP solution).
        """
        opts = self.options
        merit0 = it.merit(mu)
        failures = 0
        cuts = 0
        last = None
        while True:
            if time.perf_counter() > deadline:
                return ("time_limit", f"the wall-time safety limit ({opts.time_limit:g} s) was reached: this answer "
                        "depends on the machine's load", it, delta, False, last)
            if counts["qp_solves"] >= self.max_qp_solves:
                return "max_iterations", f"{counts['qp_solves']} QP solves without convergence", it, delta, False, last
            sol = self.solve(sub, delta)
            counts["qp_solves"] += 1
            if not sol.success:
                failures += 1
                delta *= opts.trust_shrink
                record(_row(counts, mu, delta, merit0, np.nan, np.nan, it, sol.solve_time, "qp failed"))
                if failures >= 3 or delta < opts.trust_region_min:
                    return ("qp_failure", f"QP solver {opts.solver} failed {failures} times ({sol.message})",
                            it, delta, False, last)
                continue
            failures = 0
            last = sol
            x_new = sol.z[:self.nx]
            model_impr = merit0 - (self.cost(x_new) + mu * sub.model_violation(x_new))
            if model_impr < opts.cost_tolerance or model_impr < opts.relative_cost_tolerance * abs(merit0):
                record(_row(counts, mu, delta, merit0, model_impr, np.nan, it, sol.solve_time, "converged"))
                return None, "", it, delta, True, last
            traj_new = it.trajectory.copy()
            free = self.layout.free
            traj_new[free] = x_new.reshape(traj_new[free].shape)
            # First, where the swept queries are the dear part (`early_rejection`), the
            # violations without the swept hulls: a lower bound on the merit, so a step that it
            # already rejects is rejected without them, and cut by those rows only. Measured on
            # the 70 mbm-dev problems: their cloud plans 1.03-1.06x less CPU (QP solves 3104 ->
            # 3174); their primitive plans no cheaper (QP solves 878 -> 978: there the swept cuts
            # are worth their cost), hence the default rule `sensors`.
            lower = False
            if self._early_rejection:
                candidate = self.evaluate(traj_new, lower=True)
                lower = (merit0 - candidate.merit(mu)) / model_impr <= opts.accept_ratio
            if not lower:
                candidate = self.evaluate(traj_new)
            true_impr = merit0 - candidate.merit(mu)
            counts["iterations"] += 1
            accepted = true_impr / model_impr > opts.accept_ratio
            record(_row(counts, mu, delta, merit0, model_impr, true_impr, candidate if accepted else it,
                        sol.solve_time, "accept" if accepted else "reject early" if lower else "reject"))
            if accepted:
                return None, "", candidate, min(delta * opts.trust_expand, opts.trust_region_max), False, last
            if cuts < _MAX_CUTS:
                augmented = self._with_cuts(sub, candidate, lower)
                if augmented is not None:  # the same box again, now steering clear of what the step hit
                    sub, cuts = augmented, cuts + 1
                    continue
            delta = _shrunk_trust_region(delta, float(np.abs(x_new - sub.x0).max()), opts.trust_shrink,
                                         opts.trust_region_min)
            if delta < opts.trust_region_min:
                return None, "", it, delta, True, last

    def _stationarity(self, x, sol) -> float:
        """||H x + g + G_x^T z + z_box(limits)||_inf from the last QP's multipliers.

        The trust-region bounds are left out: at a converged point they are inactive, and the
        residual measures how far the end point is from a KKT point of the penalized problem.
        """
        qp = sol.qp
        r = self.H @ x + self.g
        if qp.G is not None and sol.dual_ineq is not None:
            r = r + (qp.G[:, :self.nx].T @ sol.dual_ineq)
        if sol.dual_box is not None:
            zb = sol.dual_box[:self.nx]
            at_limit = (np.abs(x - self.lower) < 1e-7) | (np.abs(x - self.upper) < 1e-7)
            r = r + np.where(at_limit, zb, 0.0)
        return float(np.max(np.abs(r))) if len(r) else 0.0


def _stalled(held: list, window: int, stuck_violation: float) -> bool:
    """Whether the iterate's max violation (m), recorded as (QP solves, violation) after each
    convexification, is above `stuck_violation` and above 0.9 times what it was `window` QP
    solves ago (window 0: never)."""
    solves, now = held[-1]
    if window <= 0 or solves < window or now <= stuck_violation:
        return False
    then = next(v for k, v in reversed(held) if k <= solves - window)
    return now > 0.9 * then


def _stack(linearizations, nx):
    """One Linearization of many terms' rows."""
    from ..terms import Linearization

    if not linearizations:
        return Linearization(sp.csr_matrix((0, nx)), np.zeros(0))
    if len(linearizations) == 1 and linearizations[0].A.format == "csr":
        return linearizations[0]
    return Linearization(stack_rows([l.A for l in linearizations], nx), np.concatenate([l.b for l in linearizations]))


def _row(counts, mu, delta, merit, model_impr, true_impr, it, qp_time, note):
    return {"iteration": counts["iterations"], "qp": counts["qp_solves"], "penalty": mu, "trust_region": delta,
            "merit": merit, "model_improvement": model_impr, "true_improvement": true_impr,
            "violation": it.violation, "max_violation": it.violation_max, "qp_time_s": qp_time, "step": note}


def _print_row(row, header=False):
    if header:
        print(f"{'it':>4} {'qp':>4} {'merit':>11} {'model impr':>11} {'true impr':>11} {'trust':>8} "
              f"{'penalty':>8} {'viol(mm)':>9} {'qp ms':>7}  step")
    print(f"{row['iteration']:>4} {row['qp']:>4} {row['merit']:>11.5g} {row['model_improvement']:>11.4g} "
          f"{row['true_improvement']:>11.4g} {row['trust_region']:>8.3g} {row['penalty']:>8.3g} "
          f"{row['max_violation'] * 1000:>9.3f} {row['qp_time_s'] * 1000:>7.2f}  {row['step']}")
