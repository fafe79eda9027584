r"""The compiled chain model's passes over one configuration: values, rates, second derivatives.

Each is one kernel call of
``vgt.planning.physical.compiled_model.CompiledChainModel`` (whose numpy
reference is ``vgt.planning.physical.chain_model.ChainModel``):

- :func:`point_values`: forward kinematics and every joint
  (:mod:`.kinematics`), the modules' chords, and the member x obstacle
  pairs within reach, measured (:func:`.clearance.screen_pairs`): all a
  line-search trial needs (``ChainModel.evaluate(..., derivatives=False)``);
  :func:`pose_values` is its second half, for a pose the numpy fallback solved;
- :func:`point_rates`: every module's pose derivatives, the world frame
  rates, the tip and normal Jacobians and the clearance rows
  (:mod:`.chain_terms`): what ``ChainModel.complete`` adds;
  :func:`tip_jacobian` is its tip row alone;
- :func:`point_second`: the modules' exact second derivatives
  (``CompiledChainModel.local_second``); :func:`packed_second` the same in
  one array (the structured SQP's cache of them, read by :func:`second_views`).

The kernels only chain the cores of those modules, in the order the
separate calls took, so they compute the same numbers.

Three tuples carry a point and its model between the kernels (and the
fused SQP kernels of :mod:`.sqp_terms`), in this order:

- *values* (:data:`VALUES`): ``x (3n,), theta (n, 3), nodes (n, 3),
  parent (n, 3, 3), points (J, 3), chords (n, 3), tip (3,), normal (3,),
  pairs int64 (r, 2), clearance (r,), ga (r, 3), gb (r, 3)``;
- *rates* (:data:`RATES`): ``dtop (n, 3, 3), omega_local (n, 3, 3),
  dg (n, 3, 3, 3), dh (n, 3, 3, 3), w_pos (n, 3, 3), w_rot (n, 3, 3),
  tip_jacobian (3, 3n), omega (3, 3n), normal_jacobian (3, 3n),
  clearance_jacobian (r, 3n)``;
- *model* (:data:`MODEL`): ``p (PARAM_SIZE,), members int64 (m, 2),
  member_module int64 (m,), kinds int64 (k,), params (k, P), ob_centre (k, 3),
  ob_radius (k,), level int64 (J,), local int64 (J,), fd_step``: the packed
  geometry (:func:`~vgt.compiled.kinematics.geometry_params`), the moving
  members, the packed obstacles (:func:`~vgt.compiled.distance.pack_obstacles`)
  and their bounding spheres, the joints' levels
  (``vgt.planning.physical.chain_model.chain_structure``), the central-difference
  step of the obstacles' distance curvature (length).

Shapes: ``n`` modules, ``J = 9 n + 3`` joints, ``m`` moving members, ``k``
obstacles, ``r`` measured pairs; lengths in the geometry's unit.
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_terms import frame_rates, pair_rows, tip_normal_jacobians
from .clearance import screen_pairs
from .kinematics import _chain_derivatives_core, _chain_second_core, _chain_state_core

__all__ = [
    "MODEL",
    "RATES",
    "SECOND_SIZE",
    "VALUES",
    "packed_second",
    "point_rates",
    "point_second",
    "point_values",
    "pose_values",
    "second_views",
    "tip_jacobian",
]

#: Names of the values tuple's entries (the ChainPoint attributes they fill).
VALUES = ("x", "angles", "nodes", "parent", "points", "chords", "tip", "normal", "pairs",
          "clearance", "pair_ga", "pair_gb")  # fmt: skip
#: Names of the rates tuple's entries (the ChainPoint attributes they fill).
RATES = ("chord_jacobian", "local_omega", "dg", "dh", "w_pos", "w_rot", "tip_jacobian", "omega",
         "normal_jacobian", "clearance_jacobian")  # fmt: skip
#: Names of the model tuple's entries.
MODEL = ("p", "members", "member_module", "kinds", "params", "ob_centre", "ob_radius", "level",
         "local", "fd_step")  # fmt: skip


@jit
def pose_values(x, theta, nodes, rots, parent, points, model, within, rho):
    """The values tuple (module docstring) of a solved pose.

    Parameters
    ----------
    x : array, shape (3n,)
        Actuator lengths.
    theta, nodes, rots, parent, points : arrays (n, 3), (n, 3), (n, 3, 3), (n, 3, 3), (J, 3)
        The pose (:class:`~vgt.compiled.kinematics.ChainState`'s fields).
    model : tuple
        The model tuple (module docstring).
    within : float
        Pairs whose segment is farther than this from the obstacle are dropped.
    rho : float
        Member radius, subtracted from the distances.

    Returns
    -------
    tuple
        The values tuple. The chords are ``Ot_i`` in each module's base frame, the tip
        ``O_n``, the normal ``R_n e_x``; the pairs ``(obstacle, member)`` with their
        distance minus ``rho`` and its gradient w.r.t. the member's end points.
    """
    _, members, member_module, kinds, params, ob_centre, ob_radius, _, _, _ = model
    n = nodes.shape[0]
    chords = np.empty((n, 3))
    for c in range(3):
        chords[0, c] = nodes[0, c]
    for i in range(1, n):
        for c in range(3):
            s = 0.0
            for j in range(3):
                s += parent[i, j, c] * (nodes[i, j] - nodes[i - 1, j])
            chords[i, c] = s
    tip = nodes[n - 1].copy()
    normal = rots[n - 1, :, 0].copy()
    pairs, dist, ga, gb = screen_pairs(
        points, members, member_module, nodes, kinds, params, ob_centre, ob_radius, within
    )
    return x, theta, nodes, parent, points, chords, tip, normal, pairs, dist - rho, ga, gb


@jit
def point_values(x, theta0, symmetric, model, within, rho):
    """Forward kinematics from ``theta0``, then :func:`pose_values`, in one call.

    Parameters
    ----------
    x : array, shape (3n,)
        Actuator lengths.
    theta0 : array, shape (n, 3)
        Newton start angles (rad), ignored if ``symmetric`` (start from the
        symmetric module of each module's mean length).
    model, within, rho
        As :func:`pose_values`.

    Returns
    -------
    ok : bool
        False if some module cannot be assembled or Newton misses the
        assembly branch: the values are then meaningless (use the numpy
        forward kinematics, then :func:`pose_values`).
    residual : float
        Largest relative actuator-length error over the modules.
    values : tuple
        The values tuple (module docstring).
    """
    p = model[0]
    n = x.shape[0] // 3
    theta, nodes = np.empty((n, 3)), np.empty((n, 3))
    rots, parent = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    points = np.empty((9 * n + 3, 3))
    act = x.reshape(n, 3)
    ok, residual = _chain_state_core(p, act, theta0, symmetric, theta, nodes, rots, parent, points)
    # without a pose (not ok) the values are of uninitialised arrays and no pair is kept
    values = pose_values(x, theta, nodes, rots, parent, points, model, within if ok else -np.inf,
                         rho)  # fmt: skip
    return ok, residual, values


@jit
def _member_ends(pairs, members):
    """Joint indices (r,), (r,) of both ends of each pair's member."""
    r = pairs.shape[0]
    ia = np.empty(r, dtype=np.int64)
    ib = np.empty(r, dtype=np.int64)
    for e in range(r):
        ia[e] = members[pairs[e, 1], 0]
        ib[e] = members[pairs[e, 1], 1]
    return ia, ib


@jit
def point_rates(values, model):
    """The rates tuple (module docstring) of a point, in one call.

    ``values`` and ``model`` are the point's values tuple and its model
    tuple. The clearance rows are ``ga . d a / dx + gb . d b / dx`` of the
    pairs' member end points ``a``, ``b``.
    """
    x, theta, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    p, members, _, _, _, _, _, level, local, _ = model
    n = nodes.shape[0]
    dtop, om_loc = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    dg, dh = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    _chain_derivatives_core(p, x.reshape(n, 3), theta, dtop, om_loc, dg, dh)
    w_pos, w_rot = frame_rates(parent, dtop, om_loc)
    jt, om, jn = tip_normal_jacobians(w_pos, w_rot, nodes, tip, normal)
    ia, ib = _member_ends(pairs, members)
    rows = pair_rows(points, ia, ga, ib, gb, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    return dtop, om_loc, dg, dh, w_pos, w_rot, jt, om, jn, rows


@jit
def tip_jacobian(values, model):
    """The tip Jacobian (3, 3n) of a point: the rates tuple's ``tip_jacobian`` alone."""
    x, theta, nodes, parent, _, _, tip, normal, _, _, _, _ = values
    p = model[0]
    n = nodes.shape[0]
    dtop, om_loc = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    dg, dh = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    _chain_derivatives_core(p, x.reshape(n, 3), theta, dtop, om_loc, dg, dh)
    w_pos, w_rot = frame_rates(parent, dtop, om_loc)
    return tip_normal_jacobians(w_pos, w_rot, nodes, tip, normal)[0]


@jit
def second_views(cache, n):
    """``(x_ref (3n,), d2top, domega (n, 3, 3, 3), d2g, d2h (n, 3, 3, 3, 3))``: views of a cache.

    The cache is one float64 array of :data:`SECOND_SIZE` ``* n`` entries
    (:func:`packed_second`), the actuators the second derivatives were taken
    at, then the four arrays of :func:`point_second`.
    """
    o1, o2, o3 = 3 * n, 30 * n, 57 * n
    o4 = o3 + 81 * n
    x_ref = cache[:o1]
    d2top = cache[o1:o2].reshape((n, 3, 3, 3))
    domega = cache[o2:o3].reshape((n, 3, 3, 3))
    d2g = cache[o3:o4].reshape((n, 3, 3, 3, 3))
    d2h = cache[o4 : o4 + 81 * n].reshape((n, 3, 3, 3, 3))
    return x_ref, d2top, domega, d2g, d2h


#: Entries per module of a second-derivative cache (:func:`second_views`).
SECOND_SIZE = 219


@jit
def packed_second(p, x, theta):
    """:func:`point_second` at ``x`` as a cache (:func:`second_views`), ``x`` included."""
    n = theta.shape[0]
    cache = np.empty(SECOND_SIZE * n)
    x_ref, d2top, domega, d2g, d2h = second_views(cache, n)
    x_ref[:] = x
    _chain_second_core(p, x.reshape(n, 3), theta, d2top, domega, d2g, d2h)
    return cache


@jit
def point_second(p, x, theta):
    """Exact module second derivatives ``(d2top, domega, d2g, d2h)`` at actuators ``x`` (3n,).

    Shapes (n, 3, 3, 3), (n, 3, 3, 3), (n, 3, 3, 3, 3), (n, 3, 3, 3, 3), as
    :func:`~vgt.compiled.kinematics.chain_second` without a step (NaN for a
    degenerate module); ``theta`` (n, 3) the matching face angles.
    """
    n = theta.shape[0]
    d2top, domega = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    d2g, d2h = np.empty((n, 3, 3, 3, 3)), np.empty((n, 3, 3, 3, 3))
    _chain_second_core(p, x.reshape(n, 3), theta, d2top, domega, d2g, d2h)
    return d2top, domega, d2g, d2h
