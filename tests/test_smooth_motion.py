"""Smooth detours: C2 path, TOPP-RA timing with bounded jerk, no stop, judged independently.

Every sample is judged by the truss oracle (members from lengths alone) and
the oracle's own distance code; the rates by finite differences of positions
sampled from the trajectory; the duration against the closed-form bound.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import AssemblyError
from vgt.motion import margin
from vgt.motion.clearance import certify_segment
from vgt.motion.path_timing import time_path
from vgt.motion.smooth import smooth_motion
from vgt.motion.spline import ActuatorSpline
from vgt.motion.timing import time_optimal_duration
from vgt.truss import truss_members

from tests.support.margin_oracle import margins_and_gradients
from tests.support.motion_scenes import GOAL, bump, detour_scene
from tests.support.physical_oracle import segment_sdf_bruteforce
from tests.support.truss_oracle import solve_truss_chain

REL = 1e-6


@pytest.fixture(scope="module")
def scene():
    return detour_scene()


@pytest.fixture(scope="module")
def traj(scene):
    return smooth_motion(scene, scene.start_actuators, GOAL, rate_hz=50)


def oracle_clearance(scene, act):
    g = scene.module
    segs = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members().segments
    rad = scene.planner.member_radius
    floor = scene.planner.clearance + rad + 1.0
    return min(float(segment_sdf_bruteforce(ob, segs, floor).min()) for ob in scene.obstacles) - rad


def test_scene_is_a_detour_with_a_known_clear_witness(scene):
    start = scene.start_actuators
    s = np.linspace(0, 1, 201)
    line = start + s[:, None, None] * (GOAL - start)
    assert margin(scene, line).min() < 0  # the straight move collides
    assert not certify_segment(scene, start, GOAL).certified
    witness = bump(scene, s)  # ... and a clear detour exists (judged by the oracle)
    assert min(oracle_clearance(scene, q) for q in witness[::10]) > scene.planner.clearance


def test_no_interior_stop_and_near_the_bound(traj):
    assert traj.success and traj.method == "smooth"
    t = np.linspace(0, traj.duration, 4001)[1:-1]
    pos, _, _, _ = traj.at(t)
    fd = np.diff(pos.reshape(len(t), -1), axis=0) / np.diff(t)[:, None]
    speed = np.abs(fd).max(axis=1)
    interior = (t[1:] > 0.05 * traj.duration) & (t[1:] < 0.95 * traj.duration)
    assert speed[interior].min() > 1.0  # length unit / s: it never stops on the way
    lim = traj.limits
    dist = float(np.abs(GOAL - traj.actuators[0]).max())
    bound = time_optimal_duration(dist, lim.max_velocity, lim.max_acceleration, lim.max_jerk)
    assert traj.time_optimal_bound == pytest.approx(bound)
    assert traj.duration <= 1.15 * bound, traj.duration / bound


def test_stage_times_are_reported(traj):
    from vgt.motion.smooth import STAGES

    st = traj.info["stage_times_s"]
    assert set(st) == set(STAGES)
    assert all(v >= 0.0 for v in st.values()) and st["search"] > 0.0 and st["timing"] > 0.0
    assert sum(st.values()) <= traj.info["planning_time_s"] + 1e-6


def test_limits_held_by_finite_differences(traj):
    lim = traj.limits
    for dt, k, limit in ((1e-3, 1, lim.max_velocity), (2e-3, 2, lim.max_acceleration),
                         (5e-3, 3, lim.max_jerk)):  # fmt: skip
        t = np.arange(0.0, traj.duration, dt)
        pos, _, _, _ = traj.at(t)
        rate = np.diff(pos.reshape(len(t), -1), k, axis=0) / dt**k
        assert np.abs(rate).max() <= limit * (1 + REL), (k, np.abs(rate).max())
    # the table's own samples: finite differences agree with the reported velocities
    d = np.diff(traj.actuators[:-1], axis=0) / np.diff(traj.t[:-1])[:, None, None]
    mid = 0.5 * (traj.velocities[:-2] + traj.velocities[1:-1])
    assert np.abs(d - mid).max() < 0.02 * lim.max_velocity


def test_ends_stroke_and_clearance_of_every_sample_by_the_oracle(scene, traj):
    assert np.array_equal(traj.actuators[0], scene.start_actuators)
    assert np.array_equal(traj.actuators[-1], GOAL)
    assert np.abs(traj.velocities[[0, -1]]).max() < 1e-9
    lo, hi = scene.module.stroke
    assert traj.actuators.min() >= lo and traj.actuators.max() <= hi
    for q in traj.actuators:
        assert oracle_clearance(scene, q) >= scene.planner.clearance - 1e-9


def test_clearance_between_samples(scene, traj):
    """Dense evaluation between the table's samples stays above the certified margin."""
    t = np.linspace(0, traj.duration, 3001)
    pos, _, _, _ = traj.at(t)
    assert margin(scene, pos).min() >= 0
    assert traj.info["continuous_check"]["certified"]
    assert traj.info["continuous_check"]["min_certified_margin"] >= 0


