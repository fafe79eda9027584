"""The certified stroke-limited reach (vgt.planning.physical.stroke_reach).

Oracles: the compiled pose kernel (middle nodes, top centre) for the formulas, and
the chain's forward kinematics (vgt.fk) for witnesses: chains with every actuator
in the stroke, many within 1 of a stroke limit, whose tips must never be refused.
"""

import dataclasses

import numpy as np
import pytest

import vgt
from vgt.errors import AssemblyError
from vgt.module.pose import actuator_lengths, pose_from_angles
from vgt.planning.physical import stroke_reach as sr
from vgt.planning.physical.bounds import max_reach, reach_refusal

from tests.support import numerics


def scenes():
    paper = vgt.paper_example()
    wide = dataclasses.replace(paper.module, actuator_min=430.0, actuator_max=700.0)
    five = vgt.Scene(module=wide, n_modules=5)
    return [paper, five]


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_formulas_match_the_pose_kernel(scene):
    g = scene.module
    theta = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(2000, 3))
    F, lengths = sr._exact(g, theta)
    pose = pose_from_angles(g, theta)
    np.testing.assert_allclose(lengths, actuator_lengths(pose.middle), rtol=0, atol=1e-9)
    c = pose.middle.mean(axis=1)
    np.testing.assert_allclose(F, 9.0 * np.sum(c * c, axis=1) / g.N**2, rtol=1e-12, atol=1e-12)
    finite = np.all(np.isfinite(pose.top), axis=1)
    top = np.linalg.norm(pose.top[finite], axis=1)
    assert np.all(top <= 2.0 * np.linalg.norm(c[finite], axis=1) + g.joint_offset + 1e-9)


def stroke_chains(scene, rng, count):
    """Actuator lengths (count, n, 3) in the stroke; about half of them within 1 of a limit."""
    m = scene.module
    return numerics.stroke_chains(
        m.actuator_min, m.actuator_max, (count, scene.n_modules, 3), rng, 0.5
    )


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_never_refuses_a_reachable_tip(scene):
    rng = np.random.default_rng(1)
    bound = sr.chain_stroke_reach(scene)
    tips = []
    for acts in stroke_chains(scene, rng, 400):
        try:
            tips.append(vgt.fk(scene, acts).tip)
        except AssemblyError:
            continue
    # straight chains at either end of the stroke, the longest at actuator_min
    for length in (scene.module.actuator_min, scene.module.actuator_max):
        tips.append(vgt.fk(scene, np.full((scene.n_modules, 3), length)).tip)
    assert len(tips) >= 300
    for tip in tips:
        assert np.linalg.norm(tip) <= bound
        assert sr.stroke_reach_refusal(scene, tip) is None


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_nearly_tight_on_the_straight_chain(scene):
    g = scene.module
    bound, witness = sr.module_stroke_reach(g)
    chain = vgt.fk(scene, np.full((scene.n_modules, 3), g.actuator_min))
    straight = np.linalg.norm(chain.tip) / scene.n_modules  # straight: n equal top centres
    assert witness <= bound and straight <= bound <= straight * (1 + 1e-5)


def test_refuses_targets_the_member_bound_misses():
    scene = vgt.paper_example()
    bound = sr.chain_stroke_reach(scene)
    assert bound < max_reach(scene) - 500.0  # about 2550 against n (2 l + s) = 3096
    rng = np.random.default_rng(2)
    for _ in range(20):
        u = rng.normal(size=3)
        target = rng.uniform(bound + 1.0, max_reach(scene)) * u / np.linalg.norm(u)
        assert reach_refusal(scene, target) is None
        message = sr.stroke_reach_refusal(scene, target)
        assert message is not None and "stroke-limited reach" in message


