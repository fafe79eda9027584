"""Until numba goes: whole plans on the Cython core against the same plans on the numba kernels.

Run ``python -m benchmarks.bench_sqp_port [--only LABEL]`` from the repository root.
The structured planner calls its kernels through module names
(``structured_sqp.sqp_terms``, ``structured_sqp.dual_qp`` and the kernel names
``compiled_model`` imports); for the numba column those names are pointed at
the numba kernels of ``vgt.compiled`` they replaced (the same tuples and
arguments), for the Cython column back at ``vgt.kernels``. Each case is
planned with both, interleaved (one case, then both), so both see the same
machine load; every plan is timed once after a warm-up of both. Groups: the
3-6 module mixed scenes and the 3-sphere scenes of 20 and 40 modules of
``bench_physical_speed``. Reported: median and p90 ms per plan, and the ratio
of the medians numba / Cython. The long chains' lifted terms (n >= 40) are
the same in both columns (``structured_sqp.lifted``, not switched here).
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager

import numpy as np

import vgt
from vgt.compiled import chain_point as nb_chain_point
from vgt.compiled import chain_terms as nb_chain_terms
from vgt.compiled import clearance as nb_clearance
from vgt.compiled import dual_qp as nb_dual_qp
from vgt.compiled import polish as nb_polish
from vgt.compiled import sqp_terms as nb_sqp_terms
from vgt.planning.physical import compiled_model, structured_sqp

from benchmarks.bench_physical_speed import mixed_cases, sphere_cases

#: compiled_model's kernel names -> their numba twins.
_MODEL_NAMES = {
    "point_rates": nb_chain_point.point_rates,
    "point_second": nb_chain_point.point_second,
    "point_values": nb_chain_point.point_values,
    "pose_values": nb_chain_point.pose_values,
    "point_jacobians": nb_chain_terms.point_jacobians,
    "tip_normal_terms": nb_chain_terms.tip_normal_terms,
    "weighted_hessian": nb_chain_terms.weighted_hessian,
    "clearance_world": nb_clearance.clearance_world,
    "POLISH_NEWTON_FAILED": nb_polish.POLISH_NEWTON_FAILED,
    "kernel_polish_tip": nb_polish.polish_tip,
    "SEARCH_FAILED": nb_sqp_terms.SEARCH_FAILED,
    "SEARCH_FALLBACK": nb_sqp_terms.SEARCH_FALLBACK,
    "lagrangian_curvature": nb_sqp_terms.lagrangian_curvature,
    "merit_terms": nb_sqp_terms.merit_terms,
    "trial_point": nb_sqp_terms.trial_point,
    "kernel_line_search": nb_sqp_terms.line_search,
}


@contextmanager
def numba_kernels():
    """The planner on the numba kernels inside the block (its Cython names restored after)."""
    saved = {name: getattr(compiled_model, name) for name in _MODEL_NAMES}
    saved_sqp = (structured_sqp.sqp_terms, structured_sqp.dual_qp)
    try:
        for name, fn in _MODEL_NAMES.items():
            setattr(compiled_model, name, fn)
        structured_sqp.sqp_terms, structured_sqp.dual_qp = nb_sqp_terms, nb_dual_qp
        yield
    finally:
        for name, fn in saved.items():
            setattr(compiled_model, name, fn)
        structured_sqp.sqp_terms, structured_sqp.dual_qp = saved_sqp


def _plan(scene, target, numba: bool) -> tuple[float, bool]:
    t0 = time.perf_counter()
    if numba:
        with numba_kernels():
            res = vgt.plan(scene, target)
    else:
        res = vgt.plan(scene, target)
    return 1e3 * (time.perf_counter() - t0), bool(res.success)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="run the groups whose label starts with this")
    args = ap.parse_args(argv)
    groups = [
        ("3-6 mixed", lambda: mixed_cases(30)),
        ("n=20 3 spheres", lambda: sphere_cases(20, 6)),
        ("n=40 3 spheres", lambda: sphere_cases(40, 4)),
    ]
    for scene, target, _ in mixed_cases(3) + sphere_cases(40, 1):  # compile / load, both
        for numba in (True, False):
            _plan(scene, target, numba)
    print(f"{'case':16s} {'kernels':8s} {'n':>3s} {'success':>8s} {'median':>8s} {'p90':>8s}")
    for label, make in groups:
        if not label.startswith(args.only):
            continue
        cases = make()
        rec: dict[bool, list] = {True: [], False: []}
        ok = {True: 0, False: 0}
        for scene, target, _ in cases:
            for numba in (True, False):
                dt, success = _plan(scene, target, numba)
                rec[numba].append(dt)
                ok[numba] += success
        med = {k: float(np.median(v)) for k, v in rec.items()}
        for numba in (True, False):
            t = np.array(rec[numba])
            print(
                f"{label:16s} {'numba' if numba else 'Cython':8s} {len(cases):3d} "
                f"{ok[numba] / len(cases):8.1%} {med[numba]:8.2f} {np.percentile(t, 90):8.2f}"
            )
        print(f"{label:16s} ratio of the medians numba / Cython: {med[True] / med[False]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
