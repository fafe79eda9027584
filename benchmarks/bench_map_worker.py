"""A map worker against the in-process loop: the same targets, alternating, CPU time apart.

``python -m benchmarks.bench_map_worker [--targets 60] [--rounds 3]``

For each Dask configuration (``default``: Dask's own; ``quiet``:
:data:`vgt.maps.engine.QUIET_WORKERS`, what ``vgt workspace`` runs its embedded
cluster with), one ``LocalCluster`` of one single-threaded worker process is
started and warmed up (:func:`vgt.maps.engine.warm_up`, a 3-target task); then
the targets of the box mostly out of reach (``bench_workspace.py``'s third
case) are planned ``rounds`` times by :func:`vgt.maps.tasks.plan_range`, in the
worker and in this process by turns. Per side it prints the wall time, the
planning thread's CPU time and the CPU time of the process's other threads
(in the worker: its event loop, heartbeats, monitors and statistical
profiler, which take the GIL from the plan).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

import vgt
from vgt.maps.engine import QUIET_WORKERS, warm_up
from vgt.maps.targets import make_targets
from vgt.maps.tasks import plan_range


def timed(scene, targets, start: int, stop: int) -> tuple[float, float, float]:
    """Wall, process CPU and thread CPU seconds of planning ``start .. stop - 1``."""
    t0, c0, h0 = time.perf_counter(), time.process_time(), time.thread_time()
    plan_range(scene, targets, start, stop, "default", {}, 1e-6 * scene.module.batten)
    return time.perf_counter() - t0, time.process_time() - c0, time.thread_time() - h0


def far_box(scene) -> tuple[float, ...]:
    big = scene.n_modules * (2.0 * scene.module.longeron + scene.module.joint_offset)
    lo, hi = big * np.array([0.55, -0.15, -0.15]), big * np.array([0.9, 0.15, 0.15])
    return (*lo, *hi)


def compare(config: str, n: int, rounds: int) -> None:
    import dask
    from distributed import Client, LocalCluster

    scene = vgt.paper_example()
    targets = make_targets(far_box(scene), samples=n, seed=1)
    settings = QUIET_WORKERS if config == "quiet" else {}
    with dask.config.set(settings):
        cluster = LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        )
    with Client(cluster) as client:
        client.run(warm_up)
        warm_up()
        scene_f = client.scatter(scene, broadcast=True)
        client.submit(timed, scene_f, targets, 0, 3, pure=False).result()
        timed(scene, targets, 0, 3)
        worker, loop = [], []
        for _ in range(rounds):
            worker.append(client.submit(timed, scene_f, targets, 0, n, pure=False).result())
            loop.append(timed(scene, targets, 0, n))
    cluster.close()
    w, h = np.array(worker), np.array(loop)
    print(
        f"{config:8s} worker: wall {w[:, 0].sum():6.3f} s, planning thread {w[:, 2].sum():6.3f} s, "
        f"other threads {(w[:, 1] - w[:, 2]).sum():6.3f} s | loop: wall {h[:, 0].sum():6.3f} s, "
        f"thread {h[:, 2].sum():6.3f} s, other {(h[:, 1] - h[:, 2]).sum():6.3f} s | "
        f"wall worker/loop {w[:, 0].sum() / h[:, 0].sum():.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=60)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=2, help="runs of each configuration, by turns")
    args = ap.parse_args()
    for _ in range(args.repeat):
        for config in ("default", "quiet"):
            compare(config, args.targets, args.rounds)


if __name__ == "__main__":
    main()
