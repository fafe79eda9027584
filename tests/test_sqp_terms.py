"""The compiled SQP terms (vgt.kernels.sqp_terms) against a numpy oracle.

Each kernel is compared on random, seeded configurations of random scenes
(motion and rod objectives, no normal, a soft and a hard normal goal, both
phases, with and without Hessian, on and off the actuator bounds) with the
numpy oracle of tests/support/structured_oracle.py (the convexification with
``structured_sqp._reference_convexify``, the planner's own path above
``COMPILED_CONVEXIFY`` variables).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from vgt.kernels import sqp_terms
from vgt.planning.physical.structured_sqp import StructuredProblem, _reference_convexify

from tests.support import structured_oracle as oracle
from tests.support.chain_model_oracle import ChainModel
from tests.support.physical_oracle import random_case
from tests.support.stepwise_sqp import StepwiseProblem, no_second

VALUE = 1e-12  # relative tolerance of values
DERIV = 1e-9  # relative tolerance of derivatives

NORMALS = {
    "none": {},
    "soft": {"normal": np.array([0.3, 0.2, 0.93]), "normal_weight": 0.7},
    "hard": {"normal": np.array([0.0, 0.1, 0.995]), "normal_tolerance_deg": 20.0},
}


def _problem(seed: int, objective: str, normal: str):
    """A random scene's problem with the given objective and normal goal, and an rng."""
    rng = np.random.default_rng(seed)
    case = random_case(rng, n_modules=int(rng.integers(3, 8)))
    opts = dataclasses.replace(case.scene.planner, objective=objective, **NORMALS[normal])
    scene = dataclasses.replace(case.scene, planner=opts)
    g = scene.module
    start = rng.uniform(g.actuator_min, g.actuator_max, 3 * scene.n_modules)
    margin = float(rng.choice([0.0, 1e-3]))
    prob = StepwiseProblem(scene, case.target, start, margin, 0.5 * g.batten)
    return prob, rng


def _point(prob: StructuredProblem, rng):
    """A random in-stroke configuration (some actuators on or near a bound), evaluated."""
    y = rng.uniform(0.02, 0.98, 3 * prob.n)
    y[rng.uniform(size=y.size) < 0.2] = rng.choice([0.0, 1.0, 1e-12, 1.0 - 1e-12])
    return prob.evaluate(prob.to_x(y))


def _close(got, want, rtol):
    if want is None:
        assert got is None
        return
    want = np.asarray(want, dtype=float)
    got = np.asarray(got, dtype=float)
    assert got.shape == want.shape
    scale = max(1.0, float(np.abs(want).max(initial=0.0)))
    np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * scale)


CASES = [(s, o, nrm) for s in range(4) for o in ("motion", "paper") for nrm in NORMALS]


@pytest.mark.parametrize("seed, objective, normal", CASES)
def test_linearisation_and_merit_are_the_numpy_ones(seed, objective, normal):
    prob, rng = _problem(seed, objective, normal)
    for _ in range(4):
        pt = _point(prob, rng)
        goal = prob.target + rng.normal(scale=rng.choice([1.0, 300.0]), size=3)
        for phase in ("exact", "reach"):
            second = prob.model.local_second(pt) if phase == "exact" else no_second(pt, prob.n)
            for sec in (second, None):
                got = prob.linearise(pt, phase, goal, sec)
                want = oracle.linearise(prob, pt, phase, goal, sec)
                _close(got.f, want.f, VALUE)
                for name in ("c_eq", "c_in", "y", "violation"):
                    _close(getattr(got, name), getattr(want, name), VALUE)
                for name in ("g", "j_eq", "j_in", "h", "mu_t", "mu_n"):
                    _close(getattr(got, name), getattr(want, name), DERIV)
            nu = float(rng.uniform(0.0, 1e3))
            got_m = prob.merit(pt, phase, goal, nu)
            want_m = oracle.merit(prob, pt, phase, goal, nu)
            for a, b in zip(got_m, want_m, strict=True):
                _close(a, b, VALUE)


