r"""Derivatives of one module's pose w.r.t. its three actuator lengths: the one core.

Every Jacobian of the library (the module's top pose, the chain's tip, every
truss joint in :mod:`vgt.jacobians`, hence the physical planner) is built from
:func:`pose_derivatives`:

- ``dtheta/dl = -(dF/dtheta)^{-1} dF/dl`` with ``dF_k/dl_k = -8 l_k`` (closure
  equations);
- ``dG_m/dl = N (-sin theta_m e_m + cos theta_m n0) dtheta_m/dl``;
- ``dU/dl = (I - U U^T) dw/dl / |w|`` for ``w = (G_2 - G_1) x (G_3 - G_1)``;
- ``dOt/dl = 2 (dd) U + (2 d + s) dU`` with ``dd = dG_1 . U + G_1 . dU``;
- the top frame turns at ``omega = 2 U x dU`` per unit actuator rate;
- the top-half joints ``H_m = G_m + s U`` move by ``dG_m + s dU``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_array
from ..geometry import N0, ModuleGeometry
from .equations import closure_jacobian
from .forward_kinematics import forward
from .pose import cross3, middle_nodes, middle_plane

__all__ = ["PoseDerivatives", "jacobian", "pose_derivatives"]


@dataclass(frozen=True)
class PoseDerivatives:
    """Derivatives of a module's pose w.r.t. its actuators, in its local frame.

    The last axis is always the actuator ``k``; units are length per length
    (positions) or rad per length (angles, rotation rates).

    Attributes
    ----------
    angles : array, shape (..., 3, 3)
        ``dtheta_m / dl_k`` (row m).
    middle : array, shape (..., 3, 3, 3)
        ``dG_m / dl_k``: node m, coordinate, actuator.
    offset : array, shape (..., 3, 3, 3)
        ``dH_m / dl_k`` of the top-half joints ``H_m = G_m + s U``.
    normal : array, shape (..., 3, 3)
        ``dU / dl_k`` (column k).
    top : array, shape (..., 3, 3)
        ``dOt / dl_k`` (column k).
    omega : array, shape (..., 3, 3)
        Angular velocity of the top frame per unit rate of actuator k (column k).
    """

    angles: np.ndarray
    middle: np.ndarray
    offset: np.ndarray
    normal: np.ndarray
    top: np.ndarray
    omega: np.ndarray


def pose_derivatives(geom: ModuleGeometry, lengths: ArrayLike, theta: ArrayLike) -> PoseDerivatives:
    """Analytic derivatives of the pose of modules at face angles ``theta``.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (..., 3)
        Actuator lengths.
    theta : array, shape (..., 3)
        The matching face angles (rad), e.g. ``forward(geom, lengths).angles``.

    Returns
    -------
    PoseDerivatives
    """
    lengths = np.asarray(lengths, dtype=float)
    theta = np.asarray(theta, dtype=float)
    g = middle_nodes(geom, theta)
    u, w, d = middle_plane(g)
    fl = -8.0 * lengths[..., None, :] * np.eye(3)
    dth = -np.linalg.solve(closure_jacobian(geom, theta), fl)  # (..., m, k)
    c, s = np.cos(theta), np.sin(theta)
    dg_dth = geom.N * (-s[..., None] * geom.inward + c[..., None] * N0)  # (..., m, 3)
    dg = dg_dth[..., :, :, None] * dth[..., :, None, :]  # (..., m, coord, k)
    e21 = (g[..., 1, :] - g[..., 0, :])[..., None]  # (..., 3, 1)
    e31 = (g[..., 2, :] - g[..., 0, :])[..., None]
    dg0 = dg[..., 0, :, :]
    dw = cross3(dg[..., 1, :, :] - dg0, e31, axis=-2) + cross3(e21, dg[..., 2, :, :] - dg0, axis=-2)
    wn = np.linalg.norm(w, axis=-1)[..., None, None]
    uc = u[..., :, None]
    du = (dw - uc * np.einsum("...i,...ik->...k", u, dw)[..., None, :]) / wn  # (..., 3, k)
    dh = dg + geom.joint_offset * du[..., None, :, :]
    dd = np.einsum("...ik,...i->...k", dg0, u) + np.einsum("...i,...ik->...k", g[..., 0, :], du)
    dtop = 2.0 * uc * dd[..., None, :] + (2.0 * d + geom.joint_offset)[..., None, None] * du
    omega = 2.0 * cross3(uc, du, axis=-2)
    return PoseDerivatives(dth, dg, dh, du, dtop, omega)


def jacobian(
    geom: ModuleGeometry, lengths: ArrayLike, theta: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobian of the top pose w.r.t. the three actuator lengths.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (..., 3)
    theta : array, shape (..., 3), optional
        The assembly-branch face angles (rad), if known (saves a forward solve).

    Returns
    -------
    j_pos : array, shape (..., 3, 3)
        ``dOt / dl`` (column k: actuator k), in the module's local frame.
    j_rot : array, shape (..., 3, 3)
        Angular velocity of the top frame per unit actuator rate (rad per
        length unit), local frame.
    """
    lengths = check_array(lengths, "lengths", (3,))
    if theta is None:
        theta = forward(geom, lengths).angles
    der = pose_derivatives(geom, lengths, theta)
    return der.top, der.omega
