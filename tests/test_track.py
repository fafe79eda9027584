"""Tip-path tracking, every sample judged independently.

The paths are traced by a known clear family of configurations (forward
kinematics of a smooth actuator curve that stays clear, checked here by the
truss oracle), so a failure to follow them is the tracker's fault. Each
sample of the tracked part is judged by the truss oracle (tip, normal,
members from lengths alone) and this file's own point-to-polyline and
obstacle distance code; the rates by finite differences of positions sampled
from the trajectory.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import InputError
from vgt.motion.tracking import track

from tests.support.motion_scenes import bump, detour_scene
from tests.support.physical_oracle import segment_sdf_bruteforce
from tests.support.truss_oracle import solve_truss_chain

REL = 1e-6


def solve(scene, act):
    g = scene.module
    return solve_truss_chain(g.batten, g.longeron, g.joint_offset, act)


def polyline_distance(points, vertices):
    """Distance of points (m, 3) to a polyline and the arc length of the closest point."""
    a, b = vertices[:-1], vertices[1:]
    seg = np.linalg.norm(b - a, axis=1)
    arc0 = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    best_d = np.full(len(points), np.inf)
    best_s = np.zeros(len(points))
    for i in range(len(a)):
        u = np.clip((points - a[i]) @ (b[i] - a[i]) / seg[i] ** 2, 0, 1)
        d = np.linalg.norm(points - (a[i] + u[:, None] * (b[i] - a[i])), axis=1)
        better = d < best_d
        best_d[better], best_s[better] = d[better], arc0[i] + u[better] * seg[i]
    return best_d, best_s


def witness_path(scene, u0=0.0, k=41):
    """Tip polyline of the clear family ``bump`` (and its configurations)."""
    configs = bump(scene, np.linspace(u0, 1.0, k))
    return vgt.fk(scene, configs), configs


def judge(scene, traj, path, tol, *, every=1):
    """Oracle checks of every ``every``-th sample of the tracked part."""
    t0 = traj.info["track_start_s"]
    part = np.flatnonzero(traj.t >= t0)[::every]
    tips = np.array([solve(scene, q).nodes[-1] for q in traj.actuators[part]])
    dist, arc = polyline_distance(tips, path)
    assert dist.max() <= tol, dist.max()
    assert np.all(np.diff(arc) >= -tol), np.diff(arc).min()  # forward along the path
    lo, hi = scene.module.stroke
    assert traj.actuators.min() >= lo and traj.actuators.max() <= hi
    if scene.obstacles:
        rad = scene.planner.member_radius
        floor = scene.planner.clearance + rad + 1.0
        for q in traj.actuators[part]:
            segs = solve(scene, q).members().segments
            c = min(float(segment_sdf_bruteforce(ob, segs, floor).min()) for ob in scene.obstacles)
            assert c - rad >= scene.planner.clearance - 1e-9
    return dist, arc


def check_limits(traj, speed=None):
    lim = traj.limits
    for dt, k, limit in ((1e-3, 1, lim.max_velocity), (2e-3, 2, lim.max_acceleration),
                         (5e-3, 3, lim.max_jerk)):  # fmt: skip
        t = np.arange(0.0, traj.duration, dt)
        pos, _, _, _ = traj.at(t)
        rate = np.diff(pos.reshape(len(t), -1), k, axis=0) / dt**k
        assert np.abs(rate).max() <= limit * (1 + REL), (k, np.abs(rate).max() / limit)


@pytest.fixture(scope="module")
def free_scene():
    return replace(vgt.paper_example(), obstacles=())


@pytest.fixture(scope="module")
def free_track(free_scene):
    kin, _ = witness_path(free_scene)
    return track(free_scene, kin.tip, rate_hz=20), kin.tip


@pytest.fixture(scope="module")
def sphere_scene():
    return detour_scene()


@pytest.fixture(scope="module")
def sphere_track(sphere_scene):
    kin, configs = witness_path(sphere_scene)
    return track(sphere_scene, kin.tip, rate_hz=10), kin.tip, configs


def test_witness_family_is_clear(sphere_scene):
    _, configs = witness_path(sphere_scene, k=21)
    rad = sphere_scene.planner.member_radius
    for q in configs:
        segs = solve(sphere_scene, q).members().segments
        c = float(segment_sdf_bruteforce(sphere_scene.obstacles[0], segs, 50.0).min()) - rad
        assert c > sphere_scene.planner.clearance


def test_free_track_follows_every_sample(free_scene, free_track):
    traj, path = free_track
    assert traj.success and traj.status == "success", traj.message
    assert traj.info["track_start_s"] == 0.0  # the start tip is on the first vertex
    _, arc = judge(free_scene, traj, path, 0.1)
    assert arc[-1] == pytest.approx(traj.info["path_length"], abs=0.1)  # reaches the end
    assert np.allclose(traj.tip_error, polyline_distance(traj.tip, path)[0], atol=1e-9)
    check_limits(traj)


def test_track_clear_of_an_obstacle(sphere_scene, sphere_track):
    traj, path, _ = sphere_track
    assert traj.success, traj.message
    judge(sphere_scene, traj, path, 0.1)
    check_limits(traj)
    # continuously: dense evaluation between the table's samples
    t = np.linspace(0.0, traj.duration, 2001)
    pos, _, _, _ = traj.at(t)
    assert vgt.motion.margin(sphere_scene, pos).min() >= 0


def test_tighter_tolerance_is_held(free_scene):
    kin, _ = witness_path(free_scene, k=21)
    traj = track(free_scene, kin.tip, tolerance=0.02, rate_hz=10)
    assert traj.success, traj.message
    judge(free_scene, traj, kin.tip, 0.02, every=2)


def test_speed_option_bounds_the_tip_speed(free_scene):
    configs = bump(free_scene, np.linspace(0.0, 0.6, 13))
    path = vgt.fk(free_scene, configs).tip
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    traj = track(free_scene, path, speed=10.0, rate_hz=10)
    assert traj.success, traj.message
    t = np.arange(0.0, traj.duration, 0.01)
    pos, _, _, _ = traj.at(t)
    tips = vgt.fk(free_scene, pos).tip
    tip_speed = np.linalg.norm(np.diff(tips, axis=0), axis=1) / 0.01
    assert tip_speed.max() <= 10.0 * 1.01
    assert np.median(tip_speed) >= 0.95 * 10.0  # it does go at that speed
    assert length / 10.0 <= traj.duration <= length / 10.0 + 2.0  # ramps at both ends
    check_limits(traj)


def test_normals_are_followed(free_scene):
    kin, _ = witness_path(free_scene, k=21)
    normals = kin.rotations[:, -1, :, 0]
    traj = track(free_scene, np.hstack([kin.tip, normals]), rate_hz=10)
    assert traj.success, traj.message
    _, arc = judge(free_scene, traj, kin.tip, 0.1, every=2)
    # the oracle's end-plate normal against the path's, interpolated at the same arc length
    part = np.flatnonzero(traj.t >= traj.info["track_start_s"])[::2]
    seg = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(kin.tip, axis=0), axis=1))])
    want = np.stack([np.interp(arc, seg, normals[:, c]) for c in range(3)], axis=1)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    got = np.array([solve(free_scene, q).rotations[-1][:, 0] for q in traj.actuators[part]])
    angle = np.degrees(np.arccos(np.clip((got * want).sum(axis=1), -1, 1)))
    assert angle.max() < 1.0, angle.max()


def test_approach_move_when_the_tip_is_not_on_the_first_vertex(free_scene):
    kin, _ = witness_path(free_scene, u0=0.4, k=25)
    traj = track(free_scene, kin.tip, rate_hz=10)
    assert traj.success, traj.message
    t0 = traj.info["track_start_s"]
    assert t0 > 0
    assert np.array_equal(traj.actuators[0], free_scene.start_actuators)
    pos, vel, _, _ = traj.at([t0])
    assert np.linalg.norm(vgt.fk(free_scene, pos[0]).tip - kin.tip[0]) <= 0.1
    assert np.abs(vel).max() < 1e-6  # the move ends at rest, the track starts from rest
    judge(free_scene, traj, kin.tip, 0.1, every=2)
    check_limits(traj)


def test_path_leaving_the_reach_is_an_honest_failure(free_scene):
    kin, _ = witness_path(free_scene, k=21)
    tip = kin.tip
    far = tip[-1] + 2000.0 * (tip[-1] - tip[-2]) / np.linalg.norm(tip[-1] - tip[-2])
    path = np.vstack([tip, far])
    traj = track(free_scene, path, rate_hz=10)
    assert not traj.success and traj.status == "unreachable"
    fail = traj.info["failure"]
    base = float(np.linalg.norm(np.diff(tip, axis=0), axis=1).sum())
    assert base <= fail["arc_length"] < base + 2000.0
    assert fail["why"]
    assert "arc length" in traj.message
    # the part that worked: within tolerance, forward, within the limits
    assert traj.info["arc_length_done"] > 0.5 * base
    judge(free_scene, traj, path, 0.1, every=3)
    check_limits(traj)


def test_path_through_an_obstacle_is_an_honest_failure(free_scene):
    kin, _ = witness_path(free_scene, k=21)
    # a sphere around the 12th vertex, larger than the end plate: the top battens must hit it
    sphere = vgt.Sphere(kin.tip[12], 300.0)
    scene = replace(free_scene, obstacles=(sphere,))
    seg = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(kin.tip, axis=0), axis=1))])
    start_clear = vgt.motion.margin(scene, scene.start_actuators) >= 0
    traj = track(scene, kin.tip, rate_hz=10)
    assert not traj.success and traj.status in ("blocked", "unreachable")
    assert traj.info["failure"]["arc_length"] < seg[12]
    assert np.all(traj.clearance >= 0) or not start_clear


def test_files(free_track, tmp_path):
    traj, path = free_track
    traj.write_csv(tmp_path / "t.csv")
    traj.write_json(tmp_path / "t.json")
    with open(tmp_path / "t.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == [*vgt.motion.csv_columns(3), "tip_error"]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (traj.t.size, 1 + 9 + 9 + 2 + 1)
    assert np.allclose(table[:, -1], polyline_distance(table[:, 16:19], path)[0], atol=1e-9)
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["success"] is True and data["status"] == "success"
    assert np.allclose(data["path"], path)
    # viewer contract: t, actuators and path
    assert traj.t.shape == (traj.actuators.shape[0],) and traj.path.shape == path.shape


def test_bad_paths(free_scene):
    with pytest.raises(InputError, match="path"):
        track(free_scene, np.zeros((5, 4)))
    with pytest.raises(InputError, match="repeats"):
        track(free_scene, [[0, 0, 0], [0, 0, 0], [1, 0, 0]])
    with pytest.raises(InputError, match="tolerance"):
        track(free_scene, [[0, 0, 0], [1, 0, 0]], tolerance=0)
    with pytest.raises(InputError, match="finite"):
        track(free_scene, [[0, 0, np.nan], [1, 0, 0]])


def test_sharp_corner_is_turned_at_rest(free_scene):
    tip0 = vgt.fk(free_scene, free_scene.start_actuators).tip
    corner = tip0 + np.array([0.0, 150.0, 0.0])
    path = np.array([tip0, corner, corner + np.array([0.0, 0.0, 150.0])])  # a right angle
    traj = track(free_scene, path, rate_hz=10)
    assert traj.success, traj.message
    assert traj.info["corner_stops"] == 1
    judge(free_scene, traj, path, 0.1, every=2)
    check_limits(traj)
    # at rest with the tip on the corner, moving on both legs
    (t_stop,) = traj.info["corner_stop_times_s"]
    t0 = traj.info["track_start_s"]
    pos, vel, _, _ = traj.at([t_stop, 0.5 * (t0 + t_stop), 0.5 * (t_stop + traj.duration)])
    assert np.linalg.norm(vgt.fk(free_scene, pos[0]).tip - corner) <= 0.1
    assert np.abs(vel[0]).max() < 1e-9
    assert np.abs(vel[1]).max() > 1.0 and np.abs(vel[2]).max() > 1.0


def _curled(n: int, bends) -> tuple:
    """``n`` paper modules curled alike (every module bent by ``bend``), the scene starting on
    the first: (scene with member radius 5, clearance 2, no obstacle; configurations)."""
    base = vgt.paper_example()
    g = base.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    configs = np.array([np.tile([mid + b * half, mid - b * half, mid - b * half], (n, 1))
                        for b in bends])  # fmt: skip
    scene = replace(
        base, n_modules=n, obstacles=(),
        paper=replace(base.paper, weights=float(base.paper.weights[0])),
        planner=replace(base.planner, member_radius=5.0, clearance=2.0, start=configs[0]),
    )  # fmt: skip
    return scene, configs


def _own(scene, act, truss=False) -> float:
    """Least self pair surface distance (tests/support/self_oracle), on the library's joints or
    (``truss``) on the truss oracle's, rebuilt from member lengths alone."""
    from vgt.chain import chain_fk
    from vgt.truss import member_table, world_joints

    from tests.support.self_oracle import self_minimum

    g, rad = scene.module, scene.planner.member_radius
    if truss:
        members = solve(scene, act).members()
        module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
        points = members.segments.reshape(-1, 3)
        return self_minimum(points, np.arange(len(points)).reshape(-1, 2), module, rad)[0]
    table = member_table(scene.n_modules, g.joint_offset > 0)
    return self_minimum(world_joints(g, chain_fk(g, act))[0], table.ends, table.module, rad)[0]


