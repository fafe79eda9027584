"""The certified stroke-limited hole (vgt.planning.physical.stroke_hole).

Oracles: the compiled pose kernel (middle nodes, normal, top centre) for the
formulas, central differences for the interval derivatives, and the chain's
forward kinematics (vgt.fk) for witnesses: chains with every actuator in the
stroke, many within 1 of a stroke limit, whose tips must never be refused.
"""

import dataclasses
import math

import numpy as np
import pytest

import vgt
from vgt.errors import AssemblyError
from vgt.module.pose import actuator_lengths, pose_from_angles
from vgt.planning.physical import stroke_hole as sh
from vgt.planning.physical.stroke_reach import stroke_reach_refusal

from tests.support import numerics


def stroke_chains(scene, rng, count):
    """Actuator lengths (count, n, 3) in the stroke; about 60 % of them within 1 of a limit."""
    m = scene.module
    return numerics.stroke_chains(
        m.actuator_min, m.actuator_max, (count, scene.n_modules, 3), rng, 0.6
    )


def in_stroke_angles(geom, rng, count):
    """Face angles (k, 3) in [0, pi] of modules with every actuator in the stroke."""
    theta = rng.uniform(0.0, math.pi, size=(count, 3))
    pose = pose_from_angles(geom, theta)
    lengths = actuator_lengths(pose.middle)
    ok = np.all((lengths >= geom.actuator_min) & (lengths <= geom.actuator_max), axis=1)
    return theta[ok], pose


