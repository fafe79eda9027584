"""Many targets with any planner, spread over processes.

The paper's problem has a vectorised batch solver (:func:`plan_paper_batch`);
the default planner solves one nonlinear program per target, so a batch of
targets is split over worker processes (one per core by default).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from .._checks import check_array
from ..errors import InputError
from ..scene import Scene
from .result import PlanResult

__all__ = ["plan_many"]


def _plan_one(args: tuple[Scene, np.ndarray, str, dict[str, Any]]) -> PlanResult:
    from .api import plan

    scene, target, method, options = args
    return plan(scene, target, method=method, **options)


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
        Worker processes; default ``os.cpu_count()``; 1 runs in this process.
    progress : callable, optional
        Called as ``progress(done, total)`` after each target.
    **options
        Passed to :func:`vgt.plan` for every target.

    Returns
    -------
    list of PlanResult
    """
    arr = check_array(targets, "targets", (3,))
    if arr.ndim != 2:
        raise InputError("targets", f"array of shape {arr.shape}", "expected shape (k, 3)")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("workers", workers, "expected an integer >= 1")
    jobs = [(scene, t, method, options) for t in arr]
    total = len(jobs)
    if workers == 1 or total < 2:
        out = []
        for k, job in enumerate(jobs, start=1):
            out.append(_plan_one(job))
            if progress:
                progress(k, total)
        return out
    with ProcessPoolExecutor(max_workers=min(workers, total)) as pool:
        out = []
        chunk = max(1, total // (8 * workers))
        for k, res in enumerate(pool.map(_plan_one, jobs, chunksize=chunk), start=1):
            out.append(res)
            if progress:
                progress(k, total)
    return out
