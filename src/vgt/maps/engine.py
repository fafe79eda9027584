"""Running a map's batches on Dask (distributed): the cluster, batch sizing, the results.

- :func:`dask_client` opens an embedded ``LocalCluster`` of ``workers``
  single-threaded worker processes on 127.0.0.1 (dashboard off, only critical logs,
  no statistical profiler: ``QUIET_WORKERS``), or connects to the existing
  scheduler at ``scheduler``.
- :func:`run_batches` scatters the scene to every worker once
  (``broadcast=True``), runs a pilot batch per worker, sizes the remaining
  batches from the measured planning time per target and the measured
  per-task overhead (:func:`batch_size`), keeps :data:`IN_FLIGHT` tasks per
  worker submitted (with ``retries``) and writes each finished batch to the
  run folder as it completes (in completion order, under a tqdm bar). A
  worker that dies mid-task loses nothing: the scheduler runs its tasks again
  elsewhere.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._progress import progress_bar
from ..errors import InputError
from ..scene import Scene
from .store import RunStore
from .targets import TargetSet
from .tasks import plan_part

__all__ = [
    "RETRIES",
    "TASK_SECONDS",
    "EngineStats",
    "batch_size",
    "dask_client",
    "describe_cluster",
    "load_kernels",
    "measure_task_overhead",
    "run_batches",
    "warm_up",
]

#: Times a failed task is retried (an exception in it; a dead worker's tasks are
#: rescheduled by the scheduler itself, up to ``distributed.scheduler.allowed-failures``).
RETRIES = 3

#: Aim for tasks of about this many seconds once the overhead bound is met: long
#: enough to amortise, short enough that a kill loses little and a bar moves.
TASK_SECONDS = 5.0

#: Largest per-task overhead, as a fraction of the task's planning time.
OVERHEAD_FRACTION = 0.10

#: Tasks kept in flight per worker slot (more are submitted as these finish, so a
#: map of millions of targets never floods the scheduler).
IN_FLIGHT = 4

#: Targets per pilot task (one per worker) by method.
PILOT = {"default": 2, "paper": 2048}

#: Dask settings of the embedded cluster's scheduler and workers. A worker's
#: statistical profiler samples the planning thread's stack every 10 ms and its
#: event loop ticks every 20 ms, each taking the GIL from the plan: 0.20 s of
#: other threads' CPU time per 0.87 s of planning in a worker (23 %), 0.03 s
#: (4 %) with these (benchmarks/README.md, "the worker against the loop").
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
}


@dataclass
class EngineStats:
    """What a run of :func:`run_batches` measured.

    Attributes
    ----------
    n_planned : int
        Targets planned in this run.
    n_tasks : int
        Tasks (batches) run.
    batch_size : int
        Targets per task after the pilot.
    plan_seconds : float
        Sum over tasks of the workers' planning time (s).
    encode_seconds : float
        Sum over tasks of the workers' time encoding their batch as Parquet (s).
    wall_seconds : float
        Wall-clock time of the run (s).
    task_overhead : float
        Measured cost of an empty task (s), per worker slot.
    setup_seconds : float
        Wall-clock time before the first task: warm-up, scatter, overhead probe (s).
    """

    n_planned: int = 0
    n_tasks: int = 0
    batch_size: int = 0
    plan_seconds: float = 0.0
    encode_seconds: float = 0.0
    wall_seconds: float = 0.0
    task_overhead: float = float("nan")
    setup_seconds: float = 0.0
    cluster: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the fields."""
        return {
            "n_planned": self.n_planned,
            "n_tasks": self.n_tasks,
            "batch_size": self.batch_size,
            "plan_seconds": self.plan_seconds,
            "encode_seconds": self.encode_seconds,
            "wall_seconds": self.wall_seconds,
            "task_overhead_s": self.task_overhead,
            "setup_seconds": self.setup_seconds,
        }


@contextlib.contextmanager
def dask_client(
    workers: int | None = None, scheduler: str | None = None, timeout: float = 10.0
) -> Iterator[tuple[Any, dict[str, Any]]]:
    """A Dask client and a description of its cluster, closed on exit.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the embedded LocalCluster (default: one per core);
        ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    timeout : float
        Seconds to wait for the scheduler (s).

    Raises
    ------
    InputError
        A bad ``workers`` count, or a scheduler that cannot be reached.
    """
    from distributed import Client

    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise InputError("scheduler", scheduler, "expected an address like tcp://HOST:PORT")
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, ValueError, TypeError) as err:  # TimeoutError is an OSError
            raise InputError("scheduler", scheduler, f"cannot connect ({err})") from err
        try:
            yield client, describe_cluster(client, "external")
        finally:
            client.close()
        return
    n = _workers(workers)
    import dask
    from distributed import LocalCluster

    with dask.config.set(QUIET_WORKERS):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics) bind 8787 unless told otherwise,
            # and a second map on the machine would then warn: any free loopback port
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,
        )
    try:
        with Client(cluster) as client:
            yield client, describe_cluster(client, "local")
    finally:
        cluster.close()


def _workers(workers) -> int:
    import os

    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise InputError("workers", workers, "expected an integer >= 1")
    return int(workers)


def describe_cluster(client, kind: str) -> dict[str, Any]:
    """Kind, scheduler address, workers, threads and Dask version of ``client``'s cluster."""
    import distributed

    info = client.scheduler_info()
    ws = info.get("workers", {})
    return {
        "kind": kind,
        "scheduler": info.get("address", ""),
        "workers": len(ws),
        "threads": int(sum(w.get("nthreads", 0) for w in ws.values())),
        "dask": distributed.__version__,
    }


