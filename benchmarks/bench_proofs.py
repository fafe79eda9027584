"""The proofs of unreachability: a new process's answer, and their cost in every plan.

1. ``solve_time_s`` of ``vgt plan --target ... --json`` in a new process for a
   target of each proof (beyond the reach, beyond the stroke-limited reach
   radially and sideways, inside the paper's sphere, inside the stroke-limited
   hole), and whether the search was imported: the proofs run before it is.
   The stroke-limited reach and hole are read from their disk cache (built by
   the first run if missing).
2. In one process, the proofs' step of every plan
   (:func:`vgt.planning.physical.structured._proof`, numpy) on the benchmark's
   mixed scenes (3-6 modules, 1-3 obstacles), against its peer: the same
   signed distances from the compiled core
   (:func:`vgt.distance.point_distance` per obstacle for the blocked-target
   test, :func:`vgt.distance.segment_distance` for the enclosure's rays), and
   against the plan itself.

Run: ``PYTHONPATH=src python -m benchmarks.bench_proofs``.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

import numpy as np

from benchmarks.bench_physical_speed import mixed_cases

CLI_TARGETS = {
    "beyond the reach": ("9000", "0", "0"),
    "beyond the stroke": ("2700", "0", "0"),
    "sideways, beyond the stroke": ("0", "2000", "0"),
    "inside a solid": ("400", "400", "400"),
    "inside the stroke-limited hole": ("1900", "100", "50"),
}

_CLI = (
    "import sys; from vgt.cli import main; rc = main(sys.argv[1:]);"
    "print('vgt.planning.physical.structured_search' in sys.modules, file=sys.stderr)"
)


def new_process(repeats: int = 5) -> None:
    for name, target in CLI_TARGETS.items():
        times, search = [], set()
        for _ in range(repeats):
            out = subprocess.run(
                [sys.executable, "-c", _CLI, "plan", "--target", *target, "--json"],
                capture_output=True,
                text=True,
                check=False,
            )
            times.append(json.loads(out.stdout)["solve_time_s"])
            search.add(out.stderr.strip().splitlines()[-1])
        print(
            f"new process, {name}: solve_time_s median {1e3 * statistics.median(times):.2f} ms "
            f"(min {1e3 * min(times):.2f}, max {1e3 * max(times):.2f}, {repeats} runs); "
            f"search imported: {sorted(search)}"
        )


def _best(f, repeats: int = 20) -> float:
    """Least seconds of ``repeats`` calls of ``f``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def in_process(count: int = 60) -> None:
    import vgt
    from vgt.distance import point_distance, segment_distance
    from vgt.planning.physical.enclosure import _RAYS
    from vgt.planning.physical.structured import _proof

    cases = mixed_cases(count)
    proof, peer, plan = [], [], []
    for scene, target, _ in cases:
        start = np.ascontiguousarray(np.broadcast_to(target, _RAYS.shape))
        end = np.ascontiguousarray(target + 3.0 * scene.module.batten * _RAYS)

        def compiled(obs=scene.obstacles, target=target, start=start, end=end):
            for ob in obs:
                point_distance(ob, target[None])
            if len(obs) >= 2:  # the enclosure's ray test runs only then (and only when near)
                for ob in obs:
                    segment_distance(ob, start, end)

        compiled()  # compiled before timing
        proof.append(_best(lambda scene=scene, target=target: _proof(scene, target)))
        peer.append(_best(compiled))
        t0 = time.perf_counter()
        vgt.plan(scene, target)
        plan.append(time.perf_counter() - t0)
    proof_us, peer_us = 1e6 * np.array(proof), 1e6 * np.array(peer)
    ratio = np.array(proof) / np.array(plan)
    print(
        f"in process, {count} mixed scenes: proofs (numpy) median {np.median(proof_us):.1f} us, "
        f"p90 {np.percentile(proof_us, 90):.1f} us; compiled distances (peer, an upper bound "
        f"of the rays' share) median {np.median(peer_us):.1f} us; proofs / whole plan: median "
        f"{100 * np.median(ratio):.2f} %, max {100 * ratio.max():.2f} %"
    )


if __name__ == "__main__":
    new_process()
    in_process()
