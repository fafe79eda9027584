"""Motion over time: limits, exact ends, continuous clearance, time-optimality, detours."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import InputError, PlanningError
from vgt.motion import (
    StraightMove,
    certify_segment,
    clearance,
    csv_columns,
    margin,
    plan_motion,
    time_optimal_duration,
)
from vgt.motion.clearance import _evaluate

REL = 1e-6

# A clear start for the paper's arm: its mid-stroke (straight) start puts the
# first module's offset links 42 mm inside the paper's sphere (see
# test_paper_mid_stroke_start_collides); this one bends away from it.
PAPER_START = np.array(
    [[648.69107144, 498.53236976, 502.48322964], [612.88721022, 576.2264685, 580.86678605],
     [542.04283511, 581.81740278, 508.36885188]]
)  # fmt: skip
PAPER_GOAL = np.array([[573.0, 510.0, 515.0], [565.0, 630.0, 651.0], [506.0, 579.0, 598.0]])


def paper_scene():
    return vgt.paper_example()


def detour_scene():
    """A sphere sitting on the tip's path of the straight move from mid-stroke."""
    sc0 = vgt.paper_example()
    start = sc0.start_actuators
    goal = np.array([[520.0, 640, 640], [520, 640, 640], [579.1, 579.1, 579.1]])
    mid_tip = vgt.fk(sc0, 0.5 * (start + goal)).tip
    sphere = vgt.Sphere(mid_tip + np.array([150.0, 0, 0]), 150.0)
    planner = replace(sc0.planner, clearance=5.0, member_radius=10.0)
    return replace(sc0, obstacles=(sphere,), planner=planner), start, goal


def box_capsule_scene():
    sc0 = vgt.paper_example()
    obstacles = (
        vgt.Box([1200.0, -700, 0], [150.0, 150, 300]),
        vgt.Capsule([1500.0, 600, -500], [1500.0, 600, 500], 80.0),
    )
    motion = vgt.MotionLimits(max_velocity=35.0, max_acceleration=60.0, max_jerk=150.0)
    return replace(sc0, obstacles=obstacles, motion=motion)


@pytest.fixture(scope="module")
def paper_motion():
    scene = paper_scene()
    return scene, plan_motion(scene, PAPER_START, PAPER_GOAL, rate_hz=50)


@pytest.fixture(scope="module")
def detour_motion():
    scene, start, goal = detour_scene()
    return scene, plan_motion(scene, start, goal, rate_hz=100)


@pytest.fixture(scope="module")
def box_motion():
    scene = box_capsule_scene()
    goal = np.array([[640.0, 520, 600], [500, 650, 560], [600, 600, 500]])
    return scene, plan_motion(scene, scene.start_actuators, goal, rate_hz=20)


ALL = ["paper_motion", "detour_motion", "box_motion"]


# ------------------------------------------------------------------ time-optimal bound


def test_time_optimal_duration_closed_form_values():
    # 100 mm, v 20, a 40, j 200: jerk 0.2 s, constant acc 0.3 s, cruise 4.3 s
    assert time_optimal_duration(100, 20, 40, 200) == pytest.approx(5.7, abs=1e-12)
    # no cruise, no constant-acceleration phase: d = 2 j (v/j)^(3/2), T = 4 sqrt(v/j)
    v_p = 1.0
    d = 2 * 200 * (v_p / 200) ** 1.5
    assert time_optimal_duration(d, 20, 40, 200) == pytest.approx(4 * np.sqrt(v_p / 200), rel=1e-9)
    assert time_optimal_duration(0.0, 20, 40, 200) == 0.0


def test_ruckig_single_axis_matches_closed_form():
    rng = np.random.default_rng(2345)
    for _ in range(30):
        d = rng.uniform(0.01, 200)
        v, a, j = rng.uniform(1, 50), rng.uniform(1, 80), rng.uniform(5, 400)
        limits = vgt.MotionLimits(v, a, j)
        mv = StraightMove(np.array([[0.0, 0, 0]]), np.array([[d, 0, 0]]), limits)
        assert mv.duration == pytest.approx(time_optimal_duration(d, v, a, j), rel=1e-6)


# ------------------------------------------------------------------ limits and ends


def _finite_difference_rates(motion, dt):
    """Velocity, acceleration, jerk from divided differences of sampled positions.

    A k-th divided difference is a B-spline-weighted average of the k-th
    derivative, so its magnitude never exceeds the derivative's bound.
    """
    t = np.arange(0.0, motion.duration, dt)
    pos, _, _ = motion.at(t)
    p = pos.reshape(len(t), -1)
    return np.diff(p, 1, axis=0) / dt, np.diff(p, 2, axis=0) / dt**2, np.diff(p, 3, axis=0) / dt**3


