"""The numba distance kernels (vgt.compiled.distance) against the compiled core's (vgt.distance).

vgt.distance (the Cython kernels of vgt.kernels.distance) is the reference
here: it is itself checked against brute-force oracles in test_distance.py and
against the former numpy implementation in test_kernels_distance.py. Values
must agree to 1e-12 of the scene's scale and gradients to 1e-9, on thousands
of seeded random segments and points of every kind (far, near, crossing,
inside, zero-length, short, parallel to the axes) and on explicit degenerate
cases, where the kernels must pick the same element of the generalised
gradient as the reference.

The two are ports of one closed form in the same order of operations; the
tolerances allow for the compilers' (numba's LLVM, the C compiler) freedom to
contract multiply-adds.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from vgt.compiled.distance import (
    BOX,
    CAPSULE,
    PARAM_SIZE,
    SPHERE,
    obstacle_code,
    pack_obstacles,
    point_distance_core,
    point_distance_value,
    point_distances,
    segment_distance_core,
    segment_distances,
)
from vgt.distance import distances, point_distance, segment_distance
from vgt.errors import InputError
from vgt.obstacles import Box, Sphere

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

VALUE_TOL = 1e-12  # times the scene scale
GRAD_TOL = 1e-9


def code(ob):
    out = obstacle_code(ob)
    assert out is not None
    return out


def assert_segments_match(ob, a, b, grads=True):
    kind, par = code(ob)
    d, ga, gb = segment_distances(kind, par, a, b)
    rd, rga, rgb = segment_distance(ob, a, b)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    if grads:
        np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
        np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
    return d, ga, gb


def assert_points_match(ob, p, grads=True):
    kind, par = code(ob)
    d, g = point_distances(kind, par, p)
    rd, rg = point_distance(ob, p)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    if grads:
        np.testing.assert_allclose(g, rg, rtol=0.0, atol=GRAD_TOL)
    return d, g


# ----------------------------------------------------------------------- obstacle codes


def test_obstacle_codes_pack_the_fields_the_kernels_use():
    sph, cap, box = SHAPES["sphere"], SHAPES["capsule"], SHAPES["box"]
    kind, par = code(sph)
    assert kind == SPHERE and par.dtype == np.float64 and par.flags.c_contiguous
    np.testing.assert_array_equal(par, [*sph.center, sph.radius])
    kind, par = code(cap)
    assert kind == CAPSULE
    np.testing.assert_array_equal(par, [*cap.a, *cap.b, cap.radius])
    kind, par = code(box)
    assert kind == BOX and par.size == PARAM_SIZE
    np.testing.assert_array_equal(par[:3], box.center)
    np.testing.assert_array_equal(par[3:6], box.half_extents)
    np.testing.assert_array_equal(par[6:].reshape(3, 3), box.rotation)  # box frame -> world


class _OtherSphere(Sphere):
    """A sphere class with its own (here: shifted) distance kernels."""

    point_kernel = staticmethod(lambda sph, P: (np.zeros(P.shape[1]), P))
    segment_kernel = staticmethod(lambda sph, A, B: (np.zeros(A.shape[1]), A, A[0]))


def test_shapes_without_a_compiled_kernel_get_none():
    assert obstacle_code(_OtherSphere([0.0, 0.0, 0.0], 1.0)) is None
    assert obstacle_code(object()) is None
    assert obstacle_code(Sphere([0.0, 0.0, 0.0], 1.0)) is not None
    obs = [SHAPES["sphere"], SHAPES["box"]]
    assert pack_obstacles([*obs, _OtherSphere([0.0, 0.0, 0.0], 1.0)]) is None


def test_pack_obstacles_rows_are_the_zero_padded_codes():
    obs = [SHAPES["sphere"], SHAPES["capsule"], SHAPES["box"]]
    packed = pack_obstacles(obs)
    assert packed is not None
    kinds, params = packed
    assert kinds.dtype == np.int64 and params.shape == (3, PARAM_SIZE)
    for j, ob in enumerate(obs):
        kind, par = code(ob)
        assert kinds[j] == kind
        np.testing.assert_array_equal(params[j, : par.size], par)
        assert not params[j, par.size :].any()
    kinds, params = pack_obstacles([])
    assert kinds.shape == (0,) and params.shape == (0, PARAM_SIZE)


# ------------------------------------------------------------------ random, every kind


@pytest.mark.parametrize("name", IDS)
def test_segment_distances_match_the_reference_on_random_segments(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(101 + IDS.index(name))
    # world-axis-parallel segments tie in a rotated box only by accident, in an
    # aligned one exactly: both compare gradients
    a, b = random_segments(ob, rng, 4000)
    d, _, _ = assert_segments_match(ob, a, b)
    assert np.any(d < 0) and np.any(d > 0)  # both crossing and missing segments


@pytest.mark.parametrize("name", IDS)
def test_point_distances_match_the_reference_on_random_points(name):
    ob = SHAPES[name]
    rng = np.random.default_rng(201 + IDS.index(name))
    p = random_points(ob, rng, 4000)
    # points on a rotated box's planes of symmetry tie between faces: values only
    grid = slice(3 * 800, None) if is_rotated(ob) else slice(0, 0)
    keep = np.ones(len(p), bool)
    keep[grid] = False
    assert_points_match(ob, p[keep])
    assert_points_match(ob, p[~keep], grads=False)
    assert np.any(point_distance(ob, p)[0] < 0)


@pytest.mark.parametrize("name", IDS)
def test_point_gradients_at_hessian_probes_match_the_reference(name):
    # the planner's finite-difference Hessian: gradients at c +- h e_k around
    # the closest points c of segments near the surface
    ob = SHAPES[name]
    rng = np.random.default_rng(301 + IDS.index(name))
    c, size = centre_and_size(ob)
    a = c + directions(rng, 500) * size * rng.uniform(0.8, 1.3, size=(500, 1))
    b = a + rng.normal(size=(500, 3)) * 0.3 * size
    _, ga, gb = segment_distance(ob, a, b)
    na, nb = np.linalg.norm(ga, axis=1), np.linalg.norm(gb, axis=1)
    t = nb / np.where(na + nb > 0, na + nb, 1.0)
    closest = a + t[:, None] * (b - a)
    steps = 1e-4 * size * np.concatenate([np.eye(3), -np.eye(3)])
    assert_points_match(ob, (closest[:, None, :] + steps[None]).reshape(-1, 3))


# ------------------------------------------------------------------ degenerate: sphere


def test_sphere_degenerate_cases():
    sph = SHAPES["sphere"]
    c, r = sph.center, sph.radius
    d, g = assert_points_match(sph, c[None])
    np.testing.assert_array_equal(g[0], [1.0, 0.0, 0.0])  # numpy's e_x at the centre
    assert d[0] == -r
    u = np.array([30.0, -4.0, 12.0])
    ex, ey = np.array([r, 0.0, 0.0]), np.array([0.0, r, 0.0])
    a = np.array([c - u, c + 0.5 * u, c, c + ex, c - 2.0 * ey])
    b = np.array([c + u, c - 2.0 * u, c, c + ex, c - 2.0 * ey + ex])
    # through the centre (twice), zero length at the centre and on the surface,
    # tangent to the sphere at an end point
    d, ga, gb = assert_segments_match(sph, a, b)
    assert d[0] == -r and abs(np.dot(ga[0] + gb[0], u)) < 1e-12  # a normal to the segment
    np.testing.assert_array_equal(ga[2] + gb[2], [1.0, 0.0, 0.0])
    # through the centre along directions whose smallest |u_k| ties: the
    # normal is chosen by the first smallest component, as numpy's argmin
    ties = np.array([[3.0, -3.0, 10.0], [10.0, 3.0, -3.0], [-3.0, 10.0, 3.0], [5.0, 5.0, 5.0]])
    assert_segments_match(sph, c - ties, c + ties)


# ----------------------------------------------------------------- degenerate: capsule


def test_capsule_degenerate_cases():
    cap = SHAPES["capsule"]
    axis = cap.b - cap.a
    mid = 0.5 * (cap.a + cap.b)
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    # points: on the axis, at both ends, beyond an end on the axis line
    p = np.array([mid, cap.a, cap.b, cap.b + 0.3 * axis, cap.a + 0.25 * axis])
    assert_points_match(cap, p)
    a = np.array(
        [
            cap.a,  # coincident with the axis: no common normal
            mid - 0.2 * axis,  # inside, along the axis
            cap.a + 20.0 * normal,  # parallel to the axis, outside: many closest points
            mid + 100.0 * normal,  # crossing the axis perpendicularly
            mid,  # zero length, on the axis
            cap.b + 0.5 * axis,  # on the axis line, beyond the end
            cap.a - 300.0 * normal,  # parallel, longer than the capsule
        ]
    )
    b = np.array(
        [
            cap.b,
            mid + 0.2 * axis,
            cap.b + 20.0 * normal,
            mid - 100.0 * normal,
            mid,
            cap.b + 2.0 * axis,
            cap.b - 300.0 * normal + axis,
        ]
    )
    assert_segments_match(cap, a, b)


def test_zero_length_capsule_segments():
    cap = SHAPES["point_capsule"]
    c = cap.a
    # at the centre, through it, outside, inside
    step = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 40.0, 0.0], [1.0, 2.0, 3.0]])
    a = c + step * [[1.0], [-1.0], [1.0], [1.0]]
    b = c + step
    assert_segments_match(cap, a, b)
    assert_points_match(cap, a)


# --------------------------------------------------------------------- degenerate: box


def box_world(box, local):
    return box.center + np.asarray(local, float) @ box.rotation.T


def box_degenerate_points(box):
    h = box.half_extents
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return np.concatenate(
        [
            [[0.0, 0.0, 0.0]],  # the centre: every face ties for a cube
            signs * h,  # corners
            signs * h * [1.0, 1.0, 0.0],  # edges' midpoints
            signs * h * [1.0, 0.0, 0.0],  # faces' centres
            [[h[0], 0.3 * h[1], -0.2 * h[2]], [0.5 * h[0], 0.5 * h[0], 0.0]],  # face, medial
            [[0.5 * h[0], -0.5 * h[0], 0.5 * h[0]]],  # medial edge of a cube
        ]
    )


def box_degenerate_segments(box):
    h = box.half_extents
    hx, hy, hz = h
    rows = [
        ([hx + 25.0, -0.2 * hy, -3 * hz], [hx + 25.0, -0.2 * hy, 3 * hz]),  # parallel to a face
        ([hx + 10, hy + 20, -3 * hz], [hx + 10, hy + 20, 3 * hz]),  # parallel to an edge
        ([hx, -0.2 * hy, 0.3 * hz], [hx, 0.3 * hy, -0.6 * hz]),  # in a face plane, on it
        ([-0.5 * hx, 0.1 * hy, -0.9 * hz], [-0.5 * hx, 0.1 * hy, 0.9 * hz]),  # inside, along z
        ([-2 * hx, 0.1 * hy, 0.2 * hz], [2 * hx, -0.1 * hy, 0.1 * hz]),  # through the middle
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),  # zero length at the centre
        ([0.2 * hx, 0.1 * hy, 0.0], [0.2 * hx, 0.1 * hy, 0.0]),  # zero length inside
        ([hx, hy, hz], [hx, hy, hz]),  # zero length at a corner
        ([2 * hx, 0.0, 0.0], [2 * hx, 0.0, 0.0]),  # zero length outside
        ([hx + 5, hy + 5, 0.0], [hx + 5, -hy - 5, 0.0]),  # grazing past an edge, parallel
        ([-hx, -hy, -hz], [hx, hy, hz]),  # the main diagonal
        ([-hx, 0.0, 0.0], [hx, 0.0, 0.0]),  # axis through the centre, face to face
        ([hx + 1, hy + 1, hz + 1], [hx + 50, hy + 1, hz + 1]),  # from near a corner, outward
    ]
    a = box_world(box, [r[0] for r in rows])
    b = box_world(box, [r[1] for r in rows])
    return a, b


@pytest.mark.parametrize("name", ["aligned_box", "cube", "box"])
def test_box_degenerate_cases(name):
    box = SHAPES[name]
    exact = not is_rotated(box)  # ties are resolved identically only in an exact box frame
    assert_points_match(box, box_world(box, box_degenerate_points(box)), grads=exact)
    a, b = box_degenerate_segments(box)
    d, ga, gb = assert_segments_match(box, a, b, grads=exact)
    assert d[0] == pytest.approx(25.0, abs=1e-9) and d[3] < 0
    # crossing the middle of a slab axis: no gradient along the crossing
    slab = Box([0.0, 0.0, 0.0], [10.0, 100.0, 100.0])
    d, ga, gb = assert_segments_match(slab, [[-50.0, 3.0, -2.0]], [[60.0, -1.0, 4.0]])
    assert d[0] == pytest.approx(-10.0) and abs((ga + gb)[0, 0]) < 1e-12


def test_box_segments_parallel_to_the_faces_of_a_turned_box():
    # a quarter turn about z: R holds only 0 and +-1, so the box frame is exact
    # (gradients must match at ties) and world-axis steps have exact zero
    # components there, where numpy divides by zero (inf, nan) and clamps
    box = Box([1.0, 2.0, 3.0], [30.0, 20.0, 10.0], [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0, 0, 1]])
    assert np.array_equal(np.abs(box.rotation), [[0, 1, 0], [1, 0, 0], [0, 0, 1]])
    rng = np.random.default_rng(5)
    a = box.center + rng.uniform(-60.0, 60.0, size=(600, 3))
    b = a.copy()
    axis = rng.integers(0, 3, 600)
    b[np.arange(600), axis] += rng.choice([-1.0, 1.0], 600) * rng.uniform(1.0, 90.0, 600)
    b[:100] = a[:100]  # zero length
    d, _, _ = assert_segments_match(box, a, b)
    assert np.any(d < 0) and np.any(d > 0)


# ----------------------------------------------------------------- cores, kernels, errors


@numba.njit
def _scene_distances(kinds, params, a, b):
    """A numba kernel calling the core: every obstacle x segment (k, m), grads (k, m, 3)."""
    k, m = kinds.size, a.shape[0]
    d = np.empty((k, m))
    ga, gb = np.empty((k, m, 3)), np.empty((k, m, 3))
    for j in range(k):
        for i in range(m):
            d[j, i] = segment_distance_core(kinds[j], params[j], a[i], b[i], ga[j, i], gb[j, i])
    return d, ga, gb


@numba.njit
def _scene_point_distances(kinds, params, p):
    k, m = kinds.size, p.shape[0]
    d, g = np.empty((k, m)), np.empty((k, m, 3))
    for j in range(k):
        for i in range(m):
            d[j, i] = point_distance_core(kinds[j], params[j], p[i], g[j, i])
    return d, g


@pytest.mark.parametrize("name", IDS)
def test_point_distance_value_is_the_cores_distance(name):
    """The screens' value-only kernel: the same distance as the core, to the last bit."""
    kind, params = obstacle_code(SHAPES[name])
    rng = np.random.default_rng(501 + IDS.index(name))
    g = np.zeros(3)
    for p in random_points(SHAPES[name], rng, 2000):
        assert point_distance_value(kind, params, p) == point_distance_core(kind, params, p, g)
    assert np.isnan(point_distance_value(99, params, np.zeros(3)))


