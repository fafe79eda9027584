"""Compiled chain kinematics (:mod:`vgt.compiled.kinematics`) against the numpy reference.

Run ``python -m benchmarks.bench_compiled_kinematics [--sizes 5,20,80] [--repeats 60]``.

Prints

- the cold compile time of every kernel (a fresh process with an empty
  ``NUMBA_CACHE_DIR``), and the first call in a fresh process once the disk
  cache is filled;
- warm call times, median over interleaved repeats in one process, of
  ``chain_state + chain_derivatives`` against ``chain_fk + world_joints +
  pose_derivatives`` (both started from the angles of a configuration 0.5 %
  of the stroke away, as the planner's model starts from its previous
  iterate), and of ``chain_second``
  (exact, and differenced with the planner's step) against
  ``ChainModel.local_second``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import vgt
from vgt.chain import chain_fk
from vgt.compiled.kinematics import chain_derivatives, chain_second, chain_state
from vgt.module import pose_derivatives
from vgt.planning.physical.chain_model import FD_STEP, ChainModel
from vgt.scene import Scene
from vgt.truss import world_joints

_FIRST_CALLS = """
import time
t0 = time.perf_counter()
import numpy as np, vgt
from vgt.compiled.kinematics import chain_derivatives, chain_second, chain_state
t1 = time.perf_counter()
geom = vgt.paper_example().module
act = np.full((3, 3), 580.0)
st = chain_state(geom, act)
t2 = time.perf_counter()
chain_derivatives(geom, act, st.theta)
t3 = time.perf_counter()
chain_second(geom, act, st.theta)
chain_second(geom, act, st.theta, 1e-3)
t4 = time.perf_counter()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {t3 - t2:.2f} {t4 - t3:.2f}")
"""


def first_calls(cache_dir: str) -> list[float]:
    """Seconds: import, chain_state, chain_derivatives, chain_second (both) in a new process."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_CALLS], env=env, capture_output=True, text=True, check=True
    )
    return [float(v) for v in out.stdout.split()]


BATCH = 10
"""Calls per timed sample (one timer read per call would be noise at a few microseconds)."""


def _median_us(samples: list[float]) -> float:
    return 1e6 * float(np.median(samples))


def warm_times(n: int, repeats: int) -> dict[str, float]:
    """Median microseconds per call of each variant at ``n`` modules (interleaved)."""
    geom = vgt.paper_example().module
    rng = np.random.default_rng(n)
    width = geom.actuator_max - geom.actuator_min
    near = rng.uniform(geom.actuator_min + 5, geom.actuator_max - 5, (n, 3))
    theta = chain_fk(geom, near).angles  # the start: a neighbouring iterate's angles
    act = near + rng.uniform(-0.005, 0.005, near.shape) * width
    solved = chain_fk(geom, act).angles  # second derivatives are taken at a solved point
    model = ChainModel(Scene(geom, n))
    pt = model.evaluate(act.ravel(), 0.0, 0.0)
    h = FD_STEP * (geom.actuator_max - geom.actuator_min)
    variants = {
        "numpy fk+joints+derivatives": lambda: (
            world_joints(geom, pose := chain_fk(geom, act, initial=theta)),
            pose_derivatives(geom, act, pose.angles),
        ),
        "compiled state+derivatives": lambda: chain_derivatives(
            geom,
            act,
            chain_state(geom, act, theta).theta,  # type: ignore[union-attr]
        ),
        "numpy local_second": lambda: model.local_second(pt),
        "compiled second (exact)": lambda: chain_second(geom, act, solved),
        "compiled second (differenced)": lambda: chain_second(geom, act, solved, h),
    }
    samples: dict[str, list[float]] = {k: [] for k in variants}
    for fn in variants.values():
        fn()
    for _ in range(repeats):
        for name, fn in variants.items():
            t0 = time.perf_counter()
            for _ in range(BATCH):
                fn()
            samples[name].append((time.perf_counter() - t0) / BATCH)
    return {k: _median_us(v) for k, v in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,20,80")
    parser.add_argument("--repeats", type=int, default=60)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        cold = first_calls(cache)
        cached = first_calls(cache)
    labels = ("import", "chain_state", "chain_derivatives", "chain_second")
    print("first calls in a new process, s:", "  ".join(labels))
    print("  cold (empty cache):  ", "  ".join(f"{v:.2f}" for v in cold))
    print("  disk cache filled:   ", "  ".join(f"{v:.2f}" for v in cached))
    for n in (int(v) for v in args.sizes.split(",")):
        times = warm_times(n, args.repeats)
        base = times["numpy fk+joints+derivatives"]
        print(f"n = {n}: median us per call ({args.repeats} interleaved samples of {BATCH} calls)")
        for name, us in times.items():
            ref = base if "second" not in name else times["numpy local_second"]
            print(f"  {name:32s} {us:10.1f}   x{ref / us:6.1f} vs numpy")


if __name__ == "__main__":
    main()
