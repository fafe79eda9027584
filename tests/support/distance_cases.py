"""Seeded obstacles, points and segments of every kind for the distance tests.

Far, near, crossing, inside, zero-length, very short, axis-parallel and
centred cases about each of six shapes (sphere, capsule, a zero-length
capsule, a rotated box, an axis-aligned box, a cube).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vgt.obstacles import Box, Capsule, Sphere

ROT = Rotation.from_euler("zyx", [30.0, -20.0, 65.0], degrees=True).as_matrix()


def shapes():
    return {
        "sphere": Sphere([100.0, -50.0, 30.0], 120.0),
        "capsule": Capsule([-80.0, 20.0, 10.0], [150.0, 90.0, -60.0], 45.0),
        "point_capsule": Capsule([10.0, -20.0, 5.0], [10.0, -20.0, 5.0], 30.0),
        "box": Box([20.0, 10.0, -30.0], [90.0, 40.0, 150.0], ROT),
        "aligned_box": Box([5.0, -3.0, 2.0], [40.0, 25.0, 60.0]),
        "cube": Box([0.0, 0.0, 0.0], [50.0, 50.0, 50.0]),
    }


SHAPES = shapes()
IDS = list(SHAPES)


def centre_and_size(ob):
    lo, hi = ob.bounds()
    return 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))


def scale_of(ob):
    """The scene scale: the largest coordinate of the obstacle's bounding box."""
    return float(np.abs(ob.bounds()).max())


def directions(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def random_points(ob, rng, n):
    """Far, near-surface, inside and exactly central points, mixed."""
    c, size = centre_and_size(ob)
    k = n // 5
    far = c + rng.normal(size=(k, 3)) * 4.0 * size
    near = c + directions(rng, k) * size * rng.uniform(0.3, 1.6, size=(k, 1))
    inside = c + rng.uniform(-1.0, 1.0, size=(k, 3)) * size * 0.8
    grid = c + rng.integers(-2, 3, size=(k, 3)) * 0.5 * size  # on planes of symmetry
    centre = np.tile(c, (n - 4 * k, 1))
    return np.concatenate([far, near, inside, grid, centre])


def random_segments(ob, rng, n, axis_parallel=True):
    """Segments of every kind about ``ob``: (a, b), each (n, 3)."""
    c, size = centre_and_size(ob)
    k = n // 8
    parts = []
    a = c + rng.normal(size=(k, 3)) * 3.0 * size  # far and crossing, long
    parts.append((a, a + rng.normal(size=(k, 3)) * 2.0 * size))
    a = c + directions(rng, k) * size * rng.uniform(0.5, 1.5, size=(k, 1))  # near
    parts.append((a, a + rng.normal(size=(k, 3)) * 0.5 * size))
    s = rng.normal(size=(k, 3)) * size  # through the centre
    parts.append((c + s, c - s * rng.uniform(0.2, 2.0, size=(k, 1))))
    a = c + rng.uniform(-0.7, 0.7, size=(k, 3)) * size  # inside (mostly)
    parts.append((a, c + rng.uniform(-0.7, 0.7, size=(k, 3)) * size))
    a = random_points(ob, rng, k)  # zero length
    parts.append((a, a.copy()))
    a = c + rng.normal(size=(k, 3)) * size  # very short
    parts.append((a, a + rng.normal(size=(k, 3)) * 1e-9 * size))
    a = c + rng.normal(size=(k, 3)) * size  # end point at the centre
    parts.append((a, np.tile(c, (k, 1))))
    m = n - 7 * k
    a = c + rng.normal(size=(m, 3)) * 1.5 * size
    if axis_parallel:  # along a world axis: parallel to faces of an aligned box
        step = np.zeros((m, 3))
        step[np.arange(m), rng.integers(0, 3, m)] = rng.normal(size=m) * 2.0 * size
        parts.append((a, a + step))
    else:
        parts.append((a, a + rng.normal(size=(m, 3)) * size))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def is_rotated(ob):
    return isinstance(ob, Box) and not np.array_equal(ob.rotation, np.eye(3))
