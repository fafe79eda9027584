"""Small numerical helpers shared by the tests (independent of vgt)."""

from __future__ import annotations

import numpy as np

#: The keys every plan's JSON carries (the documented interface; extra keys are allowed).
PLAN_JSON_KEYS = (
    "status",
    "success",
    "message",
    "target",
    "tip",
    "nodes",
    "actuators",
    "objective",
    "iterations",
    "max_violation",
    "solve_time_s",
)


def central_diff(fun, X: np.ndarray, h: float) -> np.ndarray:
    """Central differences of ``fun`` at ``X`` (k,) with step ``h``: shape (..., k)."""
    cols = []
    for j in range(X.size):
        e = np.zeros_like(X)
        e[j] = h
        cols.append((np.asarray(fun(X + e)) - np.asarray(fun(X - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def stroke_chains(lo: float, hi: float, shape: tuple, rng, edge_share: float) -> np.ndarray:
    """Actuator lengths of ``shape`` (count, n, 3) in ``[lo, hi]``, some within 1 of a limit.

    The witnesses a stroke proof must never refuse: uniform in the stroke, and
    that share of the lengths drawn within 1 of ``lo`` or ``hi`` (half each).
    """
    acts = rng.uniform(lo, hi, size=shape)
    edge = rng.random(shape) < edge_share
    near = np.where(rng.random(shape) < 0.5, lo + rng.random(shape), hi - rng.random(shape))
    return np.where(edge, near, acts)
