r"""The closure equations of one module and their derivatives.

Actuator ``k`` joins ``G_i`` and ``G_j`` for ``(i, j, k) = (1,2,1), (2,3,2), (3,1,3)``,
which gives, with ``c = cos(theta)``, ``s = sin(theta)``,

.. math::
    F_k = 4N^2 c_i c_j - 8N^2 s_i s_j - 12 N r (c_i + c_j) + (8l^2 - l_0^2 - 4 l_k^2) = 0.

Each ``F_k`` depends on two angles only, so ``dF/dtheta`` is cyclic bidiagonal.
:func:`closure`, :func:`closure_jacobian` and :func:`symmetric_angle` are
wrappers of the compiled kernels of :mod:`vgt.kernels` (``closure``,
``closure_jacobian``, ``symmetric_angle`` of ``vgt.kernels.kinematics``), which
also solve them (forward, inverse, derivatives).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels
from ..errors import AssemblyError
from ..geometry import ModuleGeometry

if TYPE_CHECKING:
    from ..kernels.kinematics import REL_TOL

__all__ = [
    "REL_TOL",
    "check_assemblable",
    "closure",
    "closure_jacobian",
    "symmetric_angle",
]


def __getattr__(name: str) -> float:
    """``REL_TOL``, the kernel's relative tolerance of Newton, read when asked for (PEP 562)."""
    if name == "REL_TOL":
        return kernels.kinematics.REL_TOL
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _rows(arr: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """``arr`` broadcast to ``shape`` (..., 3), as a C-contiguous float64 (b, 3)."""
    out = np.broadcast_to(np.asarray(arr, dtype=np.float64), shape)
    return np.ascontiguousarray(out).reshape(-1, 3)


def closure(geom: ModuleGeometry, theta: ArrayLike, lengths: ArrayLike) -> np.ndarray:
    """Closure residuals ``F_k`` (..., 3), length units squared, for angles (..., 3) in rad.

    ``theta`` and ``lengths`` broadcast against each other.
    """
    shape = np.broadcast_shapes(np.shape(theta), np.shape(lengths))
    th, lens = _rows(theta, shape), _rows(lengths, shape)
    out = np.empty(th.shape)
    kernels.kinematics.closure(geom.packed, th, lens, out)
    return out.reshape(shape)


def closure_jacobian(geom: ModuleGeometry, theta: ArrayLike) -> np.ndarray:
    """``dF_k / dtheta_m`` (..., 3, 3) for angles (..., 3) in rad (cyclic bidiagonal)."""
    shape = np.shape(theta)
    th = _rows(theta, shape)
    out = np.empty((th.shape[0], 3, 3))
    kernels.kinematics.closure_jacobian(geom.packed, th, out)
    return out.reshape(*shape, 3)


def symmetric_angle(geom: ModuleGeometry, length: ArrayLike) -> np.ndarray:
    """Face angle (rad) of the symmetric module whose three actuators equal ``length``.

    Solves ``12 N^2 c^2 - 24 N r c + (K - 8 N^2) = 0`` with
    ``K = 8 l^2 - l0^2 - 4 length^2`` on the branch ``theta > 90 deg``; NaN
    where there is none. ``length`` has any shape; the result has the same.
    """
    arr = np.asarray(length, dtype=np.float64)
    out = np.empty(arr.size)
    kernels.kinematics.symmetric_angle(geom.packed, np.ascontiguousarray(arr).reshape(-1), out)
    return out.reshape(arr.shape)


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
