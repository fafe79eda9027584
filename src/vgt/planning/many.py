"""``plan_many``: many targets with any planner, on the workspace engine (Dask).

Kept here under its name and signature; the work is done by
:func:`vgt.maps.many.plan_many` (the scene scattered once to every
worker, batches sized from a measured pilot, retried tasks). ``workers=1``
plans in this process.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..scene import Scene
from .result import PlanResult

__all__ = ["plan_many"]


def plan_many(
    scene: Scene,
    targets,
    method: str = "default",
    *,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> list[PlanResult]:
    """Plan every target of ``targets`` (k, 3) with ``method``; results in input order.

    Parameters
    ----------
    scene : Scene
    targets : array_like, shape (k, 3)
    method : {"default", "paper"}
    workers : int, optional
        Worker processes of the local Dask cluster; default one per core; 1
        runs in this process.
    progress : callable, optional
        Called as ``progress(done, total)`` as results arrive.
    **options
        Passed to :func:`vgt.plan` for every target; ``scheduler`` (an
        existing Dask scheduler's address) and ``batch`` (targets per task)
        go to the engine.

    Returns
    -------
    list of PlanResult
    """
    from ..maps.many import plan_many as _plan_many

    return _plan_many(scene, targets, method, workers=workers, progress=progress, **options)
