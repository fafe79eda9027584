"""The default planner against the paper's rod model on its ten targets, and timings.

Run ``python -m benchmarks.bench_physical``. For each target of the paper's
Table 2 (scene ``vgt.paper_example()``: stroke 493.02..665.21 derived from the
rod limits 740..850, sphere (400, 400, 400) r 300) it prints

- the paper's model (``method="paper"``): its tip's distance to the target,
  its actuators from the explicit chain ik and their worst excess over the
  stroke, the nodes' clearance (what the model constrains) and the smallest
  member clearance of the actual truss (what it does not);
- the default planner: status, tip error, stroke margin, member clearance,
  time per plan.

``python -m benchmarks.bench_physical --random 200`` also times the default
planner on the seeded random scenes of ``tests/test_physical_random_scenes.py``
(seed 2024; mixed shapes, and the same count with spheres only, where the rod
warm start applies) and on targets moved out of reach (1.6 times the random
targets), printing the success rate, statuses, the KKT residuals of the
successes and the median, p90 and max time per plan.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time

import numpy as np

import vgt
from vgt.chain import chain_ik
from vgt.distance import distances
from vgt.errors import UnreachableError
from vgt.planning.paper.data import PAPER_TARGETS as PAPER_TARGET_ARRAY
from vgt.truss import truss_members

TARGETS = [tuple(t) for t in PAPER_TARGET_ARRAY]


def member_clearance(scene, actuators) -> float:
    seg = truss_members(scene.module, actuators).segments
    return float(distances(scene.obstacles, seg[:, 0], seg[:, 1])[0].min())


def _stats(ms) -> str:
    ms = np.asarray(ms)
    return (
        f"median {np.median(ms):6.1f} ms, p90 {np.percentile(ms, 90):6.1f} ms, "
        f"max {ms.max():6.0f} ms"
    )


def random_scenes(n: int) -> None:
    """Time the default planner on the seeded random scenes and on unreachable targets."""
    from tests.support.physical_oracle import independent_check, random_case

    for label, kinds in (("mixed", ("sphere", "capsule", "box")), ("spheres", ("sphere",))):
        rng = np.random.default_rng(2024)
        cases = [random_case(rng, kinds=kinds) for _ in range(n)]
        for what, scale in (("feasible", 1.0), ("out of reach", 1.6)):
            times, kkt, statuses, bad = [], [], collections.Counter(), 0
            for c in cases[: n if scale == 1.0 else max(1, n // 10)]:
                target = scale * c.target
                res = vgt.plan(c.scene, target)
                times.append(1e3 * res.solve_time)
                statuses[res.status] += 1
                if res.success:
                    kkt.append(res.kkt_residual)
                    bad += not independent_check(c.scene, target, res.actuators).passes(c.scene)
            rate = statuses["converged"] / len(times)
            line = f"{label:8s} {what:12s} {len(times):4d} plans: {_stats(times)}; "
            line += f"success {rate:.1%} {dict(statuses)}"
            if kkt:
                line += (
                    f"; oracle failures {bad}; KKT median {np.median(kkt):.1e} max {max(kkt):.1e}"
                )
            print(line)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=0, help="also time N random scenes")
    args = parser.parse_args(argv)
    scene = vgt.paper_example()
    g = scene.module
    sphere = scene.obstacles[0]
    print(f"stroke [{g.actuator_min:.4f}, {g.actuator_max:.4f}], sphere {sphere.center}", end="")
    print(f" r {sphere.radius}")
    head = (
        f"{'#':>2} {'paper: reach':>12} {'stroke exc':>10} {'node clr':>8} {'member clr':>10} | "
        f"{'ours: status':>12} {'tip err':>8} {'reach gap':>9} {'stroke mgn':>10} "
        f"{'member clr':>10} {'ms':>5}"
    )
    print(head)
    print("-" * len(head))
    times = []
    for j, t in enumerate(TARGETS, start=1):
        target = np.array(t, dtype=float)
        p = vgt.plan(scene, target, method="paper")
        reach = np.linalg.norm(p.tip - target)
        node_clr = float((np.linalg.norm(p.nodes - sphere.center, axis=1) - sphere.radius).min())
        try:
            act = chain_ik(g, p.nodes)
            exc = float(max(g.actuator_min - act.min(), act.max() - g.actuator_max))
            mem = f"{member_clearance(scene, act):10.2f}"
            exc_s = f"{exc:10.2f}"
        except UnreachableError:
            mem, exc_s = f"{'no ik':>10}", f"{'no ik':>10}"
        t0 = time.perf_counter()
        d = vgt.plan(scene, target)
        dt = time.perf_counter() - t0
        times.append(dt)
        gap = d.tip_error if not d.success else 0.0
        print(
            f"{j:>2} {reach:12.2f} {exc_s} {node_clr:8.2f} {mem} | {d.status:>12} "
            f"{d.tip_error:8.1e} {gap:9.2f} {d.stroke_margin:10.2f} {d.min_clearance:10.4f} "
            f"{dt * 1e3:5.0f}"
        )
    print(f"default planner on the ten targets: {_stats(1e3 * np.array(times))}")
    if args.random:
        random_scenes(args.random)
    return 0


if __name__ == "__main__":
    sys.exit(main())
