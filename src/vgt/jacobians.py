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

*Implementation.* Both sums are the compiled core's (``vgt.kernels.chain_terms``:
``frame_rates`` for ``v_j`` and ``omega_j``, ``point_jacobians`` for the points),
one call per configuration; this module assembles their arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from . import kernels
from ._checks import check_array
from .chain import ChainPose, chain_fk
from .errors import InputError
from .geometry import ModuleGeometry
from .module import cross3, pose_derivatives
from .truss import joint_levels, member_table, world_joints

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
    batch, n = act.shape[:-2], act.shape[-2]
    rows = np.arange(9 * n + 3 if joints else 0, dtype=np.int64)
    parts = [
        (one[0], _point_jacobians(one, rows), _node_jacobians(one), _frame_omega(one[4]))
        for one in _frame_rates(geom, act, pose)
    ]
    points, jac, node_jac, omega = (
        np.stack(a).reshape(*batch, *a[0].shape) for a in zip(*parts, strict=True)
    )
    return TrussPoints(points, jac, node_jac, omega, pose)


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
    rows = np.asarray(joints, dtype=np.int64).reshape(-1)
    if rows.size and (rows.min() < 0 or rows.max() >= 9 * n + 3):
        raise InputError("joints", rows.tolist(), f"indices must be in 0..{9 * n + 2}")
    one = _frame_rates(geom, act, pose)[0]
    tip_jac = _node_jacobians(one)[-1]
    return JointJacobians(
        one[0], rows, _point_jacobians(one, rows), tip_jac, _frame_omega(one[4])[-1], pose
    )


#: One configuration's arrays, as the kernels take them (C-contiguous float64): joints
#: (P, 3), nodes (n, 3), parent, w_pos, w_rot (n, 3, 3), dg, dh (n, 3, 3, 3).
_Rates = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _frame_rates(geom: ModuleGeometry, act: np.ndarray, pose: ChainPose) -> list[_Rates]:
    """Each configuration's joints and the world rates of its frames (batch flattened).

    ``w_pos``, ``w_rot``: the velocity of ``O_j`` and the angular velocity of
    frame ``j`` per unit rate of its actuator ``k`` (column k); ``dg``, ``dh``: the
    module's own derivatives of its middle and top-half joints (in its base frame).
    """
    points, parent = world_joints(geom, pose)
    der = pose_derivatives(geom, act, pose.angles)
    n = act.shape[-2]

    def flat(a: np.ndarray, *tail: int) -> np.ndarray:
        return np.ascontiguousarray(
            np.broadcast_to(a, (*act.shape[:-2], *tail)), dtype=float
        ).reshape(-1, *tail)

    pts, nodes, par = flat(points, 9 * n + 3, 3), flat(pose.nodes, n, 3), flat(parent, n, 3, 3)
    top, om = flat(der.top, n, 3, 3), flat(der.omega, n, 3, 3)
    dg, dh = flat(der.middle, n, 3, 3, 3), flat(der.offset, n, 3, 3, 3)
    out = []
    for i in range(pts.shape[0]):
        w_pos, w_rot = kernels.chain_terms.frame_rates(par[i], top[i], om[i])
        out.append((pts[i], nodes[i], par[i], w_pos, w_rot, dg[i], dh[i]))
    return out


@lru_cache(maxsize=64)
def _node_levels(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``level`` and ``local`` of the nodes, as :func:`vgt.truss.joint_levels` of the joints.

    Node ``O_i`` (0-based ``i``) is carried by the modules ``j <= i``, through no face
    angle. Padded to the joints' count (the kernel's shapes): only the first ``n`` are read.
    """
    level = np.zeros(9 * n + 3, dtype=np.int64)
    level[:n] = np.arange(1, n + 1)
    local = np.full(9 * n + 3, -1, dtype=np.int64)
    level.flags.writeable = local.flags.writeable = False
    return level, local


def _point_jacobians(one: _Rates, rows: np.ndarray) -> np.ndarray:
    """Jacobians (r, 3, 3n) of the joints ``rows`` (r,) of one configuration."""
    points, nodes, parent, w_pos, w_rot, dg, dh = one
    level, local = joint_levels(nodes.shape[0])
    return kernels.chain_terms.point_jacobians(
        points, rows, nodes, parent, w_pos, w_rot, dg, dh, level, local
    )


def _node_jacobians(one: _Rates) -> np.ndarray:
    """Jacobians (n, 3, 3n) of the nodes ``O_1..O_n`` of one configuration."""
    points, nodes, parent, w_pos, w_rot, dg, dh = one
    n = nodes.shape[0]
    node_level, no_local = _node_levels(n)
    padded = np.zeros_like(points)
    padded[:n] = nodes
    rows = np.arange(n, dtype=np.int64)
    return kernels.chain_terms.point_jacobians(
        padded, rows, nodes, parent, w_pos, w_rot, dg, dh, node_level, no_local
    )


def _frame_omega(w_rot: np.ndarray) -> np.ndarray:
    """Angular velocity (n, 3, 3n) of the top frames: frame ``i`` turns with modules ``j <= i``."""
    n = w_rot.shape[0]
    omega = np.zeros((n, 3, 3 * n))
    for j in range(n):
        omega[j:, :, 3 * j : 3 * j + 3] = w_rot[j]
    return omega
