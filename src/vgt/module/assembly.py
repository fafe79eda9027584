"""Every assembly mode of one module: the real solutions of the closure equations.

The closure equations in half-angle tangents ``t_i = tan(theta_i / 2)`` are
biquadratic. ``t1`` is eliminated between equations 1 and 3 (resultant of
two quadratics), then ``t3`` between that quartic and equation 2 with a
Sylvester matrix whose entries are polynomials in ``t2``; its determinant
vanishes at the eigenvalues of a companion linearisation, solved with LAPACK
(``scipy.linalg.eigvals``). Each real root is completed by back substitution
and polished by Newton on the original equations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_array
from ..geometry import ModuleGeometry
from .equations import check_assemblable
from .forward_kinematics import forward_angles, newton
from .pose import ModulePose, length_residual, pose_from_angles

__all__ = ["AssemblyModes", "forward_all"]


@dataclass(frozen=True)
class AssemblyModes:
    """Real solutions of the closure equations of one module.

    Attributes
    ----------
    angles : array, shape (m, 3)
        Face angles (rad), one row per assembly mode: in ``(0, pi)`` for the
        physical modes, in ``(-pi, pi]`` otherwise.
    poses : ModulePose
        Their poses (batch axis of length m).
    assembly : int
        Row of the assembly branch (the mode :func:`forward` returns), or -1.
    residual : array, shape (m,)
        Relative actuator-length residuals.
    physical : array of bool, shape (m,)
        Whether every middle node of the mode lies strictly above the base
        plane (every ``theta_i`` in ``(0, pi)``).
    """

    angles: np.ndarray
    poses: ModulePose
    assembly: int
    residual: np.ndarray
    physical: np.ndarray


def forward_all(
    geom: ModuleGeometry, lengths: ArrayLike, *, module: int = 0, physical_only: bool = True
) -> AssemblyModes:
    """Every assembly mode of one module for actuator lengths ``(l1, l2, l3)``.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (3,)
        Actuator lengths (length units of the geometry).
    module : int
        Index reported in error messages.
    physical_only : bool
        True (default): only the modes with every middle node above the base
        plane. False: every real solution, including mirror images below the
        base and modes with nodes on both sides, each marked in
        :attr:`AssemblyModes.physical`.

    Returns
    -------
    AssemblyModes
        Sorted by ``theta``. Generic lengths have finitely many modes (e.g.
        8 at (560, 600, 620) and 4 at (650, 520, 600) for the
        paper's module). Where the solution set is a curve (an actuator equal
        to the batten lets a node fold into the base plane) the eliminant
        vanishes and a sample of it, found by multi-start Newton, is returned.
        A node exactly at ``theta = pi`` (``t = inf``) is not parametrised.

    Raises
    ------
    AssemblyError
        For non-positive lengths or lengths that break the triangle inequality.
    """
    lengths = check_array(lengths, "lengths", (3,))
    if lengths.shape != (3,):
        raise ValueError("forward_all takes one module's lengths, shape (3,)")
    check_assemblable(lengths, module)
    theta_fwd, ok = forward_angles(geom, lengths)
    candidates = [theta_fwd[None]] if ok else []
    candidates.extend(_candidates(geom, lengths, physical_only))
    cand = np.concatenate(candidates) if candidates else np.zeros((0, 3))
    sols = _polish_and_dedupe(geom, cand, lengths, physical_only)
    pose = pose_from_angles(geom, sols)
    resid = length_residual(geom, sols, lengths) if len(sols) else np.zeros(0)
    pose = ModulePose(pose.top, pose.rotation, sols, pose.middle, pose.normal, resid)
    assembly = -1
    if ok and len(sols):
        dist = np.max(np.abs(sols - theta_fwd), axis=-1)
        if dist.min() < 1e-7:
            assembly = int(np.argmin(dist))
    return AssemblyModes(sols, pose, assembly, resid, _above_base(sols))


def _candidates(geom: ModuleGeometry, lengths: np.ndarray, physical_only: bool) -> list[np.ndarray]:
    """Candidate angles, arrays (c, 3) in rad, from the eliminant (or a grid where it vanishes)."""
    c0, c1, c2 = (_biquadratic(geom, lk) for lk in lengths)
    # equation k couples angles PAIRS[k]: c0 (t1, t2), c1 (t2, t3), c2 (t3, t1).
    # In t1: eq0 = alpha0(t2) t1^2 + ..., eq2 = alpha2(t3) t1^2 + ... (symmetric forms).
    # resultant in t1 of eq0 (coefficients in t2) and eq2 (in t3): R[p, q] t2^p t3^q
    res = _resultant_t1(*_in_first(c0), *_in_first(c2))
    # equation 1 in t3 with coefficients in t2: gamma1(t2) + beta1(t2) t3 + alpha1(t2) t3^2
    alpha1, beta1, gamma1 = _in_first(c1)
    mats = _sylvester_pencil(res, [gamma1, beta1, alpha1])
    if _pencil_is_singular(mats):
        # a positive-dimensional solution set (e.g. an actuator equal to the batten
        # lets a middle node fold into the base plane): the resultant vanishes
        # identically, so fall back to a dense multi-start Newton search.
        lo = 0.05 if physical_only else 0.05 - np.pi
        grid = np.linspace(lo, np.pi - 0.05, 12 if physical_only else 24)
        return [np.stack(np.meshgrid(grid, grid, grid), -1).reshape(-1, 3)]
    out = []
    for t2 in _pencil_roots(mats, positive_only=physical_only):
        for t1 in _quad_roots(c0, t2):
            for t3 in _quad_roots(c1, t2):
                out.append(2 * np.arctan([[t1, t2, t3]]))
    return out


def _biquadratic(geom: ModuleGeometry, length: float) -> np.ndarray:
    """Coefficients of closure equation k in half-angle tangents, scaled by ``1/(4 N^2)``.

    Returns ``(P, Q, R, S)`` of ``P ti^2 tj^2 + Q (ti^2 + tj^2) + R ti tj + S = 0``.
    """
    a = 4 * geom.N**2
    b = -8 * geom.N**2
    e = -12 * geom.N * geom.r
    k = 8 * geom.longeron**2 - geom.batten**2 - 4 * length * length
    return np.array([a - 2 * e + k, k - a, 4 * b, a + 2 * e + k]) / a


def _in_first(coef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closure equation as ``alpha(tj) ti^2 + beta(tj) ti + gamma(tj)``.

    Each coefficient is a polynomial in ``tj``, lowest power first; the
    biquadratic is symmetric, so the same holds with the roles swapped.
    """
    p, q, r, s = coef
    return np.array([q, 0.0, p]), np.array([0.0, r]), np.array([s, 0.0, q])


