"""The structured SQP kernels' arguments as real plans pass them (for parity tests and benchmarks).

Imported by ``tests/test_kernels_sqp_parity.py`` and ``benchmarks/bench_sqp_kernels.py``;
not a test file. :func:`capture` plans seeded random scenes
(:func:`tests.support.physical_oracle.random_case`) of the given sizes, one
per obstacle kind, and records the arguments of every call of the fused
kernels the planner makes from Python (``dense_step``, ``iteration_terms``,
``line_search``), from whichever module it calls them (the Cython
``vgt.kernels.sqp_terms``, or the numba ``vgt.compiled.sqp_terms`` for those
not yet ported). :func:`point_arguments` derives, from a captured
``iteration_terms`` call, the arguments of the unfused kernels that
``iteration_terms`` calls inside (by the numba ``iteration_point``).
"""

from __future__ import annotations

import numpy as np

import vgt
from vgt.planning.physical import compiled_model, structured_sqp

from tests.support.physical_oracle import random_case

KINDS = ("sphere", "capsule", "box")

#: Captured kernel -> (the planner's module holding it, the attribute the planner calls).
_SITES = {
    "dense_step": ("structured_sqp", "dense_step"),
    "iteration_terms": ("structured_sqp", "iteration_terms"),
    "line_search": ("compiled_model", "kernel_line_search"),
}


def _copy(v):
    if isinstance(v, tuple):
        return tuple(_copy(u) for u in v)
    return np.array(v, copy=True) if isinstance(v, np.ndarray) else v


def _owner(site: str, attr: str):
    if site == "compiled_model":
        return compiled_model
    modules = (structured_sqp.sqp_terms, getattr(structured_sqp, "fused_terms", None))
    return next(m for m in modules if m is not None and hasattr(m, attr))


def capture(sizes=(3, 6, 20), seed: int = 11) -> dict[str, list[tuple[int, tuple]]]:
    """``{kernel: [(n modules, argument tuple)]}`` of the planner's calls on the random scenes."""
    owners = {name: _owner(*site) for name, site in _SITES.items()}
    originals = {name: getattr(owners[name], _SITES[name][1]) for name in _SITES}
    seen: dict[str, list[tuple[int, tuple]]] = {name: [] for name in _SITES}
    current = [0]

    def recorder(name):
        def record(*args):
            seen[name].append((current[0], _copy(args)))
            return originals[name](*args)

        return record

    try:
        for name in _SITES:
            setattr(owners[name], _SITES[name][1], recorder(name))
        for n in sizes:
            current[0] = n
            for i, kind in enumerate(KINDS):
                case = random_case(np.random.default_rng([n, i, seed]), n, kinds=(kind,))
                vgt.plan(case.scene, case.target)
    finally:
        for name, fn in originals.items():
            setattr(owners[name], _SITES[name][1], fn)
    return seen


def point_arguments(args: tuple) -> tuple[tuple, tuple, tuple, tuple[bool, bool]]:
    """The unfused kernels' arguments at captured ``iteration_terms`` arguments ``args``.

    Returns the arguments of ``linearisation`` (without its three flags), of
    ``hessian_weights``, of ``qp_hessian`` (with ``max_convexify`` 0: the
    Hessian before its convexification) and ``(exact, hard)``, as
    ``iteration_terms`` passes them (its steps 1-4 by the numba ``iteration_point``).
    """
    from vgt.compiled import sqp_terms as nb_sqp_terms

    values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs, lam_in = args[:9]
    first, exact, hard = args[9:]
    lin, lam_eq, cache, _, point = nb_sqp_terms.iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    x, _, nodes, parent, points, chords, tip, normal, pairs, clearance, ga, gb = values
    dtop, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, clear_jac = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model
    lower, start, scales, k, opts, ng, width_sq, _ = problem
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    lin_args = (x, lower, start, scales, chords, dtop, d2top, k, opts, tip, tip_jac, normal,
                normal_jac, ng, goal, clearance, clear_jac)  # fmt: skip
    weight_args = (g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, scales[1], hard,
                   ng)  # fmt: skip
    hess_args = (h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[1], width_sq,
                 hard, ng, 0, pairs, members, points, ga, gb, kinds, params, fd_step, tip,
                 tip_jac, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g,
                 d2h, level, local, d2top, domega)  # fmt: skip
    return lin_args, weight_args, hess_args, (exact, hard)
