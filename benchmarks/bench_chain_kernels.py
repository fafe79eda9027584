"""Per call, numba against Cython, of the structured planner's chain kernels, in one process.

Run ``python -m benchmarks.bench_chain_kernels [--lengths 3 6 20] [--repeat 7]`` from the
repository root. Until numba goes (the lead deletes this script with
``vgt.compiled``).

Inputs are real planning inputs: the points and tip polishes of plans of seeded
random scenes (spheres, capsules and boxes; :mod:`tests.support.chain_capture`), and
from each point the arguments the planner forms (:func:`~tests.support.chain_capture.point_inputs`).
Kernels: ``point_values`` (forward kinematics from the previous point's angles, every
joint, the chords, the pair screen within 50 length units), ``point_rates``,
``packed_second``, ``clearance_world`` (the captured point's pairs within 250 units,
random weights) and ``polish_tip`` (the captured polishes). Each kernel is called on
every captured input in turn, numba's then Cython's, ``--repeat`` times interleaved
(the machine's load hits both alike); a column is the median over the repeats of the
mean time per call (microseconds), ``ratio`` numba / Cython.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vgt.compiled import chain_point as numba_point
from vgt.compiled import clearance as numba_clearance
from vgt.compiled import polish as numba_polish
from vgt.kernels import chain_point, clearance

from tests.support.chain_capture import capture, point_inputs

try:  # the Cython polish (stage chain3), when present
    from vgt.kernels import polish as cython_polish
except ImportError:  # pragma: no cover - before the port
    cython_polish = None


def _calls(cap, rng) -> dict:
    """``name -> list of argument tuples`` for one chain length."""
    calls: dict = {"point_values": [], "point_rates": [], "packed_second": [],
                   "clearance_world": [], "polish_tip": list(cap.polishes)}  # fmt: skip
    previous = None
    for model, values in cap.points:
        x, theta = values[0], values[1]
        start = theta if previous is None else previous
        previous = theta
        calls["point_values"].append((x, start, False, model, 50.0, 3.0))
        calls["point_rates"].append((values, model))
        calls["packed_second"].append((model[0], x, theta))
        calls["clearance_world"].append(point_inputs(model, values, rng)["clearance_world"])
    return calls


def _time(fn, args_list, number: int) -> float:
    t0 = time.perf_counter()
    for _ in range(number):
        for args in args_list:
            fn(*args)
    return (time.perf_counter() - t0) / (number * len(args_list)) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=int, nargs="+", default=[3, 6, 20])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    pairs = {
        "point_values": (numba_point.point_values, chain_point.point_values),
        "point_rates": (numba_point.point_rates, chain_point.point_rates),
        "packed_second": (numba_point.packed_second, chain_point.packed_second),
        "clearance_world": (numba_clearance.clearance_world, clearance.clearance_world),
        "polish_tip": (numba_polish.polish_tip, getattr(cython_polish, "polish_tip", None)),
    }
    print(f"{'kernel':16} {'n':>3} {'inputs':>6} {'numba us':>9} {'cython us':>9} {'ratio':>6}")
    for n in args.lengths:
        cap = capture(n, range(args.seeds), per_plan=8)
        calls = _calls(cap, np.random.default_rng(n))
        for name, (nb, cy) in pairs.items():
            todo = calls[name]
            if not todo:
                continue
            for fn in (nb, cy):  # compile / load, and warm the caches
                if fn is not None:
                    _time(fn, todo, 1)
            number = max(1, int(2000 / len(todo)))
            t_nb, t_cy = [], []
            for _ in range(args.repeat):
                t_nb.append(_time(nb, todo, number))
                if cy is not None:
                    t_cy.append(_time(cy, todo, number))
            m_nb = float(np.median(t_nb))
            if cy is None:
                print(f"{name:16} {n:3d} {len(todo):6d} {m_nb:9.1f} {'-':>9} {'-':>6}")
                continue
            m_cy = float(np.median(t_cy))
            print(f"{name:16} {n:3d} {len(todo):6d} {m_nb:9.1f} {m_cy:9.1f} {m_nb / m_cy:6.2f}")


if __name__ == "__main__":
    main()
