"""Motions judged by the independent truss oracle and the tests' own distance code.

Nothing here uses the library's kinematics or distances: every sampled
configuration goes through :func:`truss_oracle.solve_truss_chain` (a truss
solved from member lengths alone), and its members are measured against the
obstacles by :func:`physical_oracle.segment_sdf_bruteforce` (dense sampling of
each member, polished by scalar minimisation). Stroke and rate limits are
judged on the sampled table by divided differences.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.errors import PlanningError
from vgt.motion import MOTION_STATUS_MESSAGES, Motion, move, plan_motion

from tests.support.physical_oracle import segment_sdf_bruteforce
from tests.support.truss_oracle import solve_truss_chain
from tests.test_motion import (  # noqa: F401 (fixtures)
    ALL,
    box_motion,
    detour_motion,
    detour_scene,
    paper_motion,
)

N_JUDGED = 24  # evenly spread samples per motion, plus the ones nearest an obstacle


def _judged(motion: Motion) -> np.ndarray:
    """Indices of the samples judged by the oracle: evenly spread and the lowest clearance."""
    even = np.linspace(0, len(motion.t) - 1, N_JUDGED).round().astype(int)
    near = np.argsort(motion.clearance)[:8]
    return np.unique(np.concatenate([even, near]))


def _oracle_clearance(scene, actuators) -> tuple[float, np.ndarray]:
    """Least member-surface distance to any obstacle, and the nodes, from the oracle alone."""
    g = scene.module
    sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, actuators)
    segs = sol.members().segments
    floor = scene.planner.clearance + scene.planner.member_radius + 1e-3
    least = min(
        (float(segment_sdf_bruteforce(ob, segs, floor).min()) for ob in scene.obstacles),
        default=np.inf,
    )
    return least - scene.planner.member_radius, sol.nodes


@pytest.mark.parametrize("name", ALL)
def test_sampled_motion_is_clear_by_the_truss_oracle(name, request):
    scene, motion = request.getfixturevalue(name)
    for k in _judged(motion):
        clear, nodes = _oracle_clearance(scene, motion.actuators[k])
        assert clear >= scene.planner.clearance - 1e-6, (k, clear)
        np.testing.assert_allclose(motion.nodes[k], nodes, atol=1e-6)


@pytest.mark.parametrize("name", ALL)
def test_samples_between_the_table_rows_are_clear_by_the_truss_oracle(name, request):
    # the continuous check claims clearance at every time, not only at the rows
    scene, motion = request.getfixturevalue(name)
    worst = np.argsort(motion.clearance)[:4]
    dt = 1.0 / motion.rate_hz
    times = np.clip(motion.t[worst][:, None] + dt * np.array([-0.5, -0.25, 0.25, 0.5]), 0, None)
    pos, _, _ = motion.at(np.clip(times.ravel(), 0.0, motion.duration))
    for q in pos:
        assert _oracle_clearance(scene, q)[0] >= scene.planner.clearance - 1e-6


@pytest.mark.parametrize("name", ALL)
def test_stroke_and_limits_by_divided_differences_of_the_table(name, request):
    scene, motion = request.getfixturevalue(name)
    lo, hi = scene.module.stroke
    assert motion.actuators.min() >= lo - 1e-9 and motion.actuators.max() <= hi + 1e-9
    # the rows are 1 / rate apart except the last one; a k-th divided difference
    # is a weighted mean of the k-th derivative, so it is bounded by the limit
    dt = 1.0 / motion.rate_hz
    p = motion.actuators[:-1].reshape(len(motion.t) - 1, -1)
    np.testing.assert_allclose(np.diff(motion.t[:-1]), dt, rtol=1e-9)
    lim = motion.limits
    for order, bound in ((1, lim.max_velocity), (2, lim.max_acceleration), (3, lim.max_jerk)):
        rate = np.abs(np.diff(p, order, axis=0)) / dt**order
        assert rate.max() <= bound * (1 + 1e-6), (order, rate.max(), bound)


def test_motion_ends_on_the_oracle_tip_of_the_goal(request):
    scene, start, goal = detour_scene()
    motion = request.getfixturevalue("detour_motion")[1]
    g = scene.module
    for q, k in ((start, 0), (goal, -1)):
        sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, q)
        np.testing.assert_allclose(motion.tip[k], sol.nodes[-1], atol=1e-6)


# ------------------------------------------------------------------ failures are results


def test_unclear_start_is_a_result_with_a_status():
    scene = vgt.paper_example()  # the straight mid-stroke arm crosses the sphere
    goal = np.array([[573.0, 510.0, 515.0], [565.0, 630.0, 651.0], [506.0, 579.0, 598.0]])
    motion = plan_motion(scene, scene.start_actuators, goal, raise_on_failure=False)
    assert not motion.success and not motion.certified
    assert motion.status == "start_not_clear" and "start" in motion.message
    assert motion.t.size == 0 and motion.actuators.shape == (0, 3, 3)
    assert motion.to_dict()["status"] == "start_not_clear"
    # the oracle agrees the start is not clear
    assert _oracle_clearance(scene, scene.start_actuators)[0] < 0
    with pytest.raises(PlanningError) as err:
        plan_motion(scene, scene.start_actuators, goal)
    assert isinstance(err.value.result, Motion) and err.value.result.status == "start_not_clear"


def test_no_clear_path_is_a_result_with_a_status():
    scene, start, goal = detour_scene()
    motion = plan_motion(scene, start, goal, max_waypoints=0, raise_on_failure=False)
    assert motion.status == "no_clear_path" and not motion.success
    assert motion.status in MOTION_STATUS_MESSAGES


def test_move_with_an_unplannable_goal_is_a_result():
    scene = vgt.load_scene("examples/obstacles.toml")
    out = move(scene, (9000.0, 0.0, 0.0))
    res, motion = out.plan, out.motion
    assert not res.success and not out.success
    assert isinstance(motion, Motion) and motion.status == "goal_not_planned"
    assert out.status == "goal_not_planned" and out.message == motion.message
    assert res.status in motion.message
    with pytest.warns(DeprecationWarning, match="unpacking"):
        old_plan, old_motion = out  # the old tuple, for scripts that unpack it
    assert old_plan is res and old_motion is motion


def test_move_starts_the_motion_where_the_plan_started():
    scene = vgt.load_scene("examples/obstacles.toml")
    start = np.full((scene.n_modules, 3), 540.0)
    out = move(scene, (3096.0, -628.0, -624.0), plan_options={"start": start}, rate_hz=10)
    res, motion = out.plan, out.motion
    assert res.success and motion.success and out.success and out.status == "converged"
    np.testing.assert_array_equal(motion.start, start)
    np.testing.assert_array_equal(motion.actuators[0], start)
    np.testing.assert_allclose(motion.actuators[-1], res.actuators, atol=1e-9)
