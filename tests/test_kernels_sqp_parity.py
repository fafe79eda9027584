"""Until numba goes: the Cython SQP kernels against the numba ones they replace, on real plans.

Temporary (the lead deletes it with ``vgt.compiled``). The arguments are
captured from the planner's own calls while it plans seeded random scenes
(``tests.support.physical_oracle.random_case``) of 3, 6 and 20 modules with
spheres, capsules and boxes; each Cython kernel (``vgt.kernels.dual_qp``,
...) is then called on them beside its numba twin (``vgt.compiled.*``), and
the results must agree bit for bit (the port keeps the order of the
floating-point operations).
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.compiled import dual_qp as nb_dual_qp
from vgt.compiled import sqp_terms as nb_sqp_terms
from vgt.kernels import dual_qp, sqp_terms
from vgt.planning.physical import structured_sqp

from tests.support.physical_oracle import random_case

SIZES = (3, 6, 20)
KINDS = ("sphere", "capsule", "box")


def _copy(v):
    return np.array(v, copy=True) if isinstance(v, np.ndarray) else v


@pytest.fixture(scope="module")
def captured():
    """``{kernel name: [argument tuples]}`` of the planner's calls on the random scenes."""
    names = ("dense_step", "iteration_terms")
    # the module the planner calls each from: the Cython one, else the numba one not yet ported
    modules = (structured_sqp.sqp_terms, getattr(structured_sqp, "fused_terms", None))
    owner = {name: next(m for m in modules if hasattr(m, name)) for name in names}
    seen: dict[str, list] = {name: [] for name in names}
    originals = {name: getattr(owner[name], name) for name in names}

    def recorder(name):
        def record(*args):
            seen[name].append(tuple(_copy(v) for v in args))
            return originals[name](*args)

        return record

    try:
        for name in names:
            setattr(owner[name], name, recorder(name))
        for n in SIZES:
            for i, kind in enumerate(KINDS):
                case = random_case(np.random.default_rng([n, i, 11]), n, kinds=(kind,))
                vgt.plan(case.scene, case.target)
    finally:
        for name, fn in originals.items():
            setattr(owner[name], name, fn)
    return seen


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


def _point_terms(args):
    """The numba iteration's own pieces at captured ``iteration_terms`` arguments.

    Returns the arguments of ``linearisation`` (without its three flags), of
    ``hessian_weights`` and of ``qp_hessian``, as ``iteration_terms`` passes them.
    """
    values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs, lam_in = args[:9]
    first, exact, hard = args[9:]
    lin, lam_eq, cache, _, point = nb_sqp_terms.iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    x, _, nodes, parent, points, chords, tip, normal, pairs, clearance, ga, gb = values
    dtop, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, clear_jac = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model
    lower, start, scales, k, opts, ng, width_sq, _ = problem
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    lin_args = (x, lower, start, scales, chords, dtop, d2top, k, opts, tip, tip_jac, normal,
                normal_jac, ng, goal, clearance, clear_jac)  # fmt: skip
    weight_args = (g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, scales[1], hard,
                   ng)  # fmt: skip
    hess_args = (h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[1], width_sq,
                 hard, ng, 0, pairs, members, points, ga, gb, kinds, params, fd_step, tip,
                 tip_jac, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g,
                 d2h, level, local, d2top, domega)  # fmt: skip
    return lin_args, weight_args, hess_args, (exact, hard)


def test_linearisation_and_weights_match_numba_on_the_points_of_plans(captured):
    calls = captured["iteration_terms"]
    assert len(calls) >= 30
    seen_pairs = 0
    for k, args in enumerate(calls):
        lin_args, weight_args, hess_args, (exact, hard) = _point_terms(args)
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