def _resultant_t1(
    a0: np.ndarray, b0: np.ndarray, g0: np.ndarray, a2: np.ndarray, b2: np.ndarray, g2: np.ndarray
) -> np.ndarray:
    """Resultant of ``a0 x^2 + b0 x + g0`` (polys in t2) and ``a2 x^2 + b2 x + g2`` (in t3)."""

    def outer(p: np.ndarray, q: np.ndarray) -> np.ndarray:  # p(t2) * q(t3) as 2-D coefficients
        return np.outer(p, q)

    def pad(m: np.ndarray) -> np.ndarray:
        out = np.zeros((5, 5))
        out[: m.shape[0], : m.shape[1]] = m
        return out

    ag = pad(outer(a0, g2)) - pad(outer(g0, a2))  # a0 g2 - a2 g0
    ab = pad(outer(a0, b2)) - pad(outer(b0, a2))  # a0 b2 - a2 b0
    bg = pad(outer(b0, g2)) - pad(outer(g0, b2))  # b0 g2 - b2 g0
    return _mul2(ag, ag) - _mul2(ab, bg)


def _mul2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.zeros((x.shape[0] + y.shape[0] - 1, x.shape[1] + y.shape[1] - 1))
    for p in range(x.shape[0]):
        for q in range(x.shape[1]):
            if x[p, q] != 0.0:
                out[p : p + y.shape[0], q : q + y.shape[1]] += x[p, q] * y
    return out[:5, :5]


