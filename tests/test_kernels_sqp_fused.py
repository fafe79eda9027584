"""The structured SQP's fused kernels against its step-by-step path and the numpy model.

The fused kernels are ``vgt.kernels.sqp_terms``' (``iteration_terms``,
``dense_step``, ``line_search``, ``trial_point``, ``tip_correction``).
:func:`sqp_solve` takes one kernel call per step of an iteration; the
step-by-step path (tests/support/stepwise_sqp.py's ``StepwiseProblem``: the
SQP's Python, the model's passes and the SQP term kernels called one at a
time, as on the numpy model) is their reference.
Here the two are compared whole (iterates, multipliers, messages, iteration
and evaluation counts) and kernel by kernel on random seeded points, steps
and multipliers; the whole solve is also compared with the numpy
:class:`ChainModel` (finite-difference module second derivatives, numpy
forward kinematics and distances), and the member x obstacle screen with
every pair measured by the numpy distances.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from vgt.distance import distances
from vgt.kernels.clearance import screen_pairs
from vgt.planning.physical import structured_sqp as sqp
from vgt.planning.physical.compiled_model import CompiledChainModel
from vgt.planning.physical.structured_sqp import StructuredProblem, sqp_solve

from tests.support import structured_oracle as oracle
from tests.support.physical_oracle import random_case
from tests.support.stepwise_sqp import StepwiseProblem

NORMALS = {
    "none": {},
    "soft": {"normal": np.array([0.3, 0.2, 0.93]), "normal_weight": 0.7},
    "hard": {"normal": np.array([0.0, 0.1, 0.995]), "normal_tolerance_deg": 20.0},
}


def _scene(seed: int, n: int | None = None, objective: str = "motion", normal: str = "none"):
    """A random scene (1-5 mixed obstacles) with the given objective and normal goal."""
    rng = np.random.default_rng(seed)
    case = random_case(rng, n_modules=n)
    opts = dataclasses.replace(case.scene.planner, objective=objective, **NORMALS[normal])
    return dataclasses.replace(case.scene, planner=opts), case.target, rng


def _problem(scene, target, fused: bool = True, numpy_model: bool = False):
    """The SQP's problem as ``structured.py`` poses it (start clipped into the stroke).

    Not ``fused`` or on the ``numpy_model``: the step-by-step one (``StepwiseProblem``).
    """
    g = scene.module
    start = np.clip(scene.start_actuators, g.actuator_min, g.actuator_max)
    args = (scene, target, start, 1e-6 * g.batten, 0.5 * g.batten)
    if fused and not numpy_model:
        return StructuredProblem(*args)
    return StepwiseProblem(*args, numpy_model=numpy_model)


def _runs(prob: StructuredProblem):
    """An exact solve and a reach run (stopping on the goal) from the problem's start."""
    tip_tol = 1e-3 * prob.length
    return (
        sqp_solve(prob, prob.start, "exact", max_iter=40, kkt_tol=1e-7),
        sqp_solve(prob, prob.start, "reach", max_iter=40, tip_tol=tip_tol),
    )


SOLVE_CASES = [(s, None, "motion", "none") for s in range(8)] + [
    (20, 4, "paper", "none"),
    (21, 5, "motion", "hard"),
    (22, 6, "paper", "soft"),
    (23, 12, "motion", "none"),
]


@pytest.mark.parametrize("seed, n, objective, normal", SOLVE_CASES)
def test_fused_solves_are_the_step_by_step_ones(seed, n, objective, normal):
    scene, target, _ = _scene(seed, n, objective, normal)
    fused, stepwise = _problem(scene, target), _problem(scene, target, fused=False)
    assert isinstance(fused.model, CompiledChainModel) and type(fused) is StructuredProblem
    for a, b in zip(_runs(fused), _runs(stepwise), strict=True):
        assert (a.iterations, a.message, a.converged) == (b.iterations, b.message, b.converged)
        for name in ("x", "lam_eq", "lam_in"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.kkt is None) == (b.kkt is None)
        if a.kkt is not None:
            assert a.kkt.as_dict() == b.kkt.as_dict()
        assert a.point.complete and b.point.complete
        np.testing.assert_array_equal(a.point.tip_jacobian, b.point.tip_jacobian)
    assert fused.model.n_evaluations == stepwise.model.n_evaluations


@pytest.mark.parametrize("seed", range(10, 16))
def test_fused_solves_follow_the_numpy_model(seed):
    """Same steps as on the numpy model, whose module second derivatives are differences."""
    scene, target, _ = _scene(seed)
    fast = _runs(_problem(scene, target))
    ref = _runs(_problem(scene, target, numpy_model=True))
    for a, b, tol in zip(fast, ref, (1e-5, 1e-3), strict=True):  # exact, reach (less damped)
        assert (a.message, a.converged) == (b.message, b.converged)
        assert a.lam_eq.shape == b.lam_eq.shape
        assert a.iterations == b.iterations
        assert np.abs(a.x - b.x).max() <= tol * scene.module.batten
        assert a.lam_in.shape == b.lam_in.shape


