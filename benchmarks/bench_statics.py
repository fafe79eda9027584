"""Timings of ``vgt.statics`` and of force-limited plans, against peers in the same process.

Run: ``python -m benchmarks.bench_statics [--yardstick PATH]``. Prints two tables:

- ``vgt.statics`` per configuration, one at a time and in a batch of 1000, for
  n = 3 and 20 modules; the peer is the chain's forward kinematics alone
  (``vgt.fk``, which statics includes), and ``vgt.loads.actuator_forces`` (the
  Jacobian transpose without the member forces) is shown beside it;
- force-limited plans on 3-6 modules (no obstacles, a 2000 N payload, the
  limit 0.92 times the largest force of the unconstrained plan, so that the
  least-motion plan overloads an actuator and a plan within the limit exists),
  median of 5 each, against the yardstick (scipy SLSQP on the paper's rod
  problem, :mod:`benchmarks.yardstick`) and the unconstrained plan, timed in
  the same process; ``cpu ratio`` is the ratio of the medians of this
  process's CPU time over 15 interleaved plan / yardstick solve pairs
  (:func:`cpu_medians`), which the other processes on a shared machine
  inflate much less.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import statistics
import time
from pathlib import Path

import numpy as np

import vgt
from vgt.loads import actuator_forces

YARDSTICK = Path(__file__).with_name("yardstick.py")


def per_call(fn, number: int, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def median_time(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def statics_rows() -> None:
    base = vgt.paper_example().module
    loads = vgt.Loads(tip_force=[0.0, 0.0, -2000.0], actuator_stiffness=2.0e4)
    rng = np.random.default_rng(3)
    print(f"{'vgt.statics, per configuration':34s} {'statics':>11s} {'forces':>11s} {'fk':>11s}")
    for n in (3, 20):
        scene = vgt.Scene(base, n, loads=loads)
        one = rng.uniform(520.0, 630.0, (n, 3))
        many = rng.uniform(520.0, 630.0, (1000, n, 3))
        for label, act, count, number in (("single", one, 1, 200), ("batch 1000", many, 1000, 2)):
            t_st = per_call(lambda a=act, s=scene: vgt.statics(s, a), number) / count
            t_f = per_call(lambda a=act, s=scene: actuator_forces(s, a), number) / count
            t_fk = per_call(lambda a=act, s=scene: vgt.fk(s, a), number) / count
            print(
                f"{f'n = {n}, {label}':34s} {t_st * 1e6:8.1f} us {t_f * 1e6:8.1f} us "
                f"{t_fk * 1e6:8.1f} us   ({t_st / t_fk:.1f}x fk)"
            )


def cpu_medians(scene, target, yard, pairs: int = 15) -> tuple[float, float]:
    """Medians of this process's CPU time of a plan and of a yardstick solve, interleaved.

    ``time.process_time`` of ``pairs`` plan / ``yardstick.solve_once`` pairs:
    the other processes of a shared machine inflate it much less than wall time.
    """
    if yard is None:
        return float("nan"), float("nan")
    plans, solves = [], []
    for _ in range(pairs):
        t0 = time.process_time()
        vgt.plan(scene, target)
        plans.append(time.process_time() - t0)
        t0 = time.process_time()
        yard.solve_once()
        solves.append(time.process_time() - t0)
    return statistics.median(plans), statistics.median(solves)


def plan_rows(yardstick_path: Path) -> None:
    yard = None
    if yardstick_path.is_file():
        spec = importlib.util.spec_from_file_location("yardstick", yardstick_path)
        assert spec is not None and spec.loader is not None
        yard = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(yard)
    else:
        print(f"(no yardstick at {yardstick_path}: ratios skipped)")
    base = vgt.paper_example().module
    print(
        f"\n{'force-limited plan':22s} {'limited':>10s} {'free':>10s} {'yardstick':>10s} "
        f"{'ratio':>7s} {'cpu ratio':>9s}  status, planner"
    )
    for n in (3, 4, 5, 6):
        target = (790.0 * n, -120.0, 160.0)
        free_scene = vgt.Scene(base, n, loads=vgt.Loads(tip_force=[0.0, 0.0, -2000.0]))
        free = vgt.plan(free_scene, target)
        limit = 0.92 * float(np.abs(free.actuator_forces).max())
        loads = dataclasses.replace(free_scene.loads, actuator_force_max=limit)
        scene = dataclasses.replace(free_scene, loads=loads)
        res = vgt.plan(scene, target)  # warm
        t_lim = median_time(lambda s=scene, t=target: vgt.plan(s, t))
        t_free = median_time(lambda s=free_scene, t=target: vgt.plan(s, t))
        t_yard = yard.yardstick(repeats=5) if yard is not None else float("nan")
        c_lim, c_yard = cpu_medians(scene, target, yard)
        print(
            f"{f'n = {n}':22s} {t_lim * 1e3:7.1f} ms {t_free * 1e3:7.1f} ms "
            f"{t_yard * 1e3:7.2f} ms {t_lim / t_yard:6.1f}x {c_lim / c_yard:8.1f}x  {res.status}, "
            f"{res.diagnostics.get('planner')} (force margin {res.force_margin:.3g})"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--yardstick", type=Path, default=YARDSTICK)
    args = parser.parse_args()
    statics_rows()
    plan_rows(args.yardstick)


if __name__ == "__main__":
    main()
