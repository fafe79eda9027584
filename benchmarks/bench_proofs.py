"""The proofs of unreachability: a new process's answer, and their cost in every plan.

1. ``solve_time_s`` of ``vgt plan --target ... --json`` in a new process for a
   target of each proof (beyond the reach, beyond the stroke-limited reach
   radially and sideways, inside the paper's sphere, inside the stroke-limited
   hole), and whether the search was imported: the proofs run before it is.
   The stroke-limited reach and hole are read from their disk cache (built by
   the first run if missing). Then ``vgt.plan`` of a caged target
   (``tests/test_proofs_first.py``'s ``enclosed``: the enclosure proof's flood
   fill), the scene passed as its dictionary, and what was loaded when it
   answered (compiled kernels, ``scipy.ndimage``).
2. In one process, the proofs' step of every plan
   (:func:`vgt.planning.physical.structured._proof`) on the benchmark's
   mixed scenes (3-6 modules, 1-3 obstacles), against its peer: the same
   signed distances from the compiled core
   (:func:`vgt.distance.point_distance` per obstacle for the blocked-target
   test, :func:`vgt.distance.distances` for the enclosure's rays), and
   against the plan itself.

3. Wall time of whole CLI runs in new processes (``vgt plan --target 9000 0 0``, ``vgt
   plan --target 2433 -85 100``, ``import vgt``, the caged target's plan) against
   ``python -c "import numpy, scipy.optimize"`` (issue 22's bar: a CLI plan within 2x of
   it), interleaved run by run, with the caged plan's ``solve_time_s``; ``--before SRC``
   adds the same runs of another checkout's ``src`` (e.g. main's).

Run: ``PYTHONPATH=src python -m benchmarks.bench_proofs [--wall-only] [--before SRC]``
(from the repository's root: the caged scene is built by ``tests/support``).
"""

from __future__ import annotations

import argparse
import json
import os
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


# A new process planning the caged target: the scene as its dictionary (argv 1), the target
# (argv 2); it prints the plan's solve_time_s, its proof and what was loaded when it answered.
_CAGED = """
import json, sys
import vgt
from vgt.planning.physical import structured
from vgt.scene import scene_from_dict

seen = {}
proof = structured._named_proof

def spy(scene, target):
    got = proof(scene, target)
    seen["loaded"] = sorted(m for m in sys.modules if m.startswith("vgt.kernels.")
                            or m == "scipy.ndimage")
    return got

structured._named_proof = spy
scene = scene_from_dict(json.loads(sys.argv[1]))
res = vgt.plan(scene, json.loads(sys.argv[2]))
print(json.dumps({"status": res.status, "proof": res.diagnostics.get("proof"),
                  "solve_time_s": res.solve_time, "loaded": seen["loaded"]}))
"""


def caged_case() -> list[str]:
    """``argv`` of ``python`` planning ``tests/test_proofs_first.py``'s caged target."""
    import vgt
    from vgt.scene import PaperModel, PlannerOptions, Scene

    from tests.support.physical_oracle import cage_walls, random_rotation

    paper = vgt.load_scene("examples/paper.toml")  # its stroke written out (no kernel)
    base = paper.module
    act = np.full((4, 3), 0.5 * (base.actuator_min + base.actuator_max))
    target = vgt.chain.chain_fk(base, act).tip
    walls = cage_walls(target, 450.0, 30.0, random_rotation(np.random.default_rng(1)))
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(
        base, 4, paper=PaperModel(weights=np.float64(0.01)), planner=planner, obstacles=tuple(walls)
    )
    return ["-c", _CAGED, json.dumps(scene.to_dict()), json.dumps(target.tolist())]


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
    argv = caged_case()
    runs = [
        json.loads(subprocess.run([sys.executable, *argv], capture_output=True, text=True).stdout)
        for _ in range(repeats)
    ]
    times = [r["solve_time_s"] for r in runs]
    print(
        f"new process, caged target ({runs[0]['proof']}): solve_time_s median "
        f"{1e3 * statistics.median(times):.2f} ms (min {1e3 * min(times):.2f}, max "
        f"{1e3 * max(times):.2f}, {repeats} runs); loaded when it answered: "
        f"{sorted({m for r in runs for m in r['loaded']})}"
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
    from vgt.distance import distances, point_distance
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
                distances(obs, start, end)

        compiled()  # compiled before timing
        proof.append(_best(lambda scene=scene, target=target: _proof(scene, target)))
        peer.append(_best(compiled))
        t0 = time.perf_counter()
        vgt.plan(scene, target)
        plan.append(time.perf_counter() - t0)
    proof_us, peer_us = 1e6 * np.array(proof), 1e6 * np.array(peer)
    ratio = np.array(proof) / np.array(plan)
    print(
        f"in process, {count} mixed scenes: proofs median {np.median(proof_us):.1f} us, "
        f"p90 {np.percentile(proof_us, 90):.1f} us; compiled distances (peer, an upper bound "
        f"of the rays' share) median {np.median(peer_us):.1f} us; proofs / whole plan: median "
        f"{100 * np.median(ratio):.2f} %, max {100 * ratio.max():.2f} %"
    )


WALL = {
    "python -c 'import numpy, scipy.optimize'": ["-c", "import numpy, scipy.optimize"],
    "python -c 'import vgt'": ["-c", "import vgt"],
    "vgt plan --target 9000 0 0": ["-m", "vgt", "plan", "--target", "9000", "0", "0"],
    "vgt plan --target 2433 -85 100": ["-m", "vgt", "plan", "--target", "2433", "-85", "100"],
}


def wall(sources: dict[str, str], repeats: int = 5) -> None:
    """Median wall time of each command of :data:`WALL` per ``sources`` (label -> src dir).

    With the caged target's plan (:func:`caged_case`) too, and its ``solve_time_s``.
    """
    commands = dict(WALL, **{"caged target (enclosure proof)": caged_case()})
    runs: dict[tuple[str, str], list[float]] = {}
    solve: dict[str, list[float]] = {}
    for _ in range(repeats):
        for label, src in sources.items():
            env = dict(os.environ, PYTHONPATH=src)
            for name, argv in commands.items():
                if name.startswith("python -c 'import numpy") and label != next(iter(sources)):
                    continue  # the same command whatever the source
                t0 = time.perf_counter()
                out = subprocess.run(
                    [sys.executable, *argv], env=env, capture_output=True, text=True, check=False
                )
                runs.setdefault((label, name), []).append(time.perf_counter() - t0)
                if name.startswith("caged"):
                    solve.setdefault(label, []).append(json.loads(out.stdout)["solve_time_s"])
    base = statistics.median(runs[(next(iter(sources)), next(iter(WALL)))])
    for (label, name), times in runs.items():
        med = statistics.median(times)
        print(
            f"wall, {label:6s} {name:36s} median {1e3 * med:6.0f} ms ({med / base:.2f}x "
            f"numpy+scipy.optimize; runs {', '.join(f'{1e3 * t:.0f}' for t in times)})"
        )
    for label, times in solve.items():
        med = statistics.median(times)
        print(
            f"caged target, {label:6s} solve_time_s median {1e3 * med:.2f} ms ({med / base:.4f}x "
            f"numpy+scipy.optimize's wall time; runs {', '.join(f'{1e3 * t:.2f}' for t in times)})"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--wall-only", action="store_true")
    parser.add_argument("--before", metavar="SRC", help="another checkout's src, timed alike")
    args = parser.parse_args()
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    sources = {"after": here} if args.before is None else {"after": here, "before": args.before}
    wall(sources)
    if not args.wall_only:
        new_process()
        in_process()
