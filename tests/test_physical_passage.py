"""The free-path start (vgt.planning.physical.passage) and the strategy that uses it.

The path is judged by the independent signed distances of the truss oracle's
support module; the plan it leads to by the truss oracle. The window scene is
one of ``benchmarks/bench_hard_scenes.py`` (family a, seed 7, scene 15): four
thin walls around a square hole, the straight start crossing a wall, a valid
plan known to exist (its hidden witness passes the oracle).
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.planning.physical.passage import free_path, threaded_start

from tests.support.physical_oracle import independent_check, point_sdf


def _window_case():
    from benchmarks.bench_hard_scenes import make_cases, witness_ok

    case = make_cases("a", 16, 7)[15]
    assert case.kind.startswith("window")
    assert witness_ok(case)
    return case


def _clear(scene, points) -> np.ndarray:
    return np.min([point_sdf(ob, points) for ob in scene.obstacles], axis=0)


def test_free_path_threads_the_window():
    case = _window_case()
    scene = case.scene
    pts = free_path(scene, case.target)
    assert pts is not None
    np.testing.assert_allclose(pts[0], 0.0)
    np.testing.assert_allclose(pts[-1], case.target)
    need = scene.planner.clearance + scene.planner.member_radius
    # the path's points, and points between them, clear every wall
    fine = (
        pts[:-1, None, :]
        + np.linspace(0.0, 1.0, 9)[None, :, None] * np.diff(pts, axis=0)[:, None, :]
    )
    inner = fine[1:-1].reshape(-1, 3)  # the first and last steps join cell centres to the ends
    assert _clear(scene, inner).min() > 0.0
    assert _clear(scene, pts[1:-1]).min() > need
    # the start configuration's truss crosses a wall (truss oracle)
    assert independent_check(scene, case.target, scene.start_actuators).min_clearance < 0.0


def test_threaded_start_in_stroke():
    case = _window_case()
    g = case.scene.module
    x0 = threaded_start(case.scene, case.target)
    assert x0 is not None and x0.shape == (case.scene.n_modules, 3)
    assert np.all(x0 >= g.actuator_min) and np.all(x0 <= g.actuator_max)


def test_free_path_none_without_obstacles():
    scene = vgt.paper_example()
    bare = vgt.Scene(scene.module, scene.n_modules, planner=scene.planner)
    assert free_path(bare, np.array([3000.0, 100.0, 0.0])) is None


@pytest.mark.slow
def test_window_scene_planned_through_the_hole():
    case = _window_case()
    res = vgt.plan(case.scene, case.target)
    assert res.success, res.message
    assert res.diagnostics["strategy"] == "exact after reach from free path"
    assert independent_check(case.scene, case.target, res.actuators).passes(case.scene)
