"""Closed-form inverse kinematics of one module, and why a top centre is unreachable.

Given the top centre ``Ot`` (local frame), the middle-plane normal is
``U = Ot / |Ot|`` and its distance ``d = (|Ot| - s) / 2``; each face angle then
solves one equation ``A_i cos(theta_i) + B sin(theta_i) = C_i`` in closed form.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_array
from ..errors import UnreachableError
from ..geometry import ModuleGeometry
from .equations import lengths_from_cs
from .scalar import inverse_one, lengths_one

__all__ = ["inverse", "inverse_angles", "unreachable_reason"]


def _inverse_cs(geom: ModuleGeometry, top: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cosines and sines of the assembly-branch face angles, and a reachability code.

    With ``A_i = N U.e_i``, ``B = N U.n0``, ``C_i = d - U.M_i = d + (r/N) A_i``
    and ``R_i = sqrt(A_i^2 + B^2)``, the two roots of ``A cos + B sin = C`` are
    ``cos = (A C -/+ B w) / R^2``, ``sin = (B C +/- A w) / R^2`` with
    ``w = sqrt(R^2 - C^2)``. The assembly branch is the root with the larger
    angle in ``(0, pi)``: the smaller cosine among roots with ``sin > 0``.
    """
    rho = np.sqrt(np.einsum("...i,...i->...", top, top))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = top / rho[..., None]
        a = u @ (geom.N * geom.inward.T)  # (..., 3)
        b = geom.N * u[..., 0:1]
        c = (0.5 * (rho - geom.joint_offset))[..., None] + (geom.r / geom.N) * a
        r2 = a * a + b * b
        w = np.sqrt(r2 - c * c)
        ac, bc, bw, aw = a * c, b * c, b * w, a * w
        cos_p, sin_p = (ac - bw) / r2, (bc + aw) / r2
        cos_m, sin_m = (ac + bw) / r2, (bc - aw) / r2
    ok_p, ok_m = sin_p > 0, sin_m > 0
    take_p = ok_p & ~(ok_m & (cos_m < cos_p))
    cos = np.where(take_p, cos_p, cos_m)
    sin = np.where(take_p, sin_p, sin_m)
    bad_side = ~(ok_p | ok_m)  # true for NaN (no real root) too
    code = np.where(bad_side.any(axis=-1), 2 + np.argmax(bad_side, axis=-1), 0)
    code[~(u[..., 0] > 0)] = 1  # behind the base
    return cos, sin, code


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
    cos, sin, code = _inverse_cs(geom, np.asarray(top, dtype=float))
    theta = np.arctan2(sin, cos)
    return np.where((code == 0)[..., None], theta, np.nan), code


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
    if top.ndim == 1:
        cos1, sin1, code1 = inverse_one(geom, *top.tolist())
        if code1 or cos1 is None or sin1 is None:
            raise UnreachableError(module, top, unreachable_reason(code1))
        return np.array(lengths_one(geom, cos1, sin1))
    cos, sin, code = _inverse_cs(geom, top)
    if code.any():
        idx = np.unravel_index(int(np.argmax(code != 0)), code.shape)
        raise UnreachableError(module, top[idx], unreachable_reason(int(code[idx])))
    return lengths_from_cs(geom, cos, sin)
