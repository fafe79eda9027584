"""The lifted QP's terms (``vgt.kernels.lifted``) per call, on real plans.

Run ``python -m benchmarks.bench_lifted_terms [--repeats 30]``.

:func:`capture` records the arguments of every ``lifted_iteration_terms`` call
of plans of :func:`tests.support.physical_oracle.random_case` scenes (spheres,
capsules, boxes) of 40 and 80 modules (:data:`SCENES`; the structured SQP lifts
chains of ``LIFTED_MIN_MODULES`` = 40 modules or more); :func:`qp_arguments` turns one into
the arguments of ``lifted_qp_terms`` at the point ``iteration_point`` completes.
Prints, per size, the median microseconds per call over interleaved repeats
of ``lifted_iteration_terms`` (the whole iteration's terms: the point's rates,
second derivatives, linearisation, then the lifted QP's), ``lifted_qp_terms``
alone and ``banded_matrix`` (the convexification's ``P + rho A^T A``) (the
numba peers went with numba: benchmarks/README.md keeps the last ratios).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vgt
from vgt.kernels import lifted as cy


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy(v) for v in value)
    return value


#: ``(modules, seed)`` of the captured plans' :func:`random_case` scenes: long plans
#: whose iterations measure member x obstacle pairs (223 and 143 iterations).
SCENES = ((40, 15), (80, 9))


def capture(scenes=SCENES) -> list[tuple]:
    """The arguments of the planner's ``lifted_iteration_terms`` in plans of ``(n, seed)``."""
    from vgt.planning.physical import structured_sqp

    from tests.support.physical_oracle import random_case

    seen: list[tuple] = []
    kernel = structured_sqp.lifted  # the module the planner calls
    original = kernel.lifted_iteration_terms

    def recording(*args):
        seen.append(_copy(args))
        return original(*args)

    kernel.lifted_iteration_terms = recording
    try:
        for n, seed in scenes:
            case = random_case(np.random.default_rng(seed), n_modules=n)
            vgt.plan(case.scene, case.target)
    finally:
        kernel.lifted_iteration_terms = original
    return seen


def qp_arguments(args: tuple, iteration_point) -> tuple:
    """The arguments of ``lifted_qp_terms`` for captured ``lifted_iteration_terms`` ``args``."""
    values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs, lam_in = args[:9]
    first, exact, hard = args[9:]
    lin, lam_eq, _, _, point = iteration_point(
        values, _copy(cache), refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    _, _, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    _, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, _ = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model
    scales, ng = problem[2], problem[5]
    return (
        h, lin[1], lin[3], lin[5], mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[0], scales[1],
        hard, ng, exact, fd_step, kinds, params, pairs, members, points, ga, gb, tip, tip_jac,
        normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local,
        d2top, domega,
    )  # fmt: skip


def per_call(n: int, raw: list[tuple], calls: list[tuple], repeats: int) -> dict[str, float]:
    """Median microseconds per call of each variant over the captured calls (interleaved).

    ``raw`` the captured ``lifted_iteration_terms`` arguments, ``calls`` their
    :func:`qp_arguments`.
    """
    mods = (("cython", cy),)
    terms = [(9 * n, *cy.lifted_qp_terms(*q)[::2]) for q in calls]
    variants = {}
    for name, mod in mods:
        variants[f"{name} lifted_iteration_terms"] = lambda m=mod: [
            m.lifted_iteration_terms(*a) for a in raw
        ]
        variants[f"{name} lifted_qp_terms"] = lambda m=mod: [m.lifted_qp_terms(*q) for q in calls]
        variants[f"{name} banded_matrix"] = lambda m=mod: [
            m.banded_matrix(nz, coo, rs[2], 1.0, 1e-3, rs[0], 6 * n, 1.0) for nz, coo, rs in terms
        ]
    samples: dict[str, list[float]] = {k: [] for k in variants}
    for fn in variants.values():
        fn()
    for _ in range(repeats):
        for name, fn in variants.items():
            t0 = time.perf_counter()
            fn()
            samples[name].append((time.perf_counter() - t0) / len(calls))
    return {k: 1e6 * float(np.median(v)) for k, v in samples.items()}


def main() -> None:
    from vgt.kernels import sqp_terms

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    for n, seed in SCENES:
        raw = capture(((n, seed),))
        calls = [qp_arguments(a, sqp_terms.iteration_point) for a in raw]
        times = per_call(n, raw, calls, args.repeats)
        print(f"n = {n}: {len(calls)} captured iterations")
        for name, us in times.items():
            print(f"  {name:26s} {us:9.1f} us per call")


if __name__ == "__main__":
    main()
