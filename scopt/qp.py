"""QP assembly and the solver call through qpsolvers, with per-solver tolerances.

A QP here is  min 1/2 z^T P z + q^T z  s.t.  G z <= h,  lb <= z <= ub  (sparse CSC).
"""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass, field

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

#: an inexact exit (iteration limit) is used when its primal residual is below this, m or rad
INEXACT_PRIMAL_TOLERANCE = 1e-5

#: Tolerances per backend. The SQP needs steps that satisfy the linearized constraints to
#: about 1e-6 m: a loose first-order solver gives slightly infeasible steps, which the merit
#: function then rejects. OSQP gets 1e-6 tolerances, polishing (an active-set refinement
#: that makes its answer exact when it succeeds) and an iteration cap of 4000 (past that
#: it crawls; an inexact answer still goes to the ratio test); the interior-point solvers
#: (clarabel, piqp) are accurate by default; proxqp stops on scaled residuals, so it gets
#: 1e-9 and a duality-gap check to land within ~1e-5 of the optimum; scs gets 1e-7.
#: Clarabel runs without iterative refinement of its KKT solves: its 1e-8 termination
#: tolerances still decide when it stops (the same interior-point iterations on a plan's QPs),
#: and refinement (up to 10 steps per solve towards 1e-13) was 40 % of its time on the Panda's
#: QPs; steps moved by at most 3e-5 rad (`benchmarks/compare.py`: 70/70, QPs 899 -> 882, CPU 1.05x).
#: OSQP's rho adapts every 50 iterations, as OSQP 1.x does by default, set here so that no
#: version adapts by the clock (OSQP 0.6's default, 0, timed its setup: plans varied with load).
SOLVER_SETTINGS = {
    "osqp": dict(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000, polishing=True, verbose=False,
                 adaptive_rho_interval=50),
    "clarabel": dict(verbose=False, iterative_refinement_enable=False),
    "proxqp": dict(eps_abs=1e-9, eps_rel=0.0, check_duality_gap=True, verbose=False),
    "piqp": dict(verbose=False),
    "highs": dict(output_flag=False),  # no banner on stdout
    "scs": dict(eps_abs=1e-7, eps_rel=1e-7, verbose=False),
}


#: What a solver gets on a QP that a solve has already failed on (`solve_qp(careful=True)`):
#: Clarabel its iterative refinement back. Without it, it lost scenes/planar2r_links.yaml as
#: OSQP's fallback (28 fallback solves on QPs OSQP could not solve), with it the scene plans.
CAREFUL_SETTINGS = {"clarabel": dict(iterative_refinement_enable=True)}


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
    #: scratch shared by the QPs of one convexification (they differ only in lb, ub)
    shared: dict = field(default_factory=dict, repr=False, compare=False)


@dataclass
class QPSolution:
    """Primal z, inequality duals (for G), box duals, success flag and times (s)."""

    z: np.ndarray | None
    dual_ineq: np.ndarray | None
    dual_box: np.ndarray | None
    success: bool
    solve_time: float
    message: str = ""


_HIGHS_QUIET = False


@contextlib.contextmanager
def _quiet_stdout(active: bool):
    """Send what C code prints on stdout to /dev/null (OSQP prints polishing notes even when quiet)."""
    if not active:
        yield
        return
    import os
    import sys

    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (e.g. captured): nothing to guard
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _silence_highs_banner() -> None:
    """HiGHS prints a copyright banner on stdout the first time a solver is made: swallow it."""
    global _HIGHS_QUIET
    if _HIGHS_QUIET:
        return
    import os
    import sys

    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _HIGHS_QUIET = True


