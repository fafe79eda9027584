r"""The actuator force limit as planner rows: ``|f_i| <= actuator_force_max``, exact gradients.

Under the end-plate wrench ``w = (F, M)`` (about the tip, world frame) the
actuator forces are ``f = J^T w`` (:func:`vgt.loads.actuator_forces`): for
actuator ``b`` of module ``j``,

.. math::
    f_{jb} = F \cdot c_{jb} + M \cdot \omega_{jb}, \qquad
    c_{jb} = v_{jb} + \omega_{jb} \times (O_n - O_j),

with ``v_{jb}``, ``omega_{jb}`` the world velocity of ``O_j`` and angular
velocity of frame ``j`` per unit rate of that actuator (so ``c`` is the tip
Jacobian's column, ``omega`` the tip's angular velocity column). Their
derivatives w.r.t. actuator ``a`` of module ``i``:

- ``i < j``: everything from frame ``i`` up turns rigidly with
  ``Omega = omega_{ia}``, so ``d c = Omega x c``, ``d omega = Omega x omega``
  and ``d f_{jb} = Omega . (c_{jb} x F + omega_{jb} x M)``;
- ``i > j``: only the tip moves, ``d c_{jb} = omega_{jb} x c_{ia}``, so
  ``d f_{jb} = c_{ia} . (F x omega_{jb})``;
- ``i = j``: with ``L = O_n - O_j`` and the module's own second derivatives
  (local frame, turned by ``R_{j-1}``),
  ``d c_{jb} = R (d^2 Ot / dl_a dl_b) + (R d omega_b / dl_a) x L
  + omega_b x (omega_a x L)`` and ``d omega_{jb} = R d omega_b / dl_a``.

The module second derivatives are the chain's exact ones
(:func:`module_second`, the one place this package takes them from).
"""

from __future__ import annotations

import numpy as np

from ...chain import ChainPose
from ...geometry import ModuleGeometry
from ...module import cross3

__all__ = ["force_jacobian", "force_jacobian_at", "module_second"]


def module_second(
    geom: ModuleGeometry, actuators: np.ndarray, angles: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every module's exact ``d^2 Ot / dl_a dl_b`` and ``d omega_b / dl_a``, (n, a, 3, b) each.

    The one place this module takes the chain's second derivatives from
    (:func:`vgt.planning.physical.chain_kernels.chain_second`, the Cython core).
    """
    from .chain_kernels import chain_second

    d2top, domega, _, _ = chain_second(geom, actuators, angles)
    return d2top, domega


def force_jacobian(
    geom: ModuleGeometry,
    actuators: np.ndarray,
    pose: ChainPose,
    tip_jacobian: np.ndarray,
    tip_omega: np.ndarray,
    wrench: np.ndarray,
) -> np.ndarray:
    """``d f / d l`` of the actuator forces ``f = J^T w`` (module docstring).

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (n, 3)
        One configuration.
    pose : ChainPose
        Its forward kinematics (no batch axis).
    tip_jacobian, tip_omega : array, shape (3, 3n)
        ``d O_n / d l`` and the tip's angular velocity per unit actuator rate
        (the chain Jacobian's rows ``v`` and ``omega``).
    wrench : array, shape (6,)
        ``(F, M)`` on the end plate, ``M`` about the tip, world frame.

    Returns
    -------
    array, shape (3n, 3n)
        Row ``3 j + b``: the force of actuator ``b`` of module ``j``; column
        ``3 i + a``: the actuator it is differentiated by (force per length).
    """
    parent = np.concatenate([np.eye(3)[None], pose.rotations[:-1]])
    return force_jacobian_at(
        geom, actuators, pose.angles, parent, pose.nodes, tip_jacobian, tip_omega, wrench
    )


def force_jacobian_at(
    geom: ModuleGeometry,
    actuators: np.ndarray,
    angles: np.ndarray,
    parent: np.ndarray,
    nodes: np.ndarray,
    tip_jacobian: np.ndarray,
    tip_omega: np.ndarray,
    wrench: np.ndarray,
) -> np.ndarray:
    """:func:`force_jacobian` from the pose's parts (as a chain point holds them).

    Parameters
    ----------
    geom : ModuleGeometry
    actuators : array, shape (n, 3)
    angles : array, shape (n, 3)
        The modules' face angles (rad).
    parent : array, shape (n, 3, 3)
        World rotations of the modules' base frames ``R_0 = I, R_1 .. R_{n-1}``.
    nodes : array, shape (n, 3)
        World top centres ``O_1 .. O_n``.
    tip_jacobian, tip_omega, wrench
        As :func:`force_jacobian`.

    Returns
    -------
    array, shape (3n, 3n)
        As :func:`force_jacobian`.
    """
    n = actuators.shape[0]
    force, moment = wrench[:3], wrench[3:]
    d2top, domega = module_second(geom, actuators, angles)  # local frames
    col, om = tip_jacobian, tip_omega
    up = cross3(col.T, force) + cross3(om.T, moment)  # (3n, 3): c x F + omega x M
    down = cross3(force, om.T)  # (3n, 3): F x omega
    blk = np.repeat(np.arange(n), 3)
    lower = up @ om  # [jb, ia] = Omega_ia . (c_jb x F + omega_jb x M)
    upper = down @ col  # [jb, ia] = c_ia . (F x omega_jb)
    out = np.where(blk[None, :] < blk[:, None], lower, 0.0)
    out += np.where(blk[None, :] > blk[:, None], upper, 0.0)
    # the blocks of one module, F . d c + M . d omega, as triple products:
    # F . (R d2Ot) = (R^T F) . d2Ot; F . (R dw_b x L) + M . R dw_b = (R^T (L x F + M)) . dw_b;
    # F . (omega_b x (omega_a x L)) = (omega_a x L) . (F x omega_b)
    ell = nodes[-1] - nodes  # L = O_n - O_j, (j, coord)
    own = om.T.reshape(n, 3, 3)  # omega_a of module j, (j, a, coord)
    turn = cross3(own, ell[:, None, :])  # omega_a x L, (j, a, coord)
    f_local = np.einsum("jik,i->jk", parent, force)
    g_local = np.einsum("jik,ji->jk", parent, cross3(ell, force) + moment)
    blocks = (
        np.einsum("jakb,jk->jba", d2top, f_local)
        + np.einsum("jakb,jk->jba", domega, g_local)
        + np.einsum("jai,jbi->jba", turn, down.reshape(n, 3, 3))
    )
    idx = np.arange(n)
    out.reshape(n, 3, n, 3)[idx, :, idx, :] = blocks
    return out
