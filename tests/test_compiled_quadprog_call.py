"""quadprog's routine called from a kernel is quadprog's ``solve_qp``, to the last bit.

:func:`vgt.compiled.quadprog_call.solve_qp` against ``quadprog.solve_qp``
on random seeded QPs (equality rows, inconsistent rows, a G that is not
positive definite), and :func:`vgt.compiled.sqp_terms.quadprog_step`
against the step-by-step route it replaces (``quadprog_qp``, quadprog's
Python call, ``step_terms``) on random elastic QPs of the structured SQP.
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog

from vgt.compiled import quadprog_call, sqp_terms
from vgt.planning.physical.problem import BOUND_ACTIVE_TOL
from vgt.planning.physical.structured_sqp import ELASTIC_PENALTY

pytestmark = pytest.mark.skipif(
    not quadprog_call.AVAILABLE, reason="quadprog release without the verified qpgen2_"
)

_MESSAGES = {1: "constraints are inconsistent", 2: "not positive definite"}


def _reference(G, a, ct, b, meq):
    """``(status, x, lagrangian)`` of ``quadprog.solve_qp`` (status from its ValueError)."""
    try:
        x, _, _, _, lagr, _ = quadprog.solve_qp(G, a, np.asfortranarray(ct.T), b, meq)
    except ValueError as err:
        return next(k for k, text in _MESSAGES.items() if text in str(err)), None, None
    return 0, x, lagr


def _random_qp(rng):
    n = int(rng.integers(1, 31))
    m = int(rng.integers(1, 71))
    meq = int(rng.integers(0, min(n, m) + 1)) if rng.uniform() < 0.6 else 0
    a_ = rng.normal(size=(n, n))
    G = a_ @ a_.T + rng.choice([1e-6, 0.1, 1.0]) * np.eye(n)
    if rng.uniform() < 0.1:  # not positive definite
        G = G - 2.0 * np.abs(np.linalg.eigvalsh(G)).max() * np.eye(n)
    ct = rng.normal(size=(m, n))
    if rng.uniform() < 0.3:  # box rows, as the SQP's trust box
        ct[: min(m, n)] = np.eye(n)[: min(m, n)]
    return G, rng.normal(size=n), ct, rng.normal(size=m), meq


def test_solve_qp_is_quadprogs():
    rng = np.random.default_rng(20261217)
    statuses = set()
    for _ in range(600):
        G, a, ct, b, meq = _random_qp(rng)
        inputs = [v.copy() for v in (G, a, ct, b)]
        status, x, lagr = quadprog_call.solve_qp(G, a, ct, b, meq)
        for before, now in zip(inputs, (G, a, ct, b), strict=True):
            np.testing.assert_array_equal(before, now)  # the inputs are not changed
        want_status, want_x, want_lagr = _reference(G, a, ct, b, meq)
        statuses.add(want_status)
        assert status == want_status
        if status == 0:
            np.testing.assert_array_equal(x, want_x)
            np.testing.assert_array_equal(lagr, want_lagr)
    assert statuses == {0, 1, 2}  # every outcome was met


def _stepwise(h, g, j_eq, c_eq, j_in, c_in, y, radius):
    """The step by ``quadprog_qp``, quadprog's Python call and ``step_terms``, or None."""
    qp = sqp_terms.quadprog_qp(h, g, j_eq, c_eq, j_in, c_in, y, radius, ELASTIC_PENALTY)
    try:
        x, _, _, _, lagr, _ = quadprog.solve_qp(*qp, len(c_eq))
    except ValueError:
        return None
    m_eq, nv = len(c_eq), len(g)
    d, lam_eq, lam_in = x[:nv], -lagr[:m_eq], lagr[m_eq : m_eq + len(c_in)]
    terms = sqp_terms.step_terms(g, d, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, BOUND_ACTIVE_TOL)
    return (d, lam_eq, lam_in, *terms)


@pytest.mark.parametrize("nv, m_eq, m_in", [(9, 3, 0), (9, 0, 1), (12, 3, 4), (18, 3, 9)])
def test_quadprog_step_is_the_stepwise_route(nv, m_eq, m_in):
    rng = np.random.default_rng([nv, m_eq, m_in])
    for k in range(40):
        a_ = rng.normal(size=(nv, nv))
        h = a_ @ a_.T + 1e-3 * np.eye(nv)
        if k == 0:
            h = -np.eye(nv)  # quadprog refuses it: not solved
        g = rng.normal(size=nv)
        j_eq, c_eq = rng.normal(size=(m_eq, nv)), rng.normal(scale=0.1, size=m_eq)
        j_in, c_in = rng.normal(size=(m_in, nv)), rng.normal(scale=0.1, size=m_in)
        y = rng.uniform(0.0, 1.0, nv)
        y[: nv // 4] = rng.choice([0.0, 1.0], nv // 4)  # actuators on their bounds
        radius = float(rng.choice([1e-4, 0.05, 0.6]))
        args = (h, g, j_eq, c_eq, j_in, c_in, y, radius)
        got = sqp_terms.quadprog_step(*args, ELASTIC_PENALTY, BOUND_ACTIVE_TOL)
        want = _stepwise(*args)
        assert got[0] == (want is not None)
        if want is None:
            continue
        for value, ref in zip(got[1:], want, strict=True):
            np.testing.assert_array_equal(value, ref)
