"""Until numba goes: the Cython SQP kernels against the numba ones they replace, on real plans.

Temporary (the lead deletes it with ``vgt.compiled``). The arguments are
captured from the planner's own calls while it plans seeded random scenes
of 3, 6 and 20 modules with spheres, capsules and boxes
(``tests.support.sqp_capture``); each Cython kernel (``vgt.kernels.dual_qp``,
...) is then called on them beside its numba twin (``vgt.compiled.*``), and
the results must agree bit for bit (the port keeps the order of the
floating-point operations).
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.compiled import dual_qp as nb_dual_qp
from vgt.compiled import sqp_terms as nb_sqp_terms
from vgt.kernels import dual_qp, sqp_terms

from tests.support.sqp_capture import capture, point_arguments

SIZES = (3, 6, 20)


@pytest.fixture(scope="module")
def captured():
    """``{kernel name: [argument tuples]}`` of the planner's calls on the random scenes."""
    return {name: [args for _, args in calls] for name, calls in capture(SIZES).items()}


def _same(a, b, where: str) -> None:
    """``a`` and ``b`` equal to the bit (NaN where NaN), tuples item by item."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (u, v) in enumerate(zip(a, b, strict=True)):
            _same(u, v, f"{where}[{k}]")
        return
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)


def test_dual_qp_matches_numba_on_the_qps_of_plans(captured):
    calls = captured["dense_step"]
    assert len(calls) >= 30
    for k, (h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, _) in enumerate(calls):
        c_qp = nb_sqp_terms.qp_row_values(j_in, c_in)
        qp = nb_sqp_terms.dense_qp(h, g, j_eq, c_eq, j_in, c_qp, y, radius, penalty)
        want = nb_dual_qp.solve_qp(*qp, len(c_eq))
        got = dual_qp.solve_qp(*qp, len(c_eq))
        _same(got, want, f"solve_qp, call {k}")


def test_dense_step_terms_match_numba_on_the_qps_of_plans(captured):
    for k, args in enumerate(captured["dense_step"]):
        h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, tol = args
        want = nb_sqp_terms.dense_step(*args)
        _same(sqp_terms.dense_step(*args), want, f"dense_step, call {k}")
        c_qp = nb_sqp_terms.qp_row_values(j_in, c_in)
        _same(sqp_terms.qp_row_values(j_in, c_in), c_qp, f"qp_row_values, call {k}")
        qp_args = (h, g, j_eq, c_eq, j_in, c_qp, y, radius, penalty)
        _same(sqp_terms.dense_qp(*qp_args), nb_sqp_terms.dense_qp(*qp_args), f"dense_qp {k}")
        lo, hi = nb_sqp_terms.trust_box(y, radius)
        _same(sqp_terms.trust_box(y, radius), (lo, hi), f"trust_box, call {k}")
        for rows in (False, True):
            e_args = (h, g, j_eq, c_eq, j_in, c_in, lo, hi, penalty, rows)
            _same(sqp_terms.elastic_qp(*e_args), nb_sqp_terms.elastic_qp(*e_args), f"elastic {k}")
        if want[0]:
            _, d, lam_eq, lam_in = want[:4]
            s_args = (g, d, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol)
            _same(sqp_terms.step_terms(*s_args), nb_sqp_terms.step_terms(*s_args), f"step {k}")
            k_args = (g, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol)
            _same(sqp_terms.kkt_residual(*k_args), nb_sqp_terms.kkt_residual(*k_args), f"kkt {k}")


def test_linearisation_and_weights_match_numba_on_the_points_of_plans(captured):
    calls = captured["iteration_terms"]
    assert len(calls) >= 30
    seen_pairs = 0
    for k, args in enumerate(calls):
        lin_args, weight_args, hess_args, (exact, hard) = point_arguments(args)
        for hessian in (True, False):
            for ex in {exact, False}:
                a = (*lin_args, hessian, ex, hard)
                _same(sqp_terms.linearisation(*a), nb_sqp_terms.linearisation(*a), f"lin {k}")
        x, _, start, scales, chords, _, _, kk, opts, tip, _, normal, _, ng, goal, clear, _ = (
            lin_args
        )
        m_args = (x, start, scales, chords, kk, opts, tip, normal, ng, goal, clear, exact, hard)
        _same(sqp_terms.merit_terms(*m_args), nb_sqp_terms.merit_terms(*m_args), f"merit {k}")
        want = nb_sqp_terms.hessian_weights(*weight_args)
        _same(sqp_terms.hessian_weights(*weight_args), want, f"hessian_weights, call {k}")
        g, j_eq, j_in, _, _, _, prev_pairs, lam_in, pairs = weight_args[:9]
        p_args = (prev_pairs, lam_in, pairs)
        _same(sqp_terms.pair_weights(*p_args), nb_sqp_terms.pair_weights(*p_args), f"pairs {k}")
        assert sqp_terms.elastic_active(lam_in) == nb_sqp_terms.elastic_active(lam_in)
        seen_pairs += len(pairs)
        if len(j_eq):
            want_ls = nb_sqp_terms.min_norm_lstsq(j_eq.T, g)
            _same(sqp_terms.min_norm_lstsq(j_eq.T, g), want_ls, f"min_norm_lstsq, call {k}")
        hess, rows, _ = nb_sqp_terms.qp_hessian(*hess_args)
        with_normal = bool(hard and len(lam_in) and lam_in[-1] > 0.0)
        a_args = (j_eq, j_in, want[2], with_normal)
        _same(sqp_terms.active_rows(*a_args), nb_sqp_terms.active_rows(*a_args), f"rows {k}")
        _same(sqp_terms.convexify(hess, rows), nb_sqp_terms.convexify(hess, rows), f"conv {k}")
    assert seen_pairs > 0


def test_iteration_terms_match_numba_on_the_points_of_plans(captured):
    for k, args in enumerate(captured["iteration_terms"]):
        _same(sqp_terms.iteration_terms(*args), nb_sqp_terms.iteration_terms(*args), f"it {k}")
        point_args = args[:7] + args[9:]
        got = sqp_terms.iteration_point(*point_args)
        _same(got, nb_sqp_terms.iteration_point(*point_args), f"iteration_point {k}")
        _, _, hess_args, _ = point_arguments(args)
        want = nb_sqp_terms.qp_hessian(*hess_args)
        _same(sqp_terms.qp_hessian(*hess_args), want, f"qp_hessian, call {k}")
        weights = nb_sqp_terms.hessian_weights(*point_arguments(args)[1])
        curv_args = (*weights, *hess_args[14:])
        want_c = nb_sqp_terms.lagrangian_curvature(*curv_args)
        _same(sqp_terms.lagrangian_curvature(*curv_args), want_c, f"curvature, call {k}")


def _close(a, b, where: str, rtol: float, worst: list) -> None:
    """:func:`_same` within ``rtol`` of each array's (or scalar's) largest magnitude (at least 1).

    Integers and booleans must be equal; ``worst[0]`` keeps the largest relative difference.
    """
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (u, v) in enumerate(zip(a, b, strict=True)):
            _close(u, v, f"{where}[{k}]", rtol, worst)
        return
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind in "biu":
        np.testing.assert_array_equal(a, b, err_msg=where)
        return
    assert a.shape == b.shape, where
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=where)
    scale = max(1.0, float(np.nanmax(np.abs(b), initial=0.0)))
    diff = float(np.nanmax(np.abs(a - b), initial=0.0)) / scale
    worst[0] = max(worst[0], diff)
    assert diff <= rtol, (where, diff)


def test_line_search_matches_numba_on_the_steps_of_plans(captured):
    """The same outcomes and trial counts; values within 1e-10 (not bitwise: below).

    The trials' forward kinematics is ``vgt.kernels.chain_point``'s Newton,
    within about 1e-14 of numba's (its own parity test), so the points differ
    by that much (and the merit ``f + nu violation``, with ``nu`` up to 1e6,
    by up to 4e-12 of its size); the merit of a point and the second-order
    correction at a point are this module's arithmetic and equal numba's to
    the bit.
    """
    calls = captured["line_search"]
    assert len(calls) >= 30
    outcomes = set()
    worst = [0.0]
    for k, args in enumerate(calls):
        want = nb_sqp_terms.line_search(*args)
        got = sqp_terms.line_search(*args)
        _close(got, want, f"line_search, call {k}", 1e-10, worst)
        outcomes.add(want[0])
        y, d, _, bounds, theta0, symmetric, model, within, rho, merit = args
        t_args = (y, d, 1.0, np.zeros(0), bounds, theta0, symmetric, model, within, rho, merit)
        trial = sqp_terms.trial_point(*t_args)
        _close(trial, nb_sqp_terms.trial_point(*t_args), f"trial_point, call {k}", 1e-10, worst)
        if trial[0]:  # its merit, on its own values
            _same(trial[3:], nb_sqp_terms._values_merit(trial[2], merit), f"merit of trial {k}")
        values = want[3]
        c_args = (values, model, merit[5], bounds[2], merit[1][1])
        _same(sqp_terms.tip_correction(*c_args), nb_sqp_terms.tip_correction(*c_args), f"soc {k}")
    assert nb_sqp_terms.SEARCH_ACCEPTED in outcomes
    print(f"line search vs numba: largest relative difference {worst[0]:.1e}")
