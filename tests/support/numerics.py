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
