"""An independent numpy model of one module: the oracle of the compiled kernels.

These are the library's former numpy implementations (batched over a leading
axis ``...``), kept here, outside the package, only to test
:mod:`vgt.kernels` against: forward kinematics (Newton with the cyclic
bidiagonal step and backtracking, continuation from the straight module),
the closed-form inverse, the pose from face angles and the pose derivatives
(the closure Jacobian solved by LAPACK). They read the geometry's own arrays
(``midpoints``, ``inward``, ``vertices``), not the packed vector. Compare
with tolerances: the arithmetic differs (numpy's vectorised order, LAPACK).
"""

from __future__ import annotations

import numpy as np

from vgt.geometry import N0, ModuleGeometry

REL_TOL = 1e-12
PAIRS = np.array([[0, 1], [1, 2], [2, 0]])
NEXT = PAIRS[:, 1]
MIRROR = np.diag([-1.0, 1.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.cross(a, b, axis=axis)


# ----------------------------------------------------------------------------- closure equations


def closure_cs(geom: ModuleGeometry, c, s, lengths):
    n, r, l0, l = geom.N, geom.r, geom.batten, geom.longeron
    cj, sj = c[..., NEXT], s[..., NEXT]
    return (
        4 * n * n * (c * cj - 2 * s * sj)
        - 12 * n * r * (c + cj)
        + (8 * l * l - l0 * l0 - 4 * lengths * lengths)
    )


def closure_partials(geom: ModuleGeometry, c, s):
    n, r = geom.N, geom.r
    cj, sj = c[..., NEXT], s[..., NEXT]
    d_i = -4 * n * n * s * cj - 8 * n * n * c * sj + 12 * n * r * s
    d_j = -4 * n * n * c * sj - 8 * n * n * s * cj + 12 * n * r * sj
    return d_i, d_j


def closure_jacobian(geom: ModuleGeometry, theta):
    d_i, d_j = closure_partials(geom, np.cos(theta), np.sin(theta))
    jac = np.zeros((*theta.shape[:-1], 3, 3))
    k = np.arange(3)
    jac[..., k, k] = d_i
    jac[..., k, NEXT] = d_j
    return jac


def cyclic_solve(a, b, rhs):
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    r0, r1, r2 = rhs[..., 0], rhs[..., 1], rhs[..., 2]
    det = a0 * a1 * a2 + b0 * b1 * b2
    x0 = r0 * a1 * a2 - b0 * r1 * a2 + b0 * b1 * r2
    x1 = r1 * a2 * a0 - b1 * r2 * a0 + b1 * b2 * r0
    x2 = r2 * a0 * a1 - b2 * r0 * a1 + b2 * b0 * r1
    return np.stack([x0, x1, x2], axis=-1) / det[..., None]


def symmetric_angle(geom: ModuleGeometry, length):
    n, r = geom.N, geom.r
    k = 8 * geom.longeron**2 - geom.batten**2 - 4 * np.asarray(length, dtype=float) ** 2
    with np.errstate(invalid="ignore"):
        c = (r - np.sqrt(r * r - (k - 8 * n * n) / 12.0)) / n
        return np.arccos(c)


# ----------------------------------------------------------------------------- pose


def middle_nodes(geom: ModuleGeometry, theta):
    c = np.cos(theta)[..., None]
    s = np.sin(theta)[..., None]
    return geom.midpoints + geom.N * (c * geom.inward + s * N0)


def actuator_lengths(middle):
    diff = middle[..., PAIRS[:, 1], :] - middle[..., PAIRS[:, 0], :]
    return np.sqrt(np.einsum("...ij,...ij->...i", diff, diff))


def middle_plane(middle):
    w = _cross(middle[..., 1, :] - middle[..., 0, :], middle[..., 2, :] - middle[..., 0, :])
    u = w / np.linalg.norm(w, axis=-1, keepdims=True)
    d = np.einsum("...i,...i->...", middle[..., 0, :], u)
    return u, w, d


def pose_from_angles(geom: ModuleGeometry, theta):
    """``(top, rotation, middle, normal)`` for face angles ``theta`` (..., 3)."""
    theta = np.asarray(theta, dtype=float)
    g = middle_nodes(geom, theta)
    u, _, d = middle_plane(g)
    top = (2.0 * d + geom.joint_offset)[..., None] * u
    house = np.eye(3) - 2.0 * u[..., :, None] * u[..., None, :]
    return top, house @ MIRROR, g, u


def length_residual(geom: ModuleGeometry, theta, lengths):
    got = actuator_lengths(middle_nodes(geom, theta))
    return np.max(np.abs(got - lengths) / lengths, axis=-1)


# ----------------------------------------------------------------------------- forward


def newton(geom: ModuleGeometry, theta, lengths, iters: int = 40):
    """Vectorised Newton with backtracking: ``(theta, ok)``."""
    theta = np.array(theta, dtype=float)
    scale = 4.0 * lengths * lengths
    c, s = np.cos(theta), np.sin(theta)
    res = closure_cs(geom, c, s, lengths)
    norm = np.max(np.abs(res) / scale, axis=-1)
    for _ in range(iters):
        todo = ~(norm <= 0.25 * REL_TOL)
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


def _on_branch(theta, lo: float = 0.5 * np.pi):
    return np.all((theta > lo) & (theta < np.pi), axis=-1)


def _continuation(geom: ModuleGeometry, lengths, steps: int = 16):
    base = np.full_like(lengths, geom.batten)
    theta = np.repeat(symmetric_angle(geom, base[:, 0])[:, None], 3, axis=1)
    ok = np.ones(lengths.shape[0], dtype=bool)
    for t in np.linspace(0.0, 1.0, steps + 1)[1:]:
        theta, ok_t = newton(geom, theta, base + t * (lengths - base), iters=30)
        ok &= ok_t & _on_branch(theta, 0.0)
    return theta, ok


def forward_angles(geom: ModuleGeometry, lengths, initial=None):
    """Assembly-branch face angles ``(theta, ok)``; NaN where not found."""
    lengths = np.asarray(lengths, dtype=float)
    batch = lengths.shape[:-1]
    flat = lengths.reshape(-1, 3)
    if initial is None:
        start = np.repeat(symmetric_angle(geom, flat.mean(axis=-1))[:, None], 3, axis=1)
    else:
        start = np.broadcast_to(np.asarray(initial, dtype=float), lengths.shape).reshape(-1, 3)
    start = np.where(np.isfinite(start), start, np.arccos(-1.0 / 3.0))
    theta, ok = newton(geom, start, flat)
    ok &= _on_branch(theta)
    if not np.all(ok):
        bad = np.flatnonzero(~ok)
        theta[bad], ok[bad] = _continuation(geom, flat[bad])
    theta[~ok] = np.nan
    return theta.reshape(*batch, 3), ok.reshape(batch)


# ----------------------------------------------------------------------------- inverse


def inverse_cs(geom: ModuleGeometry, top):
    """Cosines, sines of the assembly-branch face angles and the reachability code."""
    top = np.asarray(top, dtype=float)
    rho = np.sqrt(np.einsum("...i,...i->...", top, top))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = top / rho[..., None]
        a = u @ (geom.N * geom.inward.T)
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
    bad_side = ~(ok_p | ok_m)
    code = np.where(bad_side.any(axis=-1), 2 + np.argmax(bad_side, axis=-1), 0)
    code = np.asarray(code)
    code[~(u[..., 0] > 0)] = 1
    return cos, sin, code


def lengths_from_cs(geom: ModuleGeometry, cos, sin):
    ci, cj = cos, cos[..., NEXT]
    si, sj = sin, sin[..., NEXT]
    n2 = geom.N * geom.N
    sq = (
        geom.batten**2 / 4 + 2 * n2 + n2 * (ci * cj - 2 * si * sj) - 3 * geom.N * geom.r * (ci + cj)
    )
    return np.sqrt(sq)


def inverse(geom: ModuleGeometry, top):
    """``(lengths, theta, code)``: NaN lengths and angles where the code is not 0."""
    cos, sin, code = inverse_cs(geom, top)
    bad = (code != 0)[..., None]
    return (
        np.where(bad, np.nan, lengths_from_cs(geom, cos, sin)),
        np.where(bad, np.nan, np.arctan2(sin, cos)),
        code,
    )


# ----------------------------------------------------------------------------- derivatives


def pose_derivatives(geom: ModuleGeometry, lengths, theta):
    """``(angles, middle, offset, normal, top, omega)`` as ``vgt.module.PoseDerivatives``."""
    lengths = np.asarray(lengths, dtype=float)
    theta = np.asarray(theta, dtype=float)
    g = middle_nodes(geom, theta)
    u, w, d = middle_plane(g)
    fl = -8.0 * lengths[..., None, :] * np.eye(3)
    dth = -np.linalg.solve(closure_jacobian(geom, theta), fl)
    c, s = np.cos(theta), np.sin(theta)
    dg_dth = geom.N * (-s[..., None] * geom.inward + c[..., None] * N0)
    dg = dg_dth[..., :, :, None] * dth[..., :, None, :]
    e21 = (g[..., 1, :] - g[..., 0, :])[..., None]
    e31 = (g[..., 2, :] - g[..., 0, :])[..., None]
    dg0 = dg[..., 0, :, :]
    dw = _cross(dg[..., 1, :, :] - dg0, e31, axis=-2) + _cross(e21, dg[..., 2, :, :] - dg0, axis=-2)
    wn = np.linalg.norm(w, axis=-1)[..., None, None]
    uc = u[..., :, None]
    du = (dw - uc * np.einsum("...i,...ik->...k", u, dw)[..., None, :]) / wn
    dh = dg + geom.joint_offset * du[..., None, :, :]
    dd = np.einsum("...ik,...i->...k", dg0, u) + np.einsum("...i,...ik->...k", g[..., 0, :], du)
    dtop = 2.0 * uc * dd[..., None, :] + (2.0 * d + geom.joint_offset)[..., None, None] * du
    omega = 2.0 * _cross(uc, du, axis=-2)
    return dth, dg, dh, du, dtop, omega