@pytest.mark.parametrize("seed", [11, 12])
def test_linearisation_of_the_numpy_models_points(seed):
    """The numpy chain model's arrays (some of them strided views) give the same terms."""
    prob, rng = _problem(seed, "paper", "hard")
    prob.model = ChainModel(prob.scene)
    for _ in range(3):
        pt = _point(prob, rng)
        second = prob.model.local_second(pt)
        got = prob.linearise(pt, "exact", prob.target, second)
        want = oracle.linearise(prob, pt, "exact", prob.target, second)
        for name in ("f", "c_in", "y", "g", "j_eq", "j_in", "h"):
            _close(getattr(got, name), getattr(want, name), DERIV)


@pytest.mark.parametrize("seed, normal", [(s, nrm) for s in range(4) for nrm in ("none", "hard")])
def test_kkt_residual_is_the_numpy_one(seed, normal):
    prob, rng = _problem(seed, "motion", normal)
    seen_bounds = 0
    for _ in range(6):
        pt = _point(prob, rng)
        for phase in ("exact", "reach"):
            lin = prob.linearise(pt, phase, prob.target)
            m_eq, m_in = len(lin.c_eq), len(lin.c_in)
            for scale in (0.0, 1e-3, 1.0, 1e6):
                lam_eq = rng.normal(scale=scale, size=m_eq)
                lam_in = rng.normal(scale=scale, size=m_in)  # some negative: a dual residual
                got = lin.kkt(lam_eq, lam_in)
                want = oracle.kkt(lin, lam_eq, lam_in)
                for name in ("stationarity", "primal", "dual", "complementarity"):
                    _close(getattr(got, name), getattr(want, name), VALUE)
                _close(got.bound_multipliers, want.bound_multipliers, VALUE)
                seen_bounds += bool(np.any(want.bound_multipliers))
    assert seen_bounds > 10  # the bound branches were taken


@pytest.mark.parametrize("nv", [3, 12, 30, 60])
def test_convexify_is_the_numpy_one(nv):
    rng = np.random.default_rng(nv)
    for _ in range(30):
        rows = rng.normal(size=(int(rng.integers(0, 5)), nv)) * 10.0 ** rng.uniform(-3.0, 0.0)
        a = rng.normal(size=(nv, nv))
        h = 0.5 * (a + a.T) * rng.choice([1e-3, 1.0, 1e3]) + rng.choice([-3.0, 0.0, 0.5]) * np.eye(
            nv
        )
        if len(rows) and rng.uniform() < 0.5:  # positive definite off the rows' span only
            h = a @ a.T / nv + 0.1 * np.eye(nv) - 10.0 ** rng.uniform(-1.0, 2.0) * (rows.T @ rows)
        got = sqp_terms.convexify(h, np.ascontiguousarray(rows))
        want = _reference_convexify(h, rows)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())


