"""The planner's chain kinematics (:mod:`vgt.planning.physical.chain_kernels`) per call.

Run ``python -m benchmarks.bench_compiled_kinematics [--sizes 3,20,40] [--repeats 60]``.

Prints

- the first calls in a fresh process of the Cython kernels (compiled at
  install);
- warm call times, median over interleaved repeats in one process, at each
  size: ``chain_state + chain_derivatives`` against ``chain_fk + world_joints +
  pose_derivatives`` (both started from the angles of a configuration 0.5 %
  of the stroke away, as the planner's model starts from its previous
  iterate), ``chain_second`` (exact) against the tests' numpy ``ChainModel.local_second``
  (tests/support/chain_model_oracle.py), and the cores themselves on
  preallocated outputs (``vgt.kernels.kinematics``).

:func:`capture` records the configurations real plans evaluate.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

import vgt
from vgt.chain import chain_fk
from vgt.kernels import kinematics as _k
from vgt.module import pose_derivatives
from vgt.planning.physical.chain_kernels import chain_derivatives, chain_second, chain_state
from vgt.scene import Scene
from vgt.truss import world_joints

from tests.support.chain_model_oracle import ChainModel

_FIRST_CALLS = """
import time
t0 = time.perf_counter()
import numpy as np, vgt
from {module} import chain_derivatives, chain_second, chain_state
t1 = time.perf_counter()
geom = vgt.paper_example().module
act = np.full((3, 3), 580.0)
st = chain_state(geom, act)
t2 = time.perf_counter()
chain_derivatives(geom, act, st.theta)
t3 = time.perf_counter()
chain_second(geom, act, st.theta)
t4 = time.perf_counter()
print(f"{{t1 - t0:.3f}} {{t2 - t1:.3f}} {{t3 - t2:.3f}} {{t4 - t3:.3f}}")
"""


def first_calls(module: str) -> list[float]:
    """Seconds: import, chain_state, chain_derivatives, chain_second in a new process."""
    code = _FIRST_CALLS.format(module=module)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return [float(v) for v in out.stdout.split()]


BATCH = 10
"""Calls per timed sample (one timer read per call would be noise at a few microseconds)."""


def _median_us(samples: list[float]) -> float:
    return 1e6 * float(np.median(samples))


def _core_variants(p: np.ndarray, act: np.ndarray, theta: np.ndarray, solved: np.ndarray):
    """The kinematics cores (Cython) on preallocated outputs."""
    n = act.shape[0]
    th, nodes = np.empty((1, n, 3)), np.empty((1, n, 3))
    rots, parent = np.empty((1, n, 3, 3)), np.empty((1, n, 3, 3))
    points, res, ok = np.empty((1, 9 * n + 3, 3)), np.empty(1), np.empty(1, dtype=np.uint8)
    first = [np.empty((n, 3, 3)) for _ in range(4)] + [np.empty((n, 3, 3, 3)) for _ in range(2)]
    second = [np.empty((n, 3, 3, 3)) for _ in range(2)] + [
        np.empty((n, 3, 3, 3, 3)) for _ in range(2)
    ]
    dth, du, dtop, omega, dg, dh = first
    out = {
        "cython _chain_state_core": lambda: _k.chain_state(
            p, act[None], theta[None], False, th, nodes, rots, parent, points, res, ok
        ),
        "cython _chain_derivatives_core": lambda: _k.derivatives(
            p, act, solved, dth, dg, dh, du, dtop, omega
        ),
        "cython _chain_second_core": lambda: _k.second(p, act, solved, *second),
    }
    return out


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
    }
    variants.update(_core_variants(geom.packed, act, theta, solved))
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


def capture(sizes=(3, 6, 20, 40), per_size: int = 2, seed: int = 5) -> list[dict]:
    """The chain configurations plans evaluate, on random scenes of every obstacle kind.

    Plans of :func:`tests.support.physical_oracle.random_case` scenes of each
    size (spheres, capsules and boxes), recording every iterate the structured
    SQP linearises at: ``p`` the packed geometry, ``x`` (n, 3) its actuators,
    ``theta`` its face angles and ``start`` the previous iterate's (the Newton
    start of the model's next evaluation).
    """
    from vgt.planning.physical import structured_sqp

    from tests.support.physical_oracle import random_case

    seen: list[tuple] = []
    sqp_terms, lifted = structured_sqp.sqp_terms, structured_sqp.lifted  # the planner's kernels
    originals = (sqp_terms.iteration_terms, lifted.lifted_iteration_terms)

    def recording(fn):
        def wrapped(*args):
            values, model = args[0], args[3]
            seen.append((model[0], values[0].copy(), values[1].copy()))
            return fn(*args)

        return wrapped

    sqp_terms.iteration_terms = recording(originals[0])
    lifted.lifted_iteration_terms = recording(originals[1])
    rng = np.random.default_rng(seed)
    out: list[dict] = []
    try:
        for n in sizes:
            for _ in range(per_size):
                case = random_case(rng, n_modules=n)
                seen.clear()
                vgt.plan(case.scene, case.target)
                start = None
                for p, x, theta in seen:
                    act = x.reshape(-1, 3)
                    prev = theta if start is None else start
                    out.append({"p": p, "x": act, "theta": theta, "start": prev})
                    start = theta
    finally:
        sqp_terms.iteration_terms, lifted.lifted_iteration_terms = originals
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3,20,40")
    parser.add_argument("--repeats", type=int, default=60)
    args = parser.parse_args()
    labels = ("import", "chain_state", "chain_derivatives", "chain_second")
    print("first calls in a new process, s:", "  ".join(labels))
    times = first_calls("vgt.planning.physical.chain_kernels")
    print(f"  {'cython':26s}", "  ".join(f"{v:.3f}" for v in times))
    for n in (int(v) for v in args.sizes.split(",")):
        times = warm_times(n, args.repeats)
        base = times["numpy fk+joints+derivatives"]
        print(f"n = {n}: median us per call ({args.repeats} interleaved samples of {BATCH} calls)")
        for name, us in times.items():
            if name.startswith("cython"):
                ratio = ""
            else:
                ref = base if "second" not in name else times["numpy local_second"]
                ratio = f"x{ref / us:6.1f} vs numpy"
            print(f"  {name:32s} {us:10.2f}   {ratio}")


if __name__ == "__main__":
    main()
