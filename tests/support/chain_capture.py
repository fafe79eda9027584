"""Real planning inputs of the chain kernels: the points and polishes of plans, captured.

:func:`capture` plans seeded random scenes (:func:`~tests.support.physical_oracle.random_case`,
all three obstacle kinds) with :func:`vgt.plan` and records every values tuple the
compiled chain model builds (``CompiledChainModel._values_point``) and the arguments
of every tip polish (``compiled_model.kernel_polish_tip``), with the model tuple of
the scene. :func:`point_inputs` then derives, from one captured point, the
arguments of each kernel of ``chain_terms`` and ``clearance`` as the planner
forms them (the rates and second derivatives by the numba ``chain_point``
kernels, the pairs those within 250 length units or
the 16 nearest, the weights of the tip,
normal and pairs drawn at random).

Used by the numba-vs-Cython parity test and by ``benchmarks/bench_chain_kernels.py``
until numba goes.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

import vgt
from vgt.planning.physical import compiled_model

from tests.support.physical_oracle import random_case


@dataclass
class Capture:
    """What the plans of one chain length passed to the kernels."""

    n: int
    points: list = field(default_factory=list)  # (model tuple, values tuple)
    polishes: list = field(default_factory=list)  # polish_tip's positional arguments


def _copy(obj):
    if isinstance(obj, tuple):
        return tuple(_copy(o) for o in obj)
    if isinstance(obj, np.ndarray):
        return obj.copy()
    return obj


@contextmanager
def _recording(cap: Capture):
    cls = compiled_model.CompiledChainModel
    values_point, polish = cls._values_point, compiled_model.kernel_polish_tip

    def record_point(self, ok, values, within):
        if ok:
            cap.points.append((self.kernel_model, _copy(values)))
        return values_point(self, ok, values, within)

    def record_polish(*args):
        cap.polishes.append(_copy(args))
        return polish(*args)

    cls._values_point = record_point
    compiled_model.kernel_polish_tip = record_polish
    try:
        yield cap
    finally:
        cls._values_point = values_point
        compiled_model.kernel_polish_tip = polish


def capture(n: int, seeds, per_plan: int = 8) -> Capture:
    """Plan one random scene per seed with ``n`` modules; keep ``per_plan`` points of each.

    The kept points are spread evenly over the plan's evaluations, so they
    hold starts, iterates with and without measured pairs, and the solution.
    """
    cap = Capture(n)
    for seed in seeds:
        case = random_case(np.random.default_rng(seed), n_modules=n)
        one = Capture(n)
        with _recording(one):
            vgt.plan(case.scene, case.target)
        if one.points:
            pick = np.unique(np.linspace(0, len(one.points) - 1, per_plan).astype(int))
            cap.points += [one.points[i] for i in pick]
        cap.polishes += one.polishes
    return cap


def point_inputs(model: tuple, values: tuple, rng) -> dict:
    """The arguments, as the planner forms them, of the chain-term and clearance kernels.

    Keys are kernel names; each value is the tuple of positional arguments.
    The numba ``chain_point`` kernels supply the rates and second derivatives.
    """
    from vgt.compiled.chain_point import point_rates, point_second

    p, members, member_module, kinds, params, ob_centre, ob_radius, level, local, fd = model
    from vgt.compiled.chain_terms import point_jacobians, tip_normal_terms
    from vgt.compiled.clearance import screen_pairs

    x, theta, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    dtop, om_loc, dg, dh, w_pos, w_rot, jt, om, jn, _ = point_rates(values, model)
    # the pairs within 250 length units (more than most plans measure), at least the 16
    # nearest, for the curvature terms
    pairs, dist, ga, gb = screen_pairs(
        points, members, member_module, nodes, kinds, params, ob_centre, ob_radius, np.inf
    )
    keep = np.sort(np.argsort(dist, kind="stable")[: max(16, int(np.sum(dist < 250.0)))])
    pairs, ga, gb = pairs[keep], ga[keep], gb[keep]
    d2top, domega, d2g, d2h = point_second(p, x, theta)
    n = nodes.shape[0]
    r = pairs.shape[0]
    ia = np.ascontiguousarray(members[pairs[:, 1], 0])
    ib = np.ascontiguousarray(members[pairs[:, 1], 1])
    obs = np.ascontiguousarray(pairs[:, 0])
    w = rng.normal(size=r)
    mu_t, mu_n = rng.normal(size=3), rng.normal(size=3)
    # the term arrays of a Lagrangian's curvature: tip, normal, both ends of each pair
    count = 2 + 2 * r
    jacs, pts, is_dir, levels, mus, t = tip_normal_terms(count, n, tip, jt, mu_t, normal, jn, mu_n)
    idx = np.concatenate((ia, ib))
    jab = point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    jacs[t:], pts[t:], levels[t:] = jab, points[idx], level[idx]
    mus[t:] = np.concatenate((w[:, None] * ga, w[:, None] * gb))
    some = np.arange(0, len(points), 3, dtype=np.int64)  # frame, middle and top joints
    out = {
        "frame_rates": (parent, dtop, om_loc),
        "tip_normal_jacobians": (w_pos, w_rot, nodes, tip, normal),
        "pair_rows": (points, ia, ga, ib, gb, nodes, parent, w_pos, w_rot, dg, dh, level, local),
        "point_jacobians": (points, some, nodes, parent, w_pos, w_rot, dg, dh, level, local),
        "tip_normal_terms": (count, n, tip, jt, mu_t, normal, jn, mu_n),
        "term_sums": (om, nodes, jacs, pts, is_dir, levels, mus),
        "weighted_hessian": (om, nodes, parent, d2top, domega, jacs, pts, is_dir, levels, mus),
        "screen_pairs": (
            points,
            members,
            member_module,
            nodes,
            kinds,
            params,
            ob_centre,
            ob_radius,
            50.0,
        ),
        "clearance_world": (
            points,
            ia,
            ib,
            obs,
            ga,
            gb,
            w,
            kinds,
            params,
            fd,
            nodes,
            parent,
            w_pos,
            w_rot,
            dg,
            dh,
            d2g,
            d2h,
            level,
            local,
        ),
        "pair_hessian": [
            (points[ia[e]], points[ib[e]], ga[e], gb[e], kinds[obs[e]], params[obs[e]], fd)
            for e in range(r)
        ],
        "own_block": [(int(j), mu_t, n, parent, d2g, d2h, local) for j in some],
        "diagonal_block": (om, parent, d2top, domega),
    }
    return out