def test_straight_line_timing_equals_the_jerk_limited_optimum():
    """A moving average of width a/j turns TOPP-RA's trapezoid into the optimal S-curve."""
    a, b = np.zeros(4), np.array([10.0, 61.0, -30.0, 5.0])
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length

    def path(s, order):
        s = np.atleast_1d(s)
        if order == 0:
            return a + s[:, None] * u
        return np.tile(u, (s.size, 1)) if order == 1 else np.zeros((s.size, 4))

    timing = time_path(path, length, 20.0, 40.0, 200.0)
    bound = time_optimal_duration(61.0, 20.0, 40.0, 200.0)
    assert bound <= timing.duration <= bound * 1.002
    assert max(timing.peak_ratio) <= 1.0


def test_spline_extremes_are_exact(rng):
    configs = 580 + rng.normal(0, 30, (6, 2, 3))
    sp = ActuatorSpline(configs)
    lo, hi = sp.extremes()
    s = np.linspace(0, sp.length, 200_001)
    dense = sp(s)
    assert np.allclose(lo, dense.min(axis=0), atol=1e-6)
    assert np.allclose(hi, dense.max(axis=0), atol=1e-6)
    assert np.allclose(sp(sp.knots), configs)


def test_spline_max_rate_is_the_exact_largest_slope(rng):
    """``max_rate`` over 1.1 against finite differences of the configurations on a dense
    grid (not the spline's own derivative), on a bent curve and on a straight one."""
    bent = 580 + rng.normal(0, 30, (7, 3, 3))
    line = 560 + np.linspace(0.0, 1.0, 5)[:, None, None] * rng.normal(0, 30, (1, 3, 3))
    for configs in (bent, line):
        sp = ActuatorSpline(configs)
        s = np.linspace(0.0, sp.length, 400_001)
        slope = np.abs(np.diff(sp.flat(s), axis=0) / np.diff(s)[:, None]).max()
        assert sp.max_rate() / 1.1 == pytest.approx(slope, rel=1e-6)


def test_spline_piece_extremes_are_exact_on_every_piece(rng):
    """Per piece against dense samples, on a bent curve and on one whose actuators move on a
    straight line (the pieces degenerate to lines: no root of a quadratic to take)."""
    bent = 580 + rng.normal(0, 30, (7, 3, 3))
    line = 560 + np.linspace(0.0, 1.0, 5)[:, None, None] * rng.normal(0, 30, (1, 3, 3))
    for configs in (bent, line):
        sp = ActuatorSpline(configs)
        lo, hi = sp.piece_extremes()
        for i, (a, b) in enumerate(zip(sp.knots[:-1], sp.knots[1:], strict=True)):
            dense = sp.flat(np.linspace(a, b, 20_001))
            assert np.allclose(lo[i], dense.min(axis=0), atol=1e-6)
            assert np.allclose(hi[i], dense.max(axis=0), atol=1e-6)


