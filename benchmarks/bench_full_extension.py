"""Targets near full extension: the structured planner against SLSQP, and the yardstick.

Each target is the tip of a configuration with every actuator near its upper bound,
bent at random, at 97-99.5 % of the straight full-stroke chain's reach
(:func:`full_extension_cases`). Under the paper's objective (module heights, plus
``PAPER_TIE_BREAK`` of the motion term) the optimum has most actuators on the upper
bound; under the motion objective few. Prints, per case, the structured planner's
outcome (certified or not, its strategy, solves), its time, SLSQP's objective on the
same scene (``--slsqp``), and the times as ratios to the yardstick timed in this process.

    python -m benchmarks.bench_full_extension --n 10 20 --objective paper --count 6
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

import vgt

from benchmarks.yardstick import yardstick


def full_extension_cases(
    n: int, count: int, objective: str = "paper", seed: int = 11
) -> list[tuple[vgt.Scene, np.ndarray, float]]:
    """``count`` scenes of ``n`` paper modules, no obstacles, and targets near full extension.

    Returns ``(scene, target, fraction)``: ``target`` the tip of ``upper - b w u``
    (``u`` uniform cubed, so most actuators sit near the upper bound; ``b`` found by
    bisection) at ``fraction`` (uniform in 0.97..0.995) of the straight chain's reach
    with every actuator at its upper bound.
    """
    rng = np.random.default_rng([seed, n])
    base = vgt.Scene(vgt.paper_example().module, n)
    planner = dataclasses.replace(base.planner, objective=objective)
    scene = dataclasses.replace(base, planner=planner)
    g = scene.module
    width = g.actuator_max - g.actuator_min
    reach = float(np.linalg.norm(vgt.fk(scene, np.full((n, 3), g.actuator_max)).tip))
    out = []
    while len(out) < count:
        frac = float(rng.uniform(0.97, 0.995))
        u = rng.uniform(0.0, 1.0, (n, 3)) ** 3
        lo, hi = 0.0, 1.0
        tip = np.zeros(3)
        for _ in range(50):
            b = 0.5 * (lo + hi)
            tip = vgt.fk(scene, g.actuator_max - b * width * u).tip
            lo, hi = (b, hi) if np.linalg.norm(tip) / reach > frac else (lo, b)
        out.append((scene, tip, frac))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 20, 30, 40])
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--objective", choices=("paper", "motion"), default="paper")
    ap.add_argument("--slsqp", action="store_true", help="also plan each with solver='slsqp'")
    args = ap.parse_args(argv)
    vgt.plan(*full_extension_cases(3, 1, args.objective)[0][:2])  # load the kernels
    yard = 1e3 * yardstick()
    print(f"yardstick {yard:.2f} ms; objective {args.objective}")
    for n in args.n:
        times = []
        cases = full_extension_cases(n, args.count, args.objective)
        for i, (scene, target, frac) in enumerate(cases):
            t = time.perf_counter()
            res = vgt.plan(scene, target)
            ms = 1e3 * (time.perf_counter() - t)
            times.append(ms)
            d = res.diagnostics
            line = (
                f"n={n:2d} #{i} {100 * frac:5.2f} %  {res.status:12s} {d['planner']:9s} "
                f"{d.get('strategy', ''):30s} objective {res.objective:.9f} "
                f"kkt {res.kkt_residual:.1e}  {ms:7.1f} ms ({ms / yard:6.1f}x)"
            )
            if args.slsqp:
                ref = vgt.plan(scene, target, solver="slsqp")
                rel = (res.objective - ref.objective) / abs(ref.objective)
                line += f"  slsqp {ref.status} {ref.objective:.9f} (ours {rel:+.2e} rel)"
            print(line)
        print(f"n={n:2d} median {statistics.median(times):.1f} ms "
              f"({statistics.median(times) / yard:.1f}x yardstick)")  # fmt: skip


if __name__ == "__main__":
    main()
