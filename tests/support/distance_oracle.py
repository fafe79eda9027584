"""The former numpy signed distances (points, segments to sphere, capsule, box): an oracle.

The library's numpy implementation before the compiled kernels
(:mod:`vgt.kernels.distance`) replaced it, kept here, outside the package, only
to test those kernels against: vectorised over the batch (structure of arrays,
points as (3, m)), written independently of the kernels' per-pair C loops.
The definitions and the choices at non-smooth points follow
:mod:`vgt.distance`'s module docstring. Shapes are chosen by ``obstacle.kind``
(not by the class's kernels), so the oracle never calls the code under test.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vgt._checks import check_array
from vgt.errors import InputError

_EX = np.array([[1.0], [0.0], [0.0]])
_BIG = 1e300


# --------------------------------------------------------------------------- public API


def point_distance(obstacle, points) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance from points to an obstacle's surface, and its gradient.

    Parameters
    ----------
    obstacle : Sphere, Capsule or Box
        The shape (see :mod:`vgt.obstacles`).
    points : array_like, shape (..., 3)
        Query points, world frame.

    Returns
    -------
    dist : ndarray, shape (...)
        Signed distance, negative inside (length unit of the obstacle data).
    grad : ndarray, shape (..., 3)
        Gradient of ``dist`` with respect to the point (a unit vector).

    Raises
    ------
    InputError
        If ``points`` is not a finite array of shape (..., 3), or ``obstacle``
        is not a known shape.
    """
    p = check_array(points, "points", (3,))
    shape = p.shape[:-1]
    impl = _kernel(obstacle, "point_kernel")
    dist, grad = impl(obstacle, np.ascontiguousarray(p.reshape(-1, 3).T))
    return dist.reshape(shape), grad.T.reshape(*shape, 3)