def _noop(scene: Scene) -> int:
    return scene.n_modules


def load_kernels() -> float:
    """Compile, or load from the disk cache, the planners' kernels here; seconds taken."""
    from ..planning.warm import warm_up as planners_warm_up

    return planners_warm_up()


def warm_up() -> bool:
    """Import the planners and load their kernels on a worker: the first task only plans.

    The kernels are compiled at install; what a worker's first plan would
    pay is the imports of the search, SciPy's optimisers and the QP solvers.
    """
    load_kernels()
    from ..planning import plan_paper_batch
    from ..planning.api import actuator_verdicts, plan
    from ..planning.physical.structured import solve_default

    return all(f is not None for f in (plan, solve_default, plan_paper_batch, actuator_verdicts))


def measure_task_overhead(client, scene_future, slots: int, repeats: int = 4) -> float:
    """Seconds of cluster time an empty task costs, per worker slot (median of rounds)."""
    from distributed import wait

    rounds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        futs = [client.submit(_noop, scene_future, pure=False) for _ in range(2 * slots)]
        wait(futs)
        rounds.append((time.perf_counter() - t0) / 2.0)
    return float(np.median(rounds))


def batch_size(per_target: float, overhead: float, remaining: int, slots: int) -> int:
    """Targets per task.

    At least ``overhead / (OVERHEAD_FRACTION * per_target)`` (overhead at most
    10 % of the planning time); within that, about :data:`TASK_SECONDS` of
    planning per task, but no more than a quarter of each slot's share of the
    ``remaining`` targets, so that the work stays balanced.
    """
    per_target = max(per_target, 1e-9)
    least = math.ceil(overhead / (OVERHEAD_FRACTION * per_target))
    wanted = min(math.ceil(TASK_SECONDS / per_target), math.ceil(remaining / (4 * slots)))
    return int(max(1, least, wanted))


def _ranges(pending: np.ndarray, size: int) -> Iterator[tuple[int, int]]:
    """Contiguous runs of pending targets cut into ranges of at most ``size``.

    The pending targets are read now, not as the ranges are consumed.
    """
    return _cut(np.flatnonzero(pending), size)


def _cut(idx: np.ndarray, size: int) -> Iterator[tuple[int, int]]:
    if idx.size == 0:
        return
    cuts = np.flatnonzero(np.diff(idx) != 1) + 1
    for run in np.split(idx, cuts):
        a, b = int(run[0]), int(run[-1]) + 1
        for s in range(a, b, size):
            yield s, min(b, s + size)


def run_batches(
    client,
    scene: Scene,
    targets: TargetSet,
    pending: np.ndarray,
    store: RunStore,
    method: str,
    options: dict[str, Any],
    tip_tol: float,
    *,
    batch: int | None = None,
    progress: bool = True,
    stats: EngineStats | None = None,
    reuse: Any = None,
) -> EngineStats:
    """Plan every pending target on the cluster, writing each batch as it finishes.

    Parameters
    ----------
    client : distributed.Client
    scene : Scene
    targets : TargetSet
    pending : array of bool, shape (n,)
        Targets still to plan (True); updated in place as batches finish.
    store : RunStore
    method, options, tip_tol
        As for :func:`vgt.maps.tasks.plan_range`.
    batch : int, optional
        Fixed targets per task (skips the pilot and the sizing).
    progress : bool
        Show a tqdm bar (after 1 s).
    stats : EngineStats, optional
        Filled and returned.
    reuse : ForwardMap, optional
        Warm starts, as for :func:`vgt.maps.tasks.plan_range` (scattered once).
    """
    stats = stats or EngineStats()
    t0 = time.perf_counter()
    slots = max(1, sum(client.nthreads().values()))
    load_kernels()  # compiled once here, then loaded by every worker from the disk cache
    client.run(warm_up)
    scene_f = client.scatter(scene, broadcast=True, hash=False)
    reuse_f = None if reuse is None else client.scatter(reuse, broadcast=True, hash=False)
    bar = progress_bar(int(pending.sum()), progress, desc="workspace", unit="target")

    def run(ranges: Iterator[tuple[int, int]]) -> None:
        from distributed import as_completed

        futs: dict[Any, tuple[int, int]] = {}
        done = as_completed(with_results=True)

        def submit_next() -> None:
            r = next(ranges, None)
            if r is not None:
                f = client.submit(
                    plan_part,
                    scene_f,
                    targets,
                    r[0],
                    r[1],
                    method,
                    options,
                    tip_tol,
                    reuse_f,
                    retries=RETRIES,
                    pure=False,
                )
                futs[f] = r
                done.add(f)

        for _ in range(IN_FLIGHT * slots):
            submit_next()
        for fut, (data, secs, enc) in done:
            a, b = futs.pop(fut)
            submit_next()  # keep the workers fed before writing this one
            store.write_part(a, b, data)
            pending[a:b] = False
            stats.n_planned += b - a
            stats.n_tasks += 1
            stats.plan_seconds += secs
            stats.encode_seconds += enc
            bar.update(b - a)

    try:
        if batch is None:
            stats.task_overhead = measure_task_overhead(client, scene_f, slots)
        stats.setup_seconds += time.perf_counter() - t0
        if batch is None:
            run(itertools.islice(_ranges(pending, PILOT[method]), slots))
            per_target = stats.plan_seconds / max(stats.n_planned, 1)
            batch = batch_size(per_target, stats.task_overhead, int(pending.sum()), slots)
        stats.batch_size = int(batch)
        run(_ranges(pending, int(batch)))
    finally:
        bar.close()
    stats.wall_seconds += time.perf_counter() - t0
    return stats
