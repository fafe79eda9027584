"""The structured SQP's kernels per call: the Cython core against the numba kernels it replaces.

Run ``python -m benchmarks.bench_sqp_kernels [--repeat R]`` from the repository root.
The arguments are those real plans pass (:func:`tests.support.sqp_capture.capture`:
seeded random scenes of 3, 6 and 20 modules, one per obstacle kind), and each
kernel of ``vgt.kernels.sqp_terms`` is called on them in the same process as
its numba twin in ``vgt.compiled.sqp_terms`` (compiled and warmed first):
``dense_step`` (the QP, its dual active-set solve and the step's terms),
``linearisation`` (with the Hessian, at the points ``iteration_terms``
linearises), ``iteration_terms`` and ``line_search`` (where the Cython module has them).
Time: per captured call the best of ``R`` rounds of 5 calls, then the median
over a size's calls (us), and the ratio numba / Cython of those medians.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vgt.compiled import sqp_terms as nb_sqp_terms
from vgt.kernels import sqp_terms

from tests.support.sqp_capture import capture, point_arguments


def _per_call(fn, args, repeat: int) -> float:
    """The best of ``repeat`` rounds of 5 calls ``fn(*args)``, per call (s)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(5):
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / 5)
    return best


def _calls(seen) -> dict[str, list[tuple[int, tuple]]]:
    """The benchmarked kernels' captured calls, ``linearisation``'s derived from the iterations."""
    calls = {name: seen[name] for name in ("dense_step", "iteration_terms", "line_search")}
    lin = []
    for n, args in seen["iteration_terms"]:
        lin_args, _, _, (exact, hard) = point_arguments(args)
        lin.append((n, (*lin_args, True, exact, hard)))
    calls["linearisation"] = lin
    return calls


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="rounds per call (default 7)")
    args = ap.parse_args(argv)
    calls = _calls(capture())
    print(f"{'kernel':<16} {'n':>3} {'calls':>5} {'numba us':>10} {'Cython us':>10} {'ratio':>6}")
    for name, got in calls.items():
        cy = getattr(sqp_terms, name, None)
        nb = getattr(nb_sqp_terms, name)
        for n in sorted({size for size, _ in got}):
            sample = [a for size, a in got if size == n]
            for a in sample[:2]:  # compiled and warm
                nb(*a)
                if cy is not None:
                    cy(*a)
            t_nb = float(np.median([_per_call(nb, a, args.repeat) for a in sample])) * 1e6
            if cy is None:
                print(f"{name:<16} {n:>3} {len(sample):>5} {t_nb:>10.1f} {'(numba)':>10} {'':>6}")
                continue
            t_cy = float(np.median([_per_call(cy, a, args.repeat) for a in sample])) * 1e6
            print(
                f"{name:<16} {n:>3} {len(sample):>5} {t_nb:>10.1f} {t_cy:>10.1f} "
                f"{t_nb / t_cy:>6.2f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
