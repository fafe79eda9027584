r"""A chain of ``n`` identical modules: frames, forward and inverse kinematics, Jacobian.

Module ``i`` sits on the top frame of module ``i - 1``; the world frame is
module 1's local frame (``docs/conventions.md``):

.. math::
    O_i = O_{i-1} + R_{i-1} Ot_i, \qquad R_i = R_{i-1} Q_i,

and from node positions alone, with ``u_i = (O_i - O_{i-1}) / |O_i - O_{i-1}|``,
``R_i = (I - 2 u_i u_i^T) R_{i-1} diag(-1, 1, 1)``: the full rotation (twist
included) is carried, so inverse kinematics from nodes is explicit.

Arrays carry a leading batch axis ``...``; the loop runs over modules only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import module as mod
from ._checks import check_array
from .errors import AssemblyError, InputError, UnreachableError
from .geometry import ModuleGeometry

__all__ = ["ChainPose", "chain_fk", "chain_ik", "chain_jacobian", "rotations_from_nodes"]


@dataclass(frozen=True)
class ChainPose:
    """Forward kinematics of a chain.

    Attributes
    ----------
    nodes : array, shape (..., n, 3)
        World positions of the top centres ``O_1 .. O_n``.
    rotations : array, shape (..., n, 3, 3)
        World rotations ``R_1 .. R_n`` of the top frames.
    angles : array, shape (..., n, 3)
        Face angles of every module (rad).
    residual : array, shape (...)
        Largest relative actuator-length residual over the modules.
    """

    nodes: np.ndarray
    rotations: np.ndarray
    angles: np.ndarray
    residual: np.ndarray

    @property
    def tip(self) -> np.ndarray:
        """Tip position ``O_n``, shape (..., 3)."""
        return self.nodes[..., -1, :]


def _check_chain_array(value: ArrayLike, name: str) -> np.ndarray:
    arr = check_array(value, name, (3,))
    if arr.ndim < 2 or arr.shape[-2] < 1:
        raise InputError(
            name, f"array of shape {arr.shape}", "expected shape (..., n, 3) with n >= 1"
        )
    return arr


def chain_fk(
    geom: ModuleGeometry, actuators: ArrayLike, initial: ArrayLike | None = None
) -> ChainPose:
    """Node positions and world rotations from actuator lengths.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (..., n, 3)
        ``(l1, l2, l3)`` of each module, module 1 first.
    initial : array, shape (..., n, 3), optional
        Face angles to start each module's Newton solve from.

    Raises
    ------
    AssemblyError
        Naming the first module whose lengths cannot be assembled.
    """
    act = _check_chain_array(actuators, "actuators")
    n = act.shape[-2]
    batch = act.shape[:-2]
    try:
        pose = mod.forward(geom, act, initial)
    except AssemblyError as err:
        module = _first_bad_module(geom, act)
        raise AssemblyError(module, err.lengths, err.reason) from err
    nodes = np.empty((*batch, n, 3))
    rots = np.empty((*batch, n, 3, 3))
    pos = np.zeros((*batch, 3))
    rot = np.broadcast_to(np.eye(3), (*batch, 3, 3))
    for i in range(n):
        pos = pos + np.einsum("...ij,...j->...i", rot, pose.top[..., i, :])
        rot = rot @ pose.rotation[..., i, :, :]
        nodes[..., i, :] = pos
        rots[..., i, :, :] = rot
    return ChainPose(nodes, rots, pose.angles, np.max(pose.residual, axis=-1))


def _first_bad_module(geom: ModuleGeometry, act: np.ndarray) -> int:
    _, ok = mod.forward_angles(geom, np.where(act > 0, act, 1.0))
    bad = ~ok | np.any(act <= 0, axis=-1)
    per_module = np.any(bad.reshape(-1, act.shape[-2]), axis=0)
    return int(np.argmax(per_module))


def rotations_from_nodes(nodes: np.ndarray) -> np.ndarray:
    """World rotations ``R_1..R_n`` (..., n, 3, 3) from node positions (..., n, 3).

    Uses ``R_i = (I - 2 u_i u_i^T) R_{i-1} diag(-1, 1, 1)``; a repeated node
    (zero-length module) gives NaN.
    """
    nodes = np.asarray(nodes, dtype=float)
    n = nodes.shape[-2]
    prev = np.concatenate([np.zeros_like(nodes[..., :1, :]), nodes[..., :-1, :]], axis=-2)
    seg = nodes - prev
    with np.errstate(invalid="ignore", divide="ignore"):
        u = seg / np.linalg.norm(seg, axis=-1, keepdims=True)
    house = np.eye(3) - 2.0 * u[..., :, None] * u[..., None, :]
    rots = np.empty((*nodes.shape[:-1], 3, 3))
    rot = np.broadcast_to(np.eye(3), (*nodes.shape[:-2], 3, 3))
    for i in range(n):
        rot = house[..., i, :, :] @ rot @ mod.MIRROR
        rots[..., i, :, :] = rot
    return rots


def local_tops(nodes: np.ndarray) -> np.ndarray:
    """Each module's top centre in its own local frame, (..., n, 3), NaN-safe."""
    nodes = np.asarray(nodes, dtype=float)
    rots = rotations_from_nodes(nodes)
    prev = np.concatenate([np.zeros_like(nodes[..., :1, :]), nodes[..., :-1, :]], axis=-2)
    prev_rot = np.concatenate(
        [np.broadcast_to(np.eye(3), (*nodes.shape[:-2], 1, 3, 3)), rots[..., :-1, :, :]], axis=-3
    )
    return np.einsum("...ji,...j->...i", prev_rot, nodes - prev)


