"""Closed-form inverse kinematics of one module, and why a top centre is unreachable.

Given the top centre ``Ot`` (local frame), the middle-plane normal is
``U = Ot / |Ot|`` and its distance ``d = (|Ot| - s) / 2``; each face angle then
solves one equation ``A_i cos(theta_i) + B sin(theta_i) = C_i`` in closed form
(the compiled kernel ``vgt.kernels.kinematics.inverse``, over the batch).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels
from .._checks import check_array
from ..errors import UnreachableError
from ..geometry import ModuleGeometry

__all__ = ["inverse", "inverse_angles", "unreachable_reason"]


def _solve(geom: ModuleGeometry, top: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel on ``top`` (..., 3): ``(first unreachable row, lengths, theta, code)``."""
    batch = top.shape[:-1]
    flat = np.ascontiguousarray(top).reshape(-1, 3)
    b = flat.shape[0]
    lengths, theta = np.empty((b, 3)), np.empty((b, 3))
    code = np.empty(b, dtype=np.int64)
    first = kernels.kinematics.inverse(geom.packed, flat, lengths, theta, code)
    return first, lengths.reshape(*batch, 3), theta.reshape(*batch, 3), code.reshape(batch)


def inverse_angles(geom: ModuleGeometry, top: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Face angles of the assembly branch for top centres, without raising.

    Parameters
    ----------
    geom : ModuleGeometry
    top : array, shape (..., 3)
        Top centre ``Ot`` in the module's local frame.

    Returns
    -------
    theta : array, shape (..., 3)
        Face angles in radians, NaN where unreachable.
    code : array of int, shape (...)
        0 reachable; 1 behind the base (``U . n0 <= 0``); ``2 + i`` side ``i``
        (0-based) has no real root in ``(0, pi)``.
    """
    _, _, theta, code = _solve(geom, np.asarray(top, dtype=np.float64))
    return theta, code


def unreachable_reason(code: int) -> str:
    """Sentence for a code of :func:`inverse_angles`."""
    if code == 1:
        return "it is behind the base plane (U . n0 <= 0)"
    side = code - 1
    return f"side {side} has no real root (middle node G{side} cannot reach the middle plane)"


def inverse(geom: ModuleGeometry, top: ArrayLike, *, module: int = 0) -> np.ndarray:
    """Actuator lengths that put the top centre at ``top``, closed form.

    Parameters
    ----------
    geom : ModuleGeometry
    top : array, shape (..., 3)
        Top centre ``Ot`` in the module's local frame.
    module : int
        Index reported in the error message.

    Returns
    -------
    lengths : array, shape (..., 3)
        ``(l1, l2, l3) = (|G2-G1|, |G3-G2|, |G1-G3|)`` on the assembly branch.

    Raises
    ------
    UnreachableError
        For the first point of the batch that no module reaches, saying why.
    """
    top = check_array(top, "top", (3,))
    first, lengths, _, code = _solve(geom, top)
    if first >= 0:
        idx = np.unravel_index(first, code.shape)
        raise UnreachableError(module, top[idx], unreachable_reason(int(code[idx])))
    return lengths
