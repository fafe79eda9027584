"""Algorithm 1 (``method="paper"``) from starts inside a sphere: outcomes and times.

Run ``python -m benchmarks.bench_paper_elastic [--count N] [--seed S]`` from the
repository root. Cases, all on the paper's 3-module arm (rods 740..850, weights 0.01)
from the scene's start ``X_0 = (795 i, 0, 0)`` (rods at mid-range):

- ``issue``: the issue's scene, sphere (800, 0, 0) r 120, target (2300, 100, 100),
  through ``vgt.plan`` (its physical check included);
- ``inside r60``: the same with radius 60 (a stroke-feasible optimum);
- ``on axis``: targets (2400, 0, 0) and (2560, 0, 0) with that sphere (a saddle of
  the violation on the axis, left along its negative curvature);
- ``random``: ``N`` scenes of ``tests/support/paper_scenes.random_scene`` (a Table 2
  target, one or two spheres of radius 60..300 covering start nodes, often
  centrally), by Algorithm 1 without and with the second-order correction, and
  by scipy SLSQP from the same start (the peer, in the same process);
- ``infeasible``: sphere (0, 0, 0) r 2600 over the whole reach (``|O_3| <= 2550``).

For each: the status counts, the median / p90 / max time per plan (ms, the
median of 3 calls each), and for ``random`` how often the plan's objective is
within 1e-6 of the best of SLSQP from 8 other starts (``best``) and no worse
than SLSQP from the same start, or SLSQP from it found no feasible point
(``same``); ``elastic used``: runs with an elastic step or an escape. The
yardstick: a Table 2 plan (feasible start, no sphere), the median over its ten
targets, and each case's median in those.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections import Counter

import numpy as np
from scipy.optimize import minimize

import vgt
from vgt.planning import PaperProblem, solve_paper_sqp
from vgt.planning.paper.data import PAPER_TARGETS

from tests.support.paper_oracle import slsqp_objectives
from tests.support.paper_scenes import SCENE, off_axis_starts, random_scene


def timed(fun, repeats: int = 3):
    """``(result, median seconds)`` of ``repeats`` calls of ``fun()``."""
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fun()
        times.append(time.perf_counter() - t0)
    return res, float(np.median(times))


def slsqp(p: PaperProblem):
    """scipy SLSQP on problem (17) from ``p.x0`` (the options of the tests' oracle)."""
    cons = {"type": "ineq", "fun": p.constraints, "jac": p.jacobian}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minimize(
            p.objective,
            p.x0,
            jac=p.gradient,
            constraints=[cons],
            method="SLSQP",
            options={"maxiter": 500, "ftol": 1e-14},
        )


def row(name: str, statuses, times, yard: float, extra: str = "") -> None:
    t = 1e3 * np.asarray(times)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(Counter(statuses).items()))
    print(
        f"{name:<22} {len(t):>4} {np.median(t):>8.2f} {np.percentile(t, 90):>8.2f} "
        f"{t.max():>8.2f} {np.median(t) / yard:>7.1f}  {counts}{extra}"
    )


def scene_of(center, radius):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scene.toml"
        path.write_text(SCENE.format(cx=center[0], cy=center[1], cz=center[2], r=radius))
        return vgt.load_scene(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=48, help="random scenes")
    ap.add_argument("--seed", type=int, default=4)
    args = ap.parse_args()

    table = vgt.paper_example()
    yard_times = [timed(lambda t=t: vgt.plan(table, t, method="paper"))[1] for t in PAPER_TARGETS]
    yard = 1e3 * float(np.median(yard_times))
    print(f"yardstick: a Table 2 plan (vgt.plan, method paper), median {yard:.2f} ms")
    print(f"{'case':<22} {'n':>4} {'median':>8} {'p90':>8} {'max':>8} {'x yard':>7}  statuses")

    for name, (center, radius), targets in (
        ("issue (vgt.plan)", ((800.0, 0, 0), 120.0), [(2300.0, 100.0, 100.0)]),
        ("inside r60 (vgt.plan)", ((800.0, 0, 0), 60.0), [(2300.0, 100.0, 100.0)]),
        ("on axis (vgt.plan)", ((800.0, 0, 0), 120.0), [(2400.0, 0, 0), (2560.0, 0, 0)]),
        ("infeasible (vgt.plan)", ((0.0, 0, 0), 2600.0), [(2300.0, 100.0, 100.0)]),
    ):
        scene = scene_of(center, radius)
        runs = [timed(lambda t=t, s=scene: vgt.plan(s, t, method="paper")) for t in targets]
        row(name, [r.status for r, _ in runs], [s for _, s in runs], yard)

    rng = np.random.default_rng(args.seed)
    problems, bests = [], []
    for _ in range(args.count):
        p = random_scene(rng)
        problems.append(p)
        found = slsqp_objectives(p, off_axis_starts(p.target, rng))
        bests.append(min(found) if found else np.inf)
    for label, kw in (("random", {}), ("random, SOC", {"second_order_correction": True})):
        runs = [timed(lambda p=p, kw=kw: solve_paper_sqp(p, eps2=1e-7, **kw)) for p in problems]
        pairs = zip(runs, bests, strict=True)
        best = sum(r.success and r.objective <= b * (1 + 1e-6) for (r, _), b in pairs)
        same = 0
        for (r, _), p in zip(runs, problems, strict=True):
            s = slsqp_objectives(p, [p.x0])
            same += r.success and (not s or r.objective <= s[0] * (1 + 1e-6))
        elastic = sum(
            r.diagnostics["elastic_steps"] + r.diagnostics["elastic_escapes"] > 0 for r, _ in runs
        )
        row(
            label,
            [r.status for r, _ in runs],
            [s for _, s in runs],
            yard,
            f"; best {best}, same {same}, elastic used {elastic}",
        )
    runs = [timed(lambda p=p: slsqp(p)) for p in problems]
    pairs = zip(runs, problems, strict=True)
    ok = [p.max_violation(r.x) <= 1e-6 and r.success for (r, _), p in pairs]
    row(
        "random, SLSQP same x0",
        ["feasible" if k else "not feasible" for k in ok],
        [s for _, s in runs],
        yard,
    )


if __name__ == "__main__":
    main()
