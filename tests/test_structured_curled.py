"""Curled chains in the structured search (issue 23): the exact phase and the refusal rule.

Plans judged from scratch by the truss oracle (:func:`tests.test_self_rows._assert_clear_plan`);
self-clearances against the numpy segment distances of :mod:`tests.support.self_oracle`
on the truss oracle's members.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import vgt
from vgt.planning.physical import structured_search as search
from vgt.planning.physical.structured_sqp import StructuredProblem

from tests.test_self_clearance import _curled, _oracle_self_minimum, _scene
from tests.test_self_rows import _assert_clear_plan, _helix, _oracle_tip


@pytest.mark.parametrize(
    "n, bend, turn", [(18, 0.9, 0.02), (20, 0.95, 0.03), (21, 0.95, 0.02)]
)  # fmt: skip
def test_curled_helices_are_planned_by_the_exact_solve_from_the_start(n, bend, turn):
    """Long curled targets: the exact phase from the straight start reaches and converges.

    Before the repeated tip correction of the line search its trust box halved and
    doubled on the tip equality's curvature, and these targets took the reach
    starts or the SLSQP fallback.
    """
    sc = _scene(n, member_radius=5.0, self_clearance=20.0)
    witness = _helix(sc, bend, turn)
    assert _oracle_self_minimum(sc, witness) > 20.0
    target = _oracle_tip(sc, witness)
    res = vgt.plan(sc, target)
    _assert_clear_plan(sc, target, res)
    assert res.diagnostics["planner"] == "structured"
    assert res.diagnostics["strategy"] in ("exact from start", "exact continued from start")


@pytest.mark.parametrize("n, bend", [(15, 0.89), (16, 0.85)])
def test_curls_at_the_stroke_limits_are_planned_without_the_fallback(n, bend):
    """Plane curls: the answer has about half its actuators at a stroke limit.

    Before the bound variables' rows in the convexification the exact phase's
    Hessian took an identity shift there (indefinite only along the bound
    variables), converged linearly, stalled, and SLSQP answered.
    """
    sc = _scene(n, member_radius=5.0, self_clearance=20.0)
    witness = _curled(sc, bend)
    target = _oracle_tip(sc, witness)
    res = vgt.plan(sc, target)
    _assert_clear_plan(sc, target, res)
    assert res.diagnostics["planner"] == "structured" and not res.diagnostics.get("fallback")
    g = sc.module
    act = np.asarray(res.actuators)
    at_limit = np.isclose(act, g.actuator_min) | np.isclose(act, g.actuator_max)
    assert at_limit.sum() >= n  # the case the rows are for


def _reach_end(prob: StructuredProblem, act: np.ndarray, target: np.ndarray):
    r = SimpleNamespace(point=prob.evaluate(act.ravel()))
    return search._reach_summary(prob, r, target)  # type: ignore[arg-type]


@pytest.mark.parametrize("extra", [-5.0, 5.0])
def test_a_reach_end_carries_its_self_clearance_apart_from_the_obstacles(extra):
    """The summary's self-clearance is the oracle's least self distance; obstacles: none."""
    probe = _scene(16, member_radius=5.0)
    act = _curled(probe, 0.87)
    own = _oracle_self_minimum(probe, act)
    need = own + extra  # the end 5 clear of the requirement, or 5 inside it
    sc = _scene(16, member_radius=5.0, self_clearance=need)
    L = sc.module.batten
    prob = StructuredProblem(sc, np.zeros(3), sc.start_actuators, 1e-6 * L, 0.5 * L)
    prob.model.enable_self_rows()
    target = _oracle_tip(sc, act) + 100.0
    end = _reach_end(prob, act, target)
    assert end.min_self_clearance == pytest.approx(own, abs=1e-6)
    assert end.required_self_clearance == need
    assert end.min_clearance == np.inf  # no obstacle: the self pairs are not in it
    assert end.tip_error == pytest.approx(np.linalg.norm([100.0] * 3), abs=1e-6)
    if extra > 0:
        assert [name for name, _ in end.violations] == ["self-clearance"]
        assert end.violations[0][1] == pytest.approx(extra, abs=1e-6)
    else:
        assert not end.violations
        assert not end.held_by_itself(1.0) and end.held_by_itself(5.0 + 1e-6)


def _end(err: float, clear: float = np.inf, own: float = np.inf):
    return ("start", None, search._ReachEnd(np.zeros(3), err, clear, 5.0, [], own, 20.0))


def test_only_ends_pressed_against_the_arm_itself_leave_the_agreement():
    tol = 0.05
    far = [_end(700.0), _end(700.0), _end(700.0 + 1e-5)]
    assert search._agree_unreachable(far, tol)
    # near the arm (self rows taken) but not pressed on it: still agreeing
    assert search._agree_unreachable([*far[:2], _end(700.0, own=20.0 + 2 * tol)], tol)
    # pressed against the arm itself: never counted; against an obstacle: counted only this
    # far (AGREE_FAR reach_tol or more) from the target
    held = _end(700.0, own=20.0 + 0.5 * tol)
    assert not search._agree_unreachable([far[0], held, held], tol)
    assert not search._agree_unreachable([held] * 3, tol)
    assert search._agree_unreachable([*far[:2], _end(700.0, clear=5.0 + 0.5 * tol)], tol)
    near = 0.5 * search.AGREE_FAR * tol
    assert search._agree_unreachable([_end(near)] * 3, tol)
    assert not search._agree_unreachable([*[_end(near)] * 2, _end(near, clear=5.0)], tol)
    assert search._agree_unreachable([*far, _end(700.0, own=20.0)], tol)
