"""The Cython chain kernels against the numba ones they replace, on real planning inputs.

Temporary, until numba goes (the lead deletes it with ``vgt.compiled``): the
points and polishes of plans of random scenes (3-40 modules, spheres, capsules
and boxes; :mod:`tests.support.chain_capture`) are passed to both versions of
each kernel, which must agree to the bit (same loops, same order of
operations, the same BLAS calls for the small matrix products). The one
exception is the forward kinematics inside ``point_values``: the Cython cores
of ``vgt.kernels.kinematics`` it chains agree with numba's copies to a few
units in the last place (the same Newton verdicts and angles, frames and
joints within 1e-14 of the chain's length), and so the tip polish, whose
evaluations are ``point_values``: on the same inputs it takes the same steps
and lands within 1e-12 of the stroke of numba's.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.compiled import chain_point as numba_point
from vgt.compiled import chain_terms as numba_terms
from vgt.compiled import clearance as numba_clearance
from vgt.compiled import polish as numba_polish
from vgt.kernels import chain_point, chain_terms, clearance, polish

from tests.support.chain_capture import capture, point_inputs

LENGTHS = (3, 6, 20, 40)


@pytest.fixture(scope="module", params=LENGTHS)
def captured(request):
    n = request.param
    cap = capture(n, range(2 if n < 40 else 1), per_plan=4)
    assert cap.points
    return cap


def _same(got, want, name):
    if isinstance(want, tuple):
        assert isinstance(got, tuple) and len(got) == len(want), name
        for g, w in zip(got, want, strict=True):
            _same(g, w, name)
        return
    got, want = np.asarray(got), np.asarray(want)
    assert got.dtype == want.dtype and got.shape == want.shape, name
    assert np.array_equal(got, want, equal_nan=True), name


PLAIN = {
    "frame_rates": chain_terms,
    "tip_normal_jacobians": chain_terms,
    "pair_rows": chain_terms,
    "point_jacobians": chain_terms,
    "term_sums": chain_terms,
    "weighted_hessian": chain_terms,
    "screen_pairs": clearance,
    "clearance_world": clearance,
}
NUMBA = {chain_terms: numba_terms, clearance: numba_clearance}


def test_chain_terms_and_clearance_match_numba_bitwise(captured):
    rng = np.random.default_rng(captured.n)
    seen_pairs = 0
    for model, values in captured.points:
        inp = point_inputs(model, values, rng)
        seen_pairs += len(inp["pair_hessian"])
        for name, mod in PLAIN.items():
            _same(getattr(mod, name)(*inp[name]), getattr(NUMBA[mod], name)(*inp[name]), name)
        got = chain_terms.tip_normal_terms(*inp["tip_normal_terms"])
        want = numba_terms.tip_normal_terms(*inp["tip_normal_terms"])
        t = want[-1]
        assert got[-1] == t
        # rows from t on are left uninitialised by both
        _same(tuple(a[:t] for a in got[:5]), tuple(a[:t] for a in want[:5]), "tip_normal_terms")
        _same(got[2], want[2], "tip_normal_terms is_dir")
        _same(got[3], want[3], "tip_normal_terms levels")
        for args in inp["pair_hessian"]:
            _same(clearance.pair_hessian(*args), numba_clearance.pair_hessian(*args), "pair")
        for args in inp["own_block"]:
            b1, b2 = np.full((3, 3), 7.0), np.full((3, 3), 7.0)
            assert clearance.own_block(*args, b1) == numba_clearance.own_block(*args, b2)
            _same(b1, b2, "own_block")
        _, m_d2, q, mm = numba_terms.term_sums(*inp["term_sums"])
        for j in range(captured.n):
            b1, b2 = np.empty((3, 3)), np.empty((3, 3))
            chain_terms.diagonal_block(j, *inp["diagonal_block"], m_d2, q, mm, b1)
            numba_terms.diagonal_block(j, *inp["diagonal_block"], m_d2, q, mm, b2)
            _same(b1, b2, "diagonal_block")
    assert seen_pairs > 0  # the clearance curvature was exercised


def _near(got: tuple, want: tuple, length: float) -> None:
    """Values tuples equal up to the kinematics' last bits (module docstring)."""
    _same(tuple(got[:2]), tuple(want[:2]), "x, theta")  # the same Newton iterates
    _same(got[8], want[8], "pairs")
    for i, (g, w) in enumerate(zip(got, want, strict=True)):
        assert g.shape == w.shape and g.dtype == w.dtype, i
        scale = 1.0 if i in (3, 7, 10, 11) else length  # unit vectors and gradients, or lengths
        assert np.abs(g - w).max(initial=0.0) <= 1e-14 * scale, i


def test_chain_point_matches_numba(captured):
    n, previous = captured.n, None
    for model, values in captured.points:
        x, theta, nodes, parent, points = values[:5]
        length = float(np.abs(points).max())
        start = theta if previous is None else previous  # the previous point's angles
        previous = theta
        for symmetric in (False, True):
            got = chain_point.point_values(x, start, symmetric, model, 50.0, 3.0)
            want = numba_point.point_values(x, start, symmetric, model, 50.0, 3.0)
            assert got[0] == want[0]
            if want[0]:
                assert abs(got[1] - want[1]) <= 1e-14
                _near(got[2], want[2], length)
        rots = np.concatenate((parent[1:], np.zeros((1, 3, 3))))
        rots[-1, :, 0] = values[7]  # the last rotation's first column is the normal
        args = (x, theta, nodes, rots, parent, points, model, 50.0, 3.0)
        _same(chain_point.pose_values(*args), numba_point.pose_values(*args), "pose_values")
        for name in ("point_rates", "tip_jacobian"):
            got = getattr(chain_point, name)(values, model)
            _same(got, getattr(numba_point, name)(values, model), name)
        for name in ("packed_second", "point_second"):
            got = getattr(chain_point, name)(model[0], x, theta)
            _same(got, getattr(numba_point, name)(model[0], x, theta), name)
        cache = numba_point.packed_second(model[0], x, theta)
        views = chain_point.second_views(cache, n)
        _same(views, numba_point.second_views(cache, n), "second_views")
        assert all(np.shares_memory(v, cache) for v in views)


def test_polish_matches_numba(captured):
    assert captured.polishes
    for values, model, target, bounds, tol, iters, theta0, symmetric, rho in captured.polishes:
        got = polish.polish_tip(values, model, target, bounds, tol, iters, theta0, symmetric, rho)
        want = numba_polish.polish_tip(
            values, model, target, bounds, tol, iters, theta0, symmetric, rho
        )
        assert got[0] == want[0] and got[2:4] == want[2:4]  # outcome, steps, evaluations
        width = bounds[2]
        assert np.abs(got[1] - want[1]).max() <= 1e-12 * width
        assert np.abs(got[4] - want[4]).max() <= 1e-12
        # one step from the first point: no evaluation between, so to the bit
        lower, upper, _, length = bounds
        args = (values, model, target, lower, upper, width, length)
        _same(polish.tip_step(*args), numba_polish.tip_step(*args), "tip_step")
