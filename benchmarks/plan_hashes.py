"""Plans of a fixed set of scenes, each as a hash of its actuators: compare two trees bit for bit.

Run ``python -m benchmarks.plan_hashes [--time]`` from the root of each tree (with
``PYTHONPATH=src``) and ``diff`` the outputs: a refactoring that must not change
what runs prints the same lines. The scenes: 40 random ones of 2-8 modules
(``tests.support.physical_oracle.random_case``; every fourth with the rod
objective, every fourth with a hard end-plate normal), the straight paper chain of
12, 20, 40 and 45 modules (the lifted QP from 40), three force-limited chains
(``[loads] actuator_force_max``: the force rows) and three curled chains that
need self rows (tests/test_self_rows.py's witnesses).

``--time`` prints instead the median plan time of the 3-6 module random scenes and
of n = 20 and 40, as ratios to the yardstick timed in the same process.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import statistics
import time

import numpy as np

import vgt
from vgt.scene import Scene

from benchmarks.yardstick import yardstick
from tests.support.physical_oracle import random_case
from tests.test_self_clearance import _curled, _scene
from tests.test_self_rows import _helix, _oracle_tip
from tests.test_structured_force_rows import _chain_scene


def cases() -> list[tuple[str, Scene, np.ndarray]]:
    """``(name, scene, target)`` of every scene of the module docstring."""
    out = []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        case = random_case(rng, n_modules=int(rng.integers(2, 9)))
        scene, opts = case.scene, case.scene.planner
        if seed % 4 == 1:
            opts = dataclasses.replace(opts, objective="paper")
        if seed % 4 == 2:
            opts = dataclasses.replace(
                opts, normal=np.array([0.0, 0.1, 0.995]), normal_tolerance_deg=20.0
            )
        out.append((f"rand{seed}", dataclasses.replace(scene, planner=opts), case.target))
    paper = vgt.paper_example()
    for n in (12, 20, 40, 45):
        sc = Scene(paper.module, n)
        out.append((f"long{n}", sc, n * sc.module.batten * np.array([0.6, 0.2, 0.3])))
    for n in (3, 4, 6):
        sc, target, _ = _chain_scene(n)
        out.append((f"force{n}", sc, np.array(target)))
    for n, shape, bend in [(15, "curl", 0.89), (16, "curl", 0.85), (21, "helix", 0.85)]:
        sc = _scene(n, member_radius=5.0, self_clearance=20.0)
        w = _curled(sc, bend) if shape == "curl" else _helix(sc, bend, 0.01)
        out.append((f"self{n}", sc, _oracle_tip(sc, w)))
    return out


def hashes() -> None:
    for name, scene, target in cases():
        res = vgt.plan(scene, target)
        a = np.ascontiguousarray(np.asarray(res.actuators, dtype=float))
        digest = hashlib.sha1(a.tobytes()).hexdigest()[:16]
        d = res.diagnostics
        print(name, res.status, digest, d.get("planner"), d.get("strategy"))


def timings(rounds: int = 3) -> None:
    chosen = [c for c in cases() if c[0].startswith("rand") and 3 <= c[1].n_modules <= 6]
    chosen += [c for c in cases() if c[0] in ("long20", "long40")]
    for _, scene, target in chosen:
        vgt.plan(scene, target)  # warm
    yard, per = [], {name: [] for name, _, _ in chosen}
    for _ in range(rounds):
        yard.append(yardstick(5))
        for name, scene, target in chosen:
            t0 = time.perf_counter()
            vgt.plan(scene, target)
            per[name].append(time.perf_counter() - t0)
    y = statistics.median(yard)
    small = [statistics.median(t) / y for name, t in per.items() if name.startswith("rand")]
    print(
        f"yardstick {y * 1e3:.2f} ms; 3-6 modules median {statistics.median(small):.3f}x "
        f"({len(small)} scenes), n = 20 {statistics.median(per['long20']) / y:.2f}x, "
        f"n = 40 {statistics.median(per['long40']) / y:.2f}x"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", action="store_true", help="time the plans instead")
    timings() if parser.parse_args().time else hashes()
