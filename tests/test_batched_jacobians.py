"""Batched joint Jacobians and member margins: equal to one-at-a-time, and to an oracle."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk
from vgt.errors import InputError
from vgt.jacobians import joint_jacobians, truss_point_jacobians
from vgt.truss import world_joints

from tests.support import margin_oracle
from tests.support.margin_oracle import margins_and_gradients
from tests.support.numerics import central_diff
from tests.support.physical_oracle import oracle_segments, segment_sdf_bruteforce

FIELDS = ("points", "jacobian", "node_jacobian", "omega")


def _configs(geom, rng, shape, n):
    return rng.uniform(geom.actuator_min + 5, geom.actuator_max - 5, (*shape, n, 3))


@pytest.mark.parametrize(("n", "shape"), [(1, (4,)), (3, (5,)), (7, (2, 3))])
def test_batched_equals_one_configuration_at_a_time(geom, rng, n, shape):
    q = _configs(geom, rng, shape, n)
    tb = truss_point_jacobians(geom, q)
    for i in np.ndindex(*shape):
        one = truss_point_jacobians(geom, q[i])
        for f in FIELDS:
            assert getattr(tb, f).shape == (*shape, *getattr(one, f).shape)
            assert np.array_equal(getattr(tb, f)[i], getattr(one, f)), f


def _joints(geom, q):
    return world_joints(geom, chain_fk(geom, q))[0]


@pytest.mark.parametrize("n", [2, 5])
def test_batched_jacobians_match_finite_differences(geom, rng, n):
    q = _configs(geom, rng, (3,), n)
    tb = truss_point_jacobians(geom, q)
    for i, qi in enumerate(q):
        fd = central_diff(lambda x: _joints(geom, x.reshape(n, 3)), qi.ravel(), 1e-5)
        scale = np.abs(tb.jacobian[i]).max()
        assert np.abs(fd - tb.jacobian[i]).max() <= 1e-7 * scale
        fd_nodes = central_diff(lambda x: chain_fk(geom, x.reshape(n, 3)).nodes, qi.ravel(), 1e-5)
        assert np.abs(fd_nodes - tb.node_jacobian[i]).max() <= 1e-7 * scale


def _mixed_scene():
    base = vgt.paper_example()
    obstacles = (
        vgt.Sphere([700.0, 300.0, 150.0], 120.0),
        vgt.Capsule([1500.0, -500.0, -300.0], [1500.0, 500.0, -300.0], 80.0),
        vgt.Box([1100.0, 0.0, 700.0], [150.0, 200.0, 100.0]),
    )
    planner = replace(base.planner, clearance=5.0, member_radius=10.0)
    return replace(base, planner=planner, obstacles=obstacles)


def _oracle_margins(scene, q):
    segs = oracle_segments(scene.module, q)
    r = scene.planner.member_radius + scene.planner.clearance
    return np.array([segment_sdf_bruteforce(ob, segs).min() - r for ob in scene.obstacles])


def test_batched_margins_match_the_truss_oracle(rng, monkeypatch):
    scene = _mixed_scene()
    geom = scene.module
    q = _configs(geom, rng, (2,), scene.n_modules)
    m, g = margins_and_gradients(scene, q)
    assert m.shape == (2, 3) and g.shape == (2, 3, q[0].size)
    for i, qi in enumerate(q):
        assert np.allclose(m[i], _oracle_margins(scene, qi), atol=1e-6)
        fd = central_diff(lambda x: _oracle_margins(scene, x.reshape(-1, 3)), qi.ravel(), 1e-4)
        assert np.allclose(g[i], fd, atol=1e-5 * max(1.0, np.abs(fd).max()))
    monkeypatch.setattr(margin_oracle, "_BATCH_ELEMENTS", 1)  # one configuration per chunk
    m1, g1 = margins_and_gradients(scene, q)
    assert np.array_equal(m1, m) and np.array_equal(g1, g)


@pytest.mark.parametrize("n", [1, 4])
def test_joint_jacobians_are_rows_of_the_full_ones(geom, rng, n):
    q = _configs(geom, rng, (), n)
    full = truss_point_jacobians(geom, q)
    joints = rng.choice(9 * n + 3, size=min(7, 9 * n + 3), replace=False)
    some = joint_jacobians(geom, q, joints)
    assert np.array_equal(some.points, full.points)
    assert np.array_equal(some.jacobian, full.jacobian[joints])
    assert np.array_equal(some.tip_jacobian, full.node_jacobian[-1])
    assert np.array_equal(some.tip_omega, full.omega[-1])
    fd = central_diff(lambda x: _joints(geom, x.reshape(n, 3))[joints], q.ravel(), 1e-5)
    assert np.abs(fd - some.jacobian).max() <= 1e-7 * np.abs(full.jacobian).max()
    with pytest.raises(InputError, match="joints"):
        joint_jacobians(geom, q, [9 * n + 3])


def test_without_the_joints_the_nodes_and_frames_rates_are_unchanged(rng):
    geom = vgt.paper_example().module
    act = rng.uniform(510.0, 640.0, (2, 4, 3))
    full = truss_point_jacobians(geom, act)
    lean = truss_point_jacobians(geom, act, joints=False)
    assert lean.jacobian.shape == (2, 0, 3, 12)
    np.testing.assert_array_equal(lean.node_jacobian, full.node_jacobian)
    np.testing.assert_array_equal(lean.omega, full.omega)
    np.testing.assert_array_equal(lean.points, full.points)
