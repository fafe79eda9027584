"""Obstacles carry their behaviour: equality, hashing, grown/scaled copies, bounds, dicts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vgt
from vgt.errors import InputError
from vgt.obstacles import OBSTACLE_TYPES, obstacle_from_dict

from tests.support.physical_oracle import point_sdf, random_rotation


def shapes():
    rot = random_rotation(np.random.default_rng(7))
    return [
        vgt.Sphere([100.0, -50.0, 20.0], 80.0),
        vgt.Capsule([0.0, 0.0, 0.0], [300.0, 100.0, -50.0], 40.0),
        vgt.Box([500.0, 20.0, -30.0], [60.0, 90.0, 30.0], rot),
    ]


def _copy(ob):
    return obstacle_from_dict(ob.to_dict())


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
def test_value_equality_and_hashing(ob):
    twin = _copy(ob)
    assert twin == ob and hash(twin) == hash(ob) and twin is not ob
    assert len({ob, twin}) == 1
    assert ob != ob.grown(1.0) and ob != "sphere"
    assert {ob: 1}[twin] == 1


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
@pytest.mark.parametrize("delta", [-15.0, 25.0])
def test_grown_moves_the_surface_by_delta(ob, delta):
    # points on the grown surface lie delta from the original (the tests' own distances);
    # for the box's growth (an enclosing box), the faces' centres do
    grown = ob.grown(delta)
    rng = np.random.default_rng(3)
    if ob.kind == "box":
        local = np.vstack([np.eye(3), -np.eye(3)]) * grown.half_extents[np.r_[0:3, 0:3]][:, None]
        surface = grown.center + local @ grown.rotation.T
    else:
        surface = _surface_points(grown, rng)
    np.testing.assert_allclose(point_sdf(ob, surface), delta, atol=1e-9)
    np.testing.assert_allclose(point_sdf(grown, surface), 0.0, atol=1e-9)


def _surface_points(ob, rng, k=200):
    """Points on a sphere's or capsule's surface: the axis point plus radius times a unit."""
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if ob.kind == "sphere":
        return ob.center + ob.radius * u
    t = rng.uniform(0, 1, (k, 1))
    axis = ob.b - ob.a
    u -= (u @ axis)[:, None] * axis / (axis @ axis)  # perpendicular to the axis
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return ob.a + t * axis + ob.radius * u


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
def test_shrinking_until_it_vanishes_is_an_error(ob):
    size = ob.half_extents.min() if ob.kind == "box" else ob.radius
    ob.grown(-0.99 * size)
    with pytest.raises(InputError, match="delta"):
        ob.grown(-size)
    with pytest.raises(InputError, match="delta"):
        ob.grown(float("nan"))


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
def test_bounds_hold_the_shape_and_touch_it(ob):
    # dense samples of the bounding box: every inside point (own sdf) lies in the
    # bounds, and points just inside each face of the bounds are near the shape
    lo, hi = ob.bounds()
    assert ob.bounds().shape == (2, 3)
    rng = np.random.default_rng(11)
    pad = 0.2 * (hi - lo)
    pts = rng.uniform(lo - pad, hi + pad, (200_000, 3))
    inside = pts[point_sdf(ob, pts) <= 0]
    assert np.all(inside >= lo - 1e-9) and np.all(inside <= hi + 1e-9)
    span = hi - lo
    np.testing.assert_allclose(inside.min(axis=0), lo, atol=0.03 * span.max())
    np.testing.assert_allclose(inside.max(axis=0), hi, atol=0.03 * span.max())


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
def test_distance_methods_match_the_tests_own_distance(ob):
    rng = np.random.default_rng(5)
    pts = rng.uniform(-200, 700, (500, 3))
    d, g = ob.point_distance(pts)
    np.testing.assert_allclose(d, point_sdf(ob, pts), atol=1e-9)
    assert g.shape == (500, 3)
    a, b = pts[:250], pts[250:]
    ds, _, _ = ob.segment_distance(a, b)
    s = np.linspace(0, 1, 2001)[:, None, None]
    brute = point_sdf(ob, a + s * (b - a)).min(axis=0)
    assert np.all(ds <= brute + 1e-9) and np.all(ds >= brute - 0.5 * np.abs(b - a).max() / 2000)


@pytest.mark.parametrize("ob", shapes(), ids=lambda o: o.kind)
def test_scaled_about_the_centre(ob):
    half = ob.scaled(0.5)
    lo, hi = ob.bounds()
    hlo, hhi = half.bounds()
    np.testing.assert_allclose(0.5 * (hlo + hhi), 0.5 * (lo + hi), atol=1e-9)
    np.testing.assert_allclose(hhi - hlo, 0.5 * (hi - lo), atol=1e-9)
    with pytest.raises(InputError, match="factor"):
        ob.scaled(0.0)


def test_registry_and_bad_tables():
    assert set(OBSTACLE_TYPES) == {"sphere", "capsule", "box"}
    with pytest.raises(InputError, match="type"):
        obstacle_from_dict({"type": "cone"})
    with pytest.raises(InputError, match="missing"):
        obstacle_from_dict({"type": "sphere", "center": [0, 0, 0]})
    with pytest.raises(InputError, match="unknown key"):
        obstacle_from_dict({"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "colour": 1})
    box = obstacle_from_dict({"type": "box", "center": [0, 0, 0], "half_extents": [1, 2, 3]})
    np.testing.assert_array_equal(box.rotation, np.eye(3))
    assert box.to_dict()["rotation"] == np.eye(3).tolist()


_coord = st.floats(-1e4, 1e4, allow_nan=False)
_size = st.floats(1e-3, 1e3, allow_nan=False)
_vec = st.lists(_coord, min_size=3, max_size=3)


@st.composite
def obstacles(draw):
    kind = draw(st.sampled_from(["sphere", "capsule", "box"]))
    if kind == "sphere":
        return vgt.Sphere(draw(_vec), draw(_size))
    if kind == "capsule":
        return vgt.Capsule(draw(_vec), draw(_vec), draw(_size))
    seed = draw(st.integers(0, 2**32 - 1))
    half = draw(st.lists(_size, min_size=3, max_size=3))
    return vgt.Box(draw(_vec), half, random_rotation(np.random.default_rng(seed)))


@given(obstacles())
@settings(max_examples=200, deadline=None)
def test_dict_round_trip_is_equal_and_hashes_equal(ob):
    twin = obstacle_from_dict(ob.to_dict())
    assert twin == ob and hash(twin) == hash(ob)
    lo, hi = ob.bounds()
    assert np.all(lo < hi)
