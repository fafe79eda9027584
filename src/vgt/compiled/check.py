"""Compiled from-scratch check of one configuration: kinematics, clearances, stroke, tip.

The numba counterpart of the numpy path of
``vgt.planning.physical.check.check_configuration``, in one kernel call:
forward kinematics from the cold start of :func:`vgt.chain.chain_fk` (each
module's Newton from the symmetric module of its mean length, nothing carried
over from a solver), every member of :func:`vgt.truss.member_table` as a
world segment, the exact signed distance of every member x obstacle pair
(:func:`~vgt.compiled.distance.segment_distance_value`, no screening), the
stroke margins and the tip error.

Reductions follow numpy's: a minimum is NaN if any entry is, and the index of
a minimum is the first one in row-major order (the first NaN, if any), as
``np.min`` and ``np.argmin``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .._check_state import CheckState
from ..geometry import ModuleGeometry
from ..truss import member_table
from ._numba import jit
from .distance import PARAM_SIZE, segment_distance_value
from .kinematics import _chain_state_core, geometry_params

__all__ = ["RESIDUAL_TOL", "CheckState", "check_state"]

#: Largest forward-kinematics residual the compiled check accepts (as the numpy check).
RESIDUAL_TOL = 1e-9


@jit
def _takes_min(v, best):
    """Whether ``v`` replaces ``best`` in a running numpy-style minimum (NaN wins, first kept)."""
    return best == best and (v < best or v != v)


@jit
def _first_min(values):
    """``(values.min(), values.argmin())`` of a non-empty C-contiguous array, as numpy."""
    flat = values.ravel()
    best, where = flat[0], 0
    for j in range(1, flat.size):
        if _takes_min(flat[j], best):
            best, where = flat[j], j
    return best, where


@jit
def _stroke_margins(act, lo, hi, margin):
    """``np.minimum(act - lo, hi - act)`` into ``margin`` (n, 3), NaN-propagating."""
    for i in range(act.shape[0]):
        for k in range(3):
            below, above = act[i, k] - lo, hi - act[i, k]
            if below != below or above != above:
                margin[i, k] = math.nan
            else:
                margin[i, k] = below if below <= above else above


@jit
def _pair_clearances(points, ends, kinds, params, radius, clear):
    """``clear[b, e]``: signed distance of member ``e`` to obstacle ``b``, minus ``radius``."""
    for b in range(kinds.shape[0]):
        kind, par = kinds[b], params[b]
        for e in range(ends.shape[0]):
            i, j = ends[e, 0], ends[e, 1]
            a_pt = (points[i, 0], points[i, 1], points[i, 2])
            b_pt = (points[j, 0], points[j, 1], points[j, 2])
            clear[b, e] = segment_distance_value(kind, par, a_pt, b_pt) - radius


@jit
def _clearance_minima(clear, per_member, per_obstacle):
    """Column and row minima of ``clear`` (k, m), as numpy's; ``+inf`` columns if k = 0."""
    k, m = clear.shape
    per_member[:] = np.inf
    for b in range(k):
        per_obstacle[b] = clear[b, 0]
        for e in range(m):
            v = clear[b, e]
            if b == 0 or _takes_min(v, per_member[e]):
                per_member[e] = v
            if _takes_min(v, per_obstacle[b]):
                per_obstacle[b] = v


@jit
def _check_core(p, act, ends, kinds, params, radius, lo, hi, target):
    """The whole check of one configuration (outputs as :class:`CheckState`, plus ``ok``).

    ``ok`` is False if a module's lengths cannot be assembled or its Newton
    does not reach the assembly branch; the other outputs are then partial.
    """
    n, k, m = act.shape[0], kinds.shape[0], ends.shape[0]
    theta, nodes = np.empty((n, 3)), np.empty((n, 3))
    rots, parent = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    points = np.empty((9 * n + 3, 3))
    ok, residual = _chain_state_core(p, act, act, True, theta, nodes, rots, parent, points)
    margin = np.empty((n, 3))
    _stroke_margins(act, lo, hi, margin)
    min_margin, worst_actuator = _first_min(margin)
    clear = np.zeros((k, m))
    per_member, per_obstacle = np.empty(m), np.empty(k)
    normal = np.empty(3)
    tip_error, min_clear, worst_pair = math.nan, np.inf, -1
    if ok:
        for i in range(3):
            normal[i] = rots[n - 1, i, 0]
        dx, dy, dz = (
            nodes[n - 1, 0] - target[0],
            nodes[n - 1, 1] - target[1],
            nodes[n - 1, 2] - target[2],
        )
        tip_error = math.sqrt(dx * dx + dy * dy + dz * dz)
        _pair_clearances(points, ends, kinds, params, radius, clear)
        _clearance_minima(clear, per_member, per_obstacle)
        if k > 0 and m > 0:
            min_clear, worst_pair = _first_min(clear)
    return (
        ok, nodes, normal, tip_error, margin, min_margin, worst_actuator, clear,
        per_member, per_obstacle, min_clear, worst_pair, residual,
    )  # fmt: skip


def check_state(
    geom: ModuleGeometry,
    act: ArrayLike,
    kinds: np.ndarray,
    params: np.ndarray,
    radius: float,
    target: ArrayLike,
) -> CheckState | None:
    """The physical check's measurements of one configuration, compiled, from a cold start.

    Parameters
    ----------
    geom : ModuleGeometry
    act : array, shape (n, 3)
        Actuator lengths (length units of ``geom``).
    kinds, params : arrays, shapes (k,) int64 and (k, PARAM_SIZE) float64
        The obstacles, as :func:`vgt.compiled.distance.pack_obstacles` packs them.
    radius : float
        Member radius subtracted from every distance.
    target : array, shape (3,)
        Tip target.

    Returns
    -------
    CheckState or None
        None if a module cannot be assembled, Newton from the cold start does
        not reach the assembly branch, or the residual exceeds
        :data:`RESIDUAL_TOL`: the numpy check decides then.
    """
    # writable copies: a read-only argument would compile another specialisation
    lengths = np.array(act, dtype=np.float64, order="C")
    goal = np.array(target, dtype=np.float64, order="C")
    if lengths.ndim != 2 or lengths.shape[1] != 3 or lengths.shape[0] < 1:
        raise ValueError(f"act: expected shape (n, 3) with n >= 1, got {lengths.shape}")
    if goal.shape != (3,):
        raise ValueError(f"target: expected shape (3,), got {goal.shape}")
    kinds = np.array(kinds, dtype=np.int64, order="C")
    params = np.array(params, dtype=np.float64, order="C")
    if kinds.ndim != 1 or params.shape != (kinds.shape[0], PARAM_SIZE):
        raise ValueError(
            f"kinds, params: expected (k,), (k, {PARAM_SIZE}), got {kinds.shape}, {params.shape}"
        )
    ends = member_table(lengths.shape[0], geom.joint_offset > 0).ends
    lo, hi = float(geom.actuator_min), float(geom.actuator_max)
    p = geometry_params(geom).packed
    ok, *out = _check_core(p, lengths, ends, kinds, params, float(radius), lo, hi, goal)
    state = CheckState(*out)
    if not ok or not state.residual <= RESIDUAL_TOL:
        return None
    return state