@pytest.mark.parametrize("name", ALL)
def test_limits_respected_at_every_sample(name, request):
    _scene, motion = request.getfixturevalue(name)
    lim = motion.limits
    # Ruckig's own output at the table's samples
    assert np.abs(motion.velocities).max() <= lim.max_velocity * (1 + REL)
    assert np.abs(motion.accelerations).max() <= lim.max_acceleration * (1 + REL)
    assert max(mv.max_jerk_used for mv in motion.moves) <= lim.max_jerk * (1 + REL)
    # independent cross-check: divided differences of positions sampled at high rate
    vel, _, _ = _finite_difference_rates(motion, 1e-3)
    _, acc, _ = _finite_difference_rates(motion, 2e-3)
    _, _, jerk = _finite_difference_rates(motion, 5e-3)
    assert np.abs(vel).max() <= lim.max_velocity * (1 + REL)
    assert np.abs(acc).max() <= lim.max_acceleration * (1 + REL)
    assert np.abs(jerk).max() <= lim.max_jerk * (1 + REL)
    # ... and the limits are actually reached (the profile is not timid)
    assert np.abs(vel).max() > 0.5 * lim.max_velocity or np.abs(acc).max() > 0.9 * (
        lim.max_acceleration
    )
    # table samples agree with the divided differences of the table itself
    k = motion.t.size - 1  # the last interval is shorter: drop it
    dt = np.diff(motion.t[:k])
    assert np.allclose(dt, 1 / motion.rate_hz)
    fd = np.diff(motion.actuators[:k], axis=0) / dt[:, None, None]
    mid_v = 0.5 * (motion.velocities[: k - 1] + motion.velocities[1:k])
    assert np.abs(fd - mid_v).max() < 0.05 * lim.max_velocity