def _sylvester_pencil(res: np.ndarray, e1: list[np.ndarray]) -> np.ndarray:
    """Sylvester matrix in ``t3`` of ``res`` and ``e1`` as ``S(t2) = sum_p mats[p] t2^p``."""
    deg = 4
    # f(t3) = sum_q res[:, q](t2) t3^q (degree 4), g(t3) = sum_q e1[q](t2) t3^q (degree 2)
    mats = np.zeros((deg + 1, 6, 6))  # S(t2) = sum_p mats[p] t2^p
    for row in range(2):  # f shifted
        for q in range(5):
            col = row + (4 - q)
            mats[:, row, col] += res[:, q]
    for row in range(4):  # g shifted
        for q in range(3):
            col = row + (2 - q)
            coeff = np.zeros(deg + 1)
            coeff[: len(e1[q])] = e1[q]
            mats[:, 2 + row, col] += coeff
    return mats


def _pencil_is_singular(mats: np.ndarray) -> bool:
    """Whether ``det S(t2)`` vanishes identically (checked at three fixed points)."""
    for y in (0.37, 1.3, 2.9):
        sv = np.linalg.svd(np.polynomial.polynomial.polyval(y, mats), compute_uv=False)
        if sv[-1] > 1e-11 * sv[0]:
            return False
    return True


def _pencil_roots(mats: np.ndarray, positive_only: bool) -> np.ndarray:
    """Real ``t2`` (positive only, if asked) where ``S(t2)`` is singular.

    They are the real eigenvalues of a companion linearisation of the pencil.
    """
    deg = mats.shape[0] - 1
    size = 6 * deg
    big_a = np.zeros((size, size))
    big_b = np.eye(size)
    big_a[: size - 6, 6:] = np.eye(size - 6)
    for p in range(deg):
        big_a[size - 6 :, 6 * p : 6 * (p + 1)] = -mats[p]
    big_b[size - 6 :, size - 6 :] = mats[deg]
    import scipy.linalg  # only forward_all needs it; keeps `import vgt` light

    vals = scipy.linalg.eigvals(big_a, big_b)
    finite = np.isfinite(vals)
    vals = vals[finite]
    scale = np.maximum(1.0, np.abs(vals))
    real = vals[np.abs(vals.imag) <= 1e-6 * scale].real
    return np.unique(real[real > 0] if positive_only else real)


def _quad_roots(coef: np.ndarray, t_other: float) -> list[float]:
    """Real roots ``t`` of a biquadratic closure equation with the other tangent fixed."""
    p, q, r, s = coef
    poly = [p * t_other**2 + q, r * t_other, q * t_other**2 + s]  # highest first
    roots = np.roots(poly) if abs(poly[0]) > 0 else np.roots(poly[1:])
    out = []
    for z in np.atleast_1d(roots):
        if abs(z.imag) <= 1e-6 * max(1.0, abs(z)):
            out.append(float(z.real))
    return out


def _polish_and_dedupe(
    geom: ModuleGeometry, candidates: np.ndarray, lengths: np.ndarray, physical_only: bool
) -> np.ndarray:
    """Newton-polished, distinct solutions (m, 3) from candidate angles (c, 3), sorted.

    Angles are wrapped into ``(-pi, pi]``; with ``physical_only`` only those
    with every node strictly above the base plane are kept.
    """
    if candidates.size == 0:
        return np.zeros((0, 3))
    lens = np.broadcast_to(lengths, candidates.shape)
    theta, ok = newton(geom, candidates, lens.copy(), iters=30)
    theta = theta[ok]
    if physical_only:
        theta = theta[_above_base(theta)]
    else:
        theta = np.pi - np.mod(np.pi - theta, 2 * np.pi)
    kept: list[np.ndarray] = []
    for t in theta[np.lexsort(theta.T[::-1])]:
        if not any(np.max(np.abs(t - k)) < 1e-8 for k in kept):
            kept.append(t)
    return np.array(kept).reshape(-1, 3)


def _above_base(theta: np.ndarray) -> np.ndarray:
    """Strictly above the base plane: a node folded into it (sin(theta) = 0) is not physical."""
    return np.all((theta > 1e-6) & (theta < np.pi - 1e-6), axis=-1)