def _random_point(prob: StructuredProblem, rng):
    """A random in-stroke configuration (some actuators on a bound), evaluated with its rates."""
    y = rng.uniform(0.02, 0.98, 3 * prob.n)
    y[rng.uniform(size=y.size) < 0.15] = rng.choice([0.0, 1.0])
    return prob.evaluate(prob.to_x(y))


def _multipliers(pt, rng, m_eq: int, hard: bool):
    """Previous-QP multipliers: tip (some large), pairs (some of a previous pair set), normal."""
    lam_eq = rng.normal(scale=rng.choice([0.1, 30.0]), size=m_eq)
    pairs = pt.pairs[rng.permutation(len(pt.pairs))[: max(0, len(pt.pairs) - 1)]]
    lam_in = np.where(
        rng.uniform(size=len(pairs) + hard) < 0.5, rng.normal(size=len(pairs) + hard), 0
    )
    return lam_eq, np.ascontiguousarray(pairs), lam_in


@pytest.mark.parametrize(
    "seed, objective, normal",
    [
        (s, o, nm)
        for s in range(3)
        for o, nm in (("motion", "none"), ("paper", "hard"), ("motion", "soft"))
    ],
)
def test_iteration_terms_are_the_step_by_step_ones(seed, objective, normal):
    scene, target, rng = _scene(30 + seed, objective=objective, normal=normal)
    fused, stepwise = _problem(scene, target), _problem(scene, target, fused=False)
    for trial in range(4):
        pt = _random_point(fused, rng)
        for phase in ("exact", "reach"):
            goal = target + rng.normal(scale=50.0, size=3)
            lam_eq, pairs, lam_in = _multipliers(
                pt, rng, 3 if phase == "exact" else 0, fused.normal_hard
            )
            first = bool(trial % 2)
            cache_f = cache_s = None
            for _ in range(2):  # without, then with the cache of the second derivatives
                got = fused.iteration(pt, phase, goal, cache_f, lam_eq, (pairs, lam_in), first)
                want = stepwise.iteration(pt, phase, goal, cache_s, lam_eq, (pairs, lam_in), first)
                (lin_f, hess_f, lam_f, cache_f), (lin_s, hess_s, lam_s, cache_s) = got, want
                for name in ("f", "g", "c_eq", "j_eq", "c_in", "j_in", "y", "violation"):
                    np.testing.assert_array_equal(getattr(lin_f, name), getattr(lin_s, name), name)
                np.testing.assert_allclose(
                    hess_f, hess_s, rtol=1e-13, atol=1e-13 * np.abs(hess_s).max()
                )
                np.testing.assert_array_equal(lam_f, lam_s)
                assert (cache_f is None) == (cache_s is None)


@pytest.mark.parametrize("seed", range(4))
def test_line_search_kernel_is_the_step_by_step_one(seed):
    """Trials, second-order corrections and the accepted point (model state included)."""
    scene, target, rng = _scene(40 + seed)
    fused, stepwise = _problem(scene, target), _problem(scene, target, fused=False)
    outcomes = set()
    for _ in range(12):
        pt = _random_point(fused, rng)
        stepwise.model._angles = fused.model._angles.copy()  # the same Newton start
        counts = fused.model.n_evaluations, stepwise.model.n_evaluations
        phase = str(rng.choice(["exact", "reach"]))
        lin = stepwise.linearise(pt, phase, target)
        d = rng.normal(scale=rng.choice([1e-3, 0.02, 0.2]), size=len(lin.y))
        nu = float(rng.uniform(1.0, 1e3))
        phi0 = lin.f + nu * lin.violation
        slope = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.0, 1.0))
        args = (pt, lin.y, d, phase, target, nu, phi0, slope, lin.violation)
        got, want = sqp._line_search(fused, *args), sqp._stepwise_line_search(stepwise, *args)
        assert (got is None) == (want is None)
        outcomes.add(got is None)
        if got is not None:
            assert got[1:] == want[1:]
            np.testing.assert_array_equal(got[0].x, want[0].x)
            np.testing.assert_array_equal(got[0].pairs, want[0].pairs)
            np.testing.assert_array_equal(got[0].clearance, want[0].clearance)
        np.testing.assert_array_equal(fused.model._angles, stepwise.model._angles)
        assert fused.model.n_evaluations - counts[0] == stepwise.model.n_evaluations - counts[1]
    assert outcomes == {True, False}  # steps accepted and steps refused