def test_margin_gradients_match_finite_differences(scene, rng):
    for _ in range(3):
        q = bump(scene, [rng.uniform(0.2, 0.8)])[0] + rng.normal(0, 3, (3, 3))
        _, g = margins_and_gradients(scene, q[None])
        h, fd = 1e-5, np.zeros(9)
        for j in range(9):
            e = np.zeros(9)
            e[j] = h
            up = margin(scene, (q.ravel() + e).reshape(3, 3))
            dn = margin(scene, (q.ravel() - e).reshape(3, 3))
            fd[j] = (up - dn) / (2 * h)
        assert np.allclose(g[0, 0], fd, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_capped_margins_equal_the_numpy_margins_below_the_cap(scene, rng):
    """The compiled chain model's capped margins against the numpy reference (and the cap)."""
    from vgt.motion.margin_jacobian import capped_margins
    from vgt.planning.physical.compiled_model import chain_model

    q = bump(scene, rng.uniform(0.0, 1.0, 40)) + rng.normal(0, 3, (40, 3, 3))
    ref_m, ref_g = margins_and_gradients(scene, q)
    cap = 40.0
    m, g = capped_margins(chain_model(scene), q, scene.planner.clearance, cap, True)
    below = ref_m < cap - 1e-6
    assert below.any() and (~below).any()
    np.testing.assert_allclose(m[below], ref_m[below], atol=1e-9)
    np.testing.assert_allclose(g[below], ref_g[below], atol=1e-7)
    assert np.all(m[~below] >= cap - 1e-6) and np.all(m <= cap)
    # values alone: the batched kernel, the same numbers
    values, none = capped_margins(chain_model(scene), q, scene.planner.clearance, cap, False)
    assert none is None
    np.testing.assert_allclose(values, m, atol=1e-9)
    bad = q[:3].copy()
    bad[1, 1] = [5.0, 5.0, 900.0]  # module 2 does not assemble
    for grad in (False, True):
        with pytest.raises(AssemblyError):
            capped_margins(chain_model(scene), bad, scene.planner.clearance, cap, grad)


def test_rrt_connect_fallback_is_certified_and_smoothed(scene):
    import ompl  # noqa: F401  (the test extra has it: a missing OMPL fails, not skips)

    from vgt.motion.sampling import sample_path

    path = sample_path(scene, scene.start_actuators, GOAL, time_limit=5.0)
    assert path.success and path.method == "rrt_connect"
    for a, b in zip(path.waypoints[:-1], path.waypoints[1:], strict=True):
        s = np.linspace(0, 1, 41)
        assert margin(scene, a + s[:, None, None] * (b - a)).min() >= 0
    traj = smooth_motion(scene, scene.start_actuators, GOAL, path=path, rate_hz=20)
    assert traj.success and traj.info["path_method"] == "rrt_connect"
    t = np.arange(0.0, traj.duration, 1e-3)
    pos, _, _, _ = traj.at(t)
    vel = np.diff(pos.reshape(len(t), -1), axis=0) / 1e-3
    assert np.abs(vel).max() <= traj.limits.max_velocity * (1 + REL)
    assert margin(scene, pos[::10]).min() >= 0


def test_move_with_smooth_timing(scene):
    out = vgt.motion.move(scene, vgt.fk(scene, GOAL).tip, timing="smooth", rate_hz=20)
    res, traj = out.plan, out.motion
    assert out.success and res.success and traj.success and traj.status == "ok"
    assert traj.method == "smooth"
    np.testing.assert_array_equal(traj.actuators[0], scene.start_actuators)
    np.testing.assert_allclose(traj.actuators[-1], res.actuators, atol=1e-9)
    assert traj.certified and traj.duration <= 1.15 * traj.time_optimal_bound
    with pytest.raises(vgt.InputError, match="timing"):
        vgt.motion.move(scene, vgt.fk(scene, GOAL).tip, timing="fast")


def test_failures_are_results_with_a_status(scene):
    bad = GOAL  # a small sphere on the middle of one of its top members
    member = truss_members(scene.module, bad).segments[-1]
    sc = replace(scene, obstacles=(vgt.Sphere(member.mean(axis=0), 20.0),))
    assert margin(sc, bad) < 0 <= margin(sc, sc.start_actuators)
    traj = smooth_motion(sc, sc.start_actuators, bad, raise_on_failure=False)
    assert not traj.success and traj.status == "goal_not_clear" and traj.t.size == 0
    with pytest.raises(vgt.PlanningError) as err:
        smooth_motion(sc, sc.start_actuators, bad)
    assert err.value.result.status == "goal_not_clear"


def test_curve_certificate_bound_holds_on_dense_samples(scene, traj):
    """Inside every certified interval of the curve, 12 samples stay above its lower bound."""
    from vgt.motion.curve_check import _evaluate
    from vgt.motion.smooth import fit_clear_spline

    spline, cert, _ = fit_clear_spline(scene, np.array(traj.info["waypoints"]))
    assert cert.certified and len(spline.configs) == traj.info["spline_vertices"]
    s0, s1 = cert.s[:-1], cert.s[1:]
    frac = np.linspace(0, 1, 14)[1:-1]
    s = (s0[:, None] + frac[None, :] * (s1 - s0)[:, None]).ravel()
    h = 1e-3 / spline.max_rate()
    m_dense, v_dense = _evaluate(scene, spline, s, h, spline.length)
    assert np.all(m_dense >= np.repeat(cert.lower_bound, frac.size) - 1e-9)
    v_end = np.repeat(np.maximum(cert.speed[:-1], cert.speed[1:]), frac.size)
    assert (v_dense / v_end).max() < cert.safety  # the assumption behind the bound
