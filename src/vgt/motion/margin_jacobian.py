r"""Per-obstacle margins of configurations and their exact gradients w.r.t. the actuators.

For configuration ``q`` and obstacle ``o`` the margin is
``m_o(q) = min_e d_o(e(q)) - r - c`` over the members ``e``. Its gradient is
that of the closest member ``e*``: with ``a, b`` its end points, the segment
distance gradients ``g_a, g_b`` (:func:`vgt.distance.distances`) and the
analytic joint Jacobians ``J_a, J_b`` (:func:`vgt.jacobians.truss_point_jacobians`),

.. math::
    \nabla_q m_o = J_a^T g_a + J_b^T g_b,

exact wherever the closest member is unique (a one-sided derivative where two tie).
The configurations are evaluated in batches (one call of the batched
:func:`~vgt.jacobians.truss_point_jacobians` and of the distances per batch),
each with the numbers it gets alone. :func:`capped_margins` is the planners'
version on the compiled chain model (only the pairs within a cap measured);
this numpy one is its reference in the tests.
"""

from __future__ import annotations

import numpy as np

from ..chain import ChainPose, chain_fk
from ..distance import distances
from ..jacobians import member_point_index, truss_point_jacobians
from ..kernels import detour as kdetour
from ..scene import Scene

__all__ = ["capped_margins", "margins_and_gradients"]

_BATCH_ELEMENTS = 2_000_000  # floats of joint Jacobians held at once


def margins_and_gradients(scene: Scene, configs) -> tuple[np.ndarray, np.ndarray]:
    """Margins to every obstacle and their gradients at several configurations.

    Parameters
    ----------
    scene : Scene
        Needs at least one obstacle.
    configs : array, shape (k, n, 3)
        Actuator lengths (length unit).

    Returns
    -------
    margin : array, shape (k, n_obstacles)
        ``m_o(q)`` (length unit).
    gradient : array, shape (k, n_obstacles, 3 n)
        ``d m_o / d q`` (dimensionless), columns in actuator order ``l1_1, l1_2, ...``.

    Raises
    ------
    AssemblyError
        A configuration that does not assemble.
    """
    q = np.asarray(configs, dtype=float)
    geom = scene.module
    n = q.shape[1]
    idx = member_point_index(n, geom.joint_offset > 0)
    k, n_obs = len(q), len(scene.obstacles)
    out_m = np.empty((k, n_obs))
    out_g = np.empty((k, n_obs, q[0].size))
    poses = chain_fk(geom, q)  # one batched forward kinematics for all configurations
    chunk = max(1, _BATCH_ELEMENTS // (9 * n * (9 * n + 3)))  # bounds the Jacobians' memory
    rows = np.arange(n_obs)[:, None]
    r = scene.planner.member_radius + scene.planner.clearance
    for lo in range(0, k, chunk):
        sl = slice(lo, min(lo + chunk, k))
        pose = ChainPose(poses.nodes[sl], poses.rotations[sl], poses.angles[sl], poses.residual[sl])
        tp = truss_point_jacobians(geom, q[sl], pose)  # batched: (c, P, 3, 3n)
        a, b = tp.points[:, idx[:, 0]], tp.points[:, idx[:, 1]]  # (c, m, 3)
        d, ga, gb = distances(scene.obstacles, a, b)  # (o, c, m), (o, c, m, 3)
        e = np.argmin(d, axis=2)  # closest member per obstacle and configuration, (o, c)
        cfg = np.arange(sl.stop - sl.start)[None, :]
        out_m[sl] = (d[rows, cfg, e] - r).T
        ja, jb = tp.jacobian[cfg, idx[e, 0]], tp.jacobian[cfg, idx[e, 1]]  # (o, c, 3, 3n)
        grad = np.einsum("ocx,ocxj->ocj", ga[rows, cfg, e], ja) + np.einsum(
            "ocx,ocxj->ocj", gb[rows, cfg, e], jb
        )
        out_g[sl] = grad.transpose(1, 0, 2)
    return out_m, out_g


def capped_margins(
    model, configs: np.ndarray, need: float, cap: float, with_grad: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """``min(m_o(q), cap)`` at several configurations, and its gradient, by the chain model.

    The compiled chain model (``vgt.planning.physical.compiled_model.chain_model``)
    measures only the member x obstacle pairs within ``cap`` of the required
    clearance ``need``, with their exact Jacobians: where no pair of an
    obstacle is that near, its capped margin is ``cap`` and its gradient zero.
    The values and the gradients of every configuration come from one call of
    ``vgt.kernels.detour.capped_margin_jacobians`` (the model's values pass
    per configuration, its rates pass only where a pair is within the cap);
    the model itself is evaluated only where that kernel's Newton from the
    symmetric start failed (it continues, or raises).
    A constraint ``min(m_o, cap) >= b`` has the feasible set of
    ``m_o >= b`` for any ``b < cap``.

    Parameters
    ----------
    model : ChainModel
        Of the scene (its obstacles).
    configs : array, shape (k, n, 3)
        Actuator lengths (length unit).
    need : float
        The required clearance (``planner.clearance``).
    cap : float
        The cap (length unit, > 0).
    with_grad : bool
        Also the gradients.

    Returns
    -------
    margin : array, shape (k, n_obstacles)
    gradient : array, shape (k, n_obstacles, 3 n), or None without ``with_grad``

    Raises
    ------
    AssemblyError
        A configuration that does not assemble.
    """
    q = np.asarray(configs, dtype=float)
    n_obs = len(model.obstacles)
    kernel_model = getattr(model, "kernel_model", None)  # the compiled model's
    m = np.full((len(q), n_obs), float(cap))
    g = np.zeros((len(q), n_obs, q[0].size)) if with_grad else None
    rows = np.arange(len(q))
    if kernel_model is not None and n_obs:
        # every sample's values and Jacobian rows in one kernel call; the model (continuation)
        # only where Newton from the symmetric start failed
        rows = kdetour.capped_margin_jacobians(
            kernel_model, np.ascontiguousarray(q.reshape(len(q), -1)), float(need),
            float(model.rho), float(cap), m, g,
        )  # fmt: skip
    at, obstacle, value, grads = [], [], [], []
    for row in rows:
        pt = model.evaluate(q[row].ravel(), need, cap, derivatives=with_grad)
        keep = pt.pairs[:, 0] >= 0 if len(pt.pairs) else np.zeros(0, dtype=bool)
        if keep.any():
            at.append(np.full(int(keep.sum()), row))
            obstacle.append(pt.pairs[keep, 0])
            value.append(pt.clearance[keep] - need)
            if g is not None:
                grads.append(pt.clearance_jacobian[keep])
    if not at:
        return m, g
    # per configuration and obstacle, its closest pair (the first after sorting), if below cap
    at_c, ob_c, c = np.concatenate(at), np.concatenate(obstacle), np.concatenate(value)
    order = np.lexsort((c, ob_c, at_c))
    first = np.ones(len(order), dtype=bool)
    first[1:] = (at_c[order][1:] != at_c[order][:-1]) | (ob_c[order][1:] != ob_c[order][:-1])
    best = order[first]
    best = best[c[best] < cap]
    m[at_c[best], ob_c[best]] = c[best]
    if g is not None:
        g[at_c[best], ob_c[best]] = np.concatenate(grads)[best]
    return m, g
