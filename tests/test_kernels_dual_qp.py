"""The dual active-set QP kernel against closed forms, the KKT conditions and PIQP and DAQP.

:func:`vgt.kernels.dual_qp.solve_qp` on random strictly convex QPs with
equalities and inequalities (the KKT conditions, which certify the unique
optimum of a strictly convex QP, checked here with numpy; the solution and
multipliers compared with DAQP's and PIQP's), on equality-only QPs (the
closed form: one linear KKT system), on bound-only QPs with a diagonal
Hessian (the closed form: the clipped unconstrained minimum), on degenerate
ones (repeated and dependent rows) and infeasible ones (the status, and
PIQP's own infeasibility verdict), and on the QPs a short-chain plan solves.
"""

from __future__ import annotations

import daqp
import numpy as np
import piqp
import pytest

import vgt
from vgt.kernels import dual_qp, sqp_terms

from benchmarks.bench_physical_speed import mixed_cases


def _random_qp(rng, n: int, m_eq: int, m_in: int, feasible: bool = False):
    """``(G, a, ct, b)``: ``G`` positive definite, ``m_eq`` equality rows, then ``m_in``.

    ``feasible``: the rows hold at a random point (the inequalities with some slack).
    """
    a_mat = rng.normal(size=(n, n))
    G = a_mat @ a_mat.T + rng.uniform(1e-3, 1.0) * np.eye(n)
    a = rng.normal(scale=rng.choice([0.1, 1.0, 100.0]), size=n)
    ct = rng.normal(size=(m_eq + m_in, n))
    b = rng.normal(size=m_eq + m_in)
    if feasible:
        b = ct @ rng.normal(size=n)
        b[m_eq:] -= rng.exponential(size=m_in) * (rng.uniform(size=m_in) < 0.5)
    return G, a, ct, b


def _kkt(G, a, ct, b, meq, x, lagr):
    """The largest KKT residual of ``x``, ``lagr``, relative to the data's scale."""
    slack = ct @ x - b
    scale = 1.0 + np.abs(a).max() + np.abs(G @ x).max()
    stat = np.abs(G @ x - a - ct.T @ lagr).max() / scale
    row_scale = 1.0 + np.abs(b) + np.abs(ct) @ np.abs(x)
    rel = slack / row_scale
    eq = np.abs(rel[:meq]).max(initial=0.0)
    ineq = max(0.0, -rel[meq:].min(initial=0.0))
    dual = max(0.0, -lagr[meq:].min(initial=0.0)) / scale
    comp = np.abs(lagr[meq:] * rel[meq:]).max(initial=0.0) / scale
    return max(stat, eq, ineq, dual, comp)


def _daqp(G, a, ct, b, meq):
    """DAQP's ``(x, lagrangian)`` in this module's sign convention, or None if not solved."""
    m = len(b)
    sense = np.zeros(m, dtype=np.int32)
    sense[:meq] = 5  # DAQP's equality flag
    x, _, flag, info = daqp.solve(G, -a, np.ascontiguousarray(ct), np.where(
        np.arange(m) < meq, b, 1e30), b, sense)  # fmt: skip
    if flag != 1:
        return None
    return np.asarray(x), -np.asarray(info["lam"])


def _piqp(G, a, ct, b, meq):
    """PIQP's (dense) ``(status, x, lagrangian)`` in this module's sign convention."""
    s = piqp.DenseSolver()
    s.settings.verbose = False
    s.settings.eps_abs = 1e-10
    s.settings.eps_rel = 1e-12
    s.setup(G, -a, ct[:meq], b[:meq], -ct[meq:], None, -b[meq:], None, None)
    status = s.solve()
    lagr = np.concatenate([-np.asarray(s.result.y), np.asarray(s.result.z_u)])
    return status, np.asarray(s.result.x), lagr