@pytest.mark.parametrize("seed", range(3))
def test_trial_and_tip_correction_are_the_step_by_step_ones(seed):
    scene, target, rng = _scene(50 + seed, normal="hard")
    fused, stepwise = _problem(scene, target), _problem(scene, target, fused=False)
    for _ in range(6):
        pt = _random_point(fused, rng)
        y, d = fused.to_y(pt.x), rng.normal(scale=0.05, size=3 * fused.n)
        corr = rng.normal(scale=1e-3, size=3 * fused.n) if rng.uniform() < 0.5 else np.zeros(0)
        stepwise.model._angles = fused.model._angles.copy()
        for phase in ("exact", "reach"):
            a, fa, va = fused.trial(y, d, 0.5, corr, phase, target)
            b, fb, vb = stepwise.trial(y, d, 0.5, corr, phase, target)
            assert (fa, va) == (fb, vb)
            np.testing.assert_array_equal(a.x, b.x)
            want = oracle.merit(fused, b, phase, target, 1.0)
            np.testing.assert_allclose([fa + va, va], want, rtol=1e-12, atol=1e-12)
        for hold in (False, True):  # with the actuators on a bound held, and without
            np.testing.assert_allclose(
                fused.tip_correction(a, target, hold),
                stepwise.tip_correction(b, target, hold),
                rtol=1e-12,
                atol=1e-15,
            )


@pytest.mark.parametrize("seed", range(6))
def test_screen_keeps_exactly_the_pairs_within_reach(seed):
    """Every member x obstacle pair measured by the numpy distances, kept where ``d < within``."""
    scene, target, rng = _scene(60 + seed)
    prob = _problem(scene, target)
    model = prob.model
    kinds = 0
    for _ in range(5):
        pt = _random_point(prob, rng)
        a, b = pt.points[model.member_index[:, 0]], pt.points[model.member_index[:, 1]]
        d, ga, gb = distances(model.obstacles, a, b)  # (k, m), (k, m, 3)
        for within in (float(rng.choice(d.ravel())) + s for s in (-1e-6, 1e-6, 50.0, 400.0)):
            members, member_module, *obstacles = model.kernel_model[1:7]
            got = screen_pairs(pt.points, members, member_module, pt.nodes, *obstacles, within)
            keep = np.argwhere(d < within)  # (obstacle, member), by obstacle then member
            np.testing.assert_array_equal(got[0], keep)
            k, e = keep[:, 0], keep[:, 1]
            np.testing.assert_allclose(got[1], d[k, e], rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(got[2], ga[k, e], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(got[3], gb[k, e], rtol=1e-9, atol=1e-9)
            kinds += len(keep) > 0
    assert kinds > 5  # pairs were kept, not only dropped


def test_problem_copies_keep_their_path():
    scene, target, _ = _scene(80)
    prob = _problem(scene, target, fused=False)
    assert type(prob.with_obstacles(scene.obstacles[:1])) is StepwiseProblem
    assert type(_problem(scene, target).with_obstacles(scene.obstacles[:1])) is StructuredProblem
    assert type(copy.copy(prob)) is StepwiseProblem


def test_a_trial_newton_cannot_reach_goes_through_the_numpy_forward_kinematics():
    """A line search whose trial's Newton fails is run step by step, as on the numpy model."""
    scene, target, rng = _scene(90, n=4)
    fused, stepwise = _problem(scene, target), _problem(scene, target, fused=False)
    pt = _random_point(fused, rng)
    lin = stepwise.linearise(pt, "exact", target)
    d = rng.normal(scale=0.05, size=len(lin.y))
    phi0 = lin.f + 10.0 * lin.violation
    bad = np.full((fused.n, 3), 3.1)  # a Newton start off the assembly branch's basin
    fused.model._angles, stepwise.model._angles = bad.copy(), bad.copy()
    search = (10.0, phi0, -1.0, lin.violation, 2, sqp.VIOLATION_FLOOR)
    merit = fused.merit_constants("exact", target)
    model = fused.model
    assert (
        model.line_search(lin.y, d, search, fused.bounds, fused.required, fused.slack, merit)
        is False
    )
    np.testing.assert_array_equal(model._angles, bad)  # the kernel left the model as it was
    fused.model._angles = bad.copy()
    args = (pt, lin.y, d, "exact", target, 10.0, phi0, -1.0, lin.violation)
    got, want = sqp._line_search(fused, *args), sqp._stepwise_line_search(stepwise, *args)
    assert (got is None) == (want is None)
    if got is not None:
        np.testing.assert_array_equal(got[0].x, want[0].x)
        assert got[1:] == want[1:]
    fused.model._angles, stepwise.model._angles = bad.copy(), bad.copy()
    a, fa, va = fused.trial(lin.y, d, 1.0, np.zeros(0), "exact", target)
    b, fb, vb = stepwise.trial(lin.y, d, 1.0, np.zeros(0), "exact", target)
    assert a.pose is not None  # solved by chain_fk (continuation)
    np.testing.assert_array_equal(a.pairs, b.pairs)
    np.testing.assert_allclose([fa, va], [fb, vb], rtol=1e-12, atol=1e-12)
