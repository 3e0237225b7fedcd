"""The TrajOpt-style SQP loop: l1 exact-penalty merit, box trust region, penalty increase.

The loop knows only the term interfaces of `scopt.terms`: exact quadratic costs, hinge
penalties (value + linearization) and hard linear rows. Schulman et al., IJRR 2014, alg. 1.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .options import PlannerOptions
from .qp import QP, solve_qp


@dataclass
class SQPOutcome:
    """What one SQP run produced (before dense validation)."""

    positions: np.ndarray  # (N+1, n)
    status: str  # converged | infeasible | max_iterations | time_limit | qp_failure
    message: str
    iterations: int  # accepted + rejected convexifications (outer iterations)
    qp_solves: int
    penalty: float
    cost: float  # quadratic cost at the end
    violation_sum: float  # sum of hinge penalties, m
    violation_max: float  # largest single hinge violation, m
    kkt_residual: float  # ||stationarity||_inf of the last QP's multipliers at the end
    log: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)


def _hinge(v):
    return np.maximum(0.0, v)


def run_sqp(initial: np.ndarray, costs, penalties, linear_constraints, lower, upper,
            options: PlannerOptions, deadline: float) -> SQPOutcome:
    """Minimize sum(costs) + mu * sum(penalties) from `initial` (N+1, n), endpoints fixed.

    `deadline` is a time.perf_counter() value after which the loop stops with 'time_limit'.
    """
    t_start = time.perf_counter()
    timings = {"collision_s": 0.0, "qp_build_s": 0.0, "qp_solve_s": 0.0}
    traj = np.array(initial, dtype=float)
    N1, n = traj.shape
    nx = n * (N1 - 2)
    H = sp.csc_matrix((nx, nx))
    g = np.zeros(nx)
    c = 0.0
    for term in costs:
        quad = term.quadratic()
        H, g, c = H + quad.H, g + quad.g, c + quad.c
    H = sp.csc_matrix(H)
    # Proximal term rho/2 ||x - x0||^2 in each QP (not in the merit): the smoothness Hessian
    # alone has eigenvalues down to ~1e-4, so its QPs are flat and first-order solvers crawl.
    rho = options.qp_regularization
    H_prox = (H + rho * sp.identity(nx, format="csc")).tocsc()
    lb_lim = np.tile(lower, N1 - 2)
    ub_lim = np.tile(upper, N1 - 2)
    traj[1:-1] = np.clip(traj[1:-1], lower, upper)
    G_hard, h_hard = None, None
    if linear_constraints:
        rows = [lc.rows() for lc in linear_constraints]
        G_hard = sp.vstack([r[0] for r in rows], format="csr")
        h_hard = np.concatenate([r[1] for r in rows])

    def quad_cost(x):
        return 0.5 * float(x @ (H @ x)) + float(g @ x) + c

    def evaluate(tr):
        t0 = time.perf_counter()
        res = [p.residuals(tr) for p in penalties]
        timings["collision_s"] += time.perf_counter() - t0
        allres = np.concatenate(res) if res else np.zeros(0)
        hinge = _hinge(allres)
        return float(hinge.sum()), float(hinge.max(initial=0.0))

    def record(row):
        log.append(row)
        if options.verbose:
            _print_row(row, header=len(log) == 1)

    x = traj[1:-1].reshape(-1)
    f0 = quad_cost(x)
    v0, vmax0 = evaluate(traj)
    mu = options.penalty_initial
    delta = options.trust_region_initial
    log, iterations, qp_solves = [], 0, 0
    status, message = None, ""
    kkt = np.nan
    last_qp = None

    while status is None:  # penalty loop
        converged_mu = False
        while not converged_mu and status is None:  # convexify
            t0 = time.perf_counter()
            lins = [p.linearize(traj) for p in penalties]
            timings["collision_s"] += time.perf_counter() - t0
            A = sp.vstack([l.A for l in lins], format="csr") if lins else sp.csr_matrix((0, nx))
            b = np.concatenate([l.b for l in lins]) if lins else np.zeros(0)
            m = A.shape[0]
            merit0 = f0 + mu * v0
            failures = 0
            while True:  # trust region
                if time.perf_counter() > deadline:
                    status, message = "time_limit", "wall-time budget exhausted"
                    break
                if qp_solves >= options.max_iterations:
                    status, message = "max_iterations", f"{qp_solves} QP solves without convergence"
                    break
                t0 = time.perf_counter()
                P = sp.block_diag([H_prox, sp.csc_matrix((m, m))], format="csc")
                q = np.concatenate([g - rho * x, np.full(m, mu)])
                Gs = [sp.hstack([A, -sp.identity(m)], format="csc")] if m else []
                hs = [-b] if m else []
                if G_hard is not None:
                    Gs.append(sp.hstack([G_hard, sp.csr_matrix((G_hard.shape[0], m))], format="csc"))
                    hs.append(h_hard)
                G = sp.vstack(Gs, format="csc") if Gs else None
                hvec = np.concatenate(hs) if hs else None
                lb = np.concatenate([np.maximum(lb_lim, x - delta), np.zeros(m)])
                ub = np.concatenate([np.minimum(ub_lim, x + delta), np.full(m, np.inf)])
                qp = QP(P, q, G, hvec, lb, ub)
                timings["qp_build_s"] += time.perf_counter() - t0
                init = np.concatenate([x, _hinge(A @ x + b)]) if m else x.copy()
                sol = solve_qp(qp, options.solver, initvals=init)
                timings["qp_solve_s"] += sol.solve_time
                qp_solves += 1
                fallback = options.qp_fallback_solver
                if not sol.success and fallback and fallback != options.solver:
                    # A first-order solver can stall on a badly conditioned QP: ask the
                    # interior-point fallback before shrinking the trust region.
                    sol = solve_qp(qp, fallback, initvals=init)
                    timings["qp_solve_s"] += sol.solve_time
                    timings["qp_fallbacks"] = timings.get("qp_fallbacks", 0) + 1
                if not sol.success:
                    failures += 1
                    delta *= options.trust_shrink
                    record(_row(iterations, qp_solves, mu, delta, merit0, np.nan, np.nan, v0, vmax0, sol.solve_time, "qp failed"))
                    if failures >= 3 or delta < options.trust_region_min:
                        status, message = "qp_failure", f"QP solver {options.solver} failed {failures} times ({sol.message})"
                        break
                    continue
                failures = 0
                last_qp = (qp, sol)
                x_new = sol.z[:nx]
                model_new = quad_cost(x_new) + mu * float(_hinge(A @ x_new + b).sum())
                model_impr = merit0 - model_new
                if model_impr < options.cost_tolerance or model_impr < options.relative_cost_tolerance * abs(merit0):
                    record(_row(iterations, qp_solves, mu, delta, merit0, model_impr, np.nan, v0, vmax0, sol.solve_time, "converged"))
                    converged_mu = True
                    break
                traj_new = traj.copy()
                traj_new[1:-1] = x_new.reshape(N1 - 2, n)
                f1 = quad_cost(x_new)
                v1, vmax1 = evaluate(traj_new)
                true_impr = merit0 - (f1 + mu * v1)
                ratio = true_impr / model_impr
                iterations += 1
                accepted = ratio > options.accept_ratio
                record(_row(iterations, qp_solves, mu, delta, merit0, model_impr, true_impr,
                                v1 if accepted else v0, vmax1 if accepted else vmax0, sol.solve_time,
                                "accept" if accepted else "reject"))
                if accepted:
                    traj, x, f0, v0, vmax0 = traj_new, x_new, f1, v1, vmax1
                    delta = min(delta * options.trust_expand, options.trust_region_max)
                    break
                delta *= options.trust_shrink
                if delta < options.trust_region_min:
                    converged_mu = True
                    break
        if status is not None:
            break
        if vmax0 <= options.constraint_tolerance:
            if rho > options.qp_regularization_final:
                # Proximal continuation: the proximal term damps the flat, low-frequency modes
                # of the smoothness cost; weaken it and converge again for the true optimum.
                rho = max(options.qp_regularization_final, rho * 0.01)
                H_prox = (H + rho * sp.identity(nx, format="csc")).tocsc()
                delta = max(delta, options.trust_region_initial * 0.5)
                continue
            status, message = "converged", "converged with every constraint satisfied"
            break
        if vmax0 > options.stuck_violation:
            status, message = "infeasible", (f"stuck in a local minimum: constraints violated by {vmax0 * 1000:.1f} mm "
                                             f"after convergence at penalty {mu:g}")
            break
        if mu * options.penalty_scale > options.penalty_max:
            status, message = "infeasible", f"constraints still violated by {vmax0 * 1000:.2f} mm at the largest penalty"
            break
        mu *= options.penalty_scale
        delta = max(delta, options.trust_region_initial * 0.5)

    if last_qp is not None:
        kkt = _stationarity(H, g, x, last_qp, nx, lb_lim, ub_lim)
    timings["total_s"] = time.perf_counter() - t_start
    return SQPOutcome(traj, status, message, iterations, qp_solves, mu, f0, v0, vmax0, kkt, log, timings)


def _stationarity(H, g, x, last_qp, nx, lb_lim, ub_lim) -> float:
    """||H x + g + G_x^T z + z_box(limits)||_inf from the last QP's multipliers.

    The trust-region bounds are left out: at a converged point they are inactive, and the
    residual measures how far the end point is from a KKT point of the penalized problem.
    """
    qp, sol = last_qp
    r = H @ x + g
    if qp.G is not None and sol.dual_ineq is not None:
        r = r + (qp.G[:, :nx].T @ sol.dual_ineq)
    if sol.dual_box is not None:
        zb = sol.dual_box[:nx]
        at_limit = (np.abs(x - lb_lim) < 1e-7) | (np.abs(x - ub_lim) < 1e-7)
        r = r + np.where(at_limit, zb, 0.0)
    return float(np.max(np.abs(r))) if len(r) else 0.0


def _row(it, qps, mu, delta, merit, model_impr, true_impr, viol, vmax, qp_time, note):
    return {"iteration": it, "qp": qps, "penalty": mu, "trust_region": delta, "merit": merit,
            "model_improvement": model_impr, "true_improvement": true_impr, "violation": viol,
            "max_violation": vmax, "qp_time_s": qp_time, "step": note}


def _print_row(row, header=False):
    if header:
        print(f"{'it':>4} {'qp':>4} {'merit':>11} {'model impr':>11} {'true impr':>11} {'trust':>8} "
              f"{'penalty':>8} {'viol(mm)':>9} {'qp ms':>7}  step")
    print(f"{row['iteration']:>4} {row['qp']:>4} {row['merit']:>11.5g} {row['model_improvement']:>11.4g} "
          f"{row['true_improvement']:>11.4g} {row['trust_region']:>8.3g} {row['penalty']:>8.3g} "
          f"{row['max_violation'] * 1000:>9.3f} {row['qp_time_s'] * 1000:>7.2f}  {row['step']}")