def test_cached_per_design():
    g = vgt.paper_example().module
    sr.module_stroke_reach(g)
    hits = sr._module_bound.cache_info().hits
    assert sr.module_stroke_reach(dataclasses.replace(g)) == sr.module_stroke_reach(g)
    assert sr._module_bound.cache_info().hits == hits + 2


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_tilt_bounds_the_sampled_modules(scene):
    g = scene.module
    theta = np.random.default_rng(3).uniform(0.0, np.pi, size=(200000, 3))
    pose = pose_from_angles(g, theta)
    lengths = actuator_lengths(pose.middle)
    ok = np.all((lengths >= g.actuator_min) & (lengths <= g.actuator_max), axis=1)
    assert ok.sum() >= 100
    angles = np.arccos(np.clip(pose.normal[ok, 0], -1, 1))
    tilt = sr.module_tilt(g)
    if angles.max() > np.pi / 2:  # a physical mode turns U away: no bound may be claimed
        assert tilt is None
    else:
        assert tilt is not None and angles.max() <= tilt


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_support_never_refuses_a_reachable_tip(scene):
    rng = np.random.default_rng(4)
    checked = 0
    for acts in stroke_chains(scene, rng, 300):
        try:
            pose = vgt.fk(scene, acts)
        except AssemblyError:
            continue
        assert np.all((pose.angles > 0) & (pose.angles < np.pi))  # the physical modes
        tip = pose.tip
        assert np.linalg.norm(tip) <= sr.stroke_support(scene, tip)
        for v in rng.normal(size=(3, 3)):
            assert v @ tip / np.linalg.norm(v) <= sr.stroke_support(scene, v) + 1e-9
        assert sr.stroke_reach_refusal(scene, tip) is None
        checked += 1
    assert checked >= 200


def test_support_refuses_sideways_and_backwards_targets():
    scene = vgt.paper_example()
    for target in ((0.0, 2000.0, 0.0), (0.0, 0.0, -2000.0), (-500.0, 0.0, 0.0)):
        target = np.array(target)
        assert np.linalg.norm(target) < sr.chain_stroke_reach(scene)  # the radial bound misses
        assert reach_refusal(scene, target) is None
        message = sr.stroke_reach_refusal(scene, target)
        assert message is not None and "in its direction" in message


def edge_witness_scenes(rng, count):
    """Scenes with obstacles every witness's truss clears, witnesses within 1 of a stroke limit.

    ``(scene, witness actuators)``: the random scenes of the physical oracle
    (``tests/support/physical_oracle.py``), their witness moved to within 1 of a
    stroke limit on about half of its actuators, obstacles kept only when they
    clear the moved witness's truss by the required clearance.
    """
    from tests.support.physical_oracle import _clear_of, oracle_segments, random_case

    out = []
    while len(out) < count:
        case = random_case(rng, n_modules=int(rng.integers(3, 6)))
        acts = stroke_chains(case.scene, rng, 1)[0]
        try:
            vgt.fk(case.scene, acts)
        except AssemblyError:
            continue
        segs = oracle_segments(case.scene.module, acts)
        opts = case.scene.planner
        need = opts.clearance + opts.member_radius + 1e-3
        kept = tuple(ob for ob in case.scene.obstacles if _clear_of(ob, segs, need))
        out.append((dataclasses.replace(case.scene, obstacles=kept), acts))
    return out


def test_no_planner_proof_refuses_an_edge_witness():
    # every proof the default planner runs before its search, on reachable targets
    from vgt.planning.physical.structured import _proof

    rng = np.random.default_rng(5)
    for scene, acts in edge_witness_scenes(rng, 150):
        tip = vgt.fk(scene, acts).tip
        assert _proof(scene, tip) is None


@pytest.mark.parametrize("scene", scenes(), ids=["paper", "wide stroke, n 5"])
def test_the_planner_reaches_edge_witnesses(scene):
    # no obstacles: the search itself is not on trial, only that nothing refuses the target
    scene = dataclasses.replace(scene, obstacles=())
    for acts in stroke_chains(scene, np.random.default_rng(6), 12):
        try:
            tip = vgt.fk(scene, acts).tip
        except AssemblyError:
            continue
        res = vgt.plan(scene, tip)
        assert res.success and res.diagnostics["planner"] != "proof", res.message


def test_the_planner_refuses_what_the_member_bound_misses():
    scene = vgt.paper_example()
    targets = [(2700.0, 0.0, 0.0), (0.0, 2000.0, 0.0), (-500.0, 300.0, 0.0), (1500.0, 2000.0, 0)]
    for target in map(np.array, targets):
        assert reach_refusal(scene, target) is None
        res = vgt.plan(scene, target)
        assert res.status == "unreachable" and res.diagnostics["planner"] == "proof"
        assert "stroke-limited reach" in res.message and res.diagnostics["n_solves"] == 0
