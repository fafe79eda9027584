r"""Per-obstacle margins of configurations, capped, and their exact gradients w.r.t. the actuators.

For configuration ``q`` and obstacle ``o`` the margin is
``m_o(q) = min_e d_o(e(q)) - r - c`` over the members ``e``. Its gradient is
that of the closest member ``e*``: with ``a, b`` its end points, the segment
distance gradients ``g_a, g_b`` and the joint Jacobians ``J_a, J_b``,

.. math::
    \nabla_q m_o = J_a^T g_a + J_b^T g_b,

exact wherever the closest member is unique (a one-sided derivative where two tie).
:func:`capped_margins` takes them on the compiled chain model, only the pairs within a
cap measured; the tests' reference is the uncapped numpy composition of
:func:`vgt.jacobians.truss_point_jacobians` and :func:`vgt.distance.distances`
(tests/support/margin_oracle.py).
"""

from __future__ import annotations

import numpy as np

from ..kernels import detour as kdetour

__all__ = ["capped_margins"]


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
