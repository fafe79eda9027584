"""Per-call cost of the signed distances and of the physical check.

1. One from-scratch check (:func:`vgt.planning.physical.check.check_configuration`)
   of a 3- and a 20-module configuration among 3 obstacles (sphere, capsule,
   box), median per call.
2. :func:`vgt.distance.point_distance` and :func:`vgt.distance.segment_distance`
   on batches of 100,000 points and segments per shape kind (their numba peers
   went with numba: benchmarks/README.md keeps the last ratios measured).

The script uses only names that exist before and after the move to the
compiled core, so it measures either checkout:
``PYTHONPATH=src python -m benchmarks.bench_distance_check``.
"""

from __future__ import annotations

import statistics
import time
from functools import partial

import numpy as np

import vgt
from vgt.distance import point_distance, segment_distance
from vgt.obstacles import Box, Capsule, Sphere
from vgt.planning.physical.check import check_configuration
from vgt.scene import Scene

BATCH = 100_000


def _median_s(fun, repeats: int, inner: int = 1) -> float:
    fun()  # warm (imports, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fun()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def _obstacles() -> tuple:
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return (
        Sphere([900.0, 300.0, 0.0], 150.0),
        Capsule([600.0, -400.0, -200.0], [1500.0, -300.0, 300.0], 80.0),
        Box([1800.0, 200.0, 400.0], [120.0, 200.0, 90.0], rot),
    )


def bench_check() -> None:
    geom = vgt.paper_example().module
    rng = np.random.default_rng(5)
    for n in (3, 20):
        scene = Scene(geom, n, obstacles=_obstacles())
        act = rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))
        target = np.array([2300.0, 100.0, 100.0])
        sec = _median_s(partial(check_configuration, scene, target, act), 30, 50)
        print(f"check, {n:2d} modules, 3 obstacles: {sec * 1e6:8.1f} us per call")


def bench_distances() -> None:
    rng = np.random.default_rng(6)
    for ob in _obstacles():
        p = rng.normal(size=(BATCH, 3)) * 600.0 + np.array([1000.0, 0.0, 0.0])
        a = rng.normal(size=(BATCH, 3)) * 600.0 + np.array([1000.0, 0.0, 0.0])
        b = a + rng.normal(size=(BATCH, 3)) * 300.0
        rows = {
            "points": _median_s(partial(point_distance, ob, p), 7),
            "segments": _median_s(partial(segment_distance, ob, a, b), 7),
        }
        for what, ours in rows.items():
            print(f"{ob.kind:8s} {what:8s} x {BATCH}: vgt.distance {ours * 1e3:7.2f} ms")


if __name__ == "__main__":
    bench_check()
    bench_distances()