def segment_distance(obstacle, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance from segments to an obstacle, and its gradient w.r.t. the end points.

    The distance of the segment is ``min over t in [0, 1]`` of the point signed
    distance at ``a + t (b - a)``: positive if the segment misses the shape,
    negative (minus the largest depth reached) if it enters it.

    Parameters
    ----------
    obstacle : Sphere, Capsule or Box
        The shape (see :mod:`vgt.obstacles`).
    a, b : array_like, shape (..., 3)
        End points of the segments, world frame; broadcast against each other.

    Returns
    -------
    dist : ndarray, shape (...)
        Signed distance of each segment (length unit of the obstacle data).
    grad_a, grad_b : ndarray, shape (..., 3)
        Gradients of ``dist`` with respect to ``a`` and to ``b``:
        ``(1 - t*) g`` and ``t* g``, with ``g`` the point-distance gradient at
        the closest (deepest) point ``a + t* (b - a)``.

    Raises
    ------
    InputError
        If ``a`` or ``b`` is not a finite array of shape (..., 3), they do not
        broadcast, or ``obstacle`` is not a known shape.
    """
    A, B, shape = _check_segments(a, b)
    dist, g, t = _kernel(obstacle, "segment_kernel")(obstacle, A, B)
    ga, gb = (1.0 - t) * g, t * g
    return dist.reshape(shape), ga.T.reshape(*shape, 3), gb.T.reshape(*shape, 3)


def distances(obstacles: Sequence, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment signed distances to several obstacles at once.

    Parameters
    ----------
    obstacles : sequence of Sphere, Capsule or Box, length k
        The shapes.
    a, b : array_like, shape (..., 3)
        End points of the segments, world frame; broadcast against each other.

    Returns
    -------
    dist : ndarray, shape (k, ...)
        ``dist[j]`` is :func:`segment_distance` of ``obstacles[j]``.
    grad_a, grad_b : ndarray, shape (k, ..., 3)
        The matching gradients with respect to ``a`` and ``b``.

    Raises
    ------
    InputError
        As :func:`segment_distance`, for any obstacle.
    """
    A, B, shape = _check_segments(a, b)
    obstacles = list(obstacles)
    impls = [_kernel(ob, "segment_kernel") for ob in obstacles]
    k, m = len(obstacles), A.shape[1]
    dist = np.empty((k, m))
    ga = np.empty((k, 3, m))
    gb = np.empty((k, 3, m))
    for j, (ob, impl) in enumerate(zip(obstacles, impls, strict=True)):
        dist[j], g, t = impl(ob, A, B)
        np.multiply(1.0 - t, g, out=ga[j])
        np.multiply(t, g, out=gb[j])
    ga = ga.transpose(0, 2, 1).reshape(k, *shape, 3)
    gb = gb.transpose(0, 2, 1).reshape(k, *shape, 3)
    return dist.reshape(k, *shape), ga, gb


# Internals work on "structure of arrays": points as (3, m) arrays, so that every
# operation runs over long contiguous rows (several times faster in numpy than
# (m, 3) or (m, p, 3) layouts). Segment routines return (dist, g, t): the
# distance (m,), the world gradient g (3, m) at the minimising point and its
# parameter t (m,).


def _check_segments(a, b):
    a = check_array(a, "a", (3,))
    b = check_array(b, "b", (3,))
    try:
        shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
    except ValueError as err:
        raise InputError(
            "b", f"array of shape {b.shape}", f"does not broadcast with a of shape {a.shape}"
        ) from err
    A = np.ascontiguousarray(np.broadcast_to(a, (*shape, 3)).reshape(-1, 3).T)
    B = np.ascontiguousarray(np.broadcast_to(b, (*shape, 3)).reshape(-1, 3).T)
    return A, B, shape


def _kernel(obstacle, name: str):
    """The oracle's closed form of the shape (``point_kernel`` or ``segment_kernel``)."""
    kernels = _KERNELS.get(getattr(obstacle, "kind", None))
    if kernels is None:
        raise InputError("obstacle", type(obstacle).__name__, "expected a Sphere, Capsule or Box")
    return kernels[0] if name == "point_kernel" else kernels[1]


def _dot(x, y):
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


def _unit_or(vec, fallback):
    """Return ``vec / |vec|`` column-wise (and ``|vec|``), ``fallback`` where ``vec == 0``.

    ``fallback`` is a callable returning a (3, m) or (3, 1) array, only called
    when needed.
    """
    n = np.sqrt(_dot(vec, vec))
    bad = n == 0
    if not bad.any():
        return vec / n, n
    out = vec / np.where(bad, 1.0, n)
    out[:, bad] = np.broadcast_to(fallback(), vec.shape)[:, bad]
    return out, n


def _perpendicular(u):
    """Return a unit vector perpendicular to each column of ``u`` (``e_x`` for zeros)."""
    k = np.argmin(np.abs(u), axis=0)
    e = np.zeros_like(u)
    e[k, np.arange(u.shape[1])] = 1.0
    return _unit_or(np.cross(u, e, axis=0), lambda: _EX)[0]


def sphere_point(sph, P):
    """Sphere kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    g, n = _unit_or(P - sph.center[:, None], lambda: _EX)
    return n - sph.radius, g


def sphere_segment(sph, A, B):
    """Sphere kernel: segments ``A``-``B`` (3, m) -> distance, gradient, parameter ``t*``."""
    u = B - A
    c = sph.center[:, None]
    uu = _dot(u, u)
    t = _dot(c - A, u) / np.where(uu > 0, uu, 1.0)
    np.clip(t, 0.0, 1.0, out=t)
    d = A + t * u - c
    g, n = _unit_or(d, lambda: _perpendicular(u))  # through the centre: any normal
    return n - sph.radius, g, t


def capsule_point(cap, P):
    """Capsule kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    u = (cap.b - cap.a)[:, None]
    uu = float(_dot(u, u)[0])
    w = P - cap.a[:, None]
    t = np.clip(_dot(w, u) / (uu if uu > 0 else 1.0), 0.0, 1.0)
    g, n = _unit_or(w - t * u, lambda: _perpendicular(u))
    return n - cap.radius, g


def capsule_segment(cap, A, B):
    """Capsule kernel: segments ``A``-``B`` (3, m) -> distance, gradient, ``t*``."""
    # closest points of x(s) = A + s d1 and y(t) = cap.a + t d2, s, t in [0, 1]
    d1 = B - A
    d2 = (cap.b - cap.a)[:, None]
    r = A - cap.a[:, None]
    aa = _dot(d1, d1)
    ee = float(_dot(d2, d2)[0])
    bb = _dot(d1, d2)
    cc = _dot(d1, r)
    ff = _dot(r, d2)
    aa_ = np.where(aa > 0, aa, 1.0)
    ee_ = ee if ee > 0 else 1.0
    denom = aa * ee - bb * bb
    proper = denom > 1e-12 * aa * ee  # neither (nearly) parallel nor degenerate
    den_ = np.where(proper, denom, 1.0)
    # candidates: the interior stationary pair, then the four end-point projections
    zero, one = np.zeros_like(aa), np.ones_like(aa)
    cands = (
        ((bb * ff - cc * ee) / den_ * proper, (aa * ff - bb * cc) / den_ * proper),
        (zero, ff / ee_),
        (one, (ff + bb) / ee_),
        (-cc / aa_, zero),
        ((bb - cc) / aa_, one),
    )
    best = None
    for s_j, t_j in cands:
        s_j = np.clip(s_j, 0.0, 1.0)
        t_j = np.clip(t_j, 0.0, 1.0)
        dd = r + s_j * d1 - t_j * d2
        q_j = _dot(dd, dd)
        if best is None:
            best, s, t = q_j, s_j, t_j
        else:
            better = q_j < best
            best = np.minimum(best, q_j)
            s = s + better * (s_j - s)
            t = t + better * (t_j - t)
    # one alternating-projection sweep: exact 1-D minimisations, never worse
    t = np.clip((bb * s + ff) / ee_, 0.0, 1.0)
    s = np.clip((bb * t - cc) / aa_, 0.0, 1.0)
    d = r + s * d1 - t * d2
    # on the axis: the common normal, or for parallel segments any perpendicular
    g, n = _unit_or(d, lambda: _unit_or(np.cross(d1, d2, axis=0), lambda: _perpendicular(d1))[0])
    return n - cap.radius, g, s


def box_point(box, P):
    """Box kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    R, h = box.rotation, box.half_extents
    q = R.T @ (P - box.center[:, None])
    d = np.abs(q) - h[:, None]
    o = np.maximum(d, 0.0)
    on = np.sqrt(_dot(o, o))
    dmax = d.max(axis=0)
    dist = on + np.minimum(dmax, 0.0)
    outside = on > 0
    g = np.copysign(o, q) / np.where(outside, on, 1.0)
    if not outside.all():
        cols = np.flatnonzero(~outside)
        k = np.argmax(d[:, cols], axis=0)
        g[:, cols] = 0.0
        g[k, cols] = np.copysign(1.0, q[k, cols])
    return dist, R @ g


def box_segment(box, A, B):
    """Box kernel: segments ``A``-``B`` (3, m) -> distance, gradient, ``t*``."""
    # in the box frame, x_k(t) = q_k + t v_k; candidate arrays are (p, m)
    R, h = box.rotation, box.half_extents
    q = R.T @ (A - box.center[:, None])  # (3, m)
    v = R.T @ (B - A)
    m = q.shape[1]

    # -- outside: min over [0, 1] of the convex, C1, piecewise-quadratic
    #    Q(t) = sum_k max(|x_k(t)| - h_k, 0)^2. Its derivative
    #    Q'/2 = sum_k v_k copysign(max(|x_k| - h_k, 0), x_k) is monotone and linear
    #    between the breakpoints |x_k(t)| = h_k, so the root is bracketed by the
    #    last knot with Q' <= 0 and the first with Q' > 0, and found by one
    #    (exact) linear interpolation; no sorting needed.
    knots = np.empty((8, m))  # candidate-major: reductions over axis 0 are fast
    knots[0] = 0.0
    knots[1] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(h[:, None] - q, v, out=knots[2:5])
        np.divide(-h[:, None] - q, v, out=knots[5:8])
    # clamp to [0, 1]; fmin/fmax map the inf and nan of v_k = 0 to 0 or 1, harmless
    np.fmax(np.fmin(knots, 1.0, out=knots), 0.0, out=knots)
    dq = np.zeros((8, m))
    for k in range(3):
        xk = knots * v[k]
        xk += q[k]
        ok = np.abs(xk)
        ok -= h[k]
        np.maximum(ok, 0.0, out=ok)
        np.copysign(ok, xk, out=ok)
        ok *= v[k]
        dq += ok
    pos = dq > 0
    # last knot with Q' <= 0 and first with Q' > 0 (knots lie in [0, 1]; Q' is
    # monotone in t), with Q' there; arithmetic masks instead of np.where
    tl = (knots - 3.0 * pos).max(axis=0)
    tr = (knots + 3.0 * ~pos).min(axis=0)
    dl = (dq - _BIG * pos).max(axis=0)
    dr = (dq + _BIG * ~pos).min(axis=0)
    inner = (tl >= 0.0) & (tr <= 1.0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t_root = tl - dl * (tr - tl) / (dr - dl)
    t = np.where(inner, t_root, (tl >= 0.0).astype(float))
    np.clip(t, 0.0, 1.0, out=t)
    x = q + t * v
    o = np.maximum(np.abs(x) - h[:, None], 0.0)
    dist = np.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
    grad = np.copysign(o, x) / np.where(dist > 0, dist, 1.0)  # (3, m), box frame

    # -- entering (Q = 0 somewhere): min over [0, 1] of the convex piecewise-linear
    #    g(t) = max_k |x_k(t)| - h_k. In oriented coordinates w_k + t u_k
    #    (u_k = |v_k| >= 0) it is the max of six lines, rising (w_k - h_k + t u_k)
    #    and falling (-w_k - h_k - t u_k). An interior minimiser is a crossing of a
    #    rising and a falling line (constant lines only cap the value), so the
    #    candidates are 0, 1, the 3 crossings x_k = 0 and, per pair of axes j < k,
    #    the 2 rising/falling crossings: 11 in all, evaluated exactly.
    sub = np.flatnonzero(dist == 0.0)
    if sub.size:
        ms = sub.size
        sgn = np.copysign(1.0, v[:, sub])
        w = sgn * q[:, sub]
        u = np.abs(v[:, sub])
        cand = np.empty((11, ms))
        cand[0] = 0.0
        cand[1] = 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(-w, u, out=cand[2:5])
            for c, (j, k) in enumerate(((0, 1), (0, 2), (1, 2))):
                ws, us, dh = w[j] + w[k], u[j] + u[k], h[j] - h[k]
                np.divide(-(ws + dh), us, out=cand[5 + 2 * c])
                np.divide(dh - ws, us, out=cand[6 + 2 * c])
        np.fmax(np.fmin(cand, 1.0, out=cand), 0.0, out=cand)  # inf/nan -> 0 or 1
        gval = np.abs(cand * u[0] + w[0]) - h[0]
        for k in (1, 2):
            np.maximum(gval, np.abs(cand * u[k] + w[k]) - h[k], out=gval)
        rs = np.arange(ms)
        kin = np.argmin(gval, axis=0)
        ts = cand[kin, rs]
        gmin = gval[kin, rs]
        # gradient: dual weights on the active lines of steepest descent and
        # ascent along the segment, making the t-derivative vanish
        alpha = np.concatenate([w - h[:, None], -w - h[:, None]])  # (6, ms)
        beta = np.concatenate([u, -u])
        lines = alpha + beta * ts
        scale = np.abs(w).max(axis=0) + h.max() + u.max(axis=0)
        active = lines >= gmin - 1e-12 * scale
        jmin = np.argmin(np.where(active, beta, np.inf), axis=0)
        jmax = np.argmax(np.where(active, beta, -np.inf), axis=0)
        smin, smax = beta[jmin, rs], beta[jmax, rs]
        spread = np.where(smax > smin, smax - smin, 1.0)
        wmin = np.where(smin >= 0, 1.0, np.where(smax <= 0, 0.0, smax / spread))
        lsign = np.concatenate([sgn, -sgn])  # d(line)/dx_k in the box frame
        gsub = np.zeros((3, ms))
        gsub[jmin % 3, rs] = wmin * lsign[jmin, rs]
        gsub[jmax % 3, rs] += (1.0 - wmin) * lsign[jmax, rs]
        t[sub] = ts
        dist[sub] = gmin
        grad[:, sub] = gsub
    return dist, R @ grad, t


_KERNELS = {
    "sphere": (sphere_point, sphere_segment),
    "capsule": (capsule_point, capsule_segment),
    "box": (box_point, box_segment),
}
