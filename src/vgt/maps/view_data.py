"""A map's targets for a 3D view: decimated evenly, labelled by status (JSON-ready, no drawing).

``DIR/reachable.json`` is :func:`reachable_data`; the viewer page of
:mod:`vgt.viz.pictures` uses :func:`view_labels` and :func:`view_index`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MAX_VIEW_POINTS", "reachable_data", "view_index", "view_labels"]

#: Most targets written for the 3D view (a bigger map is decimated).
MAX_VIEW_POINTS = 200_000


def view_index(n: int, max_points: int) -> np.ndarray:
    """At most ``max_points`` evenly spread indices of ``n`` targets."""
    return np.unique(np.linspace(0, n - 1, min(n, max_points)).round().astype(np.int64))


def view_labels(res) -> np.ndarray:
    """Status per target for the 3D view: ``"converged, tip short"`` for a plan not reached."""
    status = res.column("status").astype(object)
    status[(status == "converged") & ~res.column("reached")] = "converged, tip short"
    return status.astype(str)


def reachable_data(res, max_points: int = MAX_VIEW_POINTS) -> dict[str, Any]:
    """The map as points and statuses (JSON-ready), for a 3D view of the reachable set.

    A map of more than ``max_points`` targets is evenly decimated (``"every"``
    says how: 1 is every target).
    """
    n = res.n_targets
    idx = view_index(n, max_points)
    clear = res.column("min_clearance")[idx]
    clear_list = clear.tolist()
    for i in np.flatnonzero(~np.isfinite(clear)):  # JSON has no inf or NaN
        clear_list[i] = None
    return {
        "points": res.points[idx].tolist(),
        "status": res.column("status")[idx].tolist(),
        "reached": res.column("reached")[idx].tolist(),
        "min_clearance": clear_list,
        "every": n / len(idx),
    }
