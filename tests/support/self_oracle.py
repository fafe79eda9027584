"""The arm against itself in numpy: every member pair of modules two or more apart, no screen.

(With ``gap=1`` instead the members of adjacent modules that share no joint.)

An oracle of :mod:`vgt.kernels.self_clearance`, written another way: a pair's
distance is the least of the interior critical point of ``|a(s) - b(t)|^2``
(where the 2x2 normal equations' solution lies in the unit square) and the
four end point x segment distances (each the projection clipped to the
segment), vectorised over all pairs.
"""

from __future__ import annotations

import numpy as np

__all__ = ["segment_distances", "self_minimum", "self_pair_distances"]


def _point_segment(p, a, b) -> np.ndarray:
    d = b - a
    t = np.clip(np.einsum("...k,...k", p - a, d) / np.einsum("...k,...k", d, d), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * d), axis=-1)


def segment_distances(a0, a1, b0, b1) -> np.ndarray:
    """Least distance of segments ``a0-a1`` and ``b0-b1``, arrays of shape (..., 3) -> (...)."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    aa, ee, bb = (np.einsum("...k,...k", x, y) for x, y in ((d1, d1), (d2, d2), (d1, d2)))
    cc, ff = np.einsum("...k,...k", d1, r), np.einsum("...k,...k", d2, r)
    best = np.minimum.reduce(
        [
            _point_segment(a0, b0, b1),
            _point_segment(a1, b0, b1),
            _point_segment(b0, a0, a1),
            _point_segment(b1, a0, a1),
        ]
    )
    det = aa * ee - bb * bb
    ok = np.abs(det) > 1e-12 * aa * ee
    safe = np.where(ok, det, 1.0)
    s = (bb * ff - cc * ee) / safe  # Cramer on [[aa, -bb], [-bb, ee]] (s, t) = (-cc, ff)
    t = (aa * ff - bb * cc) / safe
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    gap = np.linalg.norm(a0 + s[..., None] * d1 - (b0 + t[..., None] * d2), axis=-1)
    return np.where(inside, np.minimum(best, gap), best)


def self_pair_distances(points, ends, module, gap: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Every member pair ``a < b`` with ``|module[a] - module[b]| >= 2`` and its distance.

    ``gap`` 1: instead the pairs of adjacent modules whose members share no joint.
    """
    module, ends = np.asarray(module), np.asarray(ends)
    a, b = np.triu_indices(len(module), 1)
    apart = np.abs(module[a] - module[b])
    shared = (ends[a][:, :, None] == ends[b][:, None, :]).any(axis=(1, 2))
    keep = (apart >= 2) if gap == 2 else ((apart == 1) & ~shared)
    a, b = a[keep], b[keep]
    seg = np.asarray(points, dtype=float)[np.asarray(ends)]
    return np.stack([a, b], axis=1), segment_distances(seg[a, 0], seg[a, 1], seg[b, 0], seg[b, 1])


def self_minimum(
    points, ends, module, radius: float, gap: int = 2
) -> tuple[float, tuple[int, int]]:
    """Least surface distance over the self pairs and its members (``inf, (-1, -1)`` if none).

    ``gap`` as :func:`self_pair_distances`.
    """
    pairs, dist = self_pair_distances(points, ends, module, gap)
    if dist.size == 0:
        return float("inf"), (-1, -1)
    i = int(np.argmin(dist))
    return float(dist[i] - 2.0 * radius), (int(pairs[i, 0]), int(pairs[i, 1]))
