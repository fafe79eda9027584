r"""One double-octahedral module: inverse, forward (all assembly modes), Jacobian.

All functions take a :class:`~vgt.geometry.ModuleGeometry` and arrays with a
leading batch axis ``...``; nothing loops in Python over the batch.

Maths (MODEL.md section 1). Middle node ``G_i`` turns about side ``i`` on a
circle of radius ``N = sqrt(l^2 - l0^2/4)``:
``G_i(theta_i) = M_i + N (cos(theta_i) e_i + sin(theta_i) n0)``. Actuator ``k``
joins ``G_i`` and ``G_j`` for ``(i, j, k) = (1,2,1), (2,3,2), (3,1,3)``, which
gives the closure equations

.. math::
    F_k = 4N^2 c_i c_j - 8N^2 s_i s_j - 12 N r (c_i + c_j) + (8l^2 - l_0^2 - 4 l_k^2) = 0.

The middle-plane normal ``U`` and distance ``d = G_1 . U`` give the top centre
``Ot = (2d + s) U`` and the top-frame rotation ``Q = (I - 2 U U^T) diag(-1, 1, 1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import check_array
from .errors import AssemblyError, UnreachableError
from .geometry import N0, ModuleGeometry

__all__ = [
    "ModulePose",
    "forward",
    "forward_all",
    "inverse",
    "inverse_angles",
    "jacobian",
    "pose_from_angles",
    "stroke_margin",
    "stroke_violations",
]

# actuator k joins middle nodes PAIRS[k] (0-based: l1 = |G2 - G1|, ...)
PAIRS = np.array([[0, 1], [1, 2], [2, 0]])
_NEXT = PAIRS[:, 1]
_MIRROR = np.diag([-1.0, 1.0, 1.0])
_REL_TOL = 1e-12  # forward: relative actuator-length residual required


@dataclass(frozen=True)
class ModulePose:
    """Pose of the top of a module in its local (bottom) frame.

    Attributes
    ----------
    top : array, shape (..., 3)
        Top centre ``Ot``.
    rotation : array, shape (..., 3, 3)
        ``Q``, top frame to bottom frame.
    angles : array, shape (..., 3)
        Face angles ``theta_i`` in radians.
    middle : array, shape (..., 3, 3)
        Middle nodes ``G_i`` (row ``i``), bottom-half joints.
    normal : array, shape (..., 3)
        Middle-plane unit normal ``U``.
    residual : array, shape (...)
        Largest relative actuator-length error ``| |G_i - G_j| - l_k | / l_k``.
    """

    top: np.ndarray
    rotation: np.ndarray
    angles: np.ndarray
    middle: np.ndarray
    normal: np.ndarray
    residual: np.ndarray


# ----------------------------------------------------------------------------- geometry


def middle_nodes(geom: ModuleGeometry, theta: np.ndarray) -> np.ndarray:
    """Middle nodes ``G_i`` for face angles ``theta`` (..., 3) -> (..., 3, 3)."""
    c = np.cos(theta)[..., None]
    s = np.sin(theta)[..., None]
    return geom.midpoints + geom.N * (c * geom.inward + s * N0)


def actuator_lengths(middle: np.ndarray) -> np.ndarray:
    """Actuator lengths ``(l1, l2, l3)`` (..., 3) from middle nodes (..., 3, 3)."""
    diff = middle[..., PAIRS[:, 1], :] - middle[..., PAIRS[:, 0], :]
    return np.sqrt(np.einsum("...ij,...ij->...i", diff, diff))


def _plane(middle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normal ``U``, unnormalised normal ``w`` and distance ``d`` of the middle plane."""
    w = cross3(middle[..., 1, :] - middle[..., 0, :], middle[..., 2, :] - middle[..., 0, :])
    u = w / np.linalg.norm(w, axis=-1, keepdims=True)
    d = np.einsum("...i,...i->...", middle[..., 0, :], u)
    return u, w, d


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (``np.cross`` costs ~30 us per call on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def reflection_rotation(u: np.ndarray) -> np.ndarray:
    """``Q = (I - 2 u u^T) diag(-1, 1, 1)`` for unit vectors ``u`` (..., 3) -> (..., 3, 3)."""
    house = np.eye(3) - 2.0 * u[..., :, None] * u[..., None, :]
    return house @ _MIRROR


def pose_from_angles(geom: ModuleGeometry, theta) -> ModulePose:
    """Pose of the top for face angles ``theta`` (..., 3) in radians."""
    theta = np.asarray(theta, dtype=float)
    g = middle_nodes(geom, theta)
    u, _, d = _plane(g)
    top = (2.0 * d + geom.joint_offset)[..., None] * u
    zero = np.zeros(theta.shape[:-1])
    return ModulePose(top, reflection_rotation(u), theta, g, u, zero)


# ----------------------------------------------------------------------------- inverse


def _inverse_cs(geom: ModuleGeometry, top: np.ndarray):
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


def _lengths_from_cs(geom: ModuleGeometry, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Actuator lengths from face-angle cosines and sines, (..., 3).

    ``l_k^2 = l0^2/4 + 2N^2 + N^2 c_i c_j - 2 N^2 s_i s_j - 3 N r (c_i + c_j)``.
    """
    ci, cj = cos, cos[..., _NEXT]
    si, sj = sin, sin[..., _NEXT]
    n2 = geom.N * geom.N
    sq = (
        geom.batten**2 / 4 + 2 * n2 + n2 * (ci * cj - 2 * si * sj) - 3 * geom.N * geom.r * (ci + cj)
    )
    return np.sqrt(sq)


def inverse_angles(geom: ModuleGeometry, top) -> tuple[np.ndarray, np.ndarray]:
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


def inverse(geom: ModuleGeometry, top, *, module: int = 0) -> np.ndarray:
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
        cos1, sin1, code1 = _inverse_one(geom, *top.tolist())
        if code1:
            raise UnreachableError(module, top, unreachable_reason(code1))
        return np.array(_lengths_one(geom, cos1, sin1))
    cos, sin, code = _inverse_cs(geom, top)
    if code.any():
        idx = np.unravel_index(int(np.argmax(code != 0)), code.shape)
        raise UnreachableError(module, top[idx], unreachable_reason(int(code[idx])))
    return _lengths_from_cs(geom, cos, sin)


# ----------------------------------------------------------------------------- forward


def closure(geom: ModuleGeometry, theta: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Closure residuals ``F_k`` (..., 3) of MODEL.md eq. (1)."""
    return _closure_cs(geom, np.cos(theta), np.sin(theta), lengths)


def _closure_cs(geom, c, s, lengths):
    n, r, l0, l = geom.N, geom.r, geom.batten, geom.longeron
    cj, sj = c[..., _NEXT], s[..., _NEXT]
    return (
        4 * n * n * (c * cj - 2 * s * sj)
        - 12 * n * r * (c + cj)
        + (8 * l * l - l0 * l0 - 4 * lengths * lengths)
    )


def closure_jacobian(geom: ModuleGeometry, theta: np.ndarray) -> np.ndarray:
    """``dF_k / dtheta_m`` (..., 3, 3)."""
    return _closure_jacobian_cs(geom, np.cos(theta), np.sin(theta))


def _closure_partials(geom, c, s):
    """``dF_k/dtheta_k`` and ``dF_k/dtheta_{k+1}``, each (..., 3): the only non-zeros."""
    n, r = geom.N, geom.r
    cj, sj = c[..., _NEXT], s[..., _NEXT]
    d_i = -4 * n * n * s * cj - 8 * n * n * c * sj + 12 * n * r * s
    d_j = -4 * n * n * c * sj - 8 * n * n * s * cj + 12 * n * r * sj
    return d_i, d_j


def _cyclic_solve(a: np.ndarray, b: np.ndarray, rhs: np.ndarray) -> np.ndarray:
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


def _closure_jacobian_cs(geom, c, s):
    d_i, d_j = _closure_partials(geom, c, s)
    jac = np.zeros((*c.shape[:-1], 3, 3))
    k = np.arange(3)
    jac[..., k, k] = d_i
    jac[..., k, _NEXT] = d_j
    return jac


def symmetric_angle(geom: ModuleGeometry, length) -> np.ndarray:
    """Face angle (rad) of the symmetric module whose three actuators equal ``length``.

    Solves ``12 N^2 c^2 - 24 N r c + (K - 8 N^2) = 0`` with
    ``K = 8 l^2 - l0^2 - 4 length^2`` on the branch ``theta > 90 deg``; NaN
    where there is none.
    """
    n, r = geom.N, geom.r
    k = 8 * geom.longeron**2 - geom.batten**2 - 4 * np.asarray(length, dtype=float) ** 2
    with np.errstate(invalid="ignore"):
        c = (r - np.sqrt(r * r - (k - 8 * n * n) / 12.0)) / n
        return np.arccos(c)


def _newton(geom, theta, lengths, iters=40):
    """Newton on the closure equations, vectorised, with backtracking where a step fails.

    Returns the angles and a mask of entries whose relative residual
    ``|F_k| / (4 l_k^2)`` reached the tolerance.
    """
    theta = np.array(theta, dtype=float)
    scale = 4.0 * lengths * lengths
    c, s = np.cos(theta), np.sin(theta)
    res = _closure_cs(geom, c, s, lengths)
    norm = np.max(np.abs(res) / scale, axis=-1)
    for _ in range(iters):
        todo = ~(norm <= 0.25 * _REL_TOL)  # NaN stays to do
        if not todo.any():
            break
        idx = None if todo.all() else np.flatnonzero(todo)
        th, cc, ss, rs, nm, ln, sc = (
            (theta, c, s, res, norm, lengths, scale)
            if idx is None
            else (theta[idx], c[idx], s[idx], res[idx], norm[idx], lengths[idx], scale[idx])
        )
        with np.errstate(all="ignore"):
            step = _cyclic_solve(*_closure_partials(geom, cc, ss), -rs)
        alpha = np.ones(th.shape[0])
        for _ in range(12):
            trial = th + alpha[:, None] * step
            ct, st = np.cos(trial), np.sin(trial)
            rt = _closure_cs(geom, ct, st, ln)
            nt = np.max(np.abs(rt) / sc, axis=-1)
            worse = ~(nt < nm) & (nm > 1e-14)
            if not worse.any():
                break
            alpha = np.where(worse, 0.5 * alpha, alpha)
        if idx is None:
            theta, c, s, res, norm = trial, ct, st, rt, nt
        else:
            theta[idx], c[idx], s[idx], res[idx], norm[idx] = trial, ct, st, rt, nt
    ok = np.isfinite(norm) & (norm <= 4 * _REL_TOL)
    return theta, ok


def _length_residual(geom, theta, lengths):
    got = actuator_lengths(middle_nodes(geom, theta))
    return np.max(np.abs(got - lengths) / lengths, axis=-1)


def _on_branch(theta: np.ndarray, lo: float = 0.5 * np.pi) -> np.ndarray:
    return np.all((theta > lo) & (theta < np.pi), axis=-1)


def forward_angles(geom: ModuleGeometry, lengths, initial=None) -> tuple[np.ndarray, np.ndarray]:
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
    theta, ok = _newton(geom, start, flat)
    # Within the stroke every face angle exceeds 90 deg; far outside it the
    # branch may cross 90 deg, so an answer off that range is re-derived by
    # continuation, which follows the branch itself.
    ok &= _on_branch(theta)
    if not np.all(ok):
        bad = np.flatnonzero(~ok)
        theta[bad], ok[bad] = _continuation(geom, flat[bad])
    theta[~ok] = np.nan
    return theta.reshape(*batch, 3), ok.reshape(batch)


def _continuation(geom, lengths, steps=16):
    """Follow the assembly branch from the straight module (all actuators ``l0``)."""
    base = np.full_like(lengths, geom.batten)
    theta = np.repeat(symmetric_angle(geom, base[:, 0])[:, None], 3, axis=1)
    ok = np.ones(lengths.shape[0], dtype=bool)
    for t in np.linspace(0.0, 1.0, steps + 1)[1:]:
        theta, ok_t = _newton(geom, theta, base + t * (lengths - base), iters=30)
        ok &= ok_t & _on_branch(theta, 0.0)
    return theta, ok


def forward(geom: ModuleGeometry, lengths, initial=None, *, module: int = 0) -> ModulePose:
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
            theta = _forward_one(geom, one, initial)
            if theta is not None:
                pose = pose_from_angles(geom, theta)
                got = _lengths_one(geom, np.cos(theta).tolist(), np.sin(theta).tolist())
                res = max(abs(g - lk) / lk for g, lk in zip(got, one, strict=True))
                return ModulePose(
                    pose.top, pose.rotation, theta, pose.middle, pose.normal, np.float64(res)
                )
    _check_assemblable(lengths, module)
    theta, ok = forward_angles(geom, lengths, initial)
    if not np.all(ok):
        idx = np.unravel_index(int(np.argmax(~ok)), ok.shape)
        raise AssemblyError(
            module,
            lengths[idx],
            "the closure equations have no solution on the assembly branch",
        )
    pose = pose_from_angles(geom, theta)
    res = _length_residual(geom, theta, lengths)
    return ModulePose(pose.top, pose.rotation, theta, pose.middle, pose.normal, res)


def _check_assemblable(lengths: np.ndarray, module: int) -> None:
    if np.any(lengths <= 0):
        idx = np.unravel_index(int(np.argmax(np.any(lengths <= 0, axis=-1))), lengths.shape[:-1])
        raise AssemblyError(module, lengths[idx], "every actuator length must be > 0")
    s = lengths.sum(axis=-1, keepdims=True)
    tri = np.any(2 * lengths >= s, axis=-1)
    if np.any(tri):
        idx = np.unravel_index(int(np.argmax(tri)), tri.shape)
        raise AssemblyError(module, lengths[idx], "they violate the triangle inequality")


# ----------------------------------------------------------------------------- all modes


@dataclass(frozen=True)
class AssemblyModes:
    """Every real solution of the closure equations with all ``G_i`` above the base.

    Attributes
    ----------
    angles : array, shape (m, 3)
        Face angles (rad) in ``(0, pi)``, one row per assembly mode.
    poses : ModulePose
        Their poses (batch axis of length m).
    assembly : int
        Row of the assembly branch (the mode :func:`forward` returns), or -1.
    residual : array, shape (m,)
        Relative actuator-length residuals.
    """

    angles: np.ndarray
    poses: ModulePose
    assembly: int
    residual: np.ndarray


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


def forward_all(geom: ModuleGeometry, lengths, *, module: int = 0) -> AssemblyModes:
    """Every assembly mode of one module for actuator lengths ``(l1, l2, l3)``.

    The closure equations in half-angle tangents ``t_i = tan(theta_i / 2)`` are
    biquadratic. ``t1`` is eliminated between equations 1 and 3 (resultant of
    two quadratics), then ``t3`` between that quartic and equation 2 with a
    Sylvester matrix whose entries are polynomials in ``t2``; its determinant
    vanishes at the eigenvalues of a companion linearisation, solved with
    LAPACK (``scipy.linalg.eig``). Each real root with ``t2 > 0`` is completed
    by back substitution and polished by Newton on the original equations.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (3,)

    Returns
    -------
    AssemblyModes
        The solutions with every ``theta_i`` in ``(0, pi)`` (their mirror
        images below the base plane are omitted), sorted by ``theta``.
    """
    lengths = check_array(lengths, "lengths", (3,))
    if lengths.shape != (3,):
        raise ValueError("forward_all takes one module's lengths, shape (3,)")
    _check_assemblable(lengths, module)
    c0, c1, c2 = (_biquadratic(geom, lk) for lk in lengths)
    # equation k couples angles PAIRS[k]: c0 (t1, t2), c1 (t2, t3), c2 (t3, t1).
    # In t1: eq0 = alpha0(t2) t1^2 + ..., eq2 = alpha2(t3) t1^2 + ... (symmetric forms).
    # resultant in t1 of eq0 (coefficients in t2) and eq2 (in t3): R[p, q] t2^p t3^q
    res = _resultant_t1(*_in_first(c0), *_in_first(c2))
    # equation 1 in t3 with coefficients in t2: gamma1(t2) + beta1(t2) t3 + alpha1(t2) t3^2
    alpha1, beta1, gamma1 = _in_first(c1)
    mats = _sylvester_pencil(res, [gamma1, beta1, alpha1])
    theta_fwd, ok = forward_angles(geom, lengths)
    candidates = [theta_fwd[None]] if ok else []
    if _pencil_is_singular(mats):
        # a positive-dimensional solution set (e.g. an actuator equal to the batten
        # lets a middle node fold into the base plane): the resultant vanishes
        # identically, so fall back to a dense multi-start Newton search.
        grid = np.linspace(0.05, np.pi - 0.05, 12)
        candidates.append(np.stack(np.meshgrid(grid, grid, grid), -1).reshape(-1, 3))
    else:
        for t2 in _pencil_roots(mats):
            for t1 in _quad_roots(c0, t2):
                for t3 in _quad_roots(c1, t2):
                    candidates.append(2 * np.arctan([[t1, t2, t3]]))
    cand = np.concatenate(candidates) if candidates else np.zeros((0, 3))
    sols = _polish_and_dedupe(geom, cand, lengths)
    pose = pose_from_angles(geom, sols)
    resid = _length_residual(geom, sols, lengths) if len(sols) else np.zeros(0)
    pose = ModulePose(pose.top, pose.rotation, sols, pose.middle, pose.normal, resid)
    assembly = -1
    if ok and len(sols):
        dist = np.max(np.abs(sols - theta_fwd), axis=-1)
        if dist.min() < 1e-7:
            assembly = int(np.argmin(dist))
    return AssemblyModes(sols, pose, assembly, resid)


def _resultant_t1(a0, b0, g0, a2, b2, g2) -> np.ndarray:
    """Resultant of ``a0 x^2 + b0 x + g0`` (polys in t2) and ``a2 x^2 + b2 x + g2`` (in t3)."""

    def outer(p, q):  # p(t2) * q(t3) as a 2-D coefficient array
        return np.outer(p, q)

    def pad(m):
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


def _pencil_roots(mats: np.ndarray) -> np.ndarray:
    """Real positive ``t2`` where ``S(t2)`` is singular: eigenvalues of a companion pencil."""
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
    return np.unique(real[real > 0])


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


def _polish_and_dedupe(geom, candidates, lengths):
    if candidates.size == 0:
        return np.zeros((0, 3))
    lens = np.broadcast_to(lengths, candidates.shape)
    theta, ok = _newton(geom, candidates, lens.copy(), iters=30)
    theta = theta[ok]
    # strictly above the base plane: a node folded into it (sin(theta) = 0) is not a mode
    theta = theta[np.all((theta > 1e-6) & (theta < np.pi - 1e-6), axis=-1)]
    kept: list[np.ndarray] = []
    for t in theta[np.lexsort(theta.T[::-1])]:
        if not any(np.max(np.abs(t - k)) < 1e-8 for k in kept):
            kept.append(t)
    return np.array(kept).reshape(-1, 3)


# ----------------------------------------------------------------------------- Jacobian


def _pose_derivatives(geom: ModuleGeometry, theta: np.ndarray):
    """``dOt/dtheta`` and angular velocity per unit ``dtheta``, each (..., 3, 3) (column m)."""
    g = middle_nodes(geom, theta)
    u, w, d = _plane(g)
    c, s = np.cos(theta), np.sin(theta)
    # dG_m/dtheta_m = N (-s e_m + c n0); other nodes do not move
    dg = geom.N * (-s[..., None] * geom.inward + c[..., None] * N0)  # (..., 3 nodes, 3)
    e21 = g[..., 1, :] - g[..., 0, :]
    e31 = g[..., 2, :] - g[..., 0, :]
    wn = np.linalg.norm(w, axis=-1)[..., None]
    dpos, domega = [], []
    for m in range(3):
        dgm = [np.zeros_like(dg[..., 0, :]) for _ in range(3)]
        dgm[m] = dg[..., m, :]
        dw = np.cross(dgm[1] - dgm[0], e31) + np.cross(e21, dgm[2] - dgm[0])
        du = (dw - u * np.einsum("...i,...i->...", u, dw)[..., None]) / wn
        dd = np.einsum("...i,...i->...", dgm[0], u) + np.einsum("...i,...i->...", g[..., 0, :], du)
        dpos.append(2.0 * dd[..., None] * u + (2.0 * d + geom.joint_offset)[..., None] * du)
        domega.append(2.0 * np.cross(u, du))
    return np.stack(dpos, axis=-1), np.stack(domega, axis=-1)


def jacobian(geom: ModuleGeometry, lengths, theta=None) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobian of the top pose w.r.t. the three actuator lengths.

    ``dtheta/dl = -(dF/dtheta)^{-1} dF/dl`` with ``dF_k/dl_k = -8 l_k``, then the
    chain rule through ``G``, ``U``, ``d``.

    Parameters
    ----------
    geom : ModuleGeometry
    lengths : array, shape (..., 3)
    theta : array, shape (..., 3), optional
        The assembly-branch face angles, if known (saves a forward solve).

    Returns
    -------
    j_pos : array, shape (..., 3, 3)
        ``dOt / dl`` (column k: actuator k), in the module's local frame.
    j_rot : array, shape (..., 3, 3)
        Angular velocity of the top frame per unit actuator rate, local frame.
    """
    lengths = check_array(lengths, "lengths", (3,))
    if theta is None:
        theta = forward(geom, lengths).angles
    fth = closure_jacobian(geom, theta)
    fl = -8.0 * lengths[..., None, :] * np.eye(3)
    dtheta = -np.linalg.solve(fth, fl)
    dpos, domega = _pose_derivatives(geom, theta)
    return dpos @ dtheta, domega @ dtheta


def stroke_margin(geom: ModuleGeometry, lengths) -> np.ndarray:
    """Distance of each actuator to the nearer end of its stroke, (..., 3); negative outside."""
    lengths = np.asarray(lengths, dtype=float)
    return np.minimum(lengths - geom.actuator_min, geom.actuator_max - lengths)


def stroke_violations(geom: ModuleGeometry, lengths, tol: float = 0.0) -> np.ndarray:
    """Mask of actuators outside ``[actuator_min - tol, actuator_max + tol]``, shape (..., 3)."""
    lengths = np.asarray(lengths, dtype=float)
    return (lengths < geom.actuator_min - tol) | (lengths > geom.actuator_max + tol)


# ----------------------------------------------------------------------------- one module, scalar
# The batch functions above pay numpy's per-call overhead (about 1 us per array
# operation), which dominates for a single module. These scalar versions of the
# same formulas serve the unbatched calls; tests check they agree with the batch path.


def _inverse_one(geom: ModuleGeometry, x: float, y: float, z: float):
    """Scalar :func:`_inverse_cs` for one top centre: ``(cos, sin, code)`` as lists."""
    rho = math.sqrt(x * x + y * y + z * z)
    if not rho > 0 or not x > 0:
        return None, None, 1
    ux, uy, uz = x / rho, y / rho, z / rho
    n, r = geom.N, geom.r
    half_d = 0.5 * (rho - geom.joint_offset)
    b = n * ux
    cos, sin = [0.0] * 3, [0.0] * 3
    for i, (ey, ez) in enumerate(_INWARD_YZ):
        a = n * (uy * ey + uz * ez)
        c = half_d + (r / n) * a
        r2 = a * a + b * b
        disc = r2 - c * c
        if disc < 0:
            return None, None, 2 + i
        w = math.sqrt(disc)
        cp, sp = (a * c - b * w) / r2, (b * c + a * w) / r2
        cm, sm = (a * c + b * w) / r2, (b * c - a * w) / r2
        if sp > 0 and not (sm > 0 and cm < cp):
            cos[i], sin[i] = cp, sp
        elif sm > 0:
            cos[i], sin[i] = cm, sm
        else:
            return None, None, 2 + i
    return cos, sin, 0


def _lengths_one(geom: ModuleGeometry, cos, sin) -> list[float]:
    n, r = geom.N, geom.r
    n2 = n * n
    base = geom.batten**2 / 4 + 2 * n2
    out = []
    for i in range(3):
        j = (i + 1) % 3
        sq = base + n2 * (cos[i] * cos[j] - 2 * sin[i] * sin[j]) - 3 * n * r * (cos[i] + cos[j])
        out.append(math.sqrt(sq))
    return out


_INWARD_YZ = ((1.0, 0.0), (-0.5, math.sqrt(3.0) / 2), (-0.5, -math.sqrt(3.0) / 2))


def _forward_one(geom: ModuleGeometry, lengths: list[float], initial=None):
    """Scalar Newton for one module's assembly-branch angles, or None to use the batch path.

    Same equations and cyclic step as :func:`_newton`; returns None where it
    does not converge on the branch (``theta > 90 deg``), so the batch path
    with its backtracking and continuation decides those cases.
    """
    n, r, l0, l = geom.N, geom.r, geom.batten, geom.longeron
    a, b, e = 4 * n * n, -8 * n * n, -12 * n * r
    consts = [8 * l * l - l0 * l0 - 4 * lk * lk for lk in lengths]
    scale = [4 * lk * lk for lk in lengths]
    if initial is None:
        mean = sum(lengths) / 3.0
        disc = r * r - (8 * l * l - l0 * l0 - 4 * mean * mean - 8 * n * n) / 12.0
        cos0 = (r - math.sqrt(disc)) / n if disc >= 0 else 2.0
        if not -1.0 <= cos0 <= 1.0:
            return None
        theta = [math.acos(cos0)] * 3  # symmetric_angle, scalar
    else:
        theta = [float(v) for v in np.asarray(initial, dtype=float).reshape(3)]
    for _ in range(30):
        c = [math.cos(t) for t in theta]
        s = [math.sin(t) for t in theta]
        res, da, db = [], [], []
        for k in range(3):
            j = (k + 1) % 3
            res.append(a * c[k] * c[j] + b * s[k] * s[j] + e * (c[k] + c[j]) + consts[k])
            da.append(-a * s[k] * c[j] + b * c[k] * s[j] - e * s[k])
            db.append(-a * c[k] * s[j] + b * s[k] * c[j] - e * s[j])
        if max(abs(res[k]) / scale[k] for k in range(3)) <= 0.25 * _REL_TOL:
            break
        det = da[0] * da[1] * da[2] + db[0] * db[1] * db[2]
        if det == 0:
            return None
        r0, r1, r2 = -res[0], -res[1], -res[2]
        x0 = (r0 * da[1] * da[2] - db[0] * r1 * da[2] + db[0] * db[1] * r2) / det
        x1 = (r1 * da[2] * da[0] - db[1] * r2 * da[0] + db[1] * db[2] * r0) / det
        x2 = (r2 * da[0] * da[1] - db[2] * r0 * da[1] + db[2] * db[0] * r1) / det
        theta = [theta[0] + x0, theta[1] + x1, theta[2] + x2]
    else:
        return None
    if not all(0.5 * math.pi < t < math.pi for t in theta):
        return None
    return np.array(theta)
