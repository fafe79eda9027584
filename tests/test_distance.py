"""Signed distances and gradients of vgt.distance against independent brute-force oracles.

The oracles share no code with the library: point distances are written from
the definitions (capsule: golden-section search along the axis; box: projection
by clamping in the box frame for outside points, checked against scipy's
bounded least squares, and the nearest face plane for inside points), and
segment distances are a dense sampling of the segment followed by a vectorised
golden-section polish (exact for these convex functions; scipy's bounded Brent
stops at ~sqrt(eps) in t, i.e. ~1e-8 at a kink, which is too coarse here).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear
from scipy.spatial.transform import Rotation

from vgt.distance import distances, point_distance, segment_distance
from vgt.errors import InputError
from vgt.obstacles import Box, Capsule, Sphere

GOLD = (np.sqrt(5.0) - 1.0) / 2.0


def golden_min(f, lo, hi, iters=90):
    """Minimise a convex function of t, vectorised over rows; returns (t, f(t))."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    x1 = hi - GOLD * (hi - lo)
    x2 = lo + GOLD * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iters):
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x2n = np.where(left, x1, lo + GOLD * (hi - lo))
        x1n = np.where(left, hi - GOLD * (hi - lo), x2)
        x1, x2 = x1n, x2n
        fn = f(np.where(left, x1, x2))
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
    t = 0.5 * (lo + hi)
    return t, f(t)


# ----------------------------------------------------------------- point oracles


def oracle_point(ob, p, iters=90):
    p = np.asarray(p, float)
    if isinstance(ob, Sphere):
        return np.linalg.norm(p - ob.center, axis=-1) - ob.radius
    if isinstance(ob, Capsule):
        flat = p.reshape(-1, 3)

        def f(t):
            return np.linalg.norm(flat - (ob.a + t[:, None] * (ob.b - ob.a)), axis=-1)

        _, d = golden_min(f, np.zeros(len(flat)), np.ones(len(flat)), iters)
        d = np.minimum(d, np.minimum(f(np.zeros(len(flat))), f(np.ones(len(flat)))))
        return d.reshape(p.shape[:-1]) - ob.radius
    # box: world-frame face normals n_k = R e_k, half extents h_k
    rel = p - ob.center
    proj = np.einsum("...i,ik->...k", rel, ob.rotation)  # coordinates along n_k
    inside = np.all(np.abs(proj) <= ob.half_extents, axis=-1)
    nearest = np.clip(proj, -ob.half_extents, ob.half_extents) @ ob.rotation.T
    outside_d = np.linalg.norm(rel - nearest, axis=-1)
    inside_d = -np.min(ob.half_extents - np.abs(proj), axis=-1)
    return np.where(inside, inside_d, outside_d)


def oracle_segment(ob, a, b, samples=1001):
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    ts = np.linspace(0.0, 1.0, samples)
    pts = a[:, None, :] + ts[None, :, None] * (b - a)[:, None, :]
    vals = oracle_point(ob, pts, iters=40)  # only to bracket the minimum
    k = np.argmin(vals, axis=1)
    lo = ts[np.maximum(k - 1, 0)]
    hi = ts[np.minimum(k + 1, samples - 1)]

    def f(t):
        return oracle_point(ob, a + t[:, None] * (b - a))

    _, fg = golden_min(f, lo, hi)
    return np.minimum(fg, vals.min(axis=1))


# ----------------------------------------------------------------- fixtures


def shapes():
    rot = Rotation.from_euler("zyx", [30.0, -20.0, 65.0], degrees=True).as_matrix()
    return [
        Sphere([100.0, -50.0, 30.0], 120.0),
        Capsule([-80.0, 20.0, 10.0], [150.0, 90.0, -60.0], 45.0),
        Box([20.0, 10.0, -30.0], [90.0, 40.0, 150.0], rot),
    ]


SHAPE_IDS = ["sphere", "capsule", "box"]


def random_segments(rng, n, spread=300.0, length=250.0):
    a = rng.uniform(-spread, spread, size=(n, 3))
    b = a + rng.normal(size=(n, 3)) * length
    return a, b


def scale_of(ob):
    if isinstance(ob, Box):
        return float(np.max(ob.half_extents))
    return float(ob.radius)


# ----------------------------------------------------------------- point distance


