import numpy as np
import pytest
import scipy.sparse as sp

from scopt.csr import csr_from_blocks, row_abs_sums, select_rows, stack_rows, with_slack_columns


def _random_csr(rng, m, n, density=0.3):
    A = sp.random(m, n, density=density, random_state=np.random.RandomState(rng.integers(1 << 31)), format="csr")
    A.data[::7] = 0.0  # explicit zeros stay entries, as in scipy's own constructions
    return A


def _same(A, B):
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    assert A.shape == B.shape
    np.testing.assert_array_equal(A.indptr, B.indptr)
    np.testing.assert_array_equal(A.indices, B.indices)
    np.testing.assert_array_equal(A.data, B.data)


def test_rows_from_blocks_are_scipys_matrix_of_the_same_triplets():
    rng = np.random.default_rng(0)
    P, W, ncols = 40, 6, 30
    columns = np.sort(rng.choice(ncols, size=(P, W)), axis=1)
    columns = np.where(np.diff(columns, axis=1, prepend=-1) > 0, columns, -1)  # distinct per row
    kept = (columns >= 0) & (rng.uniform(size=(P, W)) < 0.7)
    kept[3] = False  # an empty row
    values = rng.normal(size=(P, W))
    r, k = np.nonzero(kept)
    want = sp.csr_matrix((values[kept], (r, columns[kept])), shape=(P, ncols))
    _same(csr_from_blocks(values, columns, kept, ncols), want)


@pytest.mark.parametrize("rows", [[4, 0, 9, 9, 2], [], list(range(12))])
def test_selected_stacked_and_summed_rows_match_scipy(rows):
    rng = np.random.default_rng(1)
    A, B = _random_csr(rng, 12, 9), _random_csr(rng, 5, 9)
    _same(select_rows(A, np.array(rows, dtype=int)), A[np.array(rows, dtype=int)])
    _same(stack_rows([A, B, A], 9), sp.vstack([A, B, A], format="csr"))
    np.testing.assert_allclose(row_abs_sums(A), abs(A).sum(axis=1).A1, rtol=1e-15)


def test_slack_columns_append_signed_identities():
    rng = np.random.default_rng(2)
    A = _random_csr(rng, 6, 4)
    got = with_slack_columns(A, [(4, -1.0), (10, 0.5)], 16, sign=-1.0)
    dense = np.zeros((6, 16))
    dense[:, :4], dense[:, 4:10], dense[:, 10:16] = -A.toarray(), -np.eye(6), 0.5 * np.eye(6)
    np.testing.assert_array_equal(got.toarray(), dense)
    for i in range(6):  # each row's columns increasing: canonical CSR
        assert np.all(np.diff(got.indices[got.indptr[i]:got.indptr[i + 1]]) > 0)
