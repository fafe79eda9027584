"""Workspace maps on Dask: targets per second against workers, per-task overhead, scaling.

Run ``python benchmarks/bench_workspace.py`` (``--quick`` for fewer targets,
``--only far`` for the box mostly out of reach alone, ``--far-samples`` for its
number of targets, ``--only near`` for a box mostly in reach, ``--reuse`` to
time and count the warm starts of ``workspace(..., reuse=True)`` too).
For each method, on the same targets:

- ``loop``: the planner called in this process, one target after another
  (``vgt.plan`` for "default"; one call of the paper's batch solver plus the
  actuator checks, i.e. :func:`vgt.maps.tasks.plan_range` on the whole
  range, for "paper");
- ``workers=1`` and ``workers=2``: :func:`vgt.workspace` on an embedded
  LocalCluster (cluster start-up timed apart), batch size chosen by the engine.

A third case maps the box ``[0.55, 0.9] x [-0.15, 0.15]^2`` times ``n (2 l + s)``
of the paper's scene with the default planner: most of it out of reach (beyond
the stroke, inside or behind the sphere), as a workspace map is.

Each case times the SLSQP rod yardstick (``benchmarks/yardstick.py``) before and
after the loop and after each cluster run; ``per yd`` is targets planned per
yardstick (the median of those timings), wall time everything included but the
cluster's start-up (issue 24's bars: 0.5 on one core, 1 on 2 workers).

The per-task overhead is ``(workers * wall - loop time) / tasks``: what a task
costs beyond the planning it does, and its share of the planning time. The
estimate for a 10-million-target map uses the measured per-target cost of the
1-worker run and the measured 2-worker efficiency, on machines like this one
(``os.cpu_count()`` cores each), plus the measured cluster start-up.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

import vgt
from vgt import workspace
from vgt.geometry import ModuleGeometry
from vgt.maps.engine import dask_client
from vgt.maps.forward import forward_covered, forward_map
from vgt.maps.targets import make_targets
from vgt.maps.tasks import plan_range
from vgt.scene import PaperModel, Scene

BIG = 10_000_000


def loop_time(scene, targets, method) -> float:
    t0 = time.perf_counter()
    if method == "default":
        for t in targets.coords(0, len(targets)):
            vgt.plan(scene, t)
    else:
        plan_range(scene, targets, 0, len(targets), "paper", {}, 1e-6 * scene.module.batten)
    return time.perf_counter() - t0


def reuse_loop(scene, targets, forward_samples, options) -> dict:
    """Single plans and reuse, in this process: times, rows, what differs."""
    tol = 1e-6 * scene.module.batten
    t0 = time.perf_counter()
    single, _ = plan_range(scene, targets, 0, len(targets), "default", options, tol)
    t_single = time.perf_counter() - t0
    t0 = time.perf_counter()
    fm = forward_map(scene, targets, forward_samples, targets.seed)
    t_forward = time.perf_counter() - t0
    rows, _ = plan_range(scene, targets, 0, len(targets), "default", options, tol, fm)
    t_reuse = time.perf_counter() - t0
    covered = forward_covered(fm, targets.coords(0, len(targets)))
    return {
        "single": t_single,
        "reuse": t_reuse,
        "forward": t_forward,
        "fm": fm,
        "reached_single": int(single["reached"].sum()),
        "reached_reuse": int(rows["reached"].sum()),
        "gained": int((rows["success"] & ~single["success"]).sum()),
        "lost": int((single["success"] & ~rows["success"]).sum()),
        "status_differs": int((rows["status"] != single["status"]).sum()),
        "warm_tried": int(np.isin(rows["start"], ("forward", "neighbour", "single")).sum()),
        "covered": int((covered & single["reached"]).sum()),
    }


def bench_reuse(label, scene, box, n, repeat, forward_samples, options=None) -> None:
    """Targets per yardstick with and without reuse, in this process and on 1 and 2 workers."""
    from benchmarks.yardstick import yardstick

    targets = make_targets(box, samples=n, seed=1)
    yard = [yardstick()]
    options = dict(options or {})
    loops = [reuse_loop(scene, targets, forward_samples, options) for _ in range(repeat)]
    yard.append(yardstick())
    lp = {k: min(r[k] for r in loops) if k in ("single", "reuse", "forward") else loops[0][k]
          for k in loops[0]}  # fmt: skip
    walls = {}
    for w in (1, 2):
        for reuse in (False, True):
            walls[w, reuse] = on_cluster(
                scene, box, n, "default", w, repeat, reuse=reuse,
                forward_samples=forward_samples, options=options,
            )["wall"]  # fmt: skip
            yard.append(yardstick())
    ys = float(np.median(yard))
    fm = lp["fm"]
    print(
        f"\n{label}: {n} targets, reuse (forward map of {forward_samples} samples), "
        f"planner options {options}"
    )
    print(
        f"  yardstick {1e3 * ys:.2f} ms (median of {len(yard)}); forward map "
        f"{lp['forward']:.3f} s ({1e6 * lp['forward'] / max(forward_samples, 1):.1f} us/sample), "
        f"{fm.n_screened} clear, {fm.n_in_box} in the box, {fm.n_cells} cells of "
        f"{int(np.prod(fm.shape))} certified ({fm.n_checked} checks from scratch)"
    )
    print(
        f"  reached: single {lp['reached_single']}, reuse {lp['reached_reuse']} "
        f"(gained {lp['gained']}, lost {lp['lost']}, status differs {lp['status_differs']}; "
        f"warm plans tried {lp['warm_tried']}); reached targets in a forward-certified cell: "
        f"{lp['covered']} of {lp['reached_single']}"
    )
    head = ("", "loop s", "loop /yd", "1 wk /yd", "2 wk /yd", "ms/reached")
    print("  " + "".join(f"{h:>11}" for h in head))
    for name, key, reuse in (("single", "single", False), ("reuse", "reuse", True)):
        reached = lp["reached_reuse" if reuse else "reached_single"]
        row = (
            name,
            f"{lp[key]:.3f}",
            f"{ys * n / lp[key]:.2f}",
            f"{ys * n / walls[1, reuse]:.2f}",
            f"{ys * n / walls[2, reuse]:.2f}",
            f"{1e3 * lp[key] / max(reached, 1):.2f}",
        )
        print("  " + "".join(f"{v:>11}" for v in row))
    print("  (/yd: targets per yardstick, wall time; reuse's loop includes its forward map)")


def on_cluster(scene, box, n, method, workers, repeat, **reuse) -> dict:
    t0 = time.perf_counter()
    with dask_client(workers) as (client, _):
        client.wait_for_workers(workers)
        startup = time.perf_counter() - t0
        runs = []
        # a small map (seed 0) warms the workers up (imports, caches); then the best of
        # `repeat` runs on the benchmark's targets (seed 1, those of the loop)
        for k, size in enumerate([max(2, n // 20)] + [n] * repeat):
            with tempfile.TemporaryDirectory() as tmp:
                res = workspace(
                    scene,
                    box,
                    samples=size,
                    seed=min(k, 1),
                    method=method,
                    out=tmp,
                    client=client,
                    progress=False,
                    pictures=False,
                    **reuse,
                )
            if k:  # a forward map (reuse) is computed before the run: its time counts too
                runs.append((res.stats, 0.0 if res.forward is None else res.forward.seconds))
    st, fwd = min(runs, key=lambda r: r[0].wall_seconds - r[0].setup_seconds + r[1])
    return {
        "startup": startup,
        "wall": st.wall_seconds - st.setup_seconds + fwd,
        "setup": st.setup_seconds,
        "tasks": st.n_tasks,
        "batch": st.batch_size,
        "plan": st.plan_seconds,
        "encode": st.encode_seconds,
        "empty_task": st.task_overhead,
    }


def bench(label, scene, box, n, method, repeat) -> dict:
    from benchmarks.yardstick import yardstick

    targets = make_targets(box, samples=n, seed=1)
    yard = [yardstick()]
    loop = min(loop_time(scene, targets, method) for _ in range(repeat))
    yard.append(yardstick())
    runs = {}
    for w in (1, 2):
        runs[w] = on_cluster(scene, box, n, method, w, repeat)
        yard.append(yardstick())
    ys = float(np.median(yard))  # the SLSQP rod yardstick, timed between the runs here
    print(f"\n{label}: {n} targets, method {method!r}")
    print(
        f"  loop in this process: {loop:.3f} s, {n / loop:.1f} targets/s, "
        f"{ys * n / loop:.2f} targets per yardstick ({1e3 * ys:.2f} ms, median of 4 timings)"
    )
    head = (
        "workers",
        "tasks",
        "batch",
        "wall s",
        "targets/s",
        "vs loop",
        "plan s",
        "encode",
        "other",
        "overhead",
        "empty task",
        "setup s",
        "per yd",
    )
    print("  " + "".join(f"{h:>11}" for h in head))
    print(
        "  "
        + "".join(
            f"{u:>11}"
            for u in (
                "",
                "",
                "",
                "",
                "",
                "",
                "in tasks",
                "ms/task",
                "ms/task",
                "% of plan",
                "ms",
                "",
                "targets",
            )
        )
    )
    for w, r in runs.items():
        idle = w * r["wall"] - r["plan"]  # worker time not spent planning
        other = (idle - r["encode"]) / r["tasks"]  # dispatch, transfer, waiting
        row = (
            w,
            r["tasks"],
            r["batch"],
            f"{r['wall']:.3f}",
            f"{n / r['wall']:.1f}",
            f"{loop / r['wall']:.2f}x",
            f"{r['plan']:.3f}",
            f"{1e3 * r['encode'] / r['tasks']:.1f}",
            f"{1e3 * other:.1f}",
            f"{100 * idle / r['plan']:.1f}",
            f"{1e3 * r['empty_task']:.1f}",
            f"{r['setup']:.2f}",
            f"{ys * n / r['wall']:.2f}",
        )
        print("  " + "".join(f"{v:>11}" for v in row))
    starts = ", ".join(f"{r['startup']:.1f} s" for r in runs.values())
    print(
        f"  (cluster start-up {starts}; encode: Parquet on the worker; other: dispatch, transfer)"
    )
    return {"loop": loop, "runs": runs, "n": n, "yardstick": ys}


def estimate(label, res) -> None:
    n, r1, r2 = res["n"], res["runs"][1], res["runs"][2]
    per_target = r1["wall"] / n  # one worker process, overhead included
    eff = (r1["wall"] / r2["wall"]) / 2  # measured parallel efficiency of 2 workers
    cores = os.cpu_count() or 1
    startup = max(r1["startup"] + r1["setup"], r2["startup"] + r2["setup"])
    print(
        f"\n{label}: 10 million targets, estimated from {1e3 * per_target:.4f} ms/target on "
        f"one worker and {100 * eff:.0f} % efficiency at 2 workers ({cores} cores/machine)"
    )
    print(f"  {'machines':>8}  {'workers':>7}  {'time':>12}")
    for m in (1, 10, 100):
        w = m * cores
        t = BIG * per_target / (w * min(1.0, eff)) + startup
        print(f"  {m:8d}  {w:7d}  {t / 3600:9.2f} h  ({t:,.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=2, help="best of this many timed runs")
    ap.add_argument(
        "--only",
        choices=("default", "paper", "far", "near"),
        default=None,
        help="one case: the default planner's box, the paper's batch solver, the box "
        "mostly out of reach, or the box mostly in reach",
    )
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="with far / near: also maps with reuse=True (warm starts, a forward map)",
    )
    ap.add_argument("--forward-samples", type=int, default=20_000)
    ap.add_argument(
        "--max-iter",
        type=int,
        default=None,
        help="with --reuse: the planner's max_iter in the reuse comparison (a cut budget "
        "makes single plans refuse reachable targets, which warm starts may reach)",
    )
    ap.add_argument(
        "--far-samples",
        type=int,
        default=None,
        help="targets of the box mostly out of reach (default 300, 60 with --quick)",
    )
    ap.add_argument(
        "--modules",
        type=int,
        default=3,
        help="modules of the far group's arm (the refusal benchmark's scene; default 3)",
    )
    args = ap.parse_args()
    scene = vgt.paper_example()
    runs = []
    if args.only in (None, "default"):
        n_default = 8 if args.quick else 48
        box = (1800.0, -500.0, -500.0, 2700.0, 500.0, 500.0)
        d = bench("default planner, paper scene", scene, box, n_default, "default", args.repeat)
        runs.append(("default planner", d))
    if args.only in (None, "paper"):
        rod = Scene(ModuleGeometry(475.0, 475.0, 82.0, 300.0, 800.0), 3, PaperModel(weights=1e-12))
        n_paper = 100_000 if args.quick else 400_000
        p = bench(
            "paper batch solver, rod scene",
            rod,
            (2500, -510, -510, 2600, 510, 510),
            n_paper,
            "paper",
            args.repeat,
        )
        runs.append(("paper batch solver", p))
    if args.only in (None, "far"):
        from benchmarks.bench_physical_speed import refusal_box

        scene = refusal_box(args.modules, 1)[0][0]  # the paper's arm, n modules
        big = args.modules * (2.0 * scene.module.longeron + scene.module.joint_offset)
        lo, hi = big * np.array([0.55, -0.15, -0.15]), big * np.array([0.9, 0.15, 0.15])
        far = bench(
            f"default planner, paper scene (n = {args.modules}), a box mostly out of reach",
            scene,
            (*lo, *hi),
            args.far_samples or (60 if args.quick else 300),
            "default",
            args.repeat,
        )
        runs.append(("default planner, mostly out of reach", far))
        if args.reuse:
            bench_reuse(
                f"default planner, paper scene (n = {args.modules}), a box mostly out of reach",
                scene,
                (*lo, *hi),
                args.far_samples or (60 if args.quick else 300),
                args.repeat,
                args.forward_samples,
                {} if args.max_iter is None else {"max_iter": args.max_iter},
            )
    if args.only in (None, "near"):
        scene = vgt.paper_example()
        near = (2300.0, -250.0, -250.0, 2550.0, 250.0, 250.0)  # about 88 % reached
        n_near = 40 if args.quick else 200
        res = bench("default planner, paper scene, a box mostly in reach", scene, near,
                    n_near, "default", args.repeat)  # fmt: skip
        runs.append(("default planner, mostly in reach", res))
        if args.reuse:
            bench_reuse("default planner, paper scene, a box mostly in reach", scene, near,
                        n_near, args.repeat, args.forward_samples,
                        {} if args.max_iter is None else {"max_iter": args.max_iter})  # fmt: skip
    for label, res in runs:
        estimate(label, res)


if __name__ == "__main__":
    main()
