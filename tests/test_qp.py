"""QP backends through qpsolvers: every installed sparse solver solves the same small QP."""

import numpy as np
import pytest
import scipy.sparse as sp

import scopt.qp as qpmod
from scopt.errors import SolverNotFound
from scopt.qp import QP, SOLVER_PACKAGES, available_solvers, check_solver, solve_qp


def small_qp() -> QP:
    """min 1/2 |z|^2 - [1, 2, 3]^T z  s.t.  z0 + z1 + z2 <= 3,  0 <= z <= 1.5 (solution 0.5, 1, 1.5)."""
    P = sp.identity(3, format="csc")
    q = -np.array([1.0, 2.0, 3.0])
    G = sp.csc_matrix(np.ones((1, 3)))
    return QP(P, q, G, np.array([3.0]), np.zeros(3), np.full(3, 1.5))


@pytest.mark.parametrize("solver", list(SOLVER_PACKAGES))
def test_each_installed_solver_solves_the_small_qp(solver):
    if solver not in available_solvers():
        pytest.skip(f"{solver} is not installed (pip install {SOLVER_PACKAGES[solver]})")
    sol = solve_qp(small_qp(), solver)
    assert sol.success
    # KKT: z = (0.25, 1.25, 1.5), multiplier 0.75 on the sum row, the bound on z2 active.
    assert np.allclose(sol.z, [0.25, 1.25, 1.5], atol=1e-4)


def test_missing_solver_names_the_pip_package(monkeypatch):
    monkeypatch.setattr(qpmod, "available_solvers", lambda: ["osqp"])
    with pytest.raises(SolverNotFound, match="pip install highspy"):
        check_solver("highs")
    with pytest.raises(SolverNotFound, match="choose one of"):
        check_solver("cplex")


def test_solver_failure_is_reported_not_raised():
    bad = small_qp()
    bad.lb = np.full(3, 2.0)  # lb > ub: infeasible
    sol = solve_qp(bad, "osqp")
    assert not sol.success and sol.z is None and sol.message


@pytest.mark.parametrize("rows", [0, 5])
def test_stack_box_rows_is_g_over_the_bounded_identity_rows(rows):
    from scopt.qp import stack_box_rows

    rng = np.random.default_rng(rows)
    n = 9
    G = sp.random(rows, n, density=0.4, random_state=rows, format="csc") if rows else None
    lower, upper = rng.uniform(size=n) < 0.6, rng.uniform(size=n) < 0.5
    stacked = stack_box_rows(G, n, lower, upper)
    eye = np.eye(n)
    expected = np.vstack([np.zeros((0, n)) if G is None else G.toarray(), -eye[lower], eye[upper]])
    np.testing.assert_array_equal(stacked.toarray(), expected)
    assert stacked.has_sorted_indices and stacked.nnz == (0 if G is None else G.nnz) + lower.sum() + upper.sum()
