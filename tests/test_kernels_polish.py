"""The compiled tip polish (``vgt.kernels.polish``) against the step-by-step one.

The reference is ``structured_search._reference_polish_tip``: on the numpy
:class:`ChainModel` it is numpy throughout (forward kinematics, Jacobian,
``numpy.linalg.lstsq``); on the compiled model it calls the chain kernels one
at a time, and the kernel must then give the same actuators to the last bit.
Starts: witness configurations of random scenes moved off the target by
1e-7 to 1e-3 of the stroke, a third of them with actuators put on a bound
(the held-actuator step), so every outcome (tolerance met, step too long,
held actuators) is exercised.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.kernels.polish import tip_step
from vgt.kernels.sqp_terms import tip_correction
from vgt.planning.physical import structured_search as structured
from vgt.planning.physical.compiled_model import CompiledChainModel
from vgt.planning.physical.structured_sqp import StructuredProblem

from tests.support.chain_model_oracle import ChainModel
from tests.support.physical_oracle import random_case
from tests.support.stepwise_sqp import StepwiseProblem


def _starts(seed: int, count: int):
    """``(problem, x, actuators on a bound)`` near random scenes' witness configurations.

    Every third start has two actuators moved onto a bound, and its target is
    its own tip moved by up to 1e-4 battens (the polish then takes a step with
    those actuators held where the step would push them out).
    """
    rng = np.random.default_rng(seed)
    for k in range(count):
        case = random_case(rng, n_modules=int(rng.integers(2, 8)))
        scene, g = case.scene, case.scene.module
        width = g.actuator_max - g.actuator_min
        x = case.witness.ravel().copy()
        target = case.target
        on_bound = 2 if k % 3 == 0 else 0
        if on_bound:
            idx = rng.choice(x.size, on_bound, replace=False)
            x[idx] = np.where(rng.random(on_bound) < 0.5, g.actuator_min, g.actuator_max)
            tip = ChainModel(scene).evaluate(x, -np.inf, -np.inf).tip
            target = tip + rng.uniform(0.0, 1e-4) * g.batten * rng.normal(size=3)
        else:
            x = x + rng.choice([1e-7, 1e-5, 1e-3]) * width * rng.normal(size=x.size)
        prob = StructuredProblem(scene, target, scene.start_actuators, 1e-6 * g.batten,
                                 0.5 * g.batten)  # fmt: skip
        yield prob, np.clip(x, prob.lower, prob.upper), on_bound


def _fresh(prob: StructuredProblem, x: np.ndarray):
    """The solver's point at ``x`` on a fresh model (same Newton start for both runs)."""
    prob.model._angles = None
    pt = prob.model.evaluate(x, -np.inf, -np.inf)
    prob.model.n_evaluations = 0
    return pt


def test_kernel_polish_equals_the_step_by_step_polish_to_the_last_bit():
    counts = {"moved": 0, "held": 0}
    for prob, x, on_bound in _starts(1, 60):
        assert isinstance(prob.model, CompiledChainModel)
        got = structured._polish_tip(prob, x, at=_fresh(prob, x))
        got_evals, got_angles = prob.model.n_evaluations, prob.model._angles
        want = structured._reference_polish_tip(prob, x, at=_fresh(prob, x))
        np.testing.assert_array_equal(got, want)
        assert got_evals == prob.model.n_evaluations
        np.testing.assert_array_equal(got_angles, prob.model._angles)
        counts["moved"] += bool(np.any(want != x))
        counts["held"] += bool(on_bound and np.any(want != x))
    assert counts["moved"] > 30 and counts["held"] > 5


def test_kernel_polish_matches_the_numpy_model_polish():
    worst = 0.0
    for prob, x, _ in _starts(2, 40):
        got = structured._polish_tip(prob, x, at=_fresh(prob, x))
        ref = StepwiseProblem(prob.scene, prob.target, prob.start, 0.0, 0.0, numpy_model=True)
        want = structured._polish_tip(ref, x, at=_fresh(ref, x))  # numpy throughout
        worst = max(worst, float(np.abs(got - want).max()) / prob.width)
    assert worst <= 1e-9


def test_tip_step_inside_the_stroke_is_the_tip_correction_and_holds_bound_actuators():
    checked = held = 0
    for prob, x, on_bound in _starts(3, 40):
        pt = _fresh(prob, x)
        model = prob.model.kernel_model
        r = prob.target - pt.tip
        got = tip_step(pt.kernel_values, model, prob.target, prob.lower, prob.upper,
                       prob.width, prob.length)  # fmt: skip
        if not on_bound:
            want = tip_correction(pt.kernel_values, model, prob.target, prob.width, prob.length)
            np.testing.assert_array_equal(got, want)
            continue
        jt = prob.model.complete(pt).tip_jacobian
        g = jt.T @ r
        free = ~(((x <= prob.lower) & (g < 0)) | ((x >= prob.upper) & (g > 0)))
        want = np.zeros_like(x)
        want[free] = np.linalg.lstsq(jt[:, free] * prob.width, r, rcond=None)[0]
        scale = max(float(np.abs(want).max()), 1e-300)
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12 * scale)
        assert np.all(got[~free] == 0.0)
        checked += 1
        held += bool(np.any(~free))
    assert checked > 5 and held > 3


def test_a_failed_kernel_newton_hands_over_to_the_step_by_step_polish(monkeypatch):
    # the kernel stops where its Newton fails; chain_fk (continuation) goes on from there
    prob, x, _ = next(_starts(4, 1))
    want = structured._reference_polish_tip(prob, x, at=_fresh(prob, x))
    seen = []

    def failed_at_start(self, pt, target, bounds, tol, iters):
        seen.append(iters)
        return pt.x.copy(), 0, True

    monkeypatch.setattr(CompiledChainModel, "polish_tip", failed_at_start)
    got = structured._polish_tip(prob, x, at=_fresh(prob, x))
    assert seen == [6]
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("iters", [1, 2])
def test_kernel_polish_takes_at_most_iters_steps(iters):
    for prob, x, _ in _starts(5, 10):
        got = structured._polish_tip(prob, x, iters=iters, at=_fresh(prob, x))
        want = structured._reference_polish_tip(prob, x, iters=iters, at=_fresh(prob, x))
        np.testing.assert_array_equal(got, want)
