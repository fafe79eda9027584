r"""The closure equations of one module and their derivatives.

Actuator ``k`` joins ``G_i`` and ``G_j`` for ``(i, j, k) = (1,2,1), (2,3,2), (3,1,3)``,
which gives, with ``c = cos(theta)``, ``s = sin(theta)``,

.. math::
    F_k = 4N^2 c_i c_j - 8N^2 s_i s_j - 12 N r (c_i + c_j) + (8l^2 - l_0^2 - 4 l_k^2) = 0.

Each ``F_k`` depends on two angles only, so ``dF/dtheta`` is cyclic bidiagonal.
These numpy forms serve the public :func:`closure`, :func:`closure_jacobian` and
:func:`symmetric_angle` and the elimination of :mod:`vgt.module.assembly`; the
solvers (forward, inverse, derivatives) are the compiled kernels of ``vgt.kernels``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import AssemblyError
from ..geometry import ModuleGeometry
from ..kernels.kinematics import REL_TOL
from .pose import NEXT

__all__ = [
    "REL_TOL",
    "check_assemblable",
    "closure",
    "closure_cs",
    "closure_jacobian",
    "closure_partials",
    "symmetric_angle",
]


def closure(geom: ModuleGeometry, theta: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Closure residuals ``F_k`` (..., 3), length units squared, for angles (..., 3) in rad."""
    return closure_cs(geom, np.cos(theta), np.sin(theta), lengths)


def closure_cs(
    geom: ModuleGeometry, c: np.ndarray, s: np.ndarray, lengths: np.ndarray
) -> np.ndarray:
    """:func:`closure` from the cosines ``c`` and sines ``s`` of the angles, each (..., 3)."""
    n, r, l0, l = geom.N, geom.r, geom.batten, geom.longeron
    cj, sj = c[..., NEXT], s[..., NEXT]
    return (
        4 * n * n * (c * cj - 2 * s * sj)
        - 12 * n * r * (c + cj)
        + (8 * l * l - l0 * l0 - 4 * lengths * lengths)
    )


def closure_partials(
    geom: ModuleGeometry, c: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``dF_k/dtheta_k`` and ``dF_k/dtheta_{k+1}``, each (..., 3): the only non-zeros."""
    n, r = geom.N, geom.r
    cj, sj = c[..., NEXT], s[..., NEXT]
    d_i = -4 * n * n * s * cj - 8 * n * n * c * sj + 12 * n * r * s
    d_j = -4 * n * n * c * sj - 8 * n * n * s * cj + 12 * n * r * sj
    return d_i, d_j


def closure_jacobian(geom: ModuleGeometry, theta: np.ndarray) -> np.ndarray:
    """``dF_k / dtheta_m`` (..., 3, 3) for angles (..., 3) in rad."""
    d_i, d_j = closure_partials(geom, np.cos(theta), np.sin(theta))
    jac = np.zeros((*theta.shape[:-1], 3, 3))
    k = np.arange(3)
    jac[..., k, k] = d_i
    jac[..., k, NEXT] = d_j
    return jac


def symmetric_angle(geom: ModuleGeometry, length: ArrayLike) -> np.ndarray:
    """Face angle (rad) of the symmetric module whose three actuators equal ``length``.

    Solves ``12 N^2 c^2 - 24 N r c + (K - 8 N^2) = 0`` with
    ``K = 8 l^2 - l0^2 - 4 length^2`` on the branch ``theta > 90 deg``; NaN
    where there is none. ``length`` has any shape; the result has the same.
    """
    n, r = geom.N, geom.r
    k = 8 * geom.longeron**2 - geom.batten**2 - 4 * np.asarray(length, dtype=float) ** 2
    with np.errstate(invalid="ignore"):
        c = (r - np.sqrt(r * r - (k - 8 * n * n) / 12.0)) / n
        return np.arccos(c)


def check_assemblable(lengths: np.ndarray, module: int) -> None:
    """Refuse non-positive lengths and lengths (..., 3) that break the triangle inequality.

    Raises
    ------
    AssemblyError
        Naming ``module`` and the first offending lengths of the batch.
    """
    if np.any(lengths <= 0):
        idx = np.unravel_index(int(np.argmax(np.any(lengths <= 0, axis=-1))), lengths.shape[:-1])
        raise AssemblyError(module, lengths[idx], "every actuator length must be > 0")
    s = lengths.sum(axis=-1, keepdims=True)
    tri = np.any(2 * lengths >= s, axis=-1)
    if np.any(tri):
        idx = np.unravel_index(int(np.argmax(tri)), tri.shape)
        raise AssemblyError(module, lengths[idx], "they violate the triangle inequality")
