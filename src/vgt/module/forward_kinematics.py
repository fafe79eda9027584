"""Forward kinematics of one module on the assembly branch.

The compiled kernel ``vgt.kernels.kinematics.forward`` solves each module
of the batch: Newton on the closure equations (cyclic bidiagonal step,
backtracking) from the symmetric module or a given start; where that does not
end on the branch, continuation along the straight line in actuator space from
the straight module. This module validates the input, calls it and raises.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels
from .._checks import check_array
from ..errors import AssemblyError, InputError
from ..geometry import ModuleGeometry
from .pose import ModulePose

__all__ = ["assembly_error", "forward", "forward_angles", "newton"]


def _reasons() -> dict[int, str]:
    """The kernel's ``FORWARD_*`` failure codes and what they mean."""
    _k = kernels.kinematics

    return {
        _k.FORWARD_NOT_POSITIVE: "every actuator length must be > 0",
        _k.FORWARD_TRIANGLE: "they violate the triangle inequality",
        _k.FORWARD_NO_BRANCH: "the closure equations have no solution on the assembly branch",
    }


def assembly_error(status: np.ndarray, lengths: np.ndarray, module: int) -> AssemblyError:
    """The error for a batch with a bad row, as :func:`forward` raises it.

    Parameters
    ----------
    status : array of uint8, shape (...)
        The kernel's ``FORWARD_*`` status of each row, at least one not 0.
    lengths : array, shape (..., 3)
        The actuator lengths of those rows.
    module : int
        Index the error names.

    Returns
    -------
    AssemblyError
        For the first row with a non-positive length, else the first that
        breaks the triangle inequality, else the first with no solution.
    """
    flat = status.reshape(-1)
    reasons = _reasons()
    worst = next(code for code in sorted(reasons) if np.any(flat == code))
    row = int(np.argmax(flat == worst))
    return AssemblyError(module, lengths.reshape(-1, 3)[row], reasons[worst])


def newton(
    geom: ModuleGeometry, theta: np.ndarray, lengths: np.ndarray, iters: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """Newton on the closure equations from any start (any assembly mode), with backtracking.

    Parameters
    ----------
    geom : ModuleGeometry
    theta : array, shape (b, 3)
        Starting face angles (rad), one row per problem.
    lengths : array, shape (b, 3)
        Actuator lengths of each problem.
    iters : int
        Most Newton steps.

    Returns
    -------
    theta : array, shape (b, 3)
        The last iterate (rad).
    ok : array of bool, shape (b,)
        Entries whose relative residual ``|F_k| / (4 l_k^2)`` reached the tolerance.
    """
    lengths = np.ascontiguousarray(lengths, dtype=np.float64).reshape(-1, 3)
    out = np.array(theta, dtype=np.float64, order="C").reshape(-1, 3)
    if out.shape != lengths.shape:
        raise InputError("theta", f"array of shape {out.shape}", f"expected {lengths.shape}")
    ok = np.empty(out.shape[0], dtype=np.uint8)
    kernels.kinematics.newton(geom.packed, lengths, out, int(iters), ok)
    return out, ok.view(bool)


def _solve(
    geom: ModuleGeometry, lengths: np.ndarray, initial: ArrayLike | None
) -> tuple[int, np.ndarray, tuple[np.ndarray, ...]]:
    """Run the kernel on ``lengths`` (..., 3): ``(first bad row, status, outputs)``.

    The outputs ``theta, top, rotation, middle, normal, residual`` have the
    batch shape of ``lengths``.
    """
    batch = lengths.shape[:-1]
    flat = np.ascontiguousarray(lengths).reshape(-1, 3)
    b = flat.shape[0]
    if initial is None:
        start = flat
    else:
        try:
            start = np.broadcast_to(np.asarray(initial, dtype=np.float64), lengths.shape)
        except ValueError as err:
            raise InputError(
                "initial", f"array of shape {np.shape(initial)}", f"expected {lengths.shape}"
            ) from err
        start = np.ascontiguousarray(start).reshape(-1, 3)
    theta, top, normal = np.empty((b, 3)), np.empty((b, 3)), np.empty((b, 3))
    rot, middle = np.empty((b, 3, 3)), np.empty((b, 3, 3))
    residual = np.empty(b)
    status = np.empty(b, dtype=np.uint8)
    first = kernels.kinematics.forward(
        geom.packed, flat, start, initial is None, theta, top, rot, middle, normal, residual, status
    )
    outs = (
        theta.reshape(*batch, 3),
        top.reshape(*batch, 3),
        rot.reshape(*batch, 3, 3),
        middle.reshape(*batch, 3, 3),
        normal.reshape(*batch, 3),
        residual.reshape(batch),
    )
    return first, status.reshape(batch), outs


def forward_angles(
    geom: ModuleGeometry, lengths: ArrayLike, initial: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Face angles of the assembly branch for actuator lengths, without raising.

    Newton from ``initial`` (or from the symmetric module with the mean
    length); where that fails, continuation along the straight line in
    actuator space from equal lengths.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (..., 3)
        Actuator lengths ``(l1, l2, l3)``.
    initial : array, shape (..., 3), optional
        Face angles (rad) to start Newton from.

    Returns
    -------
    theta : array, shape (..., 3)
        Face angles (rad); NaN where no assembly-branch solution was found
        (also for non-positive lengths and lengths that break the triangle
        inequality).
    ok : array of bool, shape (...)
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    _, status, outs = _solve(geom, lengths, initial)
    return outs[0], status == kernels.kinematics.FORWARD_OK


def forward(
    geom: ModuleGeometry, lengths: ArrayLike, initial: ArrayLike | None = None, *, module: int = 0
) -> ModulePose:
    """Top pose for actuator lengths, on the assembly branch, to full double precision.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (..., 3)
        Actuator lengths ``(l1, l2, l3)``.
    initial : array, shape (..., 3), optional
        Face angles (rad) to start Newton from (e.g. a previous solution).
    module : int
        Index reported in the error message.

    Returns
    -------
    ModulePose
        With ``residual <= 1e-12`` (relative actuator-length error).

    Raises
    ------
    AssemblyError
        For the first lengths of the batch that cannot be assembled: first a
        non-positive length, else the triangle inequality, else no solution.
    """
    lengths = check_array(lengths, "lengths", (3,))
    first, status, (theta, top, rot, middle, normal, residual) = _solve(geom, lengths, initial)
    if first >= 0:
        raise assembly_error(status, lengths, module)
    res = residual if residual.ndim else np.float64(residual)
    return ModulePose(top, rot, theta, middle, normal, res)