def test_cores_called_from_a_numba_kernel_match_the_reference_distances():
    obs = [SHAPES[n] for n in ("sphere", "capsule", "box", "aligned_box")]
    kinds, params = pack_obstacles(obs)
    rng = np.random.default_rng(77)
    a, b = random_segments(SHAPES["box"], rng, 800, axis_parallel=False)
    d, ga, gb = _scene_distances(kinds, params, a, b)
    rd, rga, rgb = distances(obs, a, b)
    scale = max(scale_of(ob) for ob in obs)
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale)
    np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
    d, g = _scene_point_distances(kinds, params, a)
    for j, ob in enumerate(obs):
        rd, rg = point_distance(ob, a)
        np.testing.assert_allclose(d[j], rd, rtol=0.0, atol=VALUE_TOL * scale)
        np.testing.assert_allclose(g[j], rg, rtol=0.0, atol=GRAD_TOL)


def test_unknown_kind_gives_nan_in_the_core_and_an_error_in_the_wrapper():
    par = np.zeros(PARAM_SIZE)
    ga, gb, g = np.zeros(3), np.zeros(3), np.zeros(3)
    x = np.array([1.0, 2.0, 3.0])
    assert np.isnan(segment_distance_core(7, par, x, x, ga, gb))
    assert np.isnan(ga).all() and np.isnan(gb).all()
    assert np.isnan(point_distance_core(-1, par, x, g)) and np.isnan(g).all()
    with pytest.raises(InputError, match="kind"):
        segment_distances(7, par, x[None], x[None])
    with pytest.raises(InputError, match="kind"):
        point_distances(3, par, x[None])


