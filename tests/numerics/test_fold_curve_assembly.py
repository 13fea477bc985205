"""The CSR assembly of the fold-of-cycles matrices against dense arithmetic."""

import numpy as np
import scipy.sparse as sps

from shimmylab.numerics.periodic.fold_curve import (
    _append_column,
    _append_row,
    _replace_last_column,
)


def test_columns_and_rows_of_csr_arrays() -> None:
    rng = np.random.default_rng(0)
    dense = rng.normal(size=(7, 9)) * (rng.random((7, 9)) < 0.4)
    dense[3] = 0.0  # an empty row
    dense[:, -1] = 0.0
    dense[[1, 5], -1] = [2.0, -3.0]  # the last column in some rows only
    a = sps.csr_matrix(dense)
    col = rng.normal(size=7)
    data, idx, ptr = _append_column(a, col)
    np.testing.assert_array_equal(sps.csr_matrix((data, idx, ptr), shape=(7, 10)).toarray(),
                                  np.hstack([dense, col[:, None]]))
    data, idx, ptr = _replace_last_column(a, col)
    replaced = dense.copy()
    replaced[:, -1] = col
    np.testing.assert_array_equal(sps.csr_matrix((data, idx, ptr), shape=(7, 9)).toarray(),
                                  replaced)
    row = rng.normal(size=9)
    data, idx, ptr = _append_row(data, idx, ptr, row)
    full = sps.csr_matrix((data, idx, ptr), shape=(8, 9))
    assert full.has_sorted_indices
    np.testing.assert_array_equal(full.toarray(), np.vstack([replaced, row]))