@pytest.mark.parametrize("ob", shapes(), ids=SHAPE_IDS)
def test_point_distance_matches_oracle(ob):
    rng = np.random.default_rng(2345)
    p = rng.uniform(-350.0, 350.0, size=(400, 3))
    d, g = point_distance(ob, p)
    np.testing.assert_allclose(d, oracle_point(ob, p), rtol=0, atol=1e-9 * scale_of(ob))
    np.testing.assert_allclose(np.linalg.norm(g, axis=-1), 1.0, atol=1e-12)
    assert np.any(d < 0) and np.any(d > 0)


def test_box_oracle_projection_agrees_with_scipy_bounded_least_squares():
    ob = shapes()[2]
    rng = np.random.default_rng(3)
    for p in rng.uniform(-400.0, 400.0, size=(30, 3)):
        res = lsq_linear(ob.rotation, p - ob.center, bounds=(-ob.half_extents, ob.half_extents))
        ref = np.linalg.norm(ob.rotation @ res.x - (p - ob.center))
        if ref > 1e-6:
            assert oracle_point(ob, p) == pytest.approx(ref, abs=1e-7)


@pytest.mark.parametrize("ob", shapes(), ids=SHAPE_IDS)
def test_point_gradient_matches_finite_differences(ob):
    rng = np.random.default_rng(11)
    p = rng.uniform(-350.0, 350.0, size=(200, 3))
    _, g = point_distance(ob, p)
    h = 1e-4
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (point_distance(ob, p + e)[0] - point_distance(ob, p - e)[0]) / (2 * h)
        np.testing.assert_allclose(g[:, k], fd, atol=1e-6)


def test_point_distance_at_non_smooth_points_returns_a_unit_gradient():
    sph, cap, box = shapes()
    for ob, p in ((sph, sph.center), (cap, 0.3 * cap.a + 0.7 * cap.b), (box, box.center)):
        d, g = point_distance(ob, p)
        assert d == pytest.approx(-scale_of(ob) if ob is not box else -40.0)
        assert np.linalg.norm(g) == pytest.approx(1.0)


# ----------------------------------------------------------------- segment distance


