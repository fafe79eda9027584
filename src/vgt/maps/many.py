"""``plan_many``: a list of targets planned on the workspace engine (Dask), results in order.

The same engine as the maps: the scene is scattered to every worker once,
targets go in batches sized from a measured pilot (overhead under 10 % of
planning), tasks are retried, a dead worker's tasks run again elsewhere.
Unlike a map, nothing is written to disk and every :class:`~vgt.planning.PlanResult` comes
back whole. ``workers=1`` (without a scheduler) plans in this process: there
is nothing to set up for a few targets.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .._checks import check_array
from ..errors import InputError
from ..scene import Scene
from .engine import (
    PILOT,
    RETRIES,
    batch_size,
    dask_client,
    load_kernels,
    measure_task_overhead,
    warm_up,
)

__all__ = ["plan_many"]


def _plan_targets(scene: Scene, targets: np.ndarray, method: str, options: dict[str, Any]):
    """Plan each target with :func:`vgt.plan`; return the results and the seconds taken."""
    from ..planning.api import plan

    t0 = time.perf_counter()
    out = [plan(scene, t, method=method, **options) for t in targets]
    return out, time.perf_counter() - t0


def plan_many(
    scene: Scene,
    targets,
    method: str = "default",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    batch: int | None = None,
    **options: Any,
) -> list:
    """Plan every target of ``targets`` (k, 3) with ``method``; results in input order.

    Parameters
    ----------
    scene : Scene
    targets : array_like, shape (k, 3)
    method : {"default", "paper"}
    workers : int, optional
        Worker processes of the embedded Dask cluster (default: one per core); 1 plans in
        this process.
    scheduler : str, optional
        Address of an existing Dask scheduler to run on instead.
    progress : callable, optional
        Called as ``progress(done, total)`` as results arrive.
    batch : int, optional
        Targets per task (default: sized from a measured pilot).
    **options
        Passed to :func:`vgt.plan` for every target.

    Returns
    -------
    list of PlanResult
    """
    arr = check_array(targets, "targets", (3,))
    if arr.ndim != 2:
        raise InputError("targets", f"array of shape {arr.shape}", "expected shape (k, 3)")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InputError("workers", workers, "expected an integer >= 1")
    total = len(arr)
    if workers == 1 and scheduler is None:
        out = []
        for k, t in enumerate(arr, start=1):
            out.extend(_plan_targets(scene, t[None], method, options)[0])
            if progress:
                progress(k, total)
        return out
    results: list = [None] * total
    if not total:
        return results
    with dask_client(workers, scheduler) as (client, _):
        _run(client, scene, arr, method, options, results, progress, batch)
    return results


def _run(client, scene, arr, method, options, results, progress, batch) -> None:
    from distributed import as_completed

    slots = max(1, sum(client.nthreads().values()))
    load_kernels()  # compiled once here, then loaded by every worker from the disk cache
    client.run(warm_up)
    scene_f = client.scatter(scene, broadcast=True, hash=False)
    done = [0]

    def submit(a: int, b: int):
        f = client.submit(
            _plan_targets, scene_f, arr[a:b], method, options, retries=RETRIES, pure=False
        )
        return f, (a, b)

    def collect(futs: dict) -> float:
        seconds = 0.0
        for fut, (res, secs) in as_completed(list(futs), with_results=True):
            a, b = futs.pop(fut)
            results[a:b] = res
            seconds += secs
            done[0] += b - a
            if progress:
                progress(done[0], len(arr))
        return seconds

    start = 0
    if batch is None:  # a pilot task per slot, then batches sized from what it measured
        overhead = measure_task_overhead(client, scene_f, slots)
        step = PILOT["default"]
        start = min(len(arr), slots * step)
        per_target = collect(dict(submit(a, min(a + step, start)) for a in range(0, start, step)))
        batch = batch_size(per_target / max(start, 1), overhead, len(arr) - start, slots)
    collect(dict(submit(a, min(a + batch, len(arr))) for a in range(start, len(arr), batch)))
