"""The Cython lifted QP terms (vgt.kernels.lifted) against the numba ones, until numba goes.

On the iterations of real plans of 40 and 80 modules (random scenes with
spheres, capsules and boxes: ``benchmarks.bench_lifted_terms.capture``):
``lifted_iteration_terms``, and at the point numba's ``iteration_point``
completes ``lifted_qp_terms`` and ``banded_matrix``, give the same arrays, bit
for bit. Delete with ``vgt.compiled``.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.compiled import lifted as nb
from vgt.compiled import sqp_terms as nb_sqp
from vgt.kernels import lifted as cy

from benchmarks.bench_lifted_terms import _flat, capture, qp_arguments


@pytest.fixture(scope="module")
def raw():
    return capture()


@pytest.fixture(scope="module")
def calls(raw):
    got = [qp_arguments(a, nb_sqp.iteration_point) for a in raw]
    assert {q[27].shape[0] for q in got} == {40, 80}  # nodes (n, 3)
    return got


def _arrays(value):
    if isinstance(value, tuple):
        return [a for v in value for a in _arrays(v)]
    return [np.asarray(value)]


def test_lifted_iteration_terms_match_numba_bit_for_bit(raw):
    for args in raw[::4]:
        got, want = (
            _arrays(cy.lifted_iteration_terms(*args)),
            _arrays(nb.lifted_iteration_terms(*args)),
        )
        assert len(got) == len(want)
        for x, y in zip(got, want, strict=True):
            assert x.shape == y.shape and np.array_equal(x, y)


def test_lifted_qp_terms_match_numba_bit_for_bit(calls):
    pairs = 0
    for q in calls:
        got, want = cy.lifted_qp_terms(*q), nb.lifted_qp_terms(*q)
        for x, y in zip(_flat(got), _flat(want), strict=True):
            assert x.dtype == y.dtype or (x.dtype.kind == y.dtype.kind == "i")
            assert np.array_equal(x, y)
        pairs += len(q[17])
    assert pairs > 0  # some iterations measured member x obstacle pairs


def test_banded_matrix_matches_numba_bit_for_bit(calls):
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    for q in calls[::3]:
        coo, _, (eq, _, convex) = nb.lifted_qp_terms(*q)
        nz = 9 * q[27].shape[0]
        for args in ((coo, convex, 0.0, 0.0, eq, 0, 0.0), (none, convex, 1.0, 0.0, eq, 0, 0.0),
                     (coo, convex, 2.5, 1e-3, eq, 6 * nz // 9, 7.0)):  # fmt: skip
            assert np.array_equal(cy.banded_matrix(nz, *args), nb.banded_matrix(nz, *args))
    assert np.array_equal(cy.reduce_index(5), nb.reduce_index(5))