@pytest.mark.parametrize(
    "n, m_eq, m_in", [(1, 0, 1), (3, 1, 4), (8, 0, 20), (12, 3, 30), (25, 3, 60), (40, 10, 80)]
)
def test_random_qps_meet_the_kkt_conditions_and_match_daqp_and_piqp(n, m_eq, m_in):
    rng = np.random.default_rng([n, m_eq, m_in])
    solved = 0
    for k in range(30):
        G, a, ct, b = _random_qp(rng, n, m_eq, m_in, feasible=k % 2 == 0)
        status, x, lagr = dual_qp.solve_qp(G, a, ct, b, m_eq)
        ref = _daqp(G, a, ct, b, m_eq)
        p_status, px, _ = _piqp(G, a, ct, b, m_eq)
        if ref is None:  # random rows: some QPs are infeasible
            assert k % 2 == 1
            assert status == dual_qp.INFEASIBLE
            assert p_status == piqp.PIQP_PRIMAL_INFEASIBLE
            continue
        solved += 1
        assert status == dual_qp.SOLVED
        assert _kkt(G, a, ct, b, m_eq, x, lagr) < 1e-10
        scale = 1.0 + np.abs(ref[0]).max()
        np.testing.assert_allclose(x, ref[0], rtol=0, atol=1e-8 * scale)
        active = np.abs(ct @ x - b) <= 1e-9 * (1.0 + np.abs(b))
        if np.linalg.matrix_rank(ct[active]) == active.sum():  # unique multipliers
            tol = 1e-7 * (1 + np.abs(ref[1]).max())
            np.testing.assert_allclose(lagr, ref[1], rtol=0, atol=tol)
        assert p_status == piqp.PIQP_SOLVED
        np.testing.assert_allclose(x, px, rtol=0, atol=1e-6 * scale)
    assert solved >= 15


