"""Per-call and batch timings of one module's inverse and forward kinematics.

Run: ``python -m benchmarks.bench_kinematics``. Prints a table; the peer for
``forward`` is scipy's generic root finder on the same closure equations.
"""

from __future__ import annotations

import timeit

import numpy as np
from scipy.optimize import fsolve

import vgt
from vgt import module as mod


def best_time(fn, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    geom = vgt.paper_example().module
    rng = np.random.default_rng(7)
    batch = 100_000
    lengths = rng.uniform(geom.actuator_min, geom.actuator_max, (batch, 3))
    tops = mod.forward(geom, lengths).top
    one_len, one_top = lengths[0], tops[0]

    def scipy_forward():
        fsolve(lambda th: mod.closure(geom, th, one_len), np.full(3, 1.9106), full_output=True)

    rows = [
        ("inverse, one call", best_time(lambda: mod.inverse(geom, one_top), 2000), 1),
        ("forward, one call", best_time(lambda: mod.forward(geom, one_len), 500), 1),
        ("forward, scipy fsolve peer, one call", best_time(scipy_forward, 200), 1),
        ("inverse, batch of 100,000", best_time(lambda: mod.inverse(geom, tops), 3), batch),
        ("forward, batch of 100,000", best_time(lambda: mod.forward(geom, lengths), 3), batch),
    ]
    print(f"{'case':40s} {'time per call':>15s} {'modules/s':>14s}")
    for name, t, count in rows:
        print(f"{name:40s} {t * 1e6:12.1f} us {count / t:14,.0f}")
    ratio = rows[2][1] / rows[1][1]
    print(f"\nforward one call vs scipy fsolve: {ratio:.1f}x faster")


if __name__ == "__main__":
    main()