def test_wrappers_reject_bad_shapes():
    kind, par = code(SHAPES["box"])
    x = np.zeros((4, 3))
    with pytest.raises(InputError, match="params"):
        segment_distances(kind, par[:7], x, x)
    with pytest.raises(InputError, match="b"):
        segment_distances(kind, par, x, x[:3])
    with pytest.raises(InputError, match="a"):
        segment_distances(kind, par, x[:, :2], x[:, :2])
    with pytest.raises(InputError, match="p"):
        point_distances(kind, par, np.zeros(3))
    d, ga, gb = segment_distances(kind, par, np.zeros((0, 3)), np.zeros((0, 3)))
    assert d.shape == (0,) and ga.shape == gb.shape == (0, 3)


def test_wrappers_accept_lists_and_non_contiguous_rows():
    ob = SHAPES["capsule"]
    kind, par = code(ob)
    rng = np.random.default_rng(9)
    pts = rng.normal(size=(3, 50)) * 100.0  # rows of pts.T are not contiguous
    d, ga, gb = segment_distances(kind, list(par), pts.T, pts.T[::-1])
    rd, rga, rgb = segment_distance(ob, pts.T, pts.T[::-1])
    np.testing.assert_allclose(d, rd, rtol=0.0, atol=VALUE_TOL * scale_of(ob))
    np.testing.assert_allclose(ga, rga, rtol=0.0, atol=GRAD_TOL)
    np.testing.assert_allclose(gb, rgb, rtol=0.0, atol=GRAD_TOL)
