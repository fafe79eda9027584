"""The Cython chain kinematics cores against the numba copies they replace, until numba goes.

On the configurations real plans linearise at (``benchmarks.bench_compiled_kinematics.capture``:
3 to 40 modules, spheres, capsules and boxes): the same Newton verdicts, the
derivatives bit for bit, the frames and joints to rounding (the Cython frames
sum ``O_{i-1} + R_{i-1} Ot`` term by term, numba as ``O_{i-1} + (R_{i-1} Ot)``).
Delete with ``vgt.compiled``.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.compiled import kinematics as nb
from vgt.kernels import kinematics as _k

from benchmarks.bench_compiled_kinematics import capture


@pytest.fixture(scope="module")
def captured():
    got = capture(sizes=(3, 6, 20, 40), per_size=1)
    assert {c["x"].shape[0] for c in got} == {3, 6, 20, 40}
    return got


def _rel(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def test_chain_state_matches_numba_on_plans(captured):
    worst = 0.0
    for case in captured:
        p, act, start = case["p"], case["x"], case["start"]
        n = act.shape[0]
        th, nodes = np.empty((1, n, 3)), np.empty((1, n, 3))
        rots, parent = np.empty((1, n, 3, 3)), np.empty((1, n, 3, 3))
        points, res, ok = np.empty((1, 9 * n + 3, 3)), np.empty(1), np.empty(1, dtype=np.uint8)
        _k.chain_state(p, act[None], start[None], False, th, nodes, rots, parent, points, res, ok)
        want = [np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3))]
        want.append(np.empty((9 * n + 3, 3)))
        good, residual = nb._chain_state_core(p, act, start, False, *want)
        assert bool(ok[0]) == good
        if not good:
            continue
        assert np.array_equal(th[0], want[0]) and np.array_equal(rots[0], want[2])
        assert np.array_equal(parent[0], want[3])
        for got, ref in ((nodes[0], want[1]), (points[0], want[4])):
            worst = max(worst, _rel(got, ref))
        assert abs(res[0] - residual) <= 1e-15
    assert worst <= 1e-14


def test_derivatives_match_numba_bit_for_bit_on_plans(captured):
    for case in captured:
        p, act, theta = case["p"], case["x"], case["theta"]
        n = act.shape[0]
        dth, du, dtop, omega = (np.empty((n, 3, 3)) for _ in range(4))
        dg, dh = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
        assert _k.derivatives(p, act, theta, dth, dg, dh, du, dtop, omega) == -1
        want = [np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3, 3))]
        want.append(np.empty((n, 3, 3, 3)))
        assert nb._chain_derivatives_core(p, act, theta, *want)
        for got, ref in zip((dtop, omega, dg, dh), want, strict=True):
            assert np.array_equal(got, ref)
        second = [np.empty((n, 3, 3, 3)) for _ in range(2)]
        second += [np.empty((n, 3, 3, 3, 3)) for _ in range(2)]
        assert _k.second(p, act, theta, *second) == -1
        ref2 = [np.empty_like(a) for a in second]
        assert nb._chain_second_core(p, act, theta, *ref2)
        for got, ref in zip(second, ref2, strict=True):
            assert np.array_equal(got, ref)