@pytest.mark.parametrize("ob", shapes(), ids=SHAPE_IDS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_segment_distance_matches_brute_force(ob, seed):
    rng = np.random.default_rng(seed)
    a, b = random_segments(rng, 300)
    d, _, _ = segment_distance(ob, a, b)
    ref = oracle_segment(ob, a, b)
    tol = 1e-9 * scale_of(ob)
    # exact minimum: never above a sampled value, and equal to the polished one
    assert np.all(d <= ref + tol)
    np.testing.assert_allclose(d, ref, rtol=0, atol=tol)
    assert np.any(d < 0) and np.any(d > 0)  # both cases exercised


@pytest.mark.parametrize("ob", shapes(), ids=SHAPE_IDS)
def test_segments_piercing_the_shape(ob):
    rng = np.random.default_rng(5)
    centre = ob.center if not isinstance(ob, Capsule) else 0.5 * (ob.a + ob.b)
    direction = rng.normal(size=(200, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    offset = rng.uniform(-0.5, 0.5, size=(200, 3)) * scale_of(ob) * 0.5
    a = centre + offset - 600.0 * direction
    b = centre + offset + rng.uniform(300.0, 900.0, size=(200, 1)) * direction
    d, _, _ = segment_distance(ob, a, b)
    ref = oracle_segment(ob, a, b)
    assert np.all(d < 0)
    np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9 * scale_of(ob))


def test_segments_touching_the_sphere_and_capsule():
    sph, cap, _ = shapes()
    rng = np.random.default_rng(8)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    w = np.cross(n, rng.normal(size=(50, 3)))
    p = sph.center + sph.radius * n
    d, _, _ = segment_distance(sph, p - w, p + 0.3 * w)
    np.testing.assert_allclose(d, 0.0, atol=1e-10 * sph.radius)
    # tangent to the capsule's cylinder, perpendicular to the axis
    axis = (cap.b - cap.a) / np.linalg.norm(cap.b - cap.a)
    perp = np.cross(axis, [0.0, 0.0, 1.0])
    perp /= np.linalg.norm(perp)
    other = np.cross(axis, perp)
    foot = cap.a + 0.4 * (cap.b - cap.a) + cap.radius * perp
    d, _, _ = segment_distance(cap, foot - 200.0 * other, foot + 50.0 * other)
    assert abs(d) <= 1e-10 * cap.radius


def test_segments_parallel_to_the_capsule_axis():
    _, cap, _ = shapes()
    u = cap.b - cap.a
    axis = u / np.linalg.norm(u)
    perp = np.cross(axis, [0.0, 1.0, 0.0])
    perp /= np.linalg.norm(perp)
    rng = np.random.default_rng(9)
    offsets = rng.uniform(0.0, 200.0, size=20)
    starts = rng.uniform(-1.5, 1.5, size=20)
    lengths = rng.uniform(0.2, 2.0, size=20) * rng.choice([-1.0, 1.0], size=20)
    a = cap.a + starts[:, None] * u + offsets[:, None] * perp
    b = a + lengths[:, None] * u
    d, ga, gb = segment_distance(cap, a, b)
    np.testing.assert_allclose(d, oracle_segment(cap, a, b), atol=1e-9 * cap.radius)
    # where the ranges overlap, the distance is the offset minus the radius
    lo, hi = np.minimum(starts, starts + lengths), np.maximum(starts, starts + lengths)
    overlap = (hi > 0.0) & (lo < 1.0)
    np.testing.assert_allclose(d[overlap], offsets[overlap] - cap.radius, atol=1e-9)
    # a translation of the whole segment is smooth even when the minimiser is not unique
    fd = np.empty((20, 3))
    h = 1e-4
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, k] = segment_distance(cap, a + e, b + e)[0] - segment_distance(cap, a - e, b - e)[0]
        fd[:, k] /= 2 * h
    np.testing.assert_allclose(ga + gb, fd, atol=1e-6)
    # exactly on the axis
    d0, ga0, gb0 = segment_distance(cap, cap.a + 0.2 * u, cap.a + 0.7 * u)
    assert d0 == pytest.approx(-cap.radius)
    assert np.linalg.norm(ga0 + gb0) == pytest.approx(1.0)


def test_segments_inside_the_box_and_on_its_faces():
    _, _, box = shapes()
    rng = np.random.default_rng(13)
    local_a = rng.uniform(-0.95, 0.95, size=(200, 3)) * box.half_extents
    local_b = rng.uniform(-0.95, 0.95, size=(200, 3)) * box.half_extents
    a = box.center + local_a @ box.rotation.T
    b = box.center + local_b @ box.rotation.T
    d, _, _ = segment_distance(box, a, b)
    ref = oracle_segment(box, a, b)
    assert np.all(d < 0)
    np.testing.assert_allclose(d, ref, atol=1e-9 * scale_of(box))
    # lying in a face plane, inside the face: touching, distance zero
    fa = np.array([box.half_extents[0], -20.0, 50.0])
    fb = np.array([box.half_extents[0], 30.0, -100.0])
    d, _, _ = segment_distance(box, box.center + box.rotation @ fa, box.center + box.rotation @ fb)
    assert abs(d) <= 1e-10 * scale_of(box)
    # parallel to a face, outside: constant distance 25
    ga = np.array([box.half_extents[0] + 25.0, -20.0, -400.0])
    gb = np.array([box.half_extents[0] + 25.0, -20.0, 400.0])
    d, _, _ = segment_distance(box, box.center + box.rotation @ ga, box.center + box.rotation @ gb)
    assert d == pytest.approx(25.0, abs=1e-9)


def test_segment_through_the_box_middle_has_a_zero_gradient_along_the_crossing():
    # segment crossing the thin axis of a slab through its centre: value -h_x for
    # any small motion along x, so d/da_x + d/db_x = 0 although the point
    # gradient at the deepest point is +-e_x (a kink of the point function)
    box = Box([0.0, 0.0, 0.0], [10.0, 100.0, 100.0])
    d, ga, gb = segment_distance(box, [-50.0, 3.0, -2.0], [60.0, -1.0, 4.0])
    assert d == pytest.approx(-10.0)
    assert (ga + gb)[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("ob", shapes(), ids=SHAPE_IDS)
def test_segment_gradients_match_finite_differences(ob):
    rng = np.random.default_rng(21)
    a, b = random_segments(rng, 300)
    d, ga, gb = segment_distance(ob, a, b)
    h = 1e-4
    fda, fdb = np.empty_like(a), np.empty_like(b)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fda[:, k] = (segment_distance(ob, a + e, b)[0] - segment_distance(ob, a - e, b)[0]) / (
            2 * h
        )
        fdb[:, k] = (segment_distance(ob, a, b + e)[0] - segment_distance(ob, a, b - e)[0]) / (
            2 * h
        )
    np.testing.assert_allclose(ga, fda, atol=1e-6)
    np.testing.assert_allclose(gb, fdb, atol=1e-6)
    assert np.any(d < 0) and np.any(d > 0)


def test_zero_length_segment_is_a_point():
    rng = np.random.default_rng(4)
    p = rng.uniform(-300.0, 300.0, size=(100, 3))
    for ob in shapes():
        d, ga, gb = segment_distance(ob, p, p)
        dp, gp = point_distance(ob, p)
        np.testing.assert_allclose(d, dp, atol=1e-12 * scale_of(ob))
        np.testing.assert_allclose(ga + gb, gp, atol=1e-12)


def test_degenerate_capsule_is_a_sphere():
    cap = Capsule([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 5.0)
    sph = Sphere([1.0, 2.0, 3.0], 5.0)
    rng = np.random.default_rng(6)
    a, b = random_segments(rng, 100, spread=20.0, length=10.0)
    for got, want in zip(segment_distance(cap, a, b), segment_distance(sph, a, b), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-500, 500), min_size=6, max_size=6),
    st.floats(0.0, 1.0),
    st.integers(0, 2),
)
def test_segment_distance_never_exceeds_any_point_on_it(coords, t, which):
    ob = shapes()[which]
    a, b = np.array(coords[:3]), np.array(coords[3:])
    d, _, _ = segment_distance(ob, a, b)
    dp, _ = point_distance(ob, a + t * (b - a))
    assert d <= dp + 1e-9 * scale_of(ob)


def test_box_distance_is_invariant_under_a_rigid_motion():
    rng = np.random.default_rng(17)
    rot = Rotation.random(random_state=5).as_matrix()
    shift = np.array([300.0, -120.0, 45.0])
    h = np.array([30.0, 60.0, 90.0])
    aligned = Box([0.0, 0.0, 0.0], h)
    moved = Box(shift, h, rot)
    a, b = random_segments(rng, 300, spread=150.0, length=100.0)
    d0, ga0, gb0 = segment_distance(aligned, a, b)
    d1, ga1, gb1 = segment_distance(moved, shift + a @ rot.T, shift + b @ rot.T)
    np.testing.assert_allclose(d1, d0, atol=1e-10)
    np.testing.assert_allclose(ga1, ga0 @ rot.T, atol=1e-9)
    np.testing.assert_allclose(gb1, gb0 @ rot.T, atol=1e-9)


# ----------------------------------------------------------------- API


def test_shapes_broadcast_and_distances_stacks():
    obs = shapes()
    rng = np.random.default_rng(0)
    a = rng.uniform(-300.0, 300.0, size=(4, 5, 3))
    b = rng.uniform(-300.0, 300.0, size=(3,))
    dist, ga, gb = distances(obs, a, b)
    assert dist.shape == (3, 4, 5) and ga.shape == gb.shape == (3, 4, 5, 3)
    for j, ob in enumerate(obs):
        d, ga_j, gb_j = segment_distance(ob, a, b)
        assert d.shape == (4, 5)
        np.testing.assert_array_equal(dist[j], d)
        np.testing.assert_array_equal(ga[j], ga_j)
        np.testing.assert_array_equal(gb[j], gb_j)
    d, g = point_distance(obs[0], [0.0, 0.0, 0.0])
    assert d.shape == () and g.shape == (3,)
    assert distances([], a, b)[0].shape == (0, 4, 5)


def test_bad_input_is_rejected():
    sph = shapes()[0]
    with pytest.raises(InputError, match="points"):
        point_distance(sph, np.zeros((4, 2)))
    with pytest.raises(InputError, match="finite"):
        segment_distance(sph, [0.0, np.nan, 0.0], [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="broadcast"):
        segment_distance(sph, np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(InputError, match="obstacle"):
        segment_distance("sphere", np.zeros(3), np.ones(3))
    with pytest.raises(InputError, match="obstacle"):
        distances([sph, object()], np.zeros(3), np.ones(3))
