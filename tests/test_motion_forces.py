"""The actuator force limit along motions and tracks, judged by virtual work on the truss oracle.

The forces are recomputed here by the truss oracle (``tests/support/force_oracle.py``),
never by ``vgt.loads``: at the samples, at the reported times of an overload, and on
a dense grid of the motion's continuous form between sparse samples.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import vgt
from vgt.motion import plan_motion, smooth_motion

from tests.support.force_oracle import oracle_forces

GEOM = vgt.paper_example().module
LOAD = [0.0, 0.0, -2000.0]
# a straight move in actuator space whose largest force is in its middle (2.5 % above its ends)
A = np.array([[521.0, 609.0, 607.0], [533.0, 638.0, 615.0], [525.0, 626.0, 548.0]])
B = np.array([[572.0, 528.0, 568.0], [617.0, 584.0, 520.0], [552.0, 581.0, 568.0]])


def _scene(force_max: float | None) -> vgt.Scene:
    return vgt.Scene(GEOM, 3, loads=vgt.Loads(tip_force=LOAD, actuator_force_max=force_max))


def _worst(scene, q) -> tuple[int, int, float]:
    f = oracle_forces(scene, q)
    i, k = np.unravel_index(int(np.argmax(np.abs(f))), f.shape)
    return int(i), int(k), float(f[i, k])


def test_sample_margins_are_the_oracles_and_the_move_is_certified_below_the_limit():
    probe = _scene(1.0e9)
    dense = np.linspace(0.0, 1.0, 11)
    peak = max(abs(_worst(probe, A + s * (B - A))[2]) for s in dense)
    scene = _scene(1.04 * peak)  # 4 % above the largest force on a dense grid of the line
    motion = plan_motion(scene, A, B, rate_hz=2.0)
    assert motion.success and motion.status == "ok"
    assert motion.force_check is not None and motion.force_check.certified
    assert motion.force_margin.shape == motion.t.shape
    for k in range(0, motion.t.size, 4):
        expect = 1.04 * peak - np.abs(oracle_forces(scene, motion.actuators[k])).max()
        assert motion.force_margin[k] == pytest.approx(expect, abs=1e-5 * peak)
    assert motion.force_check.min_lower_bound <= motion.force_margin.min()
    assert motion.force_check.min_lower_bound > 0


def test_an_overload_between_sparse_samples_is_found_and_named():
    free = plan_motion(_scene(1.0e9), A, B, rate_hz=0.1)
    sampled = max(np.abs(oracle_forces(_scene(1.0e9), q)).max() for q in free.actuators)
    dense_t = np.linspace(0.0, free.duration, 13)
    pos, _, _ = free.at(dense_t)
    dense = np.array([np.abs(oracle_forces(_scene(1.0e9), q)).max() for q in pos])
    assert dense.max() > sampled + 20.0  # the design: the peak falls between the samples
    limit = 0.5 * (sampled + dense.max())
    scene = _scene(limit)
    motion = plan_motion(scene, A, B, rate_hz=0.1, raise_on_failure=False)
    assert not motion.success and motion.status == "force_violation"
    check = motion.force_check
    assert check.reason == "overload" and "between samples" in check.message
    assert motion.force_margin.min() > 0  # every sample is within the limit
    at, _, _ = motion.at([check.worst_time])
    i, k, f = _worst(scene, at[0])
    assert abs(f) > limit  # the oracle agrees: overloaded at the reported time
    assert f"module {i + 1} actuator l{k + 1}" in motion.message
    assert f"{check.worst_time:.6g} s" in motion.message
    with pytest.raises(vgt.errors.PlanningError):
        plan_motion(scene, A, B, rate_hz=0.1)


def test_an_overloaded_sample_is_named_with_its_time_and_excess():
    free = _scene(1.0e9)
    peak = max(np.abs(oracle_forces(free, A + s * (B - A))).max() for s in (0.4, 0.5, 0.6))
    limit = 0.5 * (peak + max(abs(_worst(free, A)[2]), abs(_worst(free, B)[2])))
    motion = plan_motion(_scene(limit), A, B, rate_hz=20.0, raise_on_failure=False)
    assert motion.status == "force_violation" and motion.force_check.reason == "overload"
    k = int(np.argmin(motion.force_margin))
    i, j, f = _worst(_scene(limit), motion.actuators[k])
    assert abs(f) > limit
    assert f"at t = {motion.t[k]:.6g} s module {i + 1} actuator l{j + 1}" in motion.message
    assert float(motion.message.rsplit(" by ", 1)[1]) == pytest.approx(abs(f) - limit, rel=1e-3)


@pytest.mark.parametrize("which", ["start", "goal"])
def test_an_overloaded_start_or_goal_is_refused(which):
    # B carries the larger force: the limit lies between A's and B's largest
    i, k, f = _worst(_scene(1.0e9), B)
    assert np.abs(oracle_forces(_scene(1.0e9), A)).max() < abs(f) - 10.0
    start, goal = (B, A) if which == "start" else (A, B)
    scene = _scene(abs(f) - 10.0)
    motion = plan_motion(scene, start, goal, raise_on_failure=False)
    assert motion.status == f"{which}_overloaded" and motion.t.size == 0
    assert f"module {i + 1} actuator l{k + 1}" in motion.message
    smooth = smooth_motion(scene, start, goal, raise_on_failure=False)
    assert smooth.status == f"{which}_overloaded"


def test_the_force_margin_column_comes_only_with_a_limit(tmp_path):
    limited = plan_motion(_scene(2.0e4), A, B, rate_hz=5.0)
    cols = limited.columns()
    assert cols[-3:] == ["clearance", "self_clearance", "force_margin"]
    assert limited.table().shape == (limited.t.size, len(cols))
    limited.write_csv(tmp_path / "m.csv")
    header = (tmp_path / "m.csv").read_text().splitlines()[0].split(",")
    assert header == cols
    data = limited.to_dict()
    assert data["min_force_margin"] == pytest.approx(limited.force_margin.min())
    assert data["force_check"]["certified"] is True
    json.dumps(data)
    plain = plan_motion(vgt.Scene(GEOM, 3), A, B, rate_hz=5.0)
    assert plain.columns()[-1] == "self_clearance" and "min_force_margin" not in plain.to_dict()
    unlimited = plan_motion(vgt.Scene(GEOM, 3, loads=vgt.Loads(tip_force=LOAD)), A, B)
    assert unlimited.force_margin is None and unlimited.columns()[-1] == "self_clearance"


def test_a_smooth_move_that_overloads_is_no_success():
    free = smooth_motion(_scene(1.0e9), A, B, rate_hz=0.1)
    sampled = max(np.abs(oracle_forces(_scene(1.0e9), q)).max() for q in free.actuators)
    pos = free.at(np.linspace(0.0, free.duration, 13))[0]
    dense = np.array([np.abs(oracle_forces(_scene(1.0e9), q)).max() for q in pos])
    limit = 0.5 * (max(sampled, dense[0], dense[-1]) + dense.max())
    traj = smooth_motion(_scene(limit), A, B, rate_hz=0.1, raise_on_failure=False)
    assert not traj.success and traj.status == "force_violation"
    at = traj.at([traj.force_check.worst_time])[0][0]
    assert np.abs(oracle_forces(_scene(limit), at)).max() > limit
    assert traj.columns()[-1] == "force_margin"
    ok = smooth_motion(_scene(1.04 * dense.max()), A, B, rate_hz=0.1)
    assert ok.success and ok.force_check.certified


def test_a_track_that_overloads_is_no_success_and_says_when():
    from vgt.motion.tracking import track

    from tests.support.motion_scenes import bump

    free = _scene(1.0e9)
    tip = vgt.fk(free, bump(free, np.linspace(0.0, 1.0, 41))).tip
    base = track(free, tip, rate_hz=10)
    assert base.success
    k = int(np.argmin(base.force_margin))
    peak = np.abs(oracle_forces(free, base.actuators[k])).max()
    first = np.abs(oracle_forces(free, base.actuators[0])).max()
    assert peak > first + 20.0  # the design: the largest force is not at the start
    limit = 0.5 * (peak + first)
    traj = track(_scene(limit), tip, rate_hz=10)
    assert not traj.success and traj.status == "force_violation"
    assert traj.force_margin.shape == traj.t.shape and traj.columns()[-2:] == [
        "force_margin",
        "tip_error",
    ]
    check = traj.force_check
    at = traj.at([check.worst_time])[0][0]
    assert np.abs(oracle_forces(_scene(limit), at)).max() > limit
    assert f"{check.worst_time:.6g} s" in traj.message
    assert traj.to_dict()["force_check"]["certified"] is False
