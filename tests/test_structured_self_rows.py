"""The structured SQP's self rows (issue 23): values, gradients, curvature, and plans.

Values against the numpy segment distances of :mod:`tests.support.self_oracle` on
the truss oracle's joints; gradients and the weighted curvature against central
differences of the rows; plans judged from scratch by the truss oracle.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.kernels import sqp_terms
from vgt.planning.options import DefaultOptions
from vgt.planning.physical import structured_sqp
from vgt.planning.physical.structured_sqp import StructuredProblem

from tests.support.self_oracle import self_pair_distances
from tests.support.stepwise_sqp import SteppedChainModel
from tests.support.truss_oracle import solve_truss_chain
from tests.test_self_clearance import _curled, _oracle_self_minimum, _scene
from tests.test_self_rows import _assert_clear_plan, _helix, _oracle_tip


def _problem(n: int, self_clearance: float) -> tuple[vgt.Scene, StructuredProblem]:
    sc = _scene(n, member_radius=5.0, self_clearance=self_clearance)
    L = sc.module.batten
    prob = StructuredProblem(sc, np.zeros(3), sc.start_actuators, 1e-6 * L, 0.5 * L)
    prob.model = SteppedChainModel(sc)  # with its curvature terms one kernel call each
    prob.model.enable_self_rows()  # the planner's runs turn them on when an answer needs them
    return sc, prob


def _self_keys(pt) -> list[tuple[int, int]]:
    return [tuple(map(int, k)) for k in pt.pairs[pt.pairs[:, 0] < 0]]


def _self_values(prob: StructuredProblem, x: np.ndarray, keys) -> np.ndarray:
    pt = prob.evaluate(x, derivatives=False)
    got = {tuple(map(int, k)): c for k, c in zip(pt.pairs, pt.clearance, strict=True)}
    return np.array([got[k] for k in keys])


def test_a_straight_or_gently_bent_chain_has_no_self_rows():
    sc, prob = _problem(21, 30.0)
    for act in (sc.start_actuators, _curled(sc, 0.3)):
        pt = prob.evaluate(np.ravel(act))
        assert not np.any(pt.pairs[:, 0] < 0)


def test_self_rows_are_the_oracle_distances_less_the_requirement():
    sc, prob = _problem(16, 30.0)
    act = _curled(sc, 0.87) + np.random.default_rng(3).uniform(-2.0, 2.0, (16, 3))
    pt = prob.evaluate(act.ravel())
    keys = _self_keys(pt)
    assert keys
    g = sc.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    seg = members.segments  # (m, 2, 3), the oracle's own order
    pairs, dist = self_pair_distances(seg.reshape(-1, 3), np.arange(2 * len(module)).reshape(-1, 2),
                                      module)  # fmt: skip
    lookup = {(int(a), int(b)): d for (a, b), d in zip(pairs, dist, strict=True)}
    # the library's members by their end points (either way round) among the oracle's
    ends = prob.model.self_entry[0]
    pts = pt.points[ends]
    gap = np.minimum(
        np.linalg.norm(pts[:, None] - seg[None], axis=-1).sum(-1),
        np.linalg.norm(pts[:, None, ::-1] - seg[None], axis=-1).sum(-1),
    )
    same = np.argmin(gap, axis=1)
    assert gap[np.arange(len(same)), same].max() < 1e-6 * g.batten
    need = sc.planner.required_self_clearance + (prob.required - sc.planner.clearance)
    rows = _self_values(prob, act.ravel(), keys) - prob.required  # value - required
    oracle_keys = [tuple(sorted((int(same[-1 - a]), int(same[b])))) for a, b in keys]
    want = np.array([lookup[k] for k in oracle_keys]) - 2 * sc.planner.member_radius - need
    np.testing.assert_allclose(rows, want, atol=1e-6)
    # the screen: no row farther than the slack from its requirement, and every pair within
    # it a row, or measuring what a row measures (members meeting at a joint: one row each)
    assert want.max() <= prob.slack + 1e-9
    gaps = np.array([d - 2 * sc.planner.member_radius - need for d in lookup.values()])
    for gap in gaps[gaps < prob.slack - 1e-6]:
        assert np.abs(want - gap).min() < 1e-6
    assert len(set(oracle_keys)) == len(keys)


def test_self_row_gradients_match_central_differences():
    sc, prob = _problem(16, 30.0)
    act = (_curled(sc, 0.87) + np.random.default_rng(4).uniform(-2.0, 2.0, (16, 3))).ravel()
    pt = prob.evaluate(act)
    sel = pt.pairs[:, 0] < 0
    keys = _self_keys(pt)
    h = 1e-5
    fd = np.empty((len(keys), act.size))
    for i in range(act.size):
        e = np.zeros(act.size)
        e[i] = h
        fd[:, i] = (_self_values(prob, act + e, keys) - _self_values(prob, act - e, keys)) / (2 * h)
    jac = pt.clearance_jacobian[sel]
    np.testing.assert_allclose(jac, fd, atol=1e-6 * np.abs(jac).max())


def test_self_row_curvature_matches_central_differences_of_the_rows():
    """``sum_e w_e d_e''`` (the Lagrangian's self part) against differences of ``sum w_e d_e'``."""
    sc, prob = _problem(16, 30.0)
    model = prob.model
    act = (_curled(sc, 0.87) + np.random.default_rng(5).uniform(-2.0, 2.0, (16, 3))).ravel()
    pt = prob.evaluate(act)
    keys = [tuple(map(int, k)) for k in pt.pairs]
    w = np.random.default_rng(0).uniform(0.5, 1.5, len(keys))
    w[pt.pairs[:, 0] >= 0] = 0.0  # self pairs alone (there are no obstacles anyway)
    second = model.local_second(pt)
    hess = model.lagrangian_curvature(pt, np.zeros(3), np.zeros(3), second, w)

    def grad(x):
        q = prob.evaluate(x)
        rows = {tuple(map(int, k)): r for k, r in zip(q.pairs, q.clearance_jacobian, strict=True)}
        return sum(wi * rows[k] for wi, k in zip(w, keys, strict=True))

    h = 1e-4
    fd = np.array([(grad(act + h * e) - grad(act - h * e)) / (2 * h) for e in np.eye(act.size)])
    assert np.abs(hess - hess.T).max() <= 1e-12 * np.abs(hess).max()
    assert np.abs(hess - fd).max() <= 1e-5 * np.abs(fd).max()


def test_the_kernel_needs_the_members_of_self_pairs():
    sc, prob = _problem(16, 30.0)
    model = prob.model
    pt = prob.evaluate(_curled(sc, 0.87).ravel())
    second = model.local_second(pt)
    args = list(model.curvature_arrays(pt, second))
    args[-1] = None  # no members' ends
    with pytest.raises(ValueError, match="ends"):
        sqp_terms.lagrangian_curvature(np.zeros(3), np.zeros(3), np.ones(len(pt.pairs)), *args)


def test_a_long_chain_with_self_rows_takes_the_condensed_qp():
    sc, prob = _problem(structured_sqp.LIFTED_MIN_MODULES, 30.0)
    assert prob.lifted
    pt = prob.evaluate(_curled(sc, 0.9).ravel())
    assert np.any(pt.pairs[:, 0] < 0)
    lam_in = np.zeros(len(pt.pairs))
    _, hess, _, _ = prob.iteration(
        pt, "reach", pt.tip + 1.0, None, np.zeros(3), (pt.pairs, lam_in), True
    )
    assert isinstance(hess, np.ndarray) and hess.shape == (pt.x.size, pt.x.size)
    assert np.linalg.eigvalsh(hess).min() > 0


@pytest.mark.parametrize(
    "n, shape, bend, turn, need",
    [(16, "curl", 0.87, 0.0, 30.0), (21, "helix", 0.85, 0.01, 20.0)],
)  # fmt: skip
def test_curled_targets_are_planned_by_the_structured_sqp_itself(n, shape, bend, turn, need):
    """Witnesses clear of themselves by less than a batten: the structured SQP answers.

    The 16-module curl is the issue's case, whose least-motion plan passes
    through itself (its self rows are on at the answer); other planar curls
    still end in the SLSQP fallback (the structured exact solve stalls there,
    self rows or not).
    """
    sc = _scene(n, member_radius=5.0, self_clearance=need)
    witness = _curled(sc, bend) if shape == "curl" else _helix(sc, bend, turn)
    assert need < _oracle_self_minimum(sc, witness) < sc.module.batten + need
    target = _oracle_tip(sc, witness)
    res = vgt.plan(sc, target, options=DefaultOptions(reference=False))
    _assert_clear_plan(sc, target, res)
    assert res.diagnostics["planner"] == "structured"
    assert not res.diagnostics.get("fallback", False)
    if shape == "curl":
        assert res.diagnostics["self_rows"] > 0


def test_members_meeting_at_a_joint_give_one_row():
    """Pairs whose closest points are the same joints (or joint and member) are one row."""
    sc, prob = _problem(16, 30.0)
    act = _curled(sc, 0.87)
    pt = prob.evaluate(act.ravel())
    sel = pt.pairs[:, 0] < 0
    rows = np.column_stack([pt.clearance[sel], pt.clearance_jacobian[sel]])
    gaps = np.abs(rows[:, None, :] - rows[None, :, :]).max(axis=-1)
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() > 1e-9
    # the oracle measures such pairs several times (the test is not vacuous)
    g = sc.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    seg = members.segments.reshape(-1, 3)
    _, dist = self_pair_distances(seg, np.arange(len(seg)).reshape(-1, 2), module)
    near = np.sort(dist[dist - 2 * sc.planner.member_radius - 30.0 < prob.slack])
    assert np.any(np.diff(near) < 1e-9)


def test_self_rows_are_taken_only_when_an_answer_passes_through_itself():
    """A target whose least-motion plan is clear of itself is planned without self rows."""
    sc = _scene(16, member_radius=5.0, self_clearance=30.0)
    mild = _oracle_tip(sc, _curled(sc, 0.3))
    res = vgt.plan(sc, mild, options=DefaultOptions(reference=False))
    _assert_clear_plan(sc, mild, res)
    assert res.diagnostics["planner"] == "structured" and res.diagnostics["self_rows"] == 0
    _, prob = _problem(16, 30.0)
    fresh = StructuredProblem(sc, mild, sc.start_actuators, prob.required - sc.planner.clearance,
                              prob.slack)  # fmt: skip
    assert not fresh.model.self_rows
    curled = fresh.evaluate(_curled(sc, 0.87).ravel())
    assert not np.any(curled.pairs[:, 0] < 0)  # not measured until turned on
    fresh.model.enable_self_rows()
    assert np.any(fresh.evaluate(_curled(sc, 0.87).ravel()).pairs[:, 0] < 0)