@pytest.mark.parametrize("nv", [12, 30, 60])
def test_convexify_with_bounds_is_the_numpy_one(nv):
    """The kernel's bound candidates (``at_bound``) against the numpy reference's."""
    rng = np.random.default_rng(nv + 1)
    seen = 0
    for _ in range(30):
        rows = rng.normal(size=(int(rng.integers(0, 5)), nv))
        y = rng.uniform(0.0, 1.0, size=nv)
        on = rng.choice(nv, size=int(rng.integers(0, nv // 2)), replace=False)
        y[on] = rng.choice([0.0, 1.0], size=len(on))
        mask = sqp_terms.at_bound(y)
        np.testing.assert_array_equal(mask, np.isin(np.arange(nv), on).astype(float))
        a = rng.normal(size=(nv, nv))
        h = a @ a.T / nv + 0.1 * np.eye(nv) - 10.0 ** rng.uniform(-1.0, 2.0) * np.diag(mask)
        got = sqp_terms.convexify(h, np.ascontiguousarray(rows), mask)
        want = _reference_convexify(h, rows, y)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
        seen += bool(len(on)) and not np.allclose(np.diag(want - h), np.diag(want - h)[0])
    assert seen > 5  # the bound candidates were taken


def test_pair_weights_are_the_numpy_ones():
    prob, rng = _problem(7, "motion", "none")
    pts = [_point(prob, rng) for _ in range(12)]
    assert sum(len(p.pairs) for p in pts) > 20
    for prev, now in itertools.pairwise(pts):
        for lam in (np.zeros(len(prev.pairs)), rng.normal(size=len(prev.pairs) + 1)):
            got = sqp_terms.pair_weights(prev.pairs, lam, now.pairs)
            want = oracle.pair_weights(prob, now, oracle.pair_keys(prob, prev), lam)
            np.testing.assert_array_equal(got, want)
    # a pair seen before keeps its multiplier whatever the order of the rows
    rev = pts[3].pairs[::-1].copy()
    lam = rng.normal(size=len(rev))
    got = sqp_terms.pair_weights(rev, lam, pts[3].pairs)
    np.testing.assert_array_equal(got, -lam[::-1])


@pytest.mark.parametrize("shape", [(18, 3), (3, 18), (60, 3), (3, 3)])
def test_min_norm_lstsq_is_numpys(shape):
    rng = np.random.default_rng(shape)
    for k in range(20):
        a = rng.normal(size=shape)
        if k % 4 == 0:  # rank deficient: the minimum-norm solution
            a[:, -1] = a[:, 0]
        b = rng.normal(size=shape[0])
        want = np.linalg.lstsq(a, b, rcond=None)[0]
        for arg in (a, np.asfortranarray(a)):
            np.testing.assert_allclose(
                sqp_terms.min_norm_lstsq(arg, b), want, rtol=1e-10, atol=1e-12
            )


@pytest.mark.parametrize("m_eq, m_in", [(0, 0), (3, 0), (0, 7), (3, 12)])
def test_step_bookkeeping_is_the_numpy_formulas(m_eq, m_in):
    rng = np.random.default_rng([m_eq, m_in])
    nv = 15
    for _ in range(20):
        y = rng.uniform(-0.1, 1.1, nv)
        radius = float(rng.choice([1e-6, 0.05, 0.6]))
        lo, hi = sqp_terms.trust_box(y, radius)
        np.testing.assert_array_equal(lo, np.maximum(-y, -radius))
        np.testing.assert_array_equal(hi, np.minimum(1.0 - y, radius))
        g, d = rng.normal(size=nv), rng.normal(scale=0.1, size=nv)
        lam_eq, lam_in = rng.normal(size=m_eq), rng.normal(size=m_in)
        j_eq, j_in = rng.normal(size=(m_eq, nv)), rng.normal(size=(m_in, nv))
        size, lam, gd = sqp_terms.step_summary(g, d, lam_eq, lam_in)
        assert size == np.abs(d).max()
        assert lam == np.abs(np.concatenate([lam_eq, lam_in, [0.0]])).max()
        _close(gd, g @ d, VALUE)
        weights = rng.normal(size=max(0, m_in - 1))
        with_normal = bool(m_in and rng.uniform() < 0.5)
        rows = sqp_terms.active_rows(j_eq, j_in, weights, with_normal)
        want_rows = [j_eq, j_in[: len(weights)][weights < 0]]
        if with_normal:
            want_rows.append(j_in[-1:])
        np.testing.assert_array_equal(rows, np.vstack(want_rows))
    nan_first, nan_last = np.array([np.nan, 1.0]), np.array([2.0, np.nan])
    for a, b in ((nan_first, np.ones(1)), (np.ones(1), nan_last)):  # a NaN wins, as in numpy
        assert np.isnan(sqp_terms.step_summary(g, d, a, b)[1])
