"""The compiled distance kernels (vgt.kernels.distance, through vgt.distance) against oracles.

The oracles: the former numpy implementation (tests/support/distance_oracle.py,
vectorised, its box frame through BLAS) and central finite differences of the
distances for the gradients. test_distance.py checks the same public functions
against brute-force minimisation.

Ties: the kernels evaluate ``R^T x`` as a plain sum, the oracle through BLAS,
so for a rotated box the box-frame coordinates can differ in the last bit, and
where a choice depends on an exact tie (a point on a box's medial surface) the
choice can flip: there only the distances are compared.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from vgt import distance
from vgt.errors import InputError
from vgt.kernels import distance as k
from vgt.obstacles import Box, Sphere

from tests.support import distance_oracle as oracle
from tests.support.distance_cases import (
    IDS,
    SHAPES,
    centre_and_size,
    directions,
    is_rotated,
    random_points,
    random_segments,
    scale_of,
)
from tests.support.numerics import central_diff

VALUE_TOL = 1e-12  # times the scene scale
GRAD_TOL = 1e-9


def _code(ob):
    code = distance.obstacle_code(ob)
    assert code is not None
    return code


def _kernel_segments(ob, a, b):
    kind, par = _code(ob)
    m = len(a)
    d, ga, gb = np.empty(m), np.empty((m, 3)), np.empty((m, 3))
    assert k.segment_distances(kind, par, a, b, d, ga, gb) == k.STATUS_OK
    return d, ga, gb


def _kernel_points(ob, p):
    kind, par = _code(ob)
    d, g = np.empty(len(p)), np.empty((len(p), 3))
    assert k.point_distances(kind, par, p, d, g) == k.STATUS_OK
    return d, g


def test_distance_kernel_imports_nothing_from_vgt():
    name = "vgt.kernels.distance"
    code = (
        "import importlib.util, sys; "
        f"spec = importlib.util.spec_from_file_location({name!r}, {k.__file__!r}); "
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
        f"print(m.PARAM_SIZE, [n for n in sys.modules if n.startswith('vgt') and n != {name!r}])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["15", "[]"]


def test_layout_constants_are_the_kernels():
    assert (distance.SPHERE, distance.CAPSULE, distance.BOX) == (k.SPHERE, k.CAPSULE, k.BOX)
    assert distance.PARAM_SIZE == k.PARAM_SIZE == max(k.KIND_SIZES)
    for ob, size in ((SHAPES["sphere"], 4), (SHAPES["capsule"], 7), (SHAPES["box"], 15)):
        kind, par = _code(ob)
        assert par.size == size == k.KIND_SIZES[kind]


# ------------------------------------------------------------------ random, every kind


@pytest.mark.parametrize("name", IDS)
def test_segment_kernel_matches_the_oracle_on_random_segments(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(1101 + IDS.index(name))
    a, b = random_segments(ob, rng, 4000)
    d, ga, gb = _kernel_segments(ob, a, b)
    rd, rga, rgb = oracle.segment_distance(ob, a, b)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
    assert np.any(d < 0) and np.any(d > 0)


@pytest.mark.parametrize("name", IDS)
def test_segment_minimisers_are_the_oracles_gradient_and_parameter(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(1201 + IDS.index(name))
    a, b = random_segments(ob, rng, 2000, axis_parallel=False)
    kind, par = _code(ob)
    m = len(a)
    d, g, t = np.empty(m), np.empty((m, 3)), np.empty(m)
    assert k.segment_minimisers(kind, par, a, b, d, g, t) == k.STATUS_OK
    rd, rg, rt = oracle._kernel(ob, "segment_kernel")(ob, a.T.copy(), b.T.copy())
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    np.testing.assert_allclose(g, rg.T, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(t, rt, rtol=0.0, atol=1e-9)
    # the minimiser's point is at the segment's distance
    closest = a + t[:, None] * (b - a)
    np.testing.assert_allclose(
        oracle.point_distance(ob, closest)[0], rd, rtol=0.0, atol=1e-9 * scale_of(ob)
    )


@pytest.mark.parametrize("name", IDS)
def test_point_kernel_matches_the_oracle_on_random_points(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(1301 + IDS.index(name))
    p = random_points(ob, rng, 4000)
    d, g = _kernel_points(ob, p)
    rd, rg = oracle.point_distance(ob, p)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    keep = np.ones(len(p), bool)
    if is_rotated(ob):  # points on the planes of symmetry tie between faces: values only
        keep[3 * 800 :] = False
    np.testing.assert_allclose(g[keep], rg[keep], rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)


# ------------------------------------------------------------- gradients: finite differences


@pytest.mark.parametrize("name", IDS)
def test_point_gradients_are_the_finite_differences_of_the_distance(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(1401 + IDS.index(name))
    c, size = centre_and_size(ob)
    # outside a convex shape the distance is C1; inside, away from the medial set
    p = c + directions(rng, 60) * size * rng.uniform(1.2, 3.0, size=(60, 1))
    h = 1e-5 * size
    _, g = distance.point_distance(ob, p)
    for x, gx in zip(p, g, strict=True):
        fd = central_diff(lambda y: distance.point_distance(ob, y)[0], x, h)
        np.testing.assert_allclose(gx, fd, rtol=0.0, atol=1e-7)


@pytest.mark.parametrize("name", IDS)
def test_segment_gradients_are_the_finite_differences_of_the_distance(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(1501 + IDS.index(name))
    c, size = centre_and_size(ob)
    # segments that miss the shape (its distance is C1 in the end points there,
    # the minimiser unique for generic directions) and, for the round shapes,
    # segments through them off the centre / axis
    a = c + directions(rng, 80) * size * rng.uniform(1.3, 3.0, size=(80, 1))
    b = a + rng.normal(size=(80, 3)) * size
    d, ga, gb = distance.segment_distance(ob, a, b)
    h = 1e-5 * size
    checked = 0
    for x, y, dx, gx, gy in zip(a, b, d, ga, gb, strict=True):
        if dx < 1e-3 * size and isinstance(ob, Box):
            continue  # entering a box: piecewise linear, checked against the oracle
        xy = np.concatenate([x, y])
        fd = central_diff(lambda z: distance.segment_distance(ob, z[:3], z[3:])[0], xy, h)
        np.testing.assert_allclose(np.concatenate([gx, gy]), fd, rtol=0.0, atol=1e-6)
        checked += 1
    assert checked >= 40


# ------------------------------------------------------------------------ the batch forms


def test_packed_segment_distances_are_the_oracles_for_every_obstacle():
    obs = [SHAPES[name] for name in IDS]
    rng = np.random.default_rng(1601)
    a, b = random_segments(SHAPES["box"], rng, 800, axis_parallel=False)
    kinds, params = distance.pack_obstacles(obs)
    m = len(a)
    d, ga, gb = np.empty((len(obs), m)), np.empty((len(obs), m, 3)), np.empty((len(obs), m, 3))
    assert k.packed_segment_distances(kinds, params, a, b, d, ga, gb) == -1
    rd, rga, rgb = oracle.distances(obs, a, b)
    scale = max(scale_of(ob) for ob in obs)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale)
    np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
    # and the public form, with a batch shape and broadcasting end points
    pd, pga, pgb = distance.distances(obs, a.reshape(40, 20, 3), b[0])
    qd, qga, qgb = oracle.distances(obs, a.reshape(40, 20, 3), b[0])
    assert pd.shape == (len(obs), 40, 20) and pga.shape == pgb.shape == (len(obs), 40, 20, 3)
    np.testing.assert_allclose(pd, qd, rtol=0.0, atol=VALUE_TOL * scale)
    np.testing.assert_allclose(pga, qga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(pgb, qgb, rtol=0.0, atol=GRAD_TOL)


def test_unknown_kinds_give_nan_and_a_status():
    a, b = np.zeros((2, 3)), np.ones((2, 3))
    par = np.zeros(15)
    d, ga, gb = np.empty(2), np.empty((2, 3)), np.empty((2, 3))
    assert k.segment_distances(7, par, a, b, d, ga, gb) == k.STATUS_UNKNOWN_KIND
    assert np.isnan(d).all() and np.isnan(ga).all() and np.isnan(gb).all()
    assert k.point_distances(-1, par, a, d, ga) == k.STATUS_UNKNOWN_KIND
    assert np.isnan(d).all() and np.isnan(ga).all()
    kinds, params = distance.pack_obstacles([SHAPES["sphere"], SHAPES["box"]])
    kinds[1] = 9
    d2, g2a, g2b = np.empty((2, 2)), np.empty((2, 2, 3)), np.empty((2, 2, 3))
    assert k.packed_segment_distances(kinds, params, a, b, d2, g2a, g2b) == 1
    assert np.isfinite(d2[0]).all() and np.isnan(d2[1]).all()


def test_kernels_reject_mismatched_shapes():
    par = np.zeros(15)
    a = np.zeros((3, 3))
    with pytest.raises(ValueError, match="params"):
        k.point_distances(k.BOX, np.zeros(7), a, np.empty(3), np.empty((3, 3)))
    with pytest.raises(ValueError, match="dist"):
        k.point_distances(k.SPHERE, par, a, np.empty(2), np.empty((3, 3)))
    with pytest.raises(ValueError, match="b"):
        k.segment_distances(k.SPHERE, par, a, a[:2], np.empty(3), np.empty((3, 3)), a.copy())
    with pytest.raises(ValueError, match="columns"):
        k.packed_segment_distances(
            np.zeros(1, np.int64),
            np.zeros((1, 7)),
            a,
            a,
            np.empty((1, 3)),
            np.empty((1, 3, 3)),
            np.empty((1, 3, 3)),
        )


# -------------------------------------------------------- shapes with their own kernels


class _PaddedSphere(Sphere):
    """A sphere with its own kernels (the oracle's, one unit further out): no compiled path."""

    @staticmethod
    def point_kernel(sph, P):
        d, g = oracle.sphere_point(sph, P)
        return d - 1.0, g

    @staticmethod
    def segment_kernel(sph, A, B):
        d, g, t = oracle.sphere_segment(sph, A, B)
        return d - 1.0, g, t


def test_a_shape_with_its_own_kernels_is_measured_by_them():
    own = _PaddedSphere([10.0, 0.0, 0.0], 30.0)
    plain = Sphere([10.0, 0.0, 0.0], 30.0)
    assert distance.obstacle_code(own) is None and distance.pack_obstacles([own]) is None
    rng = np.random.default_rng(1701)
    a, b = rng.normal(size=(2, 50, 3)) * 40.0
    d, ga, gb = distance.distances([SHAPES["box"], own], a, b)
    rd, rga, rgb = oracle.distances([SHAPES["box"], plain], a, b)
    np.testing.assert_allclose(d, rd - [[0.0], [1.0]], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
    sd, sga, _ = distance.segment_distance(own, a, b)
    np.testing.assert_allclose(sd, rd[1] - 1.0, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(sga, rga[1], rtol=0.0, atol=GRAD_TOL)
    pd, pg = distance.point_distance(own, a)
    qd, qg = oracle.point_distance(plain, a)
    np.testing.assert_allclose(pd, qd - 1.0, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(pg, qg, rtol=0.0, atol=GRAD_TOL)
    with pytest.raises(InputError, match="obstacle"):
        distance.distances([SHAPES["box"], object()], a, b)


# ------------------------------------------------------------ members x obstacles, minima


def test_clearance_minima_are_numpys_with_nans_and_empty_sides():
    rng = np.random.default_rng(1801)
    for k_obs, m in ((3, 40), (1, 1), (5, 7)):
        clear = rng.normal(size=(k_obs, m))
        for nan_at in (None, (k_obs - 1, m // 2)):
            if nan_at is not None:
                clear[nan_at] = np.nan
            per_member, per_obstacle = np.empty(m), np.empty(k_obs)
            smallest, worst = k.clearance_minima(clear, per_member, per_obstacle)
            np.testing.assert_array_equal(per_member, clear.min(axis=0))
            np.testing.assert_array_equal(per_obstacle, clear.min(axis=1))
            np.testing.assert_array_equal(smallest, clear.min())
            assert worst == np.argmin(clear)
    per_member = np.empty(4)
    assert k.clearance_minima(np.zeros((0, 4)), per_member, np.empty(0)) == (np.inf, -1)
    assert np.all(per_member == np.inf)


def test_member_clearances_are_the_oracles_segment_distances():
    obs = [SHAPES[name] for name in IDS]
    rng = np.random.default_rng(1901)
    points = rng.normal(size=(30, 3)) * 100.0
    ends = rng.integers(0, 30, size=(50, 2))
    clear, per_member, per_obstacle, smallest, worst = distance.member_clearances(
        obs, points, ends, 2.5
    )
    d, _, _ = oracle.distances(obs, points[ends[:, 0]], points[ends[:, 1]])
    want = d - 2.5
    scale = max(scale_of(ob) for ob in obs)
    np.testing.assert_allclose(clear, want, rtol=0.0, atol=VALUE_TOL * scale)
    np.testing.assert_allclose(per_member, want.min(axis=0), rtol=0.0, atol=VALUE_TOL * scale)
    np.testing.assert_allclose(per_obstacle, want.min(axis=1), rtol=0.0, atol=VALUE_TOL * scale)
    assert worst == np.argmin(clear) and smallest == clear.min()
    with pytest.raises(InputError, match="ends"):
        distance.member_clearances(obs, points, [[0, 30]])
    with pytest.raises(InputError, match="points"):
        distance.member_clearances(obs, points[None], ends)
    with pytest.raises(ValueError, match="ends"):
        k.member_clearances(
            points, np.array([[0, 30]]), *distance.pack_obstacles(obs), 0.0,
            np.empty((6, 1)), np.empty(1), np.empty(6),
        )  # fmt: skip
