"""The stroke-limited reach proof against today's member bound: coverage and cost.

Run ``python -m benchmarks.bench_stroke_reach [--count N]`` from the repository root.
For the paper's arm (n = 3) and a wide-stroke arm (actuators 430..700, n = 5):
the time to build the proof once per design (the interval branch and bounds) and
per refusal call once cached, and the fraction of ``N`` uniform targets in the
box ``[-n (2 l + s), n (2 l + s)]^3`` refused by ``bounds.reach_refusal`` (the
``n (2 l + s)`` bound) and by ``stroke_reach.stroke_reach_refusal``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import vgt
from vgt.planning.physical import stroke_reach as sr
from vgt.planning.physical.bounds import max_reach, reach_refusal


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20000)
    args = ap.parse_args()
    paper = vgt.paper_example()
    wide = vgt.Scene(
        module=dataclasses.replace(paper.module, actuator_min=430.0, actuator_max=700.0),
        n_modules=5,
    )
    rng = np.random.default_rng(0)
    print(
        f"{'arm':<22} {'build s':>8} {'call us':>8} {'reach':>9} {'n(2l+s)':>8} "
        f"{'refused: member':>16} {'stroke':>7}"
    )
    for name, scene in (("paper, n 3", paper), ("wide stroke, n 5", wide)):
        t0 = time.perf_counter()
        bound = sr.chain_stroke_reach(scene)
        sr.module_tilt(scene.module)
        build = time.perf_counter() - t0
        big = max_reach(scene)
        targets = rng.uniform(-big, big, size=(args.count, 3))
        t0 = time.perf_counter()
        stroke = sum(sr.stroke_reach_refusal(scene, t) is not None for t in targets)
        call = (time.perf_counter() - t0) / len(targets)
        member = sum(reach_refusal(scene, t) is not None for t in targets)
        print(
            f"{name:<22} {build:>8.2f} {1e6 * call:>8.1f} {bound:>9.2f} {big:>8.0f} "
            f"{member / len(targets):>16.3f} {stroke / len(targets):>7.3f}"
        )


if __name__ == "__main__":
    main()
