"""The compiled detour search (vgt.kernels.detour), judged by independent oracles.

Margins against the truss oracle (members from lengths alone), the brute-force
signed distances and the numpy self-distance oracle; the edge certificate
against a dense sampling by those oracles (where it says clear, nothing
violates) and against the numpy certificate of ``vgt.motion.clearance``
(the same bound: the same breakpoints); an edge through an obstacle is
refused; the search's paths are certified and judged densely by the oracles.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.kernels import detour as kdetour
from vgt.motion.clearance import certify_segment, sample_clearances
from vgt.motion.detour import (
    compiled_checker,
    edge_certificate,
    find_detour,
    optimise_waypoints,
)

from benchmarks.bench_motion import chain_case
from tests.support.motion_scenes import GOAL, detour_scene
from tests.support.physical_oracle import segment_sdf_bruteforce
from tests.support.self_oracle import self_minimum
from tests.support.truss_oracle import solve_truss_chain


def oracle_margin(scene, act) -> float:
    """``min(m, (sigma - need_self) / 2)`` from the oracle truss and oracle distances."""
    g, plan = scene.module, scene.planner
    members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
    seg = members.segments
    m = np.inf
    for ob in scene.obstacles:
        m = min(m, float(segment_sdf_bruteforce(ob, seg).min()) - plan.member_radius)
    m -= plan.clearance
    module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
    points = seg.reshape(-1, 3)
    ends = np.arange(points.shape[0]).reshape(-1, 2)
    own = self_minimum(points, ends, module, plan.member_radius)[0]
    return min(m, 0.5 * (own - plan.required_self_clearance))


@pytest.fixture(scope="module")
def chain3():
    return chain_case(3, 3)


@pytest.fixture(scope="module")
def chain5():
    return chain_case(5, 2)


def test_margins_equal_the_oracles(chain3, chain5):
    rng = np.random.default_rng(4)
    for scene, start, goal in (chain3, chain5):
        checker = compiled_checker(scene)
        s = rng.uniform(0, 1, 6)
        q = start + s[:, None, None] * (goal - start) + rng.uniform(-25, 25, (6, *start.shape))
        got = checker.margins(np.ascontiguousarray(q))
        want = [oracle_margin(scene, x) for x in q]
        np.testing.assert_allclose(got, want, atol=1e-6)
        # the two clearances alone: the numbers of the numpy measurement, to the last bit
        clear, own = checker.clearances(np.ascontiguousarray(q))
        np_clear, np_own = sample_clearances(scene, q)
        np.testing.assert_array_equal(clear, np_clear)
        np.testing.assert_array_equal(own, np_own)
    assert (got < 0).any() or (np.asarray(want) >= 0).all()  # signs agree, both ways


def test_margin_speeds_equal_the_oracles(chain3, chain5):
    rng = np.random.default_rng(9)
    for scene, start, goal in (chain3, chain5):
        checker = compiled_checker(scene)
        g = scene.module
        s = rng.uniform(0, 1, 5)
        q = start + s[:, None, None] * (goal - start) + rng.uniform(-25, 25, (5, *start.shape))
        dq = rng.uniform(-1, 1, q.shape)
        width = rng.uniform(1e-3, 2e-3, 5)
        hi, lo = q + 0.5 * width[:, None, None] * dq, q - 0.5 * width[:, None, None] * dq
        c = np.ascontiguousarray
        m, v = checker.margin_speeds(c(q), c(hi), c(lo), width)
        np.testing.assert_allclose(m, [oracle_margin(scene, x) for x in q], atol=1e-6)
        for k in range(5):
            a = solve_truss_chain(g.batten, g.longeron, g.joint_offset, hi[k]).members().segments
            b = solve_truss_chain(g.batten, g.longeron, g.joint_offset, lo[k]).members().segments
            want = np.linalg.norm((a - b) / width[k], axis=-1).max()
            assert v[k] == pytest.approx(want, rel=1e-6)
    with pytest.raises(ValueError, match="width"):
        checker.margin_speeds(c(q), c(hi), c(lo), width[:2])


def test_curve_certificate_on_the_checker_equals_the_numpy_one(chain3):
    from vgt.motion.spline import ActuatorSpline

    scene, start, goal = chain3
    found = find_detour(scene, start, goal)
    spline = ActuatorSpline(found.waypoints)
    got = spline.certify(scene, checker=compiled_checker(scene))
    want = spline.certify(scene)
    assert got.reason == want.reason
    np.testing.assert_allclose(got.s, want.s, rtol=0, atol=0)
    np.testing.assert_allclose(got.sample_margin, want.sample_margin, atol=1e-9)
    np.testing.assert_allclose(got.speed, want.speed, rtol=1e-9)


def test_self_margin_of_a_curled_arm_equals_the_oracle():
    base = vgt.paper_example()
    paper = replace(base.paper, weights=float(base.paper.weights[0]))
    sc = replace(base, n_modules=5, paper=paper, obstacles=(),
                 planner=replace(base.planner, member_radius=5.0, clearance=2.0))  # fmt: skip
    g = sc.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    act = np.tile([mid + 0.9 * half, mid - 0.9 * half, mid - 0.9 * half], (5, 1))
    got = compiled_checker(sc).margins(act[None])[0]
    assert np.isfinite(got)
    assert got == pytest.approx(oracle_margin(sc, act), abs=1e-7)


def test_certificate_has_the_breakpoints_of_the_numpy_certificate(chain3):
    scene, start, goal = chain3
    checker = compiled_checker(scene)
    rng = np.random.default_rng(1)
    for _ in range(4):
        w = 0.5 * (start + goal) + rng.uniform(-40, 40, start.shape)
        for a, b in ((start, w), (w, goal)):
            got = edge_certificate(checker, a, b)
            want = certify_segment(scene, a, b)
            assert got.reason == want.reason
            if want.certified:
                np.testing.assert_allclose(got.s, want.s, rtol=0, atol=0)
                np.testing.assert_allclose(got.sample_margin, want.sample_margin, atol=1e-9)
                np.testing.assert_allclose(got.speed, want.speed, rtol=1e-9)
                np.testing.assert_allclose(got.lower_bound, want.lower_bound, atol=1e-9)


def test_certified_edges_are_clear_on_dense_oracle_samples():
    scene = detour_scene()
    checker = compiled_checker(scene)
    start = scene.start_actuators
    result = find_detour(scene, start, GOAL)
    assert result.success and result.method == "waypoints"
    for (a, b), cert in zip(itertools.pairwise(result.waypoints), result.certificates, strict=True):
        assert cert.certified and cert.min_lower_bound >= 0
        again = edge_certificate(checker, a, b)
        assert again.certified
        for s in np.linspace(0.0, 1.0, 41):
            assert oracle_margin(scene, a + s * (b - a)) >= -1e-9
        # and each certified interval's lower bound holds between its breakpoints
        s_mid = 0.5 * (cert.s[:-1] + cert.s[1:])
        m_mid = checker.margins(np.ascontiguousarray(a + s_mid[:, None, None] * (b - a)))
        assert np.all(m_mid >= cert.lower_bound - 1e-9)


def test_an_edge_through_an_obstacle_is_refused():
    scene = detour_scene((0.0, -120.0, 0.0))
    checker = compiled_checker(scene)
    start = scene.start_actuators
    dense = [oracle_margin(scene, start + x * (GOAL - start)) for x in np.linspace(0, 1, 21)]
    assert min(dense) < 0  # the straight move collides (oracle)
    cert = edge_certificate(checker, start, GOAL)
    assert not cert.certified and cert.reason == "collision"
    code = checker.certify(start, GOAL, 0.0, 1.5)[0]
    assert kdetour.REASONS[code] == "collision"
    # an edge grazing within the buffer is refused with it, accepted without
    clear = find_detour(scene, start, GOAL).waypoints
    a, b = clear[0], clear[1]
    low = edge_certificate(checker, a, b).min_lower_bound
    assert kdetour.REASONS[checker.certify(a, b, 0.0)[0]] == "certified"
    margins = checker.margins(np.ascontiguousarray(np.stack([a, b])))
    assert kdetour.REASONS[checker.certify(a, b, float(margins.min()) + 1.0)[0]] == "collision"
    assert low >= 0
    # an end outside the stroke
    lo, _ = scene.module.stroke
    bad = start.copy()
    bad[0, 0] = lo - 1.0
    assert edge_certificate(checker, bad, GOAL).reason == "stroke"


def test_search_is_deterministic_and_keeps_its_cone(chain5):
    scene, start, goal = chain5
    checker = compiled_checker(scene)
    a, b = np.ascontiguousarray(start), np.ascontiguousarray(goal)
    first = checker.plan(a, b, 7, step=40.0, buffer=2.0, factors=(3.0,), max_nodes=2000)
    again = checker.plan(a, b, 7, step=40.0, buffer=2.0, factors=(3.0,), max_nodes=2000)
    assert first[0] == kdetour.PLAN_FOUND
    np.testing.assert_array_equal(first[1], again[1])
    wp = first[1]
    np.testing.assert_array_equal(wp[0], start)
    np.testing.assert_array_equal(wp[-1], goal)
    length = np.abs(np.diff(wp, axis=0)).reshape(len(wp) - 1, -1).max(axis=1).sum()
    assert length <= 3.0 * np.abs(goal - start).max() * (1 + 1e-9)
    lo, hi = scene.module.stroke
    assert wp.min() >= lo and wp.max() <= hi
    for p, q in itertools.pairwise(wp):
        assert checker.certify(np.ascontiguousarray(p), np.ascontiguousarray(q), 2.0)[0] == 0
        for s in np.linspace(0.0, 1.0, 9):
            assert oracle_margin(scene, p + s * (q - p)) >= 2.0 - 1e-6


def test_bad_input_raises_naming_the_argument(chain3):
    scene, start, goal = chain3
    checker = compiled_checker(scene)
    with pytest.raises(ValueError, match="act"):
        checker.margins(np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="step"):
        checker.plan(start, goal, step=0.0)
    with pytest.raises(ValueError, match="buffer"):
        checker.plan(start, goal, buffer=-1.0)
    with pytest.raises(ValueError, match="qa, qb"):
        checker.certify(start[:2], goal)
    from tests.test_compiled_model import Blob  # a shape with its own distances only

    with pytest.raises(vgt.InputError, match=r"scene\.obstacles\[0\].*Blob"):
        compiled_checker(replace(scene, obstacles=(Blob(np.zeros(3), 1.0),)))


def _max_norm_length(wp) -> float:
    return float(np.abs(np.diff(wp, axis=0)).reshape(len(wp) - 1, -1).max(axis=1).sum())


@pytest.mark.parametrize("n, count", [(6, 1), (5, 2)])
def test_waypoint_optimisation_shortens_and_stays_clear_by_the_oracle(n, count):
    """From a seed's certified detour: shorter, not below the triangle inequality's bound,
    ends kept, in the stroke, and clear on dense oracle samples of every edge."""
    scene, start, goal = chain_case(n, count)
    checker = compiled_checker(scene)
    found = find_detour(scene, start, goal, polish=0, tries=1)
    assert found.success and found.method == "waypoints"
    before = _max_norm_length(found.waypoints)
    out = optimise_waypoints(scene, checker, found.waypoints, 0.01 * scene.module.batten)
    wp = out.waypoints
    straight = float(np.abs(goal - start).max())  # no polyline is shorter (triangle inequality)
    after = _max_norm_length(wp)
    assert after == pytest.approx(out.length, rel=1e-12)
    assert straight * (1 - 1e-9) <= after < 0.95 * before
    np.testing.assert_array_equal(wp[0], start)
    np.testing.assert_array_equal(wp[-1], goal)
    lo, hi = scene.module.stroke
    assert wp.min() >= lo and wp.max() <= hi
    assert len(out.certificates) == len(wp) - 1
    for a, b in itertools.pairwise(wp):
        for s in np.linspace(0.0, 1.0, 61):
            assert oracle_margin(scene, a + s * (b - a)) >= -1e-9


def test_waypoint_optimisation_reaches_the_straight_length_where_the_path_allows():
    """n = 6, one sphere: a detour no longer (max-norm) than the straight move exists (a
    non-dominant actuator steers around); the optimisation ends within 1 % of that bound."""
    scene, start, goal = chain_case(6, 1)
    checker = compiled_checker(scene)
    found = find_detour(scene, start, goal, polish=0, tries=1)
    out = optimise_waypoints(scene, checker, found.waypoints, 0.01 * scene.module.batten)
    assert out.length <= 1.01 * float(np.abs(goal - start).max())


def test_waypoint_optimisation_refuses_a_polyline_without_waypoints(chain3):
    scene, start, goal = chain3
    with pytest.raises(vgt.errors.InputError, match="waypoints"):
        optimise_waypoints(scene, compiled_checker(scene), np.stack([start, goal]), 1.0)


def test_waypoint_problem_margin_jacobian_equals_central_differences():
    from vgt.motion.detour import _Problem

    scene, start, goal = chain_case(5, 3)
    wp = find_detour(scene, start, goal, polish=0, tries=1).waypoints
    lo, hi = scene.module.stroke
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    k = len(wp) - 2
    prob = _Problem(scene, (start - mid) / half, (goal - mid) / half, k, 6, 1.0, mid, half,
                    0.3 * scene.module.batten, smooth=0.3)  # fmt: skip
    x = np.concatenate([((wp[1:-1] - mid) / half).ravel(), np.ones(k + 1)])
    jac = prob.margins(x, True)[1]
    h, fd = 1e-6, np.zeros_like(jac)
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        prob._last = (None, None)
        up = prob.margins(x + e, False)[0]
        prob._last = (None, None)
        fd[:, j] = (up - prob.margins(x - e, False)[0]) / (2 * h)
    assert np.abs(jac).max() > 1.0
    np.testing.assert_allclose(jac, fd, atol=1e-5 * np.abs(jac).max())
    # and the objective's gradient, the turns included
    g = prob.objective_grad(x)
    obj = prob.objective
    fd_obj = [(obj(x + h * u) - obj(x - h * u)) / (2 * h) for u in np.eye(x.size)]
    np.testing.assert_allclose(g, fd_obj, atol=1e-6)


def oracle_obstacle_margins(scene, act) -> np.ndarray:
    """Per obstacle ``min d - r - need`` of the oracle truss (members from lengths alone)."""
    g, plan = scene.module, scene.planner
    seg = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members().segments
    return np.array([float(segment_sdf_bruteforce(ob, seg).min()) for ob in scene.obstacles]) - (
        plan.member_radius + plan.clearance
    )


def test_batched_margin_jacobians_equal_the_oracle_differences_and_the_model():
    """``capped_margin_jacobians``: the values of the oracle below the cap (the cap above),
    the gradients by central differences of the numpy margins, and the per-sample chain
    model's rows (the former Python Jacobian, one model call a sample)."""
    from vgt.planning.physical.compiled_model import chain_model

    from tests.support.margin_oracle import margins_and_gradients

    scene, start, goal = chain_case(5, 3)
    model = chain_model(scene)
    need, cap = scene.planner.clearance, 0.3 * scene.module.batten
    rng = np.random.default_rng(11)
    s = rng.uniform(0, 1, 12)
    q = start + s[:, None, None] * (goal - start) + rng.uniform(-20, 20, (12, *start.shape))
    n_obs = len(scene.obstacles)
    m, g = np.empty((12, n_obs)), np.empty((12, n_obs, q[0].size))
    failed = kdetour.capped_margin_jacobians(
        model.kernel_model, np.ascontiguousarray(q.reshape(12, -1)), need, model.rho, cap, m, g
    )
    assert failed.size == 0
    below = m < cap
    assert below.sum() >= 6 and (~below).any()
    for c, x in enumerate(q):
        want = oracle_obstacle_margins(scene, x)
        np.testing.assert_allclose(m[c][below[c]], want[below[c]], atol=1e-6)
        assert np.all(want[~below[c]] >= cap - 1e-6)
        np.testing.assert_array_equal(g[c][~below[c]], 0.0)
        # the chain model's rows at this sample: each obstacle's closest pair
        pt = model.evaluate(x.ravel(), need, cap)
        for o in np.flatnonzero(below[c]):
            rows = np.flatnonzero(pt.pairs[:, 0] == o)
            e = rows[np.argmin(pt.clearance[rows])]
            np.testing.assert_allclose(g[c, o], pt.clearance_jacobian[e], atol=1e-10)
            # central differences of the numpy margins (chain_fk, numpy distances)
            h, du = 1e-5, np.eye(x.size)
            up = margins_and_gradients(scene, x + h * du.reshape(-1, *x.shape))[0]
            dn = margins_and_gradients(scene, x - h * du.reshape(-1, *x.shape))[0]
            fd = (up[:, o] - dn[:, o]) / (2 * h)
            np.testing.assert_allclose(g[c, o], fd, atol=1e-5 * max(1.0, np.abs(fd).max()))
    # values alone: the same numbers, no gradient written
    m2 = np.empty_like(m)
    kdetour.capped_margin_jacobians(
        model.kernel_model, np.ascontiguousarray(q.reshape(12, -1)), need, model.rho, cap, m2, None
    )
    np.testing.assert_array_equal(m2, m)
    with pytest.raises(ValueError, match="out"):
        kdetour.capped_margin_jacobians(
            model.kernel_model, np.ascontiguousarray(q.reshape(12, -1)), need, model.rho, cap,
            np.empty((3, n_obs)), None,
        )  # fmt: skip