def test_equality_only_qp_is_the_kkt_systems_solution():
    rng = np.random.default_rng(3)
    for n, m in [(1, 0), (1, 1), (6, 2), (20, 7), (30, 30)]:
        G, a, ct, b = _random_qp(rng, n, m, 0)
        status, x, lagr = dual_qp.solve_qp(G, a, ct, b, m)
        kkt = np.block([[G, -ct.T], [ct, np.zeros((m, m))]])
        want = np.linalg.solve(kkt, np.concatenate([a, b]))
        assert status == dual_qp.SOLVED
        np.testing.assert_allclose(x, want[:n], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(lagr, want[n:], rtol=1e-8, atol=1e-8)


def test_bounds_with_a_diagonal_hessian_clip_the_unconstrained_minimum():
    rng = np.random.default_rng(4)
    for n in (1, 5, 30):
        diag = rng.uniform(0.1, 10.0, n)
        a = rng.normal(scale=5.0, size=n)
        lo, hi = -rng.uniform(0, 1, n), rng.uniform(0, 1, n)
        ct = np.vstack([np.eye(n), -np.eye(n)])
        b = np.concatenate([lo, -hi])
        status, x, lagr = dual_qp.solve_qp(np.diag(diag), a, ct, b, 0)
        assert status == dual_qp.SOLVED
        np.testing.assert_allclose(x, np.clip(a / diag, lo, hi), rtol=1e-13, atol=1e-15)
        grad = diag * x - a  # = lagr_lo - lagr_hi: the bound a coordinate sits on
        np.testing.assert_allclose(lagr[:n] - lagr[n:], grad, atol=1e-12 * (1 + np.abs(a).max()))


def test_repeated_and_dependent_rows():
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = int(rng.integers(3, 15))
        G, a, ct, b = _random_qp(rng, n, 2, 8)
        # a third equality the sum of the first two (consistent), an inequality repeated
        ct = np.vstack([ct[:2], ct[0] + ct[1], ct[2:], ct[2]])
        b = np.concatenate([b[:2], [b[0] + b[1]], b[2:], [b[2]]])
        status, x, lagr = dual_qp.solve_qp(G, a, ct, b, 3)
        ref = _daqp(G, a, np.delete(ct, [2, len(b) - 1], axis=0), np.delete(b, [2, len(b) - 1]), 2)
        if ref is None:
            assert status == dual_qp.INFEASIBLE
            continue
        assert status == dual_qp.SOLVED
        assert _kkt(G, a, ct, b, 3, x, lagr) < 1e-10
        np.testing.assert_allclose(x, ref[0], atol=1e-8 * (1 + np.abs(ref[0]).max()))
        # the inconsistent variant of the dependent equality
        b_bad = b.copy()
        b_bad[2] += 1.0
        assert dual_qp.solve_qp(G, a, ct, b_bad, 3)[0] == dual_qp.INFEASIBLE


def test_infeasible_and_not_convex():
    G = np.eye(2)
    ct = np.array([[1.0, 0.0], [-1.0, 0.0]])
    # x0 >= 1 and x0 <= 0
    assert dual_qp.solve_qp(G, np.zeros(2), ct, np.array([1.0, 0.0]), 0)[0] == dual_qp.INFEASIBLE
    assert _piqp(G, np.zeros(2), ct, np.array([1.0, 0.0]), 0)[0] == piqp.PIQP_PRIMAL_INFEASIBLE
    # x0 = 1 and x0 = 2
    assert dual_qp.solve_qp(G, np.zeros(2), ct, np.array([1.0, -2.0]), 2)[0] == dual_qp.INFEASIBLE
    for bad in (-np.eye(2), np.diag([1.0, 0.0]), np.array([[1.0, 2.0], [2.0, 1.0]])):
        assert dual_qp.solve_qp(bad, np.ones(2), ct, np.zeros(2), 0)[0] == dual_qp.NOT_CONVEX


def test_mismatched_shapes_raise_naming_the_argument():
    G, a, ct, b = np.eye(3), np.ones(3), np.ones((2, 3)), np.zeros(2)
    for args, name in (
        ((np.ones((3, 2)), a, ct, b, 0), "G"),
        ((G, np.ones(2), ct, b, 0), "a"),
        ((G, a, np.ones((2, 4)), b, 0), "ct"),
        ((G, a, ct, np.zeros(3), 0), "b"),
        ((G, a, ct, b, 3), "meq"),
        ((G, a, ct, b, -1), "meq"),
    ):
        with pytest.raises(ValueError, match=f"^{name}: "):
            dual_qp.solve_qp(*args)


def test_inputs_are_not_changed():
    rng = np.random.default_rng(6)
    args = _random_qp(rng, 10, 2, 15)
    copies = [v.copy() for v in args]
    dual_qp.solve_qp(*args, 2)
    for v, c in zip(args, copies, strict=True):
        np.testing.assert_array_equal(v, c)


def test_the_qps_of_short_chain_plans(monkeypatch):
    """Every QP of three mixed-scene plans: KKT met, DAQP's solution (the SQP's own form)."""
    seen = []
    step = sqp_terms.dense_step

    def recording(*args):
        seen.append(tuple(np.array(v, copy=True) if isinstance(v, np.ndarray) else v for v in args))
        return step(*args)

    monkeypatch.setattr(sqp_terms, "dense_step", recording)
    for scene, target, _ in mixed_cases(3):
        vgt.plan(scene, target)
    assert len(seen) >= 10
    for h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, _ in seen:
        c_qp = sqp_terms.qp_row_values(j_in, c_in)
        G, a, ct, b = sqp_terms.dense_qp(h, g, j_eq, c_eq, j_in, c_qp, y, radius, penalty)
        status, x, lagr = dual_qp.solve_qp(G, a, ct, b, len(c_eq))
        assert status == dual_qp.SOLVED
        assert _kkt(G, a, ct, b, len(c_eq), x, lagr) < 1e-9
        ref = _daqp(G, a, ct, b, len(c_eq))
        assert ref is not None
        nv = len(g)  # the step; the slacks are of the penalty's size (1e6)
        eig = np.linalg.eigvalsh(G)
        if eig[0] >= 1e-4 * eig[-1]:  # well conditioned: one clear minimiser
            np.testing.assert_allclose(x[:nv], ref[0][:nv], rtol=0, atol=1e-6)
        else:  # a nearly flat direction (seen: eigenvalue 1.6e-7, steps 3e-3 apart, objectives
            # 1e-12 apart, DAQP's point 2e-9 infeasible): ours at least as good as DAQP's
            ours, theirs = (0.5 * z @ G @ z - a @ z for z in (x, ref[0]))
            assert ours <= theirs + 1e-9 * (1.0 + abs(theirs))
