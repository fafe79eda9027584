"""Targets near full extension: optima with most actuators on their upper bound.

Under the paper's objective (module heights) a target at 97-99.5 % of the straight
chain's reach has its optimum with most actuators on the stroke's upper bound, so the
structured SQP's iterates must land on the bound and stay there. Its line search's
second-order tip correction holds the actuators on a bound that it pushes against that
bound (``vgt.kernels.sqp_terms.tip_correction`` with ``bounds``), which the trial's clip
would hold anyway; with a minimum-norm correction over every actuator the solve stalled
short of the KKT test (issue 25's stalled n = 40 case, benchmarks/README.md "Near full
extension"). The correction is checked against numpy's least squares on the free
columns; the plan against the oracle's check and SLSQP on the same scene.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.kernels.sqp_terms import tip_correction
from vgt.planning.options import DefaultOptions
from vgt.planning.physical.structured_sqp import StructuredProblem

from benchmarks.bench_full_extension import full_extension_cases
from tests.support.check_oracle import check_reference


def _points(seed: int, count: int):
    """``(problem, point, on_bound)``: random in-stroke points, some actuators on a bound."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        n = int(rng.integers(2, 9))
        scene, target, _ = full_extension_cases(n, 1, seed=seed + k)[0]
        g = scene.module
        prob = StructuredProblem(scene, target, scene.start_actuators, 0.0, 0.5 * g.batten)
        y = rng.uniform(0.9, 1.0, 3 * n)
        on_bound = rng.uniform(size=y.size) < (0.0 if k % 4 == 0 else 0.5)
        y[on_bound] = rng.choice([0.0, 1.0], size=int(on_bound.sum()), p=[0.2, 0.8])
        yield prob, prob.evaluate(prob.to_x(y)), on_bound


def test_the_held_tip_correction_is_least_squares_off_the_actuators_it_pushes_out():
    held = 0
    for prob, pt, on_bound in _points(3, 24):
        args = (pt.kernel_values, prob.model.kernel_model, prob.target, prob.width, prob.length)
        got = tip_correction(*args, (prob.lower, prob.upper))
        jac = prob.model.complete(pt).tip_jacobian * (prob.width / prob.length)
        rhs = (pt.tip - prob.target) / prob.length
        full = -np.linalg.lstsq(jac, rhs, rcond=None)[0]
        at_upper = on_bound & (pt.x >= prob.upper)
        pushed = on_bound & np.where(at_upper, full > 0.0, full < 0.0)
        if not pushed.any():  # nothing to hold: the unbounded correction, to the last bit
            np.testing.assert_array_equal(got, tip_correction(*args))
            np.testing.assert_allclose(got, full, rtol=0.0, atol=1e-12 * np.abs(full).max())
            continue
        free = ~pushed
        want = np.zeros_like(got)
        want[free] = -np.linalg.lstsq(jac[:, free], rhs, rcond=None)[0]
        assert np.all(got[pushed] == 0.0)
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12 * np.abs(want).max())
        if free.sum() >= 3:  # it zeroes the linearised tip error with the free columns alone
            np.testing.assert_allclose(jac @ got, -rhs, atol=1e-10 * np.abs(rhs).max())
        held += 1
    assert held >= 8


def test_a_target_near_full_extension_is_certified_by_the_structured_planner():
    # 10 modules, the paper's objective, the tip of a near-full-stroke bend at 98.7 % of
    # the straight reach: the structured SQP stalled there (KKT residual 5.7e-4 after 14
    # solves) and SLSQP answered (a worse local optimum, 0.2514)
    scene, target, frac = full_extension_cases(10, 3)[2]
    assert 0.98 < frac < 0.99
    res = vgt.plan(scene, target)
    assert res.success, res.message
    assert res.diagnostics["planner"] == "structured"
    assert res.termination == "converged"
    assert res.kkt_residual <= DefaultOptions().structured["kkt_tol"]
    # from scratch on the oracle's kinematics: tip on the target, inside the stroke
    chk = check_reference(scene, target, res.actuators)
    assert chk is not None and not chk.violations, chk
    g = scene.module
    upper = np.isclose(res.actuators, g.actuator_max, rtol=0.0, atol=1e-9 * g.batten)
    assert upper.sum() >= 15  # most of the 30 actuators on the bound: the degenerate kind
    # SLSQP on the same scene, from its own starts, is no better
    ref = vgt.plan(scene, target, solver="slsqp")
    assert ref.success and ref.diagnostics["planner"] == "slsqp"
    assert res.objective <= ref.objective * (1.0 + 1e-6)
    assert res.objective == pytest.approx(ref.objective, rel=1e-2)