def chain_ik(geom: ModuleGeometry, nodes: ArrayLike) -> np.ndarray:
    """Actuator lengths from node positions, explicit (full rotation carried).

    Parameters
    ----------
    geom : ModuleGeometry
    nodes : array, shape (..., n, 3)
        World positions of ``O_1 .. O_n``.

    Returns
    -------
    actuators : array, shape (..., n, 3)

    Raises
    ------
    UnreachableError
        Naming the first module whose top centre is not reachable, and why.
    """
    nodes = _check_chain_array(nodes, "nodes")
    tops = local_tops(nodes)
    theta, code = mod.inverse_angles(geom, tops)
    if np.any(code):
        flat = code.reshape(-1, code.shape[-1])
        module = int(np.argmax(np.any(flat != 0, axis=0)))
        row = int(np.argmax(flat[:, module] != 0))
        point = tops.reshape(-1, *tops.shape[-2:])[row, module]
        raise UnreachableError(module, point, mod.unreachable_reason(int(flat[row, module])))
    return mod.actuator_lengths(mod.middle_nodes(geom, theta))


def chain_jacobian(
    geom: ModuleGeometry, actuators: ArrayLike, pose: ChainPose | None = None
) -> np.ndarray:
    """Jacobian of the tip pose w.r.t. all ``3n`` actuator lengths.

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (..., n, 3)
    pose : ChainPose, optional
        ``chain_fk(geom, actuators)`` if already computed.

    Returns
    -------
    jac : array, shape (..., 6, 3n)
        Rows 0-2: tip velocity; rows 3-5: tip angular velocity, both in the
        world frame; column ``3 i + k`` is actuator ``k`` of module ``i``.
    """
    act = _check_chain_array(actuators, "actuators")
    if pose is None:
        pose = chain_fk(geom, act)
    n = act.shape[-2]
    j_pos, j_rot = mod.jacobian(geom, act, pose.angles)  # local frames, (..., n, 3, 3)
    batch = act.shape[:-2]
    eye = np.broadcast_to(np.eye(3), (*batch, 1, 3, 3))
    parent = np.concatenate([eye, pose.rotations[..., :-1, :, :]], axis=-3)
    w_pos = parent @ j_pos  # world frame
    w_rot = parent @ j_rot
    lever = pose.tip[..., None, :] - pose.nodes  # (..., n, 3): tip relative to each node
    # a rotation omega of module i's top frame moves the tip by omega x (tip - O_i)
    cross = mod.cross3(w_rot, lever[..., :, :, None], axis=-2)
    jac = np.empty((*batch, 6, 3 * n))
    jac[..., :3, :] = np.moveaxis(w_pos + cross, -3, -2).reshape(*batch, 3, 3 * n)
    jac[..., 3:, :] = np.moveaxis(w_rot, -3, -2).reshape(*batch, 3, 3 * n)
    return jac