def test_duals_match_the_pose_kernel_and_central_differences():
    g = vgt.paper_example().module
    theta = np.random.default_rng(0).uniform(0.3, 2.8, size=(500, 3))
    tilt, dist, lengths, safe = sh._module_duals(g, theta, theta)
    pose = pose_from_angles(g, theta)
    assert np.all(safe)
    np.testing.assert_allclose(tilt.v[0], pose.normal[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tilt.v[1], tilt.v[0], rtol=0, atol=0)
    top = np.linalg.norm(pose.top, axis=1)
    np.testing.assert_allclose(np.abs(2.0 * dist.v[0] + g.joint_offset), top, rtol=1e-12)
    for k in range(3):
        np.testing.assert_allclose(
            np.sqrt(lengths[k].v[0]), actuator_lengths(pose.middle)[:, k], rtol=1e-12
        )
    h = 1e-6
    for i in range(3):
        step = np.zeros(3)
        step[i] = h
        tp, dp, lp, _ = sh._module_duals(g, theta + step, theta + step)
        tm, dm, lm, _ = sh._module_duals(g, theta - step, theta - step)
        for box, plus, minus in ((tilt, tp, tm), (dist, dp, dm), (lengths[1], lp[1], lm[1])):
            fd = (plus.v[0] - minus.v[0]) / (2 * h)
            scale = 1.0 + np.abs(fd)
            assert np.all(np.abs(box.g[i][0] - fd) <= 1e-5 * scale)
            assert np.all(np.abs(box.g[i][1] - fd) <= 1e-5 * scale)


def test_box_enclosures_contain_sampled_points():
    g = vgt.paper_example().module
    rng = np.random.default_rng(1)
    lo = rng.uniform(1.5, 2.5, size=(200, 3))
    hi = lo + rng.uniform(0.0, 0.05, size=(200, 3))
    t, d, lengths, safe = sh._module_duals(g, lo, hi)
    mid = 0.5 * (lo + hi)
    tc, dc, lc, _ = sh._module_duals(g, mid, mid)
    half = 0.5 * (hi - lo)
    encl = [sh._enclose(t, tc, half), sh._enclose(d, dc, half)]
    encl += [sh._enclose(lengths[k], lc[k], half) for k in range(3)]
    for _ in range(20):
        pt = lo + rng.random(lo.shape) * (hi - lo)
        tp, dp, lp, _ = sh._module_duals(g, pt, pt)
        for (a, b), v in zip(encl, [tp, dp, *lp], strict=True):
            assert np.all(~safe | ((a <= v.v[0] + 1e-9) & (v.v[0] <= b + 1e-9)))


def test_module_facts_bound_sampled_modules():
    g = vgt.paper_example().module
    gamma, r_min, pairs = sh.hole_module_bounds(g)
    assert math.radians(12.0) < gamma < math.radians(14.0)  # tighter than module_tilt's
    theta, _ = in_stroke_angles(g, np.random.default_rng(2), 400_000)
    assert len(theta) >= 500
    pose = pose_from_angles(g, theta)
    cos = pose.normal[:, 0]
    r = np.linalg.norm(pose.top, axis=1)
    assert np.arccos(np.clip(cos, -1, 1)).max() <= gamma
    assert r.min() >= r_min
    assert len(pairs) == len(sh.KAPPAS)
    for kappa, m in pairs:
        assert np.all(r >= kappa * (1.0 - cos) - m)
        # nearly tight: some sampled module comes within 5 % of the longeron of the bound
        assert np.min(r - (kappa * (1.0 - cos) - m)) <= 0.05 * g.longeron


def paper_scenes():
    g = vgt.paper_example().module
    other = dataclasses.replace(g, joint_offset=0.0, actuator_min=500.0, actuator_max=640.0)
    return (
        [vgt.paper_example()]
        + [vgt.Scene(module=g, n_modules=n) for n in (4, 5)]
        + [vgt.Scene(module=other, n_modules=3)]
    )


IDS = ["paper", "n 4", "n 5", "no offset, stroke 500-640"]


@pytest.mark.parametrize("scene", paper_scenes(), ids=IDS)
def test_never_refuses_a_reachable_tip(scene):
    rng = np.random.default_rng(3)
    hole = sh.stroke_hole(scene)
    g = scene.module
    # the straight chain at actuator_max is the shortest straight one
    straight = vgt.fk(scene, np.full((scene.n_modules, 3), g.actuator_max)).tip
    assert 0.8 * np.linalg.norm(straight) < hole < np.linalg.norm(straight)
    tips = [straight]
    for acts in stroke_chains(scene, rng, 600):
        try:
            tips.append(vgt.fk(scene, acts).tip)
        except AssemblyError:
            continue
    assert len(tips) >= 400
    for tip in tips:
        assert np.linalg.norm(tip) >= hole
        assert sh.stroke_hole_refusal(scene, tip) is None


def test_no_hole_where_no_tilt_is_proved():
    paper = vgt.paper_example()
    wide = dataclasses.replace(paper.module, actuator_min=430.0, actuator_max=700.0)
    scene = vgt.Scene(module=wide, n_modules=5)
    assert sh.stroke_hole(scene) == 0.0
    assert sh.stroke_hole_refusal(scene, np.array([100.0, 0.0, 0.0])) is None


def test_the_planner_refuses_targets_in_the_hole():
    scene = vgt.paper_example()
    hole = sh.stroke_hole(scene)
    rng = np.random.default_rng(4)
    for _ in range(6):
        u = rng.normal(size=3)
        u[0] = abs(u[0]) * 3.0
        target = rng.uniform(0.3, 0.999) * hole * u / np.linalg.norm(u)
        if stroke_reach_refusal(scene, target) is not None:
            continue  # an earlier proof answers
        res = vgt.plan(scene, target)
        assert res.status == "unreachable" and res.diagnostics["proof"] == "stroke_hole"
        assert "stroke-limited hole" in res.message and res.diagnostics["n_solves"] == 0
    # just outside the hole (the straight chain at actuator_max): planned, not refused
    tip = vgt.fk(scene, np.full((3, 3), scene.module.actuator_max)).tip
    assert sh.stroke_hole_refusal(scene, tip) is None


@pytest.mark.parametrize("scene", paper_scenes()[::3], ids=IDS[::3])
def test_the_hole_is_nearly_the_least_tip_distance_a_local_search_finds(scene):
    # scipy's L-BFGS-B on |tip| over the stroke box, from seeded starts: an independent
    # upper bound on the least |tip|, which the proved hole may not exceed, and should
    # nearly reach
    from scipy.optimize import minimize

    g, n = scene.module, scene.n_modules

    def dist(x):
        try:
            return float(np.linalg.norm(vgt.fk(scene, x.reshape(n, 3)).tip))
        except AssemblyError:
            return 1e9

    rng = np.random.default_rng(7)
    bounds = [(g.actuator_min, g.actuator_max)] * (3 * n)
    found = min(
        minimize(dist, rng.uniform(g.actuator_min, g.actuator_max, 3 * n), bounds=bounds).fun
        for _ in range(8)
    )
    hole = sh.stroke_hole(scene)
    assert hole <= found
    assert found - hole <= 0.01 * found
