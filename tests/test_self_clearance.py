"""The arm against itself in scenes, the check from scratch and plan results.

Judged by the truss oracle's joints (member lengths alone) and the numpy pair
distances of :mod:`tests.support.self_oracle`.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import PlanningError, SceneError
from vgt.planning.physical.check import check_configuration
from vgt.scene import scene_from_dict, scene_to_dict
from vgt.truss import member_table

from tests.support.self_oracle import self_minimum
from tests.support.truss_oracle import solve_truss_chain


def _scene(n: int, **planner) -> vgt.Scene:
    base = vgt.paper_example()
    paper = replace(base.paper, weights=float(base.paper.weights[0]))
    return replace(
        base, n_modules=n, paper=paper, obstacles=(), planner=replace(base.planner, **planner)
    )


def _curled(scene: vgt.Scene, bend: float) -> np.ndarray:
    g = scene.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    return np.tile([mid + bend * half, mid - bend * half, mid - bend * half], (scene.n_modules, 1))


def _oracle_self_minimum(scene: vgt.Scene, act: np.ndarray) -> float:
    g = scene.module
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    seg = members.segments
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    points = seg.reshape(-1, 3)
    ends = np.arange(points.shape[0]).reshape(-1, 2)
    return self_minimum(points, ends, module, scene.planner.member_radius)[0]


def test_scene_key_defaults_to_the_clearance():
    sc = _scene(3, clearance=7.0)
    assert sc.planner.self_clearance is None and sc.planner.required_self_clearance == 7.0
    d = scene_to_dict(sc)
    d["planner"]["self_clearance"] = 2.5
    sc2 = scene_from_dict(d)
    assert sc2.planner.required_self_clearance == 2.5
    assert scene_from_dict(scene_to_dict(sc2)).planner.self_clearance == 2.5
    d["planner"]["self_clearance"] = -1.0
    with pytest.raises(SceneError, match=r"planner\.self_clearance"):
        scene_from_dict(d)


@pytest.mark.parametrize("n, bend", [(4, 0.5), (12, 0.9), (16, 0.6)])
def test_check_measures_the_arm_against_itself(n, bend):
    sc = _scene(n, member_radius=5.0, clearance=2.0)
    act = _curled(sc, bend)
    chk = check_configuration(sc, np.zeros(3), act, check_tip=False)
    want = _oracle_self_minimum(sc, act)
    assert chk.min_self_clearance == pytest.approx(want, abs=1e-7)
    assert chk.required_self_clearance == 2.0
    assert chk.violations == []


def test_a_chain_through_itself_is_a_violation():
    sc = _scene(16, member_radius=5.0)
    act = _curled(sc, 0.97)
    want = _oracle_self_minimum(sc, act)
    assert want < 0.0  # the witness: modules far apart overlap
    chk = check_configuration(sc, np.zeros(3), act, check_tip=False)
    assert chk.min_self_clearance == pytest.approx(want, abs=1e-7)
    ((what, by),) = chk.violations
    assert what.startswith("self-clearance of m")
    assert by == pytest.approx(-want, abs=1e-7)
    assert chk.max_violation >= -want - 1e-7
    labels = member_table(16, True).label
    assert what.split(" of ")[1].split(" to ")[0] in labels


def test_plan_json_reports_min_self_clearance():
    sc = _scene(3)
    res = vgt.plan(sc, vgt.fk(sc, _curled(sc, 0.3)).tip)
    assert res.success
    out = json.loads(json.dumps(res.to_json_dict()))
    assert out["min_self_clearance"] == pytest.approx(
        _oracle_self_minimum(sc, res.actuators.reshape(3, 3)), abs=1e-6
    )


def _oracle_samples(scene: vgt.Scene, actuators: np.ndarray) -> np.ndarray:
    return np.array([_oracle_self_minimum(scene, q) for q in actuators])


def test_a_move_to_a_curled_goal_stays_clear_of_itself():
    """Sixteen modules curl until the tip nears the base (49 clear); every sample judged."""
    from vgt.motion import plan_motion

    sc = _scene(16, member_radius=5.0, clearance=2.0)
    goal = _curled(sc, 0.87)
    assert 40.0 < _oracle_self_minimum(sc, goal) < 60.0
    motion = plan_motion(sc, sc.start_actuators, goal, rate_hz=5.0)
    assert motion.success and motion.certified
    assert motion.self_clearance.shape == motion.t.shape
    pick = np.linspace(0, motion.t.size - 1, 5).astype(int)
    want = _oracle_samples(sc, motion.actuators[pick])
    np.testing.assert_allclose(motion.self_clearance[pick], want, atol=1e-6)
    assert (motion.self_clearance >= sc.planner.required_self_clearance - 1e-9).all()
    # between samples: the certificate's bound holds on a dense check of the move
    dense = np.linspace(0.8, 1.0, 9)[:, None, None]  # where it comes near itself
    q = sc.start_actuators + dense * (goal - sc.start_actuators)
    assert (_oracle_samples(sc, q) >= 2.0 - 1e-9).all()
    assert motion.to_dict()["min_self_clearance"] == pytest.approx(
        float(motion.self_clearance.min())
    )


def test_a_goal_through_itself_is_refused_with_the_reason():
    from vgt.motion import plan_motion

    sc = _scene(16, member_radius=5.0, clearance=2.0)
    goal = _curled(sc, 0.874)
    assert _oracle_self_minimum(sc, goal) < 2.0
    with pytest.raises(PlanningError, match="self-clearance") as err:
        plan_motion(sc, sc.start_actuators, goal, rate_hz=5.0)
    motion = err.value.result
    assert not motion.success and motion.status == "goal_not_clear"


def test_truss_self_clearance_of_a_batch_equals_the_oracle_on_every_configuration():
    """``vgt.truss.self_clearance`` on a (2, 3) batch of 5-module configurations (from the
    joints) against the tests' own pair distances on the truss oracle's members."""
    from vgt.truss import self_clearance

    g = vgt.paper_example().module
    rng = np.random.default_rng(11)
    act = rng.uniform(g.actuator_min + 2, g.actuator_max - 2, (2, 3, 5, 3))
    got = self_clearance(g, act, radius=4.0)
    assert got.shape == (2, 3)
    for idx in np.ndindex(2, 3):
        members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act[idx]).members()
        module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
        points = members.segments.reshape(-1, 3)
        want = self_minimum(points, np.arange(len(points)).reshape(-1, 2), module, 4.0)[0]
        assert got[idx] == pytest.approx(want, abs=1e-7)
