"""Forward kinematics of one module on the assembly branch.

Newton on the closure equations (cyclic bidiagonal step, backtracking), from
the symmetric module or a given start; where that fails, continuation along
the straight line in actuator space from the straight module.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_array
from ..errors import AssemblyError
from ..geometry import ModuleGeometry
from .equations import (
    REL_TOL,
    check_assemblable,
    closure_cs,
    closure_partials,
    cyclic_solve,
    symmetric_angle,
)
from .pose import ModulePose, length_residual, pose_from_angles
from .scalar import forward_one, lengths_one

__all__ = ["forward", "forward_angles", "newton"]


def newton(
    geom: ModuleGeometry, theta: np.ndarray, lengths: np.ndarray, iters: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """Newton on the closure equations, vectorised, with backtracking where a step fails.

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
    theta = np.array(theta, dtype=float)
    scale = 4.0 * lengths * lengths
    c, s = np.cos(theta), np.sin(theta)
    res = closure_cs(geom, c, s, lengths)
    norm = np.max(np.abs(res) / scale, axis=-1)
    for _ in range(iters):
        todo = ~(norm <= 0.25 * REL_TOL)  # NaN stays to do
        if not todo.any():
            break
        idx = None if todo.all() else np.flatnonzero(todo)
        th, cc, ss, rs, nm, ln, sc = (
            (theta, c, s, res, norm, lengths, scale)
            if idx is None
            else (theta[idx], c[idx], s[idx], res[idx], norm[idx], lengths[idx], scale[idx])
        )
        with np.errstate(all="ignore"):
            step = cyclic_solve(*closure_partials(geom, cc, ss), -rs)
        alpha = np.ones(th.shape[0])
        for _ in range(12):
            trial = th + alpha[:, None] * step
            ct, st = np.cos(trial), np.sin(trial)
            rt = closure_cs(geom, ct, st, ln)
            nt = np.max(np.abs(rt) / sc, axis=-1)
            worse = ~(nt < nm) & (nm > 1e-14)
            if not worse.any():
                break
            alpha = np.where(worse, 0.5 * alpha, alpha)
        if idx is None:
            theta, c, s, res, norm = trial, ct, st, rt, nt
        else:
            theta[idx], c[idx], s[idx], res[idx], norm[idx] = trial, ct, st, rt, nt
    ok = np.isfinite(norm) & (norm <= 4 * REL_TOL)
    return theta, ok


def _on_branch(theta: np.ndarray, lo: float = 0.5 * np.pi) -> np.ndarray:
    return np.all((theta > lo) & (theta < np.pi), axis=-1)


def forward_angles(
    geom: ModuleGeometry, lengths: ArrayLike, initial: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Face angles of the assembly branch for actuator lengths, without raising.

    Newton from ``initial`` (or from the symmetric module with the mean
    length); where that fails, continuation along the straight line in
    actuator space from equal lengths.

    Returns
    -------
    theta : array, shape (..., 3)
        Face angles (rad); NaN where no assembly-branch solution was found.
    ok : array of bool, shape (...)
    """
    lengths = np.asarray(lengths, dtype=float)
    batch = lengths.shape[:-1]
    flat = lengths.reshape(-1, 3)
    if initial is None:
        start = np.repeat(symmetric_angle(geom, flat.mean(axis=-1))[:, None], 3, axis=1)
    else:
        start = np.broadcast_to(np.asarray(initial, dtype=float), lengths.shape).reshape(-1, 3)
    start = np.where(np.isfinite(start), start, np.arccos(-1.0 / 3.0))
    theta, ok = newton(geom, start, flat)
    # Within the stroke every face angle exceeds 90 deg; far outside it the
    # branch may cross 90 deg, so an answer off that range is re-derived by
    # continuation, which follows the branch itself.
    ok &= _on_branch(theta)
    if not np.all(ok):
        bad = np.flatnonzero(~ok)
        theta[bad], ok[bad] = _continuation(geom, flat[bad])
    theta[~ok] = np.nan
    return theta.reshape(*batch, 3), ok.reshape(batch)


def _continuation(
    geom: ModuleGeometry, lengths: np.ndarray, steps: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """Follow the assembly branch from the straight module (all actuators ``l0``)."""
    base = np.full_like(lengths, geom.batten)
    theta = np.repeat(symmetric_angle(geom, base[:, 0])[:, None], 3, axis=1)
    ok = np.ones(lengths.shape[0], dtype=bool)
    for t in np.linspace(0.0, 1.0, steps + 1)[1:]:
        theta, ok_t = newton(geom, theta, base + t * (lengths - base), iters=30)
        ok &= ok_t & _on_branch(theta, 0.0)
    return theta, ok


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
        For the first lengths of the batch that cannot be assembled.
    """
    lengths = check_array(lengths, "lengths", (3,))
    if lengths.ndim == 1:  # one module: scalar fast path, same equations
        one = lengths.tolist()
        if min(one) > 0 and 2 * max(one) < sum(one):
            theta = forward_one(geom, one, initial)
            if theta is not None:
                pose = pose_from_angles(geom, theta)
                got = lengths_one(geom, np.cos(theta).tolist(), np.sin(theta).tolist())
                res = max(abs(g - lk) / lk for g, lk in zip(got, one, strict=True))
                return ModulePose(
                    pose.top, pose.rotation, theta, pose.middle, pose.normal, np.float64(res)
                )
    check_assemblable(lengths, module)
    theta, ok = forward_angles(geom, lengths, initial)
    if not np.all(ok):
        idx = np.unravel_index(int(np.argmax(~ok)), ok.shape)
        raise AssemblyError(
            module,
            lengths[idx],
            "the closure equations have no solution on the assembly branch",
        )
    pose = pose_from_angles(geom, theta)
    res = length_residual(geom, theta, lengths)
    return ModulePose(pose.top, pose.rotation, theta, pose.middle, pose.normal, res)