@pytest.mark.parametrize("name", ALL)
def test_start_and_goal_reached_exactly(name, request):
    scene, motion = request.getfixturevalue(name)
    assert np.array_equal(motion.actuators[0], motion.start)
    assert np.array_equal(motion.actuators[-1], motion.goal)
    assert motion.t[0] == 0 and motion.t[-1] == motion.duration
    assert np.all(motion.velocities[[0, -1]] == 0) and np.all(motion.accelerations[[0, -1]] == 0)
    # Ruckig itself lands on the goal (to rounding), at rest
    pos, vel, _ = motion.moves[-1]._traj.at_time(motion.moves[-1].duration)
    assert np.abs(np.array(pos) - motion.goal.ravel()).max() < 1e-9
    assert np.abs(vel).max() < 1e-9
    assert np.allclose(motion.nodes[-1], vgt.fk(scene, motion.goal).nodes, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_each_edge_is_straight_and_synchronised(name, request):
    _, motion = request.getfixturevalue(name)
    starts = motion.segment_start_times()
    for i, mv in enumerate(motion.moves):
        t = starts[i] + np.linspace(0, mv.duration, 400)
        pos, _, _ = motion.at(t)
        d = (mv.goal - mv.start).ravel()
        rel = pos.reshape(len(t), -1) - mv.start.ravel()
        s = rel @ d / (d @ d)
        assert np.abs(rel - s[:, None] * d).max() < 1e-8  # on the line: phase-synchronised
        assert np.all(np.diff(s) >= -1e-12)  # monotone: no overshoot, stroke held
        assert s[0] == pytest.approx(0, abs=1e-12) and s[-1] == pytest.approx(1, abs=1e-12)


def test_straight_duration_is_time_optimal(paper_motion):
    _, motion = paper_motion
    assert motion.method == "straight"
    # phase synchronisation: the longest move is 1-DOF time-optimal, the others follow
    assert motion.duration == pytest.approx(motion.time_optimal_bound, rel=1e-6)
    assert motion.optimality_ratio == pytest.approx(1.0, rel=1e-6)


def test_detour_duration_close_to_time_optimal(detour_motion):
    _, motion = detour_motion
    # stops at the waypoint(s) (community Ruckig has no intermediate waypoints):
    # each edge is time-optimal; the whole is within 2x of the lower bound
    for mv in motion.moves:
        dist = np.abs(mv.goal - mv.start).max()
        lim = motion.limits
        bound = time_optimal_duration(dist, lim.max_velocity, lim.max_acceleration, lim.max_jerk)
        assert mv.duration == pytest.approx(bound, rel=1e-6)
    assert 1.0 <= motion.optimality_ratio < 2.0


# ------------------------------------------------------------------ clearance


@pytest.mark.parametrize("name", ALL)
def test_continuous_clearance_check_passes(name, request):
    scene, motion = request.getfixturevalue(name)
    assert motion.certified
    assert motion.min_certified_margin >= 0
    assert np.all(motion.clearance >= scene.planner.clearance)
    lo, hi = scene.module.stroke
    assert motion.actuators.min() >= lo and motion.actuators.max() <= hi


@pytest.mark.parametrize("name", ALL)
def test_certified_bound_holds_on_dense_samples(name, request):
    """Validate the bound: 20 samples inside every certified interval stay above it."""
    scene, motion = request.getfixturevalue(name)
    for cert, a, b in zip(
        motion.certificates, motion.waypoints[:-1], motion.waypoints[1:], strict=True
    ):
        s0, s1 = cert.s[:-1], cert.s[1:]
        frac = np.linspace(0, 1, 22)[1:-1]
        s = (s0[:, None] + frac[None, :] * (s1 - s0)[:, None]).ravel()
        m_dense, v_dense = _evaluate(scene, a, b - a, s)
        lb = np.repeat(cert.lower_bound, frac.size)
        assert np.all(m_dense >= lb - 1e-9)
        assert m_dense.min() >= 0
        # the assumption behind the bound: speeds inside stay below safety * ends
        v_end = np.repeat(np.maximum(cert.speed[:-1], cert.speed[1:]), frac.size)
        ratio = (v_dense / v_end).max()
        assert ratio < cert.safety, ratio


def test_straight_move_collides_and_the_planner_goes_around(detour_motion):
    scene, motion = detour_motion
    start, goal = motion.start, motion.goal
    # independent evidence that the straight move collides: dense samples
    s = np.linspace(0, 1, 401)
    m_line = margin(scene, start + s[:, None, None] * (goal - start))
    assert m_line.min() < -50
    cert = certify_segment(scene, start, goal)
    assert not cert.certified and cert.reason == "collision"
    assert motion.method == "waypoints" and len(motion.waypoints) >= 3
    # the sampled detour stays clear of the sphere by the required clearance
    assert motion.clearance.min() >= scene.planner.clearance
    sph = scene.obstacles[0]
    assert np.linalg.norm(motion.nodes - sph.center, axis=-1).min() > sph.radius


def test_paper_mid_stroke_start_collides():
    scene = paper_scene()
    assert clearance(scene, scene.start_actuators) < 0
    with pytest.raises(PlanningError, match="start configuration is not clear"):
        plan_motion(scene, scene.start_actuators, PAPER_GOAL)


def test_no_obstacles_gives_infinite_clearance(tmp_path):
    scene = replace(vgt.paper_example(), obstacles=())
    motion = plan_motion(scene, scene.start_actuators, PAPER_GOAL, rate_hz=10)
    assert np.all(np.isinf(motion.clearance)) and motion.certified
    motion.write_json(tmp_path / "m.json")
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["rows"][0][-2] is None  # the clearance column, before self_clearance


def test_bad_input():
    scene = paper_scene()
    lo, _ = scene.module.stroke
    bad = PAPER_GOAL.copy()
    bad[1, 2] = lo - 1
    with pytest.raises(InputError, match="stroke"):
        plan_motion(scene, PAPER_START, bad)
    with pytest.raises(InputError, match="expected"):
        plan_motion(scene, PAPER_START, PAPER_GOAL[:2])
    with pytest.raises(InputError, match="rate_hz"):
        plan_motion(scene, PAPER_START, PAPER_GOAL, rate_hz=0)


def test_zero_move(paper_motion):
    scene, _ = paper_motion
    motion = plan_motion(scene, PAPER_START, PAPER_START)
    assert motion.duration == 0 and motion.t.tolist() == [0.0]
    assert np.array_equal(motion.actuators[0], PAPER_START)


# ------------------------------------------------------------------ files


def test_csv_columns_exactly_as_interface():
    assert csv_columns(2) == [
        "t", "l1_1", "l1_2", "l1_3", "l2_1", "l2_2", "l2_3",
        "x1", "y1", "z1", "x2", "y2", "z2", "clearance", "self_clearance",
    ]  # fmt: skip


def test_csv_and_json_round_trip(paper_motion, tmp_path):
    _scene, motion = paper_motion
    motion.write(tmp_path / "m.csv")
    motion.write(tmp_path / "m.json")
    with open(tmp_path / "m.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == csv_columns(3)
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (motion.t.size, 1 + 9 + 9 + 2)
    assert np.array_equal(table, motion.table())  # repr() round-trips floats exactly
    assert np.array_equal(table[-1, 1:10], motion.goal.ravel())
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["columns"] == rows[0]
    assert np.allclose(np.array(data["rows"], dtype=float), motion.table())
    assert data["continuous_check"]["certified"] is True
    assert data["duration_s"] == pytest.approx(motion.duration)
    with pytest.raises(InputError):
        motion.write(tmp_path / "m.txt")
