"""Sparse matrices of the QP rows, built from their arrays directly.

scipy's constructors from (row, column, value) triplets, its row indexing, stacking and
row sums cost 60-115 us each on a convexification's few hundred rows (their per-call
checks and conversions, not the arithmetic); the SQP makes several per QP solve. The rows
here come in a known order with sorted, distinct columns, so each matrix is made from its
(data, indices, indptr) arrays in one step: the same matrix, entry for entry, as scipy's
canonical form of the same triplets.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def csr_from_blocks(values: np.ndarray, columns: np.ndarray, kept: np.ndarray, num_columns: int) -> sp.csr_matrix:
    """CSR matrix (P, num_columns) whose row i holds values[i, k] at columns[i, k] for the
    k with kept[i, k] (all (P, W)); each row's kept columns must be increasing and distinct."""
    counts = kept.sum(axis=1)
    indptr = np.zeros(len(values) + 1, dtype=np.int32)
    np.cumsum(counts, out=indptr[1:])
    return sp.csr_matrix((values[kept], columns[kept].astype(np.int32), indptr), shape=(len(values), num_columns))


def select_rows(A: sp.csr_matrix, rows: np.ndarray) -> sp.csr_matrix:
    """Rows `rows` (increasing or not, indices) of CSR matrix A, as `A[rows]`."""
    rows = np.asarray(rows, dtype=np.int64)
    start, stop = A.indptr[rows], A.indptr[rows + 1]
    counts = stop - start
    indptr = np.zeros(len(rows) + 1, dtype=A.indptr.dtype)
    np.cumsum(counts, out=indptr[1:])
    take = np.repeat(start - indptr[:-1], counts) + np.arange(int(indptr[-1]))
    return sp.csr_matrix((A.data[take], A.indices[take], indptr), shape=(len(rows), A.shape[1]))


def stack_rows(blocks: list, num_columns: int) -> sp.csr_matrix:
    """CSR matrices (each (m_i, num_columns)) one under the other, as `scipy.sparse.vstack`."""
    blocks = [B if B.format == "csr" else sp.csr_matrix(B) for B in blocks]
    if len(blocks) == 1:
        return blocks[0]
    if not blocks:
        return sp.csr_matrix((0, num_columns))
    offsets = np.cumsum([0] + [B.nnz for B in blocks[:-1]])
    indptr = np.concatenate([[0]] + [B.indptr[1:] + off for B, off in zip(blocks, offsets)])
    return sp.csr_matrix((np.concatenate([B.data for B in blocks]), np.concatenate([B.indices for B in blocks]),
                          indptr), shape=(sum(B.shape[0] for B in blocks), num_columns))


def row_abs_sums(A: sp.csr_matrix) -> np.ndarray:
    """sum_j |A_ij| for every row i of CSR matrix A, (m,)."""
    out = np.zeros(A.shape[0])
    nonempty = np.diff(A.indptr) > 0
    if A.nnz:
        out[nonempty] = np.add.reduceat(np.abs(A.data), A.indptr[:-1][nonempty])
    return out


def with_slack_columns(A: sp.csr_matrix, slacks: list, num_columns: int, sign: float = 1.0) -> sp.csr_matrix:
    """CSR matrix [sign * A, sum_k value_k I at columns col0_k...] (m, num_columns): row i of
    A followed, for each (col0, value) of `slacks` (increasing col0 >= A's columns), by value at
    column col0 + i."""
    m = A.shape[0]
    counts_a = np.diff(A.indptr)
    k = len(slacks)
    indptr = np.zeros(m + 1, dtype=np.int32)
    np.cumsum(counts_a + k, out=indptr[1:])
    nnz = int(indptr[-1])
    data, indices = np.empty(nnz), np.empty(nnz, dtype=np.int32)
    dest = np.arange(A.nnz) + np.repeat(np.arange(m) * k, counts_a)
    data[dest], indices[dest] = sign * A.data, A.indices
    for j, (col0, value) in enumerate(slacks):
        at = indptr[1:] - k + j
        data[at], indices[at] = value, col0 + np.arange(m)
    return sp.csr_matrix((data, indices, indptr), shape=(m, num_columns))
