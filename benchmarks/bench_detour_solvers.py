"""The waypoint optimisation's two solvers side by side on the detour cases of bench_motion.

Run ``python -m benchmarks.bench_detour_solvers`` from the repository root. Per case:
``smooth_motion`` with ``solver="slsqp"`` (scipy's SLSQP per round) and ``solver="daqp"``
(the small SQP on DAQP), best of ``--repeat`` wall times, each over the SLSQP rod
yardstick timed (5 solves) just before the case; ``ratio`` = duration over the straight
move's time-optimal bound, ``polish`` = the optimisation's stage (ms).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vgt.motion import smooth_motion

from benchmarks.bench_motion import _cases
from benchmarks.yardstick import yardstick

SOLVERS = ("slsqp", "daqp")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    head = [f"{s} {h}" for s in SOLVERS for h in ("ratio", "x yard", "polish")]
    print(f"{'case':22s} {'yard ms':>8s} " + " ".join(f"{h:>13s}" for h in head))
    chain: dict[str, list] = {s: [] for s in SOLVERS}
    for name, scene, start, goal in _cases(False):
        yard = yardstick(5)
        cells = []
        for solver in SOLVERS:
            best, out = np.inf, None
            for _ in range(max(1, args.repeat)):
                t0 = time.perf_counter()
                out = smooth_motion(scene, start, goal, sampling=False, solver=solver)
                best = min(best, time.perf_counter() - t0)
            ratio = out.duration / out.time_optimal_bound if out.success else np.inf
            polish = out.info["stage_times_s"].get("polish", 0.0) * 1e3
            cells += [ratio, best / yard, polish]
            if name.startswith("n="):
                chain[solver].append((ratio, best / yard))
        print(f"{name:22s} {yard * 1e3:8.2f} " + " ".join(f"{c:13.3f}" for c in cells))
    for solver in SOLVERS:
        r, x = np.array(chain[solver]).T
        print(
            f"chain cases, {solver}: median ratio {np.median(r):.3f} (max {r.max():.3f}, "
            f"{int((r <= 1.15).sum())} of {len(r)} within 1.15), median x yard "
            f"{np.median(x):.1f} (max {x.max():.1f})"
        )


if __name__ == "__main__":
    main()