@pytest.mark.parametrize("last_bend", [0.47, 0.4745])
def test_thirty_modules_curled_past_their_own_base_stay_clear_of_themselves(last_bend):
    """Thirty modules curled into a loop, the tip led along the loop's tips to its own base
    (to within about 270, and at 0.4745 to 13 of it, where the loop meets itself): every
    sample keeps the self-clearance by the tests' own pair distances (the nearest also on the
    truss oracle's members), and the tip follows the path; the second path is tracked or ends
    in an honest failure, never in a sample that passes through the arm."""
    sc, configs = _curled(30, np.linspace(0.44, last_bend, 9))
    path = vgt.fk(sc, configs).tip
    traj = track(sc, path, rate_hz=10)
    need = sc.planner.required_self_clearance
    own = np.array([_own(sc, q) for q in traj.actuators])
    assert own.min() >= need - 1e-9, own.min()
    for k in np.argsort(own)[:2]:
        assert _own(sc, traj.actuators[k], truss=True) >= need - 1e-9
    np.testing.assert_allclose(traj.self_clearance, own, rtol=1e-9, atol=1e-9)
    if last_bend == 0.47:
        assert traj.success, traj.message
        judge(sc, traj, path, 0.1)
        tips = vgt.fk(sc, traj.actuators).tip
        assert np.linalg.norm(tips, axis=1).min() < 300.0  # it passed near its own base
        check_limits(traj)
    else:
        assert traj.success or traj.status in ("blocked", "unreachable", "tolerance")
        judge(sc, traj, path, 0.1)