def solve_qp(qp: QP, solver: str = "osqp", initvals: np.ndarray | None = None, careful: bool = False) -> QPSolution:
    """Solve `qp` with `solver` via qpsolvers; failures come back as success=False, not raised.

    careful: with the solver's `CAREFUL_SETTINGS` on top (for a QP another solve has failed on)."""
    import qpsolvers

    if solver == "highs":
        _silence_highs_banner()

    folded = solver in _BOX_AS_ROWS
    if folded:
        G, h, lower, upper = _box_as_rows(qp)
        problem = qpsolvers.Problem(qp.P, qp.q, G, h)
    else:
        problem = qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, None, None, qp.lb, qp.ub)
    settings = {**SOLVER_SETTINGS.get(solver, {}), **(CAREFUL_SETTINGS.get(solver, {}) if careful else {})}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(), _quiet_stdout(solver == "osqp"):
            # the outcome is reported in QPSolution, not as warnings (nor as OSQP's polishing notes)
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=solver, initvals=initvals, **settings)
    except Exception as exc:  # a backend's own exception: report as a failed solve
        return QPSolution(None, None, None, False, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")
    elapsed = time.perf_counter() - t0
    finite = sol.x is not None and np.all(np.isfinite(sol.x))
    ok = bool(sol.found and finite)
    message = ""
    if finite and not sol.found:
        # An iteration limit or "inaccurate" exit with a nearly feasible point is still a
        # usable step: the SQP's ratio test judges it on the true merit.
        try:
            residual = sol.primal_residual()
        except Exception:  # noqa: BLE001 - some backends leave fields the residual needs
            residual = np.inf
        ok = bool(residual <= INEXACT_PRIMAL_TOLERANCE)
        message = f"inexact solution (primal residual {residual:.1e})"
    if not ok:
        message = message or "solver found no solution"
    z, z_box = sol.z, sol.z_box
    if folded and z is not None:  # back to qpsolvers' convention: z for G, z_box = z_upper - z_lower
        m = 0 if qp.h is None else len(qp.h)
        k = int(lower.sum())
        z_box = np.zeros(len(qp.q))
        z_box[upper] += z[m + k:]
        z_box[lower] -= z[m:m + k]
        z = z[:m] if m else None
    return QPSolution(sol.x if ok else None, z, z_box, ok, elapsed, message)


#: Solvers that qpsolvers hands box bounds as inequality rows, infinite ones included
#: (Clarabel then presolves them away): for them the finite bounds go in as rows built once
#: per convexification. Same problem, same solution; about a quarter less time in qpsolvers
#: and Clarabel's setup on the Panda's QPs.
_BOX_AS_ROWS = frozenset({"clarabel"})


def _box_as_rows(qp: QP) -> tuple:
    """(G', h', finite lower, finite upper): G' = [G; -I_l; I_u] over the finite bounds, built
    once per finiteness pattern and kept in `qp.shared` for the next trust region."""
    lower, upper = np.isfinite(qp.lb), np.isfinite(qp.ub)
    key = ("box_rows", lower.tobytes(), upper.tobytes())
    G = qp.shared.get(key)
    if G is None:
        G = qp.shared[key] = stack_box_rows(qp.G, len(qp.q), lower, upper)
    h = np.concatenate(([] if qp.h is None else [qp.h]) + [-qp.lb[lower], qp.ub[upper]])
    return G, h, lower, upper


def stack_box_rows(G: sp.csc_matrix | None, n: int, lower: np.ndarray, upper: np.ndarray) -> sp.csc_matrix:
    """[G; -I_l; I_u] (CSC) for the variables with a finite lower / upper bound (masks (n,)).

    Written column by column into CSC arrays: each column keeps G's entries, then its -1 (if
    bounded below), then its +1 (if above), so the row indices stay sorted (canonical CSC, as
    scipy's own construction gives, without its triplet sort)."""
    G = sp.csc_matrix((0, n)) if G is None else sp.csc_matrix(G)
    if not G.has_sorted_indices:
        G = G.sorted_indices()
    m = G.shape[0]
    lower, upper = np.asarray(lower, bool), np.asarray(upper, bool)
    n_low = int(lower.sum())
    counts_g = np.diff(G.indptr)
    counts = counts_g + lower + upper
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(G.indptr.dtype)
    nnz = int(indptr[-1])
    indices = np.empty(nnz, dtype=G.indices.dtype)
    data = np.empty(nnz)
    dest = np.arange(G.nnz) + np.repeat(indptr[:-1] - G.indptr[:-1], counts_g)
    indices[dest], data[dest] = G.indices, G.data
    cols = np.nonzero(lower)[0]
    at = indptr[cols] + counts_g[cols]
    indices[at], data[at] = m + np.arange(n_low), -1.0
    cols = np.nonzero(upper)[0]
    at = indptr[cols] + counts_g[cols] + lower[cols]
    indices[at], data[at] = m + n_low + np.arange(len(cols)), 1.0
    return sp.csc_matrix((data, indices, indptr), shape=(m + n_low + len(cols), n))
