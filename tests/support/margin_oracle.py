"""The per-obstacle margins and their gradients on the joint Jacobians: the tests' reference.

For configuration ``q`` and obstacle ``o`` the margin is ``m_o(q) = min_e d_o(e(q)) - r - c``
over the members ``e``; its gradient ``J_a^T g_a + J_b^T g_b`` is that of the closest member
(``vgt.motion.margin_jacobian``'s docstring), from :func:`vgt.jacobians.truss_point_jacobians`
and :func:`vgt.distance.distances`, batched. The compiled
``vgt.motion.margin_jacobian.capped_margins`` is tested against it.
"""

from __future__ import annotations

import numpy as np

from vgt.chain import ChainPose, chain_fk
from vgt.distance import distances
from vgt.jacobians import member_point_index, truss_point_jacobians
from vgt.scene import Scene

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
