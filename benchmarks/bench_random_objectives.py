"""Random scenes under either objective: which planner answers, the objective and the time.

Sixty scenes of 2-8 modules with mixed obstacles (``random_case`` of the tests' physical
oracle, one seed a scene, seeds 100-159 by default), each planned with
``objective="paper"`` or ``"motion"``. Prints one line a scene: seed, modules, status,
the planner that answered (``structured``, or ``slsqp`` as the fallback), the objective,
the KKT residual and the time, then how many fell back. Run it on two trees and compare
the lines to see what a change to the structured planner moved.

    PYTHONPATH=$PWD/src:$PWD python -m benchmarks.bench_random_objectives --objective paper
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import vgt


def main() -> None:
    from tests.support.physical_oracle import random_case

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objective", choices=("paper", "motion"), default="paper")
    parser.add_argument("--seeds", type=int, nargs=2, default=(100, 160), metavar=("FIRST", "END"))
    args = parser.parse_args()
    fallbacks = 0
    for seed in range(*args.seeds):
        rng = np.random.default_rng(seed)
        case = random_case(rng, n_modules=int(rng.integers(2, 9)))
        planner = dataclasses.replace(case.scene.planner, objective=args.objective)
        scene = dataclasses.replace(case.scene, planner=planner)
        t = time.perf_counter()
        res = vgt.plan(scene, case.target)
        ms = 1e3 * (time.perf_counter() - t)
        answered = res.diagnostics.get("planner", "?")
        fallbacks += answered == "slsqp"
        print(
            f"{seed} {scene.n_modules} {res.status} {answered} {res.objective:.10f} "
            f"{res.kkt_residual:.1e} {ms:.0f} ms",
            flush=True,
        )
    print(f"SLSQP fallbacks: {fallbacks} of {args.seeds[1] - args.seeds[0]}")


if __name__ == "__main__":
    main()
