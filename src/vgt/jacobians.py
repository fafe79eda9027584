r"""Analytic Jacobians of every truss joint w.r.t. the ``3n`` actuator lengths.

The joints are those of :func:`vgt.truss.world_joints`, in its order (the
triangles' vertices ``T``, the middle nodes ``G``, the top-half joints ``H``;
see :mod:`vgt.truss`); every member of :func:`vgt.truss.truss_members` joins
two of them (:attr:`vgt.truss.MemberTable.ends`).

Derivatives. Actuator ``k`` of module ``j`` changes ``Ot_j`` and ``Q_j``: in the
world, frame ``j`` translates by ``v_j = R_{j-1} dOt_j/dl`` and turns by
``omega_j = R_{j-1} omega^loc_j`` (both from :func:`vgt.module.pose_derivatives`). A
point ``p`` carried rigidly by frame ``j`` (every joint of modules after ``j``)
therefore moves by

.. math::
    \partial p / \partial l_{j,k} = v_{j,k} + \omega_{j,k} \times (p - O_j),

and a joint of module ``j`` itself moves by ``R_{j-1}`` times its local
derivative (``dG_m/dl``, ``dH_m/dl`` of :func:`vgt.module.pose_derivatives`).
Joints of module ``i`` do not depend on the actuators of the modules after ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_array
from .chain import ChainPose, chain_fk
from .errors import InputError
from .geometry import ModuleGeometry
from .module import cross3, pose_derivatives
from .truss import member_table, world_joints

__all__ = [
    "JointJacobians",
    "TrussPoints",
    "cross_rows",
    "joint_jacobians",
    "joint_points",
    "member_point_index",
    "truss_point_jacobians",
]


@dataclass(frozen=True)
class TrussPoints:
    """Joints of a configuration (or a batch ``...`` of them) and their Jacobians.

    The shapes are those of one configuration; a batch has its leading axes
    ``...`` in front of each.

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
        :func:`vgt.truss.truss_members`, in the same order
        (:attr:`vgt.truss.MemberTable.ends`, read-only).
    """
    return member_table(n, with_offset).ends


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along axis -2 (vectors as columns), broadcasting: :func:`vgt.module.cross3`."""
    return cross3(a, b, axis=-2)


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
    return world_joints(geom, pose)[0]


def truss_point_jacobians(
    geom: ModuleGeometry,
    actuators: ArrayLike,
    pose: ChainPose | None = None,
    *,
    joints: bool = True,
) -> TrussPoints:
    """Every joint of the truss and its analytic Jacobian w.r.t. the actuators.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (..., n, 3)
        Actuator lengths of one configuration, or of a batch of them (leading
        axes ``...``); each configuration's result is the one it gets alone.
    pose : ChainPose, optional
        ``chain_fk(geom, actuators)`` if already computed (same batch axes).
    joints : bool
        False: leave out the joints' Jacobians (``jacobian`` has no rows,
        shape (..., 0, 3, 3n)); the nodes' and the frames' rates are the same.
        For callers that need no joint's motion (a plan without obstacles).

    Returns
    -------
    TrussPoints
        Every array with the leading batch axes ``...`` in front of the shapes
        given there.
    """
    act = check_array(actuators, "actuators", (3,))
    if act.ndim < 2:
        raise InputError("actuators", f"array of shape {act.shape}", "expected shape (..., n, 3)")
    if pose is None:
        pose = chain_fk(geom, act)
    n = act.shape[-2]
    nodes = pose.nodes
    points, w_pos, w_rot, wg, wh = _frame_rates(geom, act, pose, joints)
    if wg is not None and wh is not None:
        jac = _carried(w_pos, w_rot, points, nodes, np.arange(n)[None, :] < _levels(n)[:, None])
        base_g, base_h = 3 * (n + 1), 3 * (n + 1) + 3 * n
        for i in range(n):
            cols = slice(3 * i, 3 * i + 3)
            jac[..., base_g + 3 * i : base_g + 3 * i + 3, :, cols] += wg[..., i, :, :, :]
            jac[..., base_h + 3 * i : base_h + 3 * i + 3, :, cols] += wh[..., i, :, :, :]
    else:
        jac = np.zeros((*points.shape[:-2], 0, 3, 3 * n))

    upto = np.arange(n)[None, :] <= np.arange(n)[:, None]  # node i moves with modules j <= i
    node_jac = _carried(w_pos, w_rot, nodes, nodes, upto)
    omega = np.moveaxis(w_rot[..., None, :, :, :] * upto[:, :, None, None], -3, -2)
    omega = omega.reshape(*omega.shape[:-2], 3 * n)
    return TrussPoints(points, jac, node_jac, omega, pose)


def _levels(n: int) -> np.ndarray:
    """Level of every joint (the modules ``j < level`` carry it rigidly), shape (9 n + 3,)."""
    return np.concatenate(
        [np.repeat(np.arange(n + 1), 3), np.repeat(np.arange(n), 3), np.repeat(np.arange(n), 3)]
    )


