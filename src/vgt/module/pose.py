"""Pose of one module from its face angles: middle nodes, middle plane, top frame.

Middle node ``G_i`` turns about side ``i`` on a circle of radius
``N = sqrt(l^2 - l0^2/4)``: ``G_i(theta_i) = M_i + N (cos(theta_i) e_i + sin(theta_i) n0)``.
The middle-plane normal ``U`` and distance ``d = G_1 . U`` give the top centre
``Ot = (2d + s) U`` and the top-frame rotation ``Q = (I - 2 U U^T) diag(-1, 1, 1)``
(the top is the mirror image of the bottom in the middle plane). The pose from
face angles is computed by the compiled kernel ``vgt.kernels.kinematics.pose``;
:func:`middle_plane`, :func:`reflection_rotation` and :func:`cross3` are the
numpy helpers for given nodes and normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels
from ..geometry import ModuleGeometry

__all__ = [
    "MIRROR",
    "NEXT",
    "PAIRS",
    "ModulePose",
    "actuator_lengths",
    "cross3",
    "length_residual",
    "middle_nodes",
    "middle_plane",
    "pose_from_angles",
    "reflection_rotation",
    "stroke_margin",
    "stroke_violations",
]

PAIRS = np.array([[0, 1], [1, 2], [2, 0]])
"""Actuator ``k`` joins middle nodes ``PAIRS[k]`` (0-based: ``l1 = |G2 - G1|``, ...), (3, 2)."""
NEXT = PAIRS[:, 1]
"""Second node of each actuator, ``(1, 2, 0)``: equation ``k`` couples angles ``k, NEXT[k]``."""
MIRROR = np.diag([-1.0, 1.0, 1.0])
"""``diag(-1, 1, 1)``: the top frame is the bottom frame mirrored, then reflected in the plane."""


@dataclass(frozen=True)
class ModulePose:
    """Pose of the top of a module in its local (bottom) frame.

    Attributes
    ----------
    top : array, shape (..., 3)
        Top centre ``Ot`` (length units of the geometry).
    rotation : array, shape (..., 3, 3)
        ``Q``, top frame to bottom frame.
    angles : array, shape (..., 3)
        Face angles ``theta_i`` in radians.
    middle : array, shape (..., 3, 3)
        Middle nodes ``G_i`` (row ``i``), bottom-half joints.
    normal : array, shape (..., 3)
        Middle-plane unit normal ``U``.
    residual : array, shape (...), or float64 for one module
        Largest relative actuator-length error ``| |G_i - G_j| - l_k | / l_k``.
    """

    top: np.ndarray
    rotation: np.ndarray
    angles: np.ndarray
    middle: np.ndarray
    normal: np.ndarray
    residual: np.ndarray | np.float64


def cross3(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """Cross product of 3-vectors along ``axis`` (-1 or -2), broadcasting.

    The one cross product of the kinematics (``np.cross`` costs ~30 us per
    call on small arrays).

    Parameters
    ----------
    a, b : array, shape (..., 3) for ``axis=-1``, (..., 3, k) for ``axis=-2``
    axis : int
        Axis holding the vector components.

    Returns
    -------
    array
        ``a x b``, the broadcast shape of ``a`` and ``b``.
    """
    if axis == -1:  # written out: the single-module fast paths call this
        a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
        b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    else:
        keys: list[tuple[Any, ...]] = [
            (Ellipsis, i) + (slice(None),) * (-1 - axis) for i in range(3)
        ]
        a0, a1, a2 = (a[key] for key in keys)
        b0, b1, b2 = (b[key] for key in keys)
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=axis)


def middle_nodes(geom: ModuleGeometry, theta: ArrayLike) -> np.ndarray:
    """Middle nodes ``G_i`` for face angles ``theta`` (..., 3) in rad -> (..., 3, 3)."""
    return pose_from_angles(geom, theta).middle


def actuator_lengths(middle: np.ndarray) -> np.ndarray:
    """Actuator lengths ``(l1, l2, l3)`` (..., 3) from middle nodes (..., 3, 3)."""
    diff = middle[..., PAIRS[:, 1], :] - middle[..., PAIRS[:, 0], :]
    return np.sqrt(np.einsum("...ij,...ij->...i", diff, diff))


def middle_plane(middle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plane through the middle nodes.

    Parameters
    ----------
    middle : array, shape (..., 3, 3)
        Middle nodes ``G_i`` (row ``i``).

    Returns
    -------
    u : array, shape (..., 3)
        Unit normal ``U``.
    w : array, shape (..., 3)
        Unnormalised normal ``w = (G_2 - G_1) x (G_3 - G_1)``.
    d : array, shape (...)
        Distance ``G_1 . U`` of the plane from the module's origin.
    """
    w = cross3(middle[..., 1, :] - middle[..., 0, :], middle[..., 2, :] - middle[..., 0, :])
    u = w / np.linalg.norm(w, axis=-1, keepdims=True)
    d = np.einsum("...i,...i->...", middle[..., 0, :], u)
    return u, w, d


