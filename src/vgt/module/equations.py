r"""The closure equations of one module and their derivatives.

Actuator ``k`` joins ``G_i`` and ``G_j`` for ``(i, j, k) = (1,2,1), (2,3,2), (3,1,3)``,
which gives, with ``c = cos(theta)``, ``s = sin(theta)``,

.. math::
    F_k = 4N^2 c_i c_j - 8N^2 s_i s_j - 12 N r (c_i + c_j) + (8l^2 - l_0^2 - 4 l_k^2) = 0.

Each ``F_k`` depends on two angles only, so ``dF/dtheta`` is cyclic bidiagonal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import AssemblyError
from ..geometry import ModuleGeometry
from .pose import NEXT

__all__ = [
    "REL_TOL",
    "check_assemblable",
    "closure",
    "closure_cs",
    "closure_jacobian",
    "closure_partials",
    "cyclic_solve",
    "lengths_from_cs",
    "symmetric_angle",
]

REL_TOL = 1e-12
"""Relative actuator-length residual the forward solvers reach."""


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


def cyclic_solve(a: np.ndarray, b: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``a_k x_k + b_k x_{k+1} = rhs_k`` (k mod 3), each array (..., 3).

    The closure Jacobian couples each angle only to the next one, so the
    system is cyclic bidiagonal with determinant ``a0 a1 a2 + b0 b1 b2``;
    its solution is written out (Cramer's rule on that sparsity).
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    r0, r1, r2 = rhs[..., 0], rhs[..., 1], rhs[..., 2]
    det = a0 * a1 * a2 + b0 * b1 * b2
    x0 = r0 * a1 * a2 - b0 * r1 * a2 + b0 * b1 * r2
    x1 = r1 * a2 * a0 - b1 * r2 * a0 + b1 * b2 * r0
    x2 = r2 * a0 * a1 - b2 * r0 * a1 + b2 * b0 * r1
    return np.stack([x0, x1, x2], axis=-1) / det[..., None]


def lengths_from_cs(geom: ModuleGeometry, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Actuator lengths (..., 3) from face-angle cosines and sines, each (..., 3).

    ``l_k^2 = l0^2/4 + 2N^2 + N^2 c_i c_j - 2 N^2 s_i s_j - 3 N r (c_i + c_j)``.
    """
    ci, cj = cos, cos[..., NEXT]
    si, sj = sin, sin[..., NEXT]
    n2 = geom.N * geom.N
    sq = (
        geom.batten**2 / 4 + 2 * n2 + n2 * (ci * cj - 2 * si * sj) - 3 * geom.N * geom.r * (ci + cj)
    )
    return np.sqrt(sq)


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
