r"""A chain of ``n`` identical modules: frames, forward and inverse kinematics, Jacobian.

Module ``i`` sits on the top frame of module ``i - 1``; the world frame is
module 1's local frame (``docs/conventions.md``):

.. math::
    O_i = O_{i-1} + R_{i-1} Ot_i, \qquad R_i = R_{i-1} Q_i,

and from node positions alone, with ``u_i = (O_i - O_{i-1}) / |O_i - O_{i-1}|``,
``R_i = (I - 2 u_i u_i^T) R_{i-1} diag(-1, 1, 1)``: the full rotation (twist
included) is carried, so inverse kinematics from nodes is explicit.

Arrays carry a leading batch axis ``...``. Every function here validates its
input and calls one compiled kernel of ``vgt.kernels.kinematics`` (``chain_fk``,
``chain_frames``, ``inverse``, ``chain_jacobian``), which loops over the batch
and the modules in C.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import kernels
from . import module as mod
from ._checks import check_array
from .errors import InputError, UnreachableError
from .geometry import ModuleGeometry
from .module.forward_kinematics import assembly_error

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
    batch, n = act.shape[:-2], act.shape[-2]
    flat = _flat_chains(act)
    if initial is None:
        start = flat
    else:
        try:
            start = _flat_chains(np.broadcast_to(np.asarray(initial, dtype=np.float64), act.shape))
        except ValueError as err:
            raise InputError(
                "initial", f"array of shape {np.shape(initial)}", f"expected {act.shape}"
            ) from err
    b = flat.shape[0]
    theta, nodes = np.empty((b, n, 3)), np.empty((b, n, 3))
    rots, residual = np.empty((b, n, 3, 3)), np.empty(b)
    status = np.empty((b, n), dtype=np.uint8)
    first = kernels.kinematics.chain_fk(
        geom.packed, flat, start, initial is None, theta, nodes, rots, residual, status
    )
    if first >= 0:
        module = int(np.argmax(np.any(status != 0, axis=0)))
        raise assembly_error(status, flat, module)
    return ChainPose(
        nodes.reshape(act.shape),
        rots.reshape(*batch, n, 3, 3),
        theta.reshape(act.shape),
        residual.reshape(batch)[()],
    )


def _flat_chains(arr: np.ndarray) -> np.ndarray:
    """``arr`` (..., n, 3) as a C-contiguous float64 (b, n, 3)."""
    b = int(np.prod(arr.shape[:-2], dtype=np.int64))
    return np.ascontiguousarray(arr, dtype=np.float64).reshape(b, arr.shape[-2], 3)


def _frames(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local top centres (..., n, 3) and world rotations (..., n, 3, 3) from nodes."""
    flat = _flat_chains(nodes)
    b, n = flat.shape[:2]
    tops, rots = np.empty((b, n, 3)), np.empty((b, n, 3, 3))
    kernels.kinematics.chain_frames(flat, tops, rots)
    return tops.reshape(nodes.shape), rots.reshape(*nodes.shape, 3)


def rotations_from_nodes(nodes: np.ndarray) -> np.ndarray:
    """World rotations ``R_1..R_n`` (..., n, 3, 3) from node positions (..., n, 3).

    Uses ``R_i = (I - 2 u_i u_i^T) R_{i-1} diag(-1, 1, 1)``; a repeated node
    (zero-length module) gives NaN.
    """
    return _frames(np.asarray(nodes, dtype=np.float64))[1]


def local_tops(nodes: np.ndarray) -> np.ndarray:
    """Each module's top centre in its own local frame, (..., n, 3), NaN-safe."""
    return _frames(np.asarray(nodes, dtype=np.float64))[0]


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
    n = nodes.shape[-2]
    tops, _ = _frames(nodes)
    flat = tops.reshape(-1, 3)
    lengths, theta = np.empty(flat.shape), np.empty(flat.shape)
    code = np.empty(flat.shape[0], dtype=np.int64)
    if kernels.kinematics.inverse(geom.packed, flat, lengths, theta, code) >= 0:
        per_chain = code.reshape(-1, n)
        module = int(np.argmax(np.any(per_chain != 0, axis=0)))
        row = int(np.argmax(per_chain[:, module] != 0))
        point = tops.reshape(-1, n, 3)[row, module]
        raise UnreachableError(module, point, mod.unreachable_reason(int(per_chain[row, module])))
    return lengths.reshape(nodes.shape)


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
    batch, n = pose.angles.shape[:-2], act.shape[-2]
    shape = (*batch, n, 3)
    flat = _flat_chains(np.broadcast_to(act, shape))
    b = flat.shape[0]
    jac = np.empty((b, 6, 3 * n))
    kernels.kinematics.chain_jacobian(
        geom.packed,
        flat,
        _flat_chains(pose.angles),
        _flat_chains(pose.nodes),
        np.ascontiguousarray(pose.rotations, dtype=np.float64).reshape(b, n, 3, 3),
        jac,
    )
    return jac.reshape(*batch, 6, 3 * n)