def reflection_rotation(u: np.ndarray) -> np.ndarray:
    """``Q = (I - 2 u u^T) diag(-1, 1, 1)`` for unit vectors ``u`` (..., 3) -> (..., 3, 3)."""
    house = np.eye(3) - 2.0 * u[..., :, None] * u[..., None, :]
    return house @ MIRROR


def pose_from_angles(geom: ModuleGeometry, theta: ArrayLike) -> ModulePose:
    """Pose of the top for face angles ``theta`` (..., 3) in radians (residual 0).

    A degenerate middle plane (the three middle nodes on a line) gives a NaN frame.
    """
    theta = np.asarray(theta, dtype=np.float64)
    batch = theta.shape[:-1]
    flat = np.ascontiguousarray(theta).reshape(-1, 3)
    b = flat.shape[0]
    top, normal = np.empty((b, 3)), np.empty((b, 3))
    rot, middle = np.empty((b, 3, 3)), np.empty((b, 3, 3))
    kernels.kinematics.pose(geom.packed, flat, top, rot, middle, normal)
    return ModulePose(
        top.reshape(*batch, 3),
        rot.reshape(*batch, 3, 3),
        theta,
        middle.reshape(*batch, 3, 3),
        normal.reshape(*batch, 3),
        np.zeros(batch),
    )


def length_residual(geom: ModuleGeometry, theta: ArrayLike, lengths: ArrayLike) -> np.ndarray:
    """Largest relative actuator-length error of face angles ``theta`` (..., 3), shape (...)."""
    theta = np.asarray(theta, dtype=np.float64)
    batch = theta.shape[:-1]
    flat = np.ascontiguousarray(theta).reshape(-1, 3)
    lens = np.ascontiguousarray(np.broadcast_to(lengths, theta.shape), dtype=np.float64)
    out = np.empty(flat.shape[0])
    kernels.kinematics.length_residual(geom.packed, flat, lens.reshape(-1, 3), out)
    return out.reshape(batch)


def stroke_margin(geom: ModuleGeometry, lengths: ArrayLike) -> np.ndarray:
    """Distance of each actuator to the nearer end of its stroke, (..., 3); negative outside."""
    lengths = np.asarray(lengths, dtype=float)
    return np.minimum(lengths - geom.actuator_min, geom.actuator_max - lengths)


def stroke_violations(geom: ModuleGeometry, lengths: ArrayLike, tol: float = 0.0) -> np.ndarray:
    """Mask of actuators outside ``[actuator_min - tol, actuator_max + tol]``, shape (..., 3)."""
    lengths = np.asarray(lengths, dtype=float)
    return (lengths < geom.actuator_min - tol) | (lengths > geom.actuator_max + tol)
