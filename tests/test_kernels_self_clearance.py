"""The arm-against-itself distances (``vgt.kernels.self_clearance``) against oracles.

The segment distance of :mod:`tests.support.self_oracle` is not Ericson's
clamping sequence (the kernel's): it takes the least of the interior critical
point and the four end point x segment distances. The chains are solved by the
truss oracle (member lengths alone), and every member pair of modules two or
more apart is measured, with no screen.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk
from vgt.kernels import self_clearance as sk
from vgt.truss import member_table, world_joints

from tests.support.self_oracle import segment_distances
from tests.support.self_oracle import self_minimum as oracle_minimum
from tests.support.truss_oracle import solve_truss_chain


def _oracle_distance(a0, a1, b0, b1) -> float:
    return float(segment_distances(a0, a1, b0, b1))


def _two_members(a0, a1, b0, b1):
    points = np.ascontiguousarray(np.stack([a0, a1, b0, b1]), dtype=float)
    ends = np.array([[0, 1], [2, 3]], dtype=np.int64)
    return points, ends, np.array([0, 2], dtype=np.int64)


def _random_pairs(rng, count, kinds=(0, 1, 2, 3)):
    for _ in range(count):
        kind = kinds[rng.integers(len(kinds))]
        a0, a1, b0 = rng.normal(size=(3, 3))
        if kind == 0:  # general
            b1 = rng.normal(size=3)
        elif kind == 1:  # parallel
            b1 = b0 + rng.normal() * (a1 - a0)
        elif kind == 2:  # collinear, overlapping or not
            b0 = a0 + rng.normal() * (a1 - a0)
            b1 = a0 + rng.normal() * (a1 - a0)
        else:  # crossing at an interior point, offset a little
            c = a0 + rng.uniform() * (a1 - a0)
            dirn = rng.normal(size=3)
            b0, b1 = c - dirn + 1e-3 * rng.normal(size=3), c + dirn
        yield a0, a1, b0, b1


def test_segment_distance_matches_the_oracle():
    rng = np.random.default_rng(7)
    for a0, a1, b0, b1 in _random_pairs(rng, 2000):
        points, ends, module = _two_members(a0, a1, b0, b1)
        pairs, dist, st, unit = sk.self_pairs(points, ends, module, 0.0, np.inf)
        assert pairs.tolist() == [[0, 1]]
        want = _oracle_distance(a0, a1, b0, b1)
        assert dist[0] == pytest.approx(want, rel=1e-9, abs=1e-12)
        ca, cb = a0 + st[0, 0] * (a1 - a0), b0 + st[0, 1] * (b1 - b0)
        assert np.linalg.norm(ca - cb) == pytest.approx(want, rel=1e-9, abs=1e-12)
        if want > 1e-6:
            assert np.allclose(unit[0], (ca - cb) / want, atol=1e-9)


def test_gradient_by_central_differences():
    """``dd/da0 = (1 - s) u`` etc. against central differences of the oracle distance.

    Parallel segments are left out: where the closest points are not unique the
    distance has a kink and no gradient.
    """
    rng = np.random.default_rng(11)
    checked = 0
    for a0, a1, b0, b1 in _random_pairs(rng, 300, kinds=(0, 3)):
        if _oracle_distance(a0, a1, b0, b1) < 1e-2:
            continue
        points, ends, module = _two_members(a0, a1, b0, b1)
        _, _, st, unit = sk.self_pairs(points, ends, module, 0.0, np.inf)
        s, t = st[0]
        grads = [(1 - s) * unit[0], s * unit[0], -(1 - t) * unit[0], -t * unit[0]]
        h = 1e-6
        for j in range(4):
            for k in range(3):
                plus, minus = points.copy(), points.copy()
                plus[j, k] += h
                minus[j, k] -= h
                fd = (_oracle_distance(*plus) - _oracle_distance(*minus)) / (2 * h)
                assert grads[j][k] == pytest.approx(fd, abs=2e-5)
        checked += 1
    assert checked > 100


def _curled(n: int, geom, bend: float) -> np.ndarray:
    """Every module bent by the same fraction of its stroke, in the same direction."""
    lo, hi = geom.actuator_min, geom.actuator_max
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    one = np.array([mid + bend * half, mid - bend * half, mid - bend * half])
    return np.tile(one, (n, 1))


def _oracle_pairs(geom, act):
    """Every member pair of modules two or more apart, measured on the truss oracle."""
    sol = solve_truss_chain(geom.batten, geom.longeron, geom.joint_offset, act)
    members = sol.members()
    # the oracle lists module 1's base battens as module 0; the library's plates
    # are owned by the module below them, the base plate by "module -1"
    module = np.where(np.array([k == "bottom_batten" for k in members.kinds]), -1, members.modules)
    a, b = np.triu_indices(len(module), 1)
    keep = np.abs(module[a] - module[b]) >= 2
    a, b = a[keep], b[keep]
    seg = members.segments
    dist = segment_distances(seg[a, 0], seg[a, 1], seg[b, 0], seg[b, 1])
    return dict(zip(zip(a.tolist(), b.tolist(), strict=True), dist.tolist(), strict=True)), members


def _library_points(geom, act):
    pose = chain_fk(geom, act)
    points, _ = world_joints(geom, pose)
    table = member_table(act.shape[0], geom.joint_offset > 0)
    return (
        np.ascontiguousarray(points),
        np.ascontiguousarray(table.ends, dtype=np.int64),
        np.ascontiguousarray(table.module, dtype=np.int64),
    )


@pytest.mark.parametrize("n, bend", [(3, 0.0), (6, 0.9), (16, 0.97), (21, 0.97)])
def test_chain_minimum_and_pairs_match_the_oracle(n, bend):
    geom = vgt.paper_example().module
    act = _curled(n, geom, bend)
    oracle, members = _oracle_pairs(geom, act)
    points, ends, module = _library_points(geom, act)
    same = _oracle_index(points[ends], members.segments)
    assert (module == np.where(same < 3, -1, members.modules[same])).all()
    radius = 5.0
    best, a, b = sk.self_minimum(points, ends, module, radius)
    want = min(oracle.values()) - 2 * radius
    assert best == pytest.approx(want, abs=1e-7)
    assert oracle[_key(same, a, b)] - 2 * radius == pytest.approx(best, abs=1e-7)
    within = want + 150.0
    pairs, dist, _, _ = sk.self_pairs(points, ends, module, radius, within)
    expect = {k for k, v in oracle.items() if v - 2 * radius <= within - 1e-6}
    got = {_key(same, pa, pb) for pa, pb in pairs.tolist()}
    assert expect <= got
    for (pa, pb), d in zip(pairs.tolist(), dist, strict=True):
        assert d == pytest.approx(oracle[_key(same, pa, pb)] - 2 * radius, abs=1e-7)
        assert d <= within


def _oracle_index(lib_segments, oracle_segments) -> np.ndarray:
    """For each library member, the oracle member with the same two end points."""
    out = np.full(len(lib_segments), -1)
    for e, (p, q) in enumerate(lib_segments):
        gap = np.minimum(
            np.abs(oracle_segments[:, 0] - p).max(1) + np.abs(oracle_segments[:, 1] - q).max(1),
            np.abs(oracle_segments[:, 0] - q).max(1) + np.abs(oracle_segments[:, 1] - p).max(1),
        )
        out[e] = int(np.argmin(gap))
        assert gap[out[e]] < 1e-6
    assert sorted(out.tolist()) == list(range(len(oracle_segments)))
    return out


def _key(same, a, b):
    x, y = int(same[a]), int(same[b])
    return (x, y) if x < y else (y, x)


def test_curled_chain_comes_near_itself_and_straight_one_does_not():
    geom = vgt.paper_example().module
    straight = sk.self_minimum(*_library_points(geom, _curled(16, geom, 0.0)), 0.0)[0]
    curled = sk.self_minimum(*_library_points(geom, _curled(16, geom, 0.97)), 0.0)[0]
    assert curled < 0.5 * straight


def test_no_self_pairs_and_bad_input():
    geom = vgt.paper_example().module
    points, ends, module = _library_points(geom, _curled(1, geom, 0.0))
    assert sk.self_minimum(points, ends, module, 0.0) == (np.inf, -1, -1)
    assert sk.self_pairs(points, ends, module, 0.0, np.inf)[0].shape == (0, 2)
    with pytest.raises(ValueError, match="member_module"):
        sk.self_minimum(points, ends, module[:-1], 0.0)
    bad = ends.copy()
    bad[0, 0] = points.shape[0]
    with pytest.raises(ValueError, match="ends: row 0"):
        sk.self_pairs(points, bad, module, 0.0, 1.0)


def test_batched_minima_along_a_motion_match_the_oracle():
    """``self_minima`` warm-starts each sample from the previous closest pair: the values
    and pairs are still the least of every self pair (the oracle measures them all), also
    where the closest pair changes (the curl grows, reverses, and jumps to random bends)."""
    geom = vgt.paper_example().module
    rng = np.random.default_rng(3)
    lo, hi = geom.actuator_min, geom.actuator_max
    bends = [
        _curled(12, geom, b)
        for b in np.concatenate([np.linspace(0, 0.97, 25), np.linspace(0.97, 0.3, 10)])
    ]
    bends += [rng.uniform(lo, hi, (12, 3)) for _ in range(10)]
    stack = [_library_points(geom, a) for a in bends]
    _, ends, module = stack[0]
    points = np.ascontiguousarray(np.stack([p for p, _, _ in stack]))
    radius = 5.0
    dist, pairs = sk.self_minima(points, ends, module, radius)
    assert dist.shape == (len(bends),) and pairs.shape == (len(bends), 2)
    changes = 0
    for i, p in enumerate(points):
        want, _ = oracle_minimum(p, ends, module, radius)
        assert dist[i] == pytest.approx(want, abs=1e-7)
        assert dist[i] == sk.self_minimum(p, ends, module, radius)[0]
        a, b = pairs[i]
        assert a < b and abs(module[a] - module[b]) >= 2
        got = _oracle_distance(p[ends[a, 0]], p[ends[a, 1]], p[ends[b, 0]], p[ends[b, 1]])
        assert got - 2 * radius == pytest.approx(dist[i], abs=1e-7)
        changes += i > 0 and tuple(pairs[i]) != tuple(pairs[i - 1])
    assert changes >= 3  # the warm start was wrong often enough to be tested


def test_batched_minima_without_self_pairs():
    geom = vgt.paper_example().module
    points, ends, module = _library_points(geom, _curled(1, geom, 0.5))
    dist, pairs = sk.self_minima(np.stack([points, points]), ends, module, 1.0)
    assert np.isinf(dist).all() and (pairs == -1).all()
    dist, pairs = sk.self_minima(np.empty((0, *points.shape)), ends, module, 1.0)
    assert dist.shape == (0,) and pairs.shape == (0, 2)
    with pytest.raises(ValueError, match="member_module"):
        sk.self_minima(points[None], ends, module[:-1], 0.0)