@pytest.mark.parametrize("n, count", [(4, 1), (3, 1)])
def test_daqp_sqp_reaches_the_slsqp_objective(n, count):
    """The waypoint optimisation's SQP on DAQP against scipy's SLSQP from the same detour:
    an objective (length, spread, turns) within 1 % of SLSQP's, clear by the oracle."""
    from vgt.motion.detour import _Problem

    scene, start, goal = chain_case(n, count)
    checker = compiled_checker(scene)
    found = find_detour(scene, start, goal, polish=0, tries=1)
    lo, hi = scene.module.stroke
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    values = {}
    for solver in ("slsqp", "daqp"):
        out = optimise_waypoints(
            scene, checker, found.waypoints, 0.01 * scene.module.batten, solver=solver
        )
        wp = out.waypoints
        assert len(out.certificates) == len(wp) - 1
        prob = _Problem(scene, (start - mid) / half, (goal - mid) / half, len(wp) - 2, 8, 0.0,
                        mid, half, smooth=0.3)  # fmt: skip
        values[solver] = prob.cost((wp - mid) / half)
        for a, b in itertools.pairwise(wp):
            for s in np.linspace(0.0, 1.0, 31):
                assert oracle_margin(scene, a + s * (b - a)) >= -1e-9
    assert values["daqp"] <= 1.01 * values["slsqp"]
    with pytest.raises(vgt.errors.InputError, match="solver"):
        optimise_waypoints(scene, checker, found.waypoints, 1.0, solver="cobyla")


