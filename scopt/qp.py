"""QP assembly and the solver call through qpsolvers, with per-solver tolerances.

A QP here is  min 1/2 z^T P z + q^T z  s.t.  G z <= h,  lb <= z <= ub  (sparse CSC).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .errors import SolverNotFound

#: pip package that provides each qpsolvers backend
SOLVER_PACKAGES = {
    "osqp": "osqp",
    "clarabel": "clarabel",
    "proxqp": "proxsuite",
    "piqp": "piqp",
    "highs": "highspy",
    "scs": "scs",
}

#: Tolerances per backend. The SQP needs steps that satisfy the linearized constraints to
#: about 1e-6 m: a loose first-order solver gives slightly infeasible steps, which the merit
#: function then rejects. OSQP gets tight tolerances and polishing (an exact active-set
#: refinement); the interior-point solvers (clarabel, piqp) are accurate by default;
#: proxqp and scs get 1e-7 / 1e-6 absolute tolerances.
SOLVER_SETTINGS = {
    "osqp": dict(eps_abs=1e-7, eps_rel=1e-7, max_iter=40000, polishing=True, verbose=False),
    "clarabel": dict(verbose=False),
    "proxqp": dict(eps_abs=1e-7, eps_rel=0.0, verbose=False),
    "piqp": dict(verbose=False),
    "highs": dict(),
    "scs": dict(eps_abs=1e-7, eps_rel=1e-7, verbose=False),
}


def available_solvers() -> list:
    """Sparse QP solvers that qpsolvers finds installed here."""
    import qpsolvers

    return [s for s in SOLVER_PACKAGES if s in qpsolvers.sparse_solvers]


def check_solver(name: str) -> None:
    """Raise SolverNotFound naming the pip package when `name` is not usable."""
    if name not in SOLVER_PACKAGES:
        raise SolverNotFound(f"unknown QP solver {name!r}; choose one of {', '.join(SOLVER_PACKAGES)}")
    if name not in available_solvers():
        raise SolverNotFound(
            f"QP solver {name!r} is not installed: pip install {SOLVER_PACKAGES[name]} "
            f"(or pip install 'scopt[solvers]' for all of them)"
        )


@dataclass
class QP:
    """One QP instance (kept so it can be inspected, saved or benchmarked apart from the solve)."""

    P: sp.csc_matrix
    q: np.ndarray
    G: sp.csc_matrix | None
    h: np.ndarray | None
    lb: np.ndarray
    ub: np.ndarray


@dataclass
class QPSolution:
    """Primal z, inequality duals (for G), box duals, success flag and times (s)."""

    z: np.ndarray | None
    dual_ineq: np.ndarray | None
    dual_box: np.ndarray | None
    success: bool
    solve_time: float
    message: str = ""


def solve_qp(qp: QP, solver: str = "osqp", initvals: np.ndarray | None = None) -> QPSolution:
    """Solve `qp` with `solver` via qpsolvers; failures come back as success=False, not raised."""
    import qpsolvers

    problem = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, None, None, qp.lb, qp.ub)
    settings = SOLVER_SETTINGS.get(solver, {})
    t0 = time.perf_counter()
    try:
        sol = qpsolvers.solve_problem(problem, solver=solver, initvals=initvals, **settings)
    except Exception as exc:  # a backend's own exception: report as a failed solve
        return QPSolution(None, None, None, False, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")
    elapsed = time.perf_counter() - t0
    ok = sol.found and sol.x is not None and np.all(np.isfinite(sol.x))
    return QPSolution(sol.x if ok else None, sol.z, sol.z_box, bool(ok), elapsed, "" if ok else "solver found no solution")
