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

Computed by the compiled kernel ``vgt.kernels.kinematics.derivatives``, over the batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels
from .._checks import check_array
from ..geometry import ModuleGeometry
from .forward_kinematics import forward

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
        NaN for a module whose closure Jacobian or middle plane is degenerate.
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64)
    batch = np.broadcast_shapes(lengths.shape, theta.shape)[:-1]
    lens = np.ascontiguousarray(np.broadcast_to(lengths, (*batch, 3))).reshape(-1, 3)
    angles = np.ascontiguousarray(np.broadcast_to(theta, (*batch, 3))).reshape(-1, 3)
    b = lens.shape[0]
    dth, du, dtop, omega = (np.empty((b, 3, 3)) for _ in range(4))
    dg, dh = np.empty((b, 3, 3, 3)), np.empty((b, 3, 3, 3))
    kernels.kinematics.derivatives(geom.packed, lens, angles, dth, dg, dh, du, dtop, omega)
    m2, m3 = (*batch, 3, 3), (*batch, 3, 3, 3)
    return PoseDerivatives(
        dth.reshape(m2),
        dg.reshape(m3),
        dh.reshape(m3),
        du.reshape(m2),
        dtop.reshape(m2),
        omega.reshape(m2),
    )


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
