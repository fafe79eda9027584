"""The planners keep the arm clear of itself: the self rows (issue 23, the planners' part).

Judged by the truss oracle's joints (member lengths alone) and the numpy pair
distances of :mod:`tests.support.self_oracle`, the rows' gradients by central
differences.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk
from vgt.jacobians import joint_points
from vgt.planning.options import DefaultOptions
from vgt.planning.physical.problem import PhysicalProblem

from tests.support.self_oracle import self_pair_distances
from tests.support.truss_oracle import solve_truss_chain
from tests.test_self_clearance import _curled, _oracle_self_minimum, _scene


def _helix(scene: vgt.Scene, bend: float, turn: float) -> np.ndarray:
    """Every module bent by ``bend`` of its stroke, the bend direction turning ``turn`` rad each."""
    g = scene.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    phi = turn * np.arange(scene.n_modules)[:, None] + 2 * np.pi * np.arange(3)[None, :] / 3
    return mid + bend * half * np.cos(phi)


def _oracle_tip(scene: vgt.Scene, act: np.ndarray) -> np.ndarray:
    g = scene.module
    return solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).nodes[-1]


def _assert_clear_plan(scene: vgt.Scene, target: np.ndarray, res) -> None:
    assert res.success, res.message
    act = np.asarray(res.actuators)
    need = scene.planner.required_self_clearance
    own = _oracle_self_minimum(scene, act)
    assert own >= need - 1e-6 * scene.module.batten
    assert res.min_self_clearance == pytest.approx(own, abs=1e-6)
    assert np.linalg.norm(_oracle_tip(scene, act) - target) <= 1e-6 * scene.module.batten


def test_straight_and_gently_bent_chains_have_no_self_rows():
    sc = _scene(21, member_radius=5.0, self_clearance=30.0)
    for act in (sc.start_actuators, _curled(sc, 0.3)):
        prob = PhysicalProblem(sc, np.zeros(3))
        assert prob.screen_self(act.ravel()) == 0
        assert prob.n_inequalities == 0


def test_self_rows_values_and_gradients():
    """Rows against the oracle's segment distances; their Jacobian against central differences."""
    sc = _scene(16, member_radius=5.0, self_clearance=300.0)
    act = _curled(sc, 0.85) + np.random.default_rng(1).uniform(-3.0, 3.0, (16, 3))
    prob = PhysicalProblem(sc, np.zeros(3))
    assert prob.screen_self(act.ravel()) > 0
    y = prob.to_y(act.ravel())
    rows = prob.inequality(y)
    g = sc.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    seg = members.segments  # (m, 2, 3), the oracle's own order
    ends = np.arange(2 * len(module)).reshape(-1, 2)
    pairs, dist = self_pair_distances(seg.reshape(-1, 3), ends, module)
    lookup = {(int(a), int(b)): d for (a, b), d in zip(pairs, dist, strict=True)}
    # each library member is the oracle's member with the same two ends (either way round)
    pts = joint_points(g, chain_fk(g, act))[prob.self_ends]
    gap = np.minimum(
        np.linalg.norm(pts[:, None] - seg[None], axis=-1).sum(-1),
        np.linalg.norm(pts[:, None, ::-1] - seg[None], axis=-1).sum(-1),
    )
    same = np.argmin(gap, axis=1)
    assert gap[np.arange(len(same)), same].max() < 1e-6 * g.batten
    want = np.array(
        [lookup[tuple(sorted((int(same[a]), int(same[b]))))] for a, b in prob.self_rows]
    )
    want = np.minimum(want - 2 * sc.planner.member_radius, prob.self_reach) - prob.required_self
    np.testing.assert_allclose(rows * g.batten, want, atol=1e-6)
    jac, h = prob.inequality_jac(y), 1e-6
    fd = np.empty_like(jac)
    for i in range(y.size):
        e = np.zeros_like(y)
        e[i] = h
        fd[:, i] = (prob.inequality(y + e) - prob.inequality(y - e)) / (2 * h)
    np.testing.assert_allclose(jac, fd, atol=1e-5 * np.abs(jac).max())


@pytest.mark.parametrize("solver", ["structured", "slsqp"])
def test_the_issue_case_tip_near_its_own_base(solver):
    """16 modules, members of radius 5, the tip 68 from the base: clear by 30 (refused before)."""
    sc = _scene(16, member_radius=5.0, self_clearance=30.0)
    witness = _curled(sc, 0.87)
    assert _oracle_self_minimum(sc, witness) > 30.0  # a clear configuration exists
    target = _oracle_tip(sc, witness)
    assert np.linalg.norm(target) < 0.2 * sc.module.batten
    res = vgt.plan(sc, target, options=DefaultOptions(solver=solver))
    _assert_clear_plan(sc, target, res)
    assert res.diagnostics["planner"] == solver and res.diagnostics["self_rows"] > 0


@pytest.mark.parametrize(
    "n, shape, bend, turn",
    [(15, "curl", 0.89, 0.0), (16, "curl", 0.85, 0.0), (21, "helix", 0.85, 0.01),
     (21, "helix", 0.95, 0.02)],
)  # fmt: skip
def test_curled_witnesses_give_clear_plans(n, shape, bend, turn):
    sc = _scene(n, member_radius=5.0, self_clearance=20.0)
    witness = _curled(sc, bend) if shape == "curl" else _helix(sc, bend, turn)
    own = _oracle_self_minimum(sc, witness)
    assert 20.0 < own < sc.module.batten + 20.0  # clear, and passing near itself
    target = _oracle_tip(sc, witness)
    res = vgt.plan(sc, target)
    _assert_clear_plan(sc, target, res)


def test_a_tip_only_reached_through_itself_is_unreachable():
    """The tip 68 from the base centre puts a top batten's midpoint (an inradius
    ``L / (2 sqrt 3)`` from the tip) within ``68 + L / sqrt 3`` of a base batten's:
    no configuration there is 400 clear of itself at ``L = 475``."""
    sc = _scene(16, member_radius=5.0, self_clearance=400.0)
    target = _oracle_tip(sc, _curled(sc, 0.87))
    g = sc.module
    assert np.linalg.norm(target) + g.batten / np.sqrt(3) < 400.0 + 2 * 5.0
    res = vgt.plan(sc, target)
    assert not res.success and res.status == "unreachable", res.message
    act = np.asarray(res.actuators)
    assert _oracle_self_minimum(sc, act) >= 400.0 - 1e-6 * g.batten
    assert "pressed against itself: base batten" in res.message and " to m16 " in res.message
