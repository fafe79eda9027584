r"""Analytic Jacobians of every truss joint w.r.t. the ``3n`` actuator lengths.

The joints of a chain configuration (world frame) are, in this order,

- the vertices ``T_{t,a} = O_t + R_t V_a`` of triangles ``t = 0..n`` (triangle 0
  is the base, triangle ``t`` the top of module ``t``), ``3 (n + 1)`` points;
- the middle nodes ``G_{i,j} = O_{i-1} + R_{i-1} G_j(theta_i)`` of module ``i``,
  ``3 n`` points;
- the top-half joints ``H_{i,j} = G_{i,j} + s R_{i-1} U_i``, ``3 n`` points.

Every member of :func:`vgt.truss.truss_members` joins two of them.

Derivatives. Actuator ``k`` of module ``j`` changes ``Ot_j`` and ``Q_j``: in the
world, frame ``j`` translates by ``v_j = R_{j-1} dOt_j/dl`` and turns by
``omega_j = R_{j-1} omega^loc_j`` (both from :func:`vgt.module.jacobian`). A
point ``p`` carried rigidly by frame ``j`` (every joint of modules after ``j``)
therefore moves by

.. math::
    \partial p / \partial l_{j,k} = v_{j,k} + \omega_{j,k} \times (p - O_j),

and a joint of module ``j`` itself moves by ``R_{j-1}`` times its local
derivative: ``dG_m/dl = N (-sin theta_m e_m + cos theta_m n0) dtheta_m/dl``
with ``dtheta/dl = -(dF/dtheta)^{-1} dF/dl`` (closure equations, ``dF_k/dl_k =
-8 l_k``), and ``dU/dl = (I - U U^T) dw/dl / |w|`` for
``w = (G_2 - G_1) x (G_3 - G_1)``. Joints of module ``i`` do not depend on the
actuators of the modules after ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import module as mod
from ._checks import check_array
from .chain import ChainPose, chain_fk
from .errors import InputError
from .geometry import N0, ModuleGeometry
from .truss import _member_table

__all__ = [
    "TrussPoints",
    "cross_rows",
    "joint_points",
    "member_point_index",
    "truss_point_jacobians",
]


@dataclass(frozen=True)
class TrussPoints:
    """Joints of a configuration and their Jacobians.

    Attributes
    ----------
    points : array, shape (P, 3)
        World positions, ``P = 9 n + 3`` (order in the module docstring).
    jacobian : array, shape (P, 3, 3n)
        ``d points / d actuators``; column ``3 j + k`` is actuator ``k`` of
        module ``j``.
    node_jacobian : array, shape (n, 3, 3n)
        ``d O_i / d actuators`` for the nodes ``O_1..O_n``.
    omega : array, shape (n, 3, 3n)
        Angular velocity of the top frames ``R_1..R_n`` per unit actuator rate.
    pose : ChainPose
        The forward kinematics used.
    """

    points: np.ndarray
    jacobian: np.ndarray
    node_jacobian: np.ndarray
    omega: np.ndarray
    pose: ChainPose


def member_point_index(n: int, with_offset: bool) -> np.ndarray:
    """Indices into :attr:`TrussPoints.points` of both ends of every member.

    Parameters
    ----------
    n : int
        Number of modules.
    with_offset : bool
        Whether the offset links are members (``joint_offset > 0``).

    Returns
    -------
    index : array of int, shape (m, 2)
        Row ``e`` gives the two end points of member ``e`` of
        :func:`vgt.truss.truss_members`, in the same order.
    """
    base_g, base_h = 3 * (n + 1), 3 * (n + 1) + 3 * n

    def flat(sel):
        key, i, j = sel
        if key == "V":
            return 3 * (i + 1) + j
        return (base_g if key == "G" else base_h) + 3 * i + j

    rows = _member_table(n, with_offset)
    return np.array([[flat(r[3]), flat(r[4])] for r in rows], dtype=int)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along axis -2 (vectors as columns), broadcasting; cheaper than np.cross."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-2)


def _local_derivatives(geom: ModuleGeometry, act: np.ndarray, theta: np.ndarray):
    """Local derivatives of every module w.r.t. its own three actuators.

    Returns
    -------
    dg, dh : array, shape (n, 3 nodes, 3 coords, 3 actuators)
        ``dG_m/dl_k`` and ``dH_m/dl_k`` (local frame).
    dtop : array, shape (n, 3, 3)
        ``dOt/dl_k`` (column k), as :func:`vgt.module.jacobian`'s ``j_pos``:
        ``2 (dd) U + (2 d + s) dU`` with ``dd = dG_1 . U + G_1 . dU``.
    omega : array, shape (n, 3, 3)
        Angular velocity of the top frame, ``2 U x dU`` (``j_rot``).
    """
    g = mod.middle_nodes(geom, theta)
    u, w, d = mod._plane(g)
    fth = mod.closure_jacobian(geom, theta)
    fl = -8.0 * act[..., None, :] * np.eye(3)
    dth = -np.linalg.solve(fth, fl)  # (n, m, k): dtheta_m / dl_k
    c, s = np.cos(theta), np.sin(theta)
    dg_dth = geom.N * (-s[..., None] * geom.inward + c[..., None] * N0)  # (n, m, 3)
    dg = dg_dth[..., :, :, None] * dth[..., :, None, :]  # (n, m, coord, k)
    e21 = (g[:, 1] - g[:, 0])[:, :, None]  # (n, 3, 1)
    e31 = (g[:, 2] - g[:, 0])[:, :, None]
    dw = cross_rows(dg[:, 1] - dg[:, 0], e31) + cross_rows(e21, dg[:, 2] - dg[:, 0])
    wn = np.linalg.norm(w, axis=-1)[:, None, None]
    uc = u[:, :, None]
    du = (dw - uc * np.einsum("ni,nik->nk", u, dw)[:, None, :]) / wn  # (n, 3, k)
    dh = dg + geom.joint_offset * du[:, None, :, :]
    dd = np.einsum("nik,ni->nk", dg[:, 0], u) + np.einsum("ni,nik->nk", g[:, 0], du)
    dtop = 2.0 * uc * dd[:, None, :] + (2.0 * d + geom.joint_offset)[:, None, None] * du
    omega = 2.0 * cross_rows(uc, du)
    return dg, dh, dtop, omega


def _joints(geom: ModuleGeometry, pose: ChainPose):
    """World joints (order of the module docstring) and the pieces the Jacobians reuse."""
    nodes, rots, theta = pose.nodes, pose.rotations, pose.angles
    frames = np.concatenate([np.eye(3)[None], rots], axis=0)  # R_0 .. R_n
    origins = np.concatenate([np.zeros((1, 3)), nodes], axis=0)  # O_0 .. O_n
    parent, base = frames[:-1], origins[:-1]
    verts = origins[:, None, :] + np.einsum("tij,aj->tai", frames, geom.vertices)
    g_loc = mod.middle_nodes(geom, theta)
    u_loc, _, _ = mod._plane(g_loc)
    g_w = base[:, None, :] + np.einsum("tij,taj->tai", parent, g_loc)
    h_w = g_w + geom.joint_offset * np.einsum("tij,tj->ti", parent, u_loc)[:, None, :]
    points = np.concatenate([verts.reshape(-1, 3), g_w.reshape(-1, 3), h_w.reshape(-1, 3)])
    return points, parent


def joint_points(geom: ModuleGeometry, pose: ChainPose) -> np.ndarray:
    """Every joint of a configuration, without Jacobians.

    Parameters
    ----------
    geom : ModuleGeometry
    pose : ChainPose
        ``chain_fk`` of one configuration (no batch axis).

    Returns
    -------
    points : array, shape (9 n + 3, 3)
        Same order as :attr:`TrussPoints.points`.
    """
    return _joints(geom, pose)[0]


def truss_point_jacobians(
    geom: ModuleGeometry, actuators, pose: ChainPose | None = None
) -> TrussPoints:
    """Every joint of the truss and its analytic Jacobian w.r.t. the actuators.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (n, 3)
        Actuator lengths of one configuration (no batch axis).
    pose : ChainPose, optional
        ``chain_fk(geom, actuators)`` if already computed.

    Returns
    -------
    TrussPoints
    """
    act = check_array(actuators, "actuators", (3,))
    if act.ndim != 2:
        raise InputError("actuators", f"array of shape {act.shape}", "expected shape (n, 3)")
    if pose is None:
        pose = chain_fk(geom, act)
    n = act.shape[0]
    nodes, theta = pose.nodes, pose.angles
    points, parent = _joints(geom, pose)

    # level of a point: the modules j < level carry it rigidly
    level = np.concatenate(
        [np.repeat(np.arange(n + 1), 3), np.repeat(np.arange(n), 3), np.repeat(np.arange(n), 3)]
    )
    dg, dh, j_pos, j_rot = _local_derivatives(geom, act, theta)
    w_pos = np.einsum("tij,tjk->tik", parent, j_pos)  # (n, 3, 3): column k of module j
    w_rot = np.einsum("tij,tjk->tik", parent, j_rot)
    lever = points[:, None, :] - nodes[None, :, :]  # (P, n, 3)
    rigid = w_pos[None] + cross_rows(w_rot[None], lever[:, :, :, None])
    rigid *= (np.arange(n)[None, :] < level[:, None])[:, :, None, None]
    jac = np.moveaxis(rigid, 1, 2).reshape(len(points), 3, 3 * n)

    wg = np.einsum("tij,tmjk->tmik", parent, dg)  # (n, 3 nodes, 3, 3)
    wh = np.einsum("tij,tmjk->tmik", parent, dh)
    base_g, base_h = 3 * (n + 1), 3 * (n + 1) + 3 * n
    for i in range(n):
        cols = slice(3 * i, 3 * i + 3)
        jac[base_g + 3 * i : base_g + 3 * i + 3, :, cols] += wg[i]
        jac[base_h + 3 * i : base_h + 3 * i + 3, :, cols] += wh[i]

    lever_n = nodes[:, None, :] - nodes[None, :, :]  # (n_i, n_j, 3)
    rig_n = w_pos[None] + cross_rows(w_rot[None], lever_n[:, :, :, None])
    rig_n *= (np.arange(n)[None, :] <= np.arange(n)[:, None])[:, :, None, None]
    node_jac = np.moveaxis(rig_n, 1, 2).reshape(n, 3, 3 * n)
    omega = np.moveaxis(
        w_rot[None] * (np.arange(n)[None, :] <= np.arange(n)[:, None])[:, :, None, None], 1, 2
    ).reshape(n, 3, 3 * n)
    return TrussPoints(points, jac, node_jac, omega, pose)