def test_lazy_search_stops_at_the_first_seed_that_scores_within_accept():
    """``lazy``: one search when the first seed's (optimised) detour scores within
    ``accept``, otherwise searches until ``enough`` detours are found (or ``tries``
    searches); the result is certified and clear by the oracle."""
    scene, start, goal = chain_case(6, 1)
    reach = float(np.abs(goal - start).max())
    calls = []

    def score(wp):
        calls.append(len(wp))
        return _max_norm_length(wp)

    quick = find_detour(scene, start, goal, score=score, accept=1.2 * reach)
    assert quick.success and quick.attempts == 1 and len(calls) == 1
    assert _max_norm_length(quick.waypoints) <= 1.2 * reach
    full = find_detour(scene, start, goal, score=score, accept=0.5 * reach)  # never within
    assert full.success and full.attempts == 2  # enough = 2 detours found
    every = find_detour(scene, start, goal, score=score, accept=0.5 * reach, enough=3)
    assert every.success and every.attempts == 3
    eager = find_detour(scene, start, goal, score=score, accept=1.2 * reach, lazy=False)
    assert eager.success and eager.attempts == 2
    for res in (quick, full, every, eager):
        assert all(c.certified for c in res.certificates)
        for a, b in itertools.pairwise(res.waypoints):
            for s in np.linspace(0.0, 1.0, 21):
                assert oracle_margin(scene, a + s * (b - a)) >= -1e-9
