"""The signed transport LP's equality rows (:func:`transport_constraints`).

Built from index arrays instead of scipy's ``kron``/``hstack``/``vstack``: the same
nonzero entries in sorted CSR order, and the same HiGHS solutions bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from polarinterp.backend_kinds.lp import LPProblem, signed_transport_lp, transport_constraints


def _kron_rows(m: int, n: int) -> sp.csr_matrix:  # the earlier construction, verbatim
    rows = sp.kron(sp.identity(m), np.ones((1, n)))  # (m, mn): sum over j
    cols = sp.kron(np.ones((1, m)), sp.identity(n))  # (n, mn): sum over i
    return sp.vstack([sp.hstack([rows, -rows]), sp.hstack([cols, -cols])]).tocsr()


@pytest.mark.parametrize("m", [1, 2, 3, 7])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_same_entries_as_the_kron_construction(m: int, n: int) -> None:
    A = transport_constraints(m, n)
    R = _kron_rows(m, n)
    R.eliminate_zeros()  # n = 2: scipy's kron kept explicit zeros
    assert A.shape == R.shape == (m + n, 2 * m * n)
    assert A.has_sorted_indices and A.nnz == 4 * m * n
    np.testing.assert_array_equal(A.indptr, R.indptr)
    np.testing.assert_array_equal(A.indices, R.indices)
    np.testing.assert_array_equal(A.data, R.data)
    assert A.indices.dtype == R.indices.dtype and A.data.dtype == np.float64


def test_rows_sum_the_plan() -> None:
    rng = np.random.default_rng(1)
    m, n = 4, 3
    R, S = rng.random((m, n)), rng.random((m, n))
    x = np.concatenate([R.ravel(), S.ravel()])
    got = transport_constraints(m, n) @ x
    np.testing.assert_allclose(got[:m], (R - S).sum(axis=1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(got[m:], (R - S).sum(axis=0), rtol=0, atol=1e-15)


def test_highs_solutions_same_bits_as_with_the_kron_rows() -> None:
    pytest.importorskip("highspy")
    from polarinterp.registry import get_plugin_manager

    lp = get_plugin_manager().create_backend("lp", "highs-lp")
    rng = np.random.default_rng(0)
    for it in range(60):
        m = int(rng.integers(1, 7))
        n = 2 if it % 2 == 0 else int(rng.integers(1, 7))
        D = rng.random((m, n)) ** 2 * 10
        if it % 3 == 0:
            D = np.round(D, 1)  # ties between plans
        q0 = rng.integers(-2, 3, m).astype(float)
        q1 = rng.integers(-2, 3, n).astype(float)
        q1[-1] += q0.sum() - q1.sum()
        new, _, _ = signed_transport_lp(D, q0, q1)
        old = LPProblem.build(
            np.concatenate([D.ravel(), D.ravel()]), A_eq=_kron_rows(m, n),
            b_eq=np.concatenate([q0, q1]), lb=0.0, ub=np.inf,
        )  # fmt: skip
        r_new, r_old = lp.solve_problem(new), lp.solve_problem(old)
        assert r_new.status == r_old.status
        assert r_new.x is not None and r_old.x is not None
        np.testing.assert_array_equal(r_new.x.view(np.uint64), r_old.x.view(np.uint64))
        assert r_new.objective == r_old.objective