def _frame_rates(geom: ModuleGeometry, act: np.ndarray, pose: ChainPose, joints: bool = True):
    """Joints, and the world rates of every module's frame and of its own joints.

    Returns ``points`` (..., P, 3); ``w_pos``, ``w_rot`` (..., n, 3, 3), the
    velocity of ``O_j`` and the angular velocity of frame ``j`` per unit rate
    of actuator ``k`` (column k); ``wg``, ``wh`` (..., n, 3, 3, 3), the world
    derivatives of module ``j``'s middle and top-half joints (node, coordinate, k),
    None without ``joints``.
    """
    points, parent = world_joints(geom, pose)
    der = pose_derivatives(geom, act, pose.angles)
    w_pos = np.einsum("...tij,...tjk->...tik", parent, der.top)
    w_rot = np.einsum("...tij,...tjk->...tik", parent, der.omega)
    if not joints:
        return points, w_pos, w_rot, None, None
    wg = np.einsum("...tij,...tmjk->...tmik", parent, der.middle)
    wh = np.einsum("...tij,...tmjk->...tmik", parent, der.offset)
    return points, w_pos, w_rot, wg, wh


@dataclass(frozen=True)
class JointJacobians:
    """Every joint of one configuration, the Jacobians of some of them, and the tip's.

    Attributes
    ----------
    points : array, shape (P, 3)
        Every joint, as :attr:`TrussPoints.points`.
    joints : array of int, shape (J,)
        The joints whose Jacobians were asked for (indices into ``points``).
    jacobian : array, shape (J, 3, 3n)
        Their rows of :attr:`TrussPoints.jacobian`.
    tip_jacobian : array, shape (3, 3n)
        ``d O_n / d actuators``, the last row of :attr:`TrussPoints.node_jacobian`.
    tip_omega : array, shape (3, 3n)
        The last row of :attr:`TrussPoints.omega`.
    pose : ChainPose
    """

    points: np.ndarray
    joints: np.ndarray
    jacobian: np.ndarray
    tip_jacobian: np.ndarray
    tip_omega: np.ndarray
    pose: ChainPose


def joint_jacobians(
    geom: ModuleGeometry, actuators: ArrayLike, joints: ArrayLike, pose: ChainPose | None = None
) -> JointJacobians:
    """The Jacobians of some joints and of the tip, without the others'.

    Each row equals the matching row of :func:`truss_point_jacobians` (same
    operations, bit for bit), at a cost linear in ``n`` plus the rows asked for
    instead of quadratic in ``n``.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (n, 3)
        One configuration.
    joints : array of int, shape (J,)
        Indices into the joints (:attr:`TrussPoints.points`).
    pose : ChainPose, optional
        ``chain_fk(geom, actuators)`` if already computed.

    Returns
    -------
    JointJacobians
    """
    act = check_array(actuators, "actuators", (3,))
    if act.ndim != 2:
        raise InputError("actuators", f"array of shape {act.shape}", "expected shape (n, 3)")
    if pose is None:
        pose = chain_fk(geom, act)
    n = act.shape[0]
    rows = np.asarray(joints, dtype=int).reshape(-1)
    if rows.size and (rows.min() < 0 or rows.max() >= 9 * n + 3):
        raise InputError("joints", rows.tolist(), f"indices must be in 0..{9 * n + 2}")
    points, w_pos, w_rot, wg, wh = _frame_rates(geom, act, pose)
    mask = np.arange(n)[None, :] < _levels(n)[rows, None]
    jac = _carried(w_pos, w_rot, points[rows], pose.nodes, mask)
    for base, own in ((3 * (n + 1), wg), (3 * (n + 1) + 3 * n, wh)):
        for r in np.flatnonzero((rows >= base) & (rows < base + 3 * n)):
            i, m = divmod(int(rows[r]) - base, 3)
            jac[r, :, 3 * i : 3 * i + 3] += own[i, m]
    last = np.ones((1, n), dtype=bool)  # the tip moves with every module
    tip_jac = _carried(w_pos, w_rot, pose.nodes[-1:], pose.nodes, last)[0]
    tip_omega = np.moveaxis(w_rot[None] * last[:, :, None, None], -3, -2).reshape(3, 3 * n)
    return JointJacobians(points, rows, jac, tip_jac, tip_omega, pose)


def _carried(
    w_pos: np.ndarray, w_rot: np.ndarray, points: np.ndarray, nodes: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """Jacobian of points carried rigidly by the module frames, ``v_j + omega_j x (p - O_j)``.

    Parameters
    ----------
    w_pos, w_rot : array, shape (..., n, 3, 3)
        World velocity of ``O_j`` and angular velocity of frame ``j`` per unit
        rate of its actuator ``k`` (column k).
    points : array, shape (..., P, 3)
    nodes : array, shape (..., n, 3)
        ``O_1 .. O_n``.
    mask : array of bool, shape (P, n)
        Whether point ``p`` is carried by module ``j``.

    Returns
    -------
    array, shape (..., P, 3, 3 n)
        Column ``3 j + k``: actuator ``k`` of module ``j``.
    """
    lever = points[..., :, None, :] - nodes[..., None, :, :]  # (..., P, n, 3)
    rigid = w_pos[..., None, :, :, :] + cross_rows(w_rot[..., None, :, :, :], lever[..., None])
    rigid *= mask[:, :, None, None]
    rigid = np.moveaxis(rigid, -3, -2)  # (..., P, 3, n, 3)
    return rigid.reshape(*rigid.shape[:-2], 3 * nodes.shape[-2])
