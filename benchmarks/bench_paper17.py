"""Problem (17)'s solvers per solve, as ratios to the yardstick timed in the same process.

Run: ``python -m benchmarks.bench_paper17 [--rounds R]``. Cases:

- Algorithm 1 (``solve_paper_sqp`` from the paper's ``X_0``, multipliers 0.003) on
  Table 2's ten targets and the three obstacle cases;
- the interior point alone (``solve_paper_fast(..., use_single_contact=False)``) on
  the three obstacle cases and ``scaling_problem(n)``, n = 10, 40, 100;
- the paper path (``bench_physical_speed.paper_path``).

Each case is timed ``rounds`` times, interleaved with the yardstick; the table gives
medians (ms per solve, or us per call for the paper path) and the median ratio to the
yardstick. The iteration counts and objectives are printed too, so that two trees
can be compared for the same work.
"""

from __future__ import annotations

import argparse
import statistics
import time

from vgt.planning import PaperProblem, solve_paper_sqp
from vgt.planning.paper.data import OBSTACLE_CASES, PAPER_TARGETS, paper_x0, scaling_problem
from vgt.planning.paper.fast import solve_paper_fast

from benchmarks.bench_physical_speed import paper_path
from benchmarks.yardstick import yardstick


def _cases():
    table2 = [PaperProblem.paper_example(tuple(t)) for t in PAPER_TARGETS]
    obstacles = [PaperProblem.paper_example(t, spheres=[(c, r)]) for c, r, t, _ in OBSTACLE_CASES]
    scaling = [scaling_problem(n) for n in (10, 40, 100)]

    def sqp(p):
        return solve_paper_sqp(p, x0=paper_x0(p.n), lambda0=0.003, record_history=False)

    def ipm(p):
        return solve_paper_fast(p, use_single_contact=False)

    return [
        ("Algorithm 1, Table 2 (10)", table2, sqp),
        ("Algorithm 1, obstacles (3)", obstacles, sqp),
        ("IPM, obstacles (3)", obstacles, ipm),
        ("IPM, scaling n=10,40,100", scaling, ipm),
    ]


def _time(problems, solve, repeats) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        for p in problems:
            solve(p)
    return (time.perf_counter() - t0) / (repeats * len(problems))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cases = _cases()
    for name, problems, solve in cases:  # the work: iterations and objectives
        res = [solve(p) for p in problems]
        print(
            f"{name}: iterations {[r.iterations for r in res]}, status "
            f"{sorted({r.status for r in res})}, objectives "
            f"{[round(float(r.objective), 6) for r in res]}"
        )
    times: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    ratios: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    yard = []
    for _ in range(args.rounds):
        y = yardstick(5)
        yard.append(y)
        for name, problems, solve in cases:
            t = _time(problems, solve, args.repeats)
            times[name].append(t)
            ratios[name].append(t / y)
    print(f"yardstick median {1e3 * statistics.median(yard):.2f} ms")
    print(f"{'case':32s} {'ms/solve':>9s} {'x yardstick':>12s}")
    for name, _, _ in cases:
        print(
            f"{name:32s} {1e3 * statistics.median(times[name]):9.3f} "
            f"{statistics.median(ratios[name]):12.4f}"
        )
    print(paper_path())


if __name__ == "__main__":
    main()
