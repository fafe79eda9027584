"""Compiled signed distances, with gradients, from points and segments to obstacles.

The same quantities as :mod:`vgt.distance` (its module docstring gives the
definitions, the gradient conventions and the choices at non-smooth points),
for one point or segment at a time, in numba, for the numba kernels that
measure distances inside their own loops (:mod:`vgt.compiled.clearance`,
:mod:`vgt.compiled.sqp_terms`, :mod:`vgt.compiled.polish`) until they move to
the compiled core. Each kernel mirrors the closed form of
``vgt.kernels.distance`` step by step, in the same order of operations, so
the two agree to rounding, and at the degenerate points (a point at a sphere's
centre, a segment through it, a zero-length segment, a segment parallel to a
box face or inside a box) they pick the same element of the generalised
gradient.

An obstacle enters the kernels as an integer kind and a float64 parameter
vector, the layout of :func:`vgt.distance.obstacle_code` and
:func:`vgt.distance.pack_obstacles` (re-exported here with the kinds
:data:`SPHERE`, :data:`CAPSULE`, :data:`BOX` and :data:`PARAM_SIZE`).

Three levels of entry point:

- :func:`segment_distance_core` and :func:`point_distance_core`: one segment
  or point, outputs written into caller-owned (3,) arrays; jitted, for other
  numba kernels; :func:`segment_distance_value`, the distance alone of a
  segment given as two 3-tuples (no arrays, so cheaper in a tight loop);
- :func:`segment_distances_into` and :func:`point_distances_into`: a batch of
  (m, 3) rows into preallocated outputs; jitted;
- :func:`segment_distances` and :func:`point_distances`: the same from
  Python, with shapes checked and outputs allocated.

Inputs must be finite (not checked in the kernels). A kind without a kernel
gives NaN outputs instead of raising (numba kernels do not raise); the Python
wrappers reject it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..distance import BOX, CAPSULE, PARAM_SIZE, SPHERE, obstacle_code, pack_obstacles
from ..errors import InputError
from ._numba import jit

__all__ = [
    "BOX",
    "CAPSULE",
    "PARAM_SIZE",
    "SPHERE",
    "obstacle_code",
    "pack_obstacles",
    "point_distance_core",
    "point_distance_value",
    "point_distances",
    "point_distances_into",
    "segment_distance_core",
    "segment_distance_value",
    "segment_distances",
    "segment_distances_into",
]

_EX = (1.0, 0.0, 0.0)


# ------------------------------------------------------------- 3-vectors as float tuples


@jit
def _dot(x, y):
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@jit
def _sub(x, y):
    return (x[0] - y[0], x[1] - y[1], x[2] - y[2])


@jit
def _cross(x, y):
    return (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])


@jit
def _clip01(x):
    return min(max(x, 0.0), 1.0)


@jit
def _unit(vec):
    """``(vec / |vec|, |vec|)``; ``((0, 0, 0), 0)`` for a zero vector (the caller's fallback)."""
    n = math.sqrt(_dot(vec, vec))
    if n == 0.0:
        return (0.0, 0.0, 0.0), n
    return (vec[0] / n, vec[1] / n, vec[2] / n), n


@jit
def _perpendicular(u):
    """A unit vector perpendicular to ``u`` (``e_x`` for ``u = 0``), as ``vgt.distance``'s."""
    k = 0  # first index of the smallest |u_k|
    if abs(u[1]) < abs(u[k]):
        k = 1
    if abs(u[2]) < abs(u[k]):
        k = 2
    e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
    g, n = _unit(_cross(u, e))
    if n == 0.0:
        return _EX
    return g


# ----------------------------------------------------------------------- sphere, capsule


@jit
def _sphere_point(par, p):
    """Sphere: point ``p`` -> (distance, unit gradient)."""
    g, n = _unit((p[0] - par[0], p[1] - par[1], p[2] - par[2]))
    if n == 0.0:
        g = _EX
    return n - par[3], g


@jit
def _sphere_segment(par, a, b):
    """Sphere: segment ``a``-``b`` -> (distance, gradient at the closest point, ``t*``)."""
    u = _sub(b, a)
    c = (par[0], par[1], par[2])
    uu = _dot(u, u)
    t = _clip01(_dot(_sub(c, a), u) / (uu if uu > 0 else 1.0))
    d = (a[0] + t * u[0] - c[0], a[1] + t * u[1] - c[1], a[2] + t * u[2] - c[2])
    g, n = _unit(d)
    if n == 0.0:  # through the centre: any normal
        g = _perpendicular(u)
    return n - par[3], g, t


@jit
def _capsule_point(par, p):
    """Capsule: point ``p`` -> (distance, unit gradient)."""
    ca = (par[0], par[1], par[2])
    u = (par[3] - par[0], par[4] - par[1], par[5] - par[2])
    uu = _dot(u, u)
    w = _sub(p, ca)
    t = _clip01(_dot(w, u) / (uu if uu > 0 else 1.0))
    g, n = _unit((w[0] - t * u[0], w[1] - t * u[1], w[2] - t * u[2]))
    if n == 0.0:
        g = _perpendicular(u)
    return n - par[6], g


@jit
def _capsule_gap_sq(r, d1, d2, s, t):
    """``|r + s d1 - t d2|^2`` and the vector itself."""
    dd = (
        r[0] + s * d1[0] - t * d2[0],
        r[1] + s * d1[1] - t * d2[1],
        r[2] + s * d1[2] - t * d2[2],
    )
    return _dot(dd, dd), dd


@jit
def _capsule_candidate(j, aa, bb, cc, ee, ff, aa_, ee_, den_, proper):
    """Candidate ``j`` (0..4) of the segment-axis problem: the interior pair, 4 end projections."""
    if j == 0:
        s = (bb * ff - cc * ee) / den_ * proper
        t = (aa * ff - bb * cc) / den_ * proper
    elif j == 1:
        s, t = 0.0, ff / ee_
    elif j == 2:
        s, t = 1.0, (ff + bb) / ee_
    elif j == 3:
        s, t = -cc / aa_, 0.0
    else:
        s, t = (bb - cc) / aa_, 1.0
    return _clip01(s), _clip01(t)


@jit
def _capsule_segment(par, a, b):
    """Capsule: segment ``a``-``b`` -> (distance, gradient at the closest point, ``t*``)."""
    # closest points of x(s) = a + s d1 and y(t) = cap.a + t d2, s, t in [0, 1]
    d1 = _sub(b, a)
    d2 = (par[3] - par[0], par[4] - par[1], par[5] - par[2])
    r = (a[0] - par[0], a[1] - par[1], a[2] - par[2])
    aa, ee, bb = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    cc, ff = _dot(d1, r), _dot(r, d2)
    aa_ = aa if aa > 0 else 1.0
    ee_ = ee if ee > 0 else 1.0
    denom = aa * ee - bb * bb
    proper = 1.0 if denom > 1e-12 * aa * ee else 0.0  # neither (nearly) parallel nor degenerate
    den_ = denom if proper else 1.0
    best, s, t = np.inf, 0.0, 0.0
    for j in range(5):
        s_j, t_j = _capsule_candidate(j, aa, bb, cc, ee, ff, aa_, ee_, den_, proper)
        q_j = _capsule_gap_sq(r, d1, d2, s_j, t_j)[0]
        if j == 0:
            best, s, t = q_j, s_j, t_j
        elif q_j < best:
            best = q_j
            # the reference's masked update, kept for identical rounding
            s = s + (s_j - s)
            t = t + (t_j - t)
    # one alternating-projection sweep: exact 1-D minimisations, never worse
    t = _clip01((bb * s + ff) / ee_)
    s = _clip01((bb * t - cc) / aa_)
    d = _capsule_gap_sq(r, d1, d2, s, t)[1]
    g, n = _unit(d)
    if n == 0.0:  # on the axis: the common normal, or for parallel segments any perpendicular
        g, nc = _unit(_cross(d1, d2))
        if nc == 0.0:
            g = _perpendicular(d1)
    return n - par[6], g, s


# ------------------------------------------------------------------------------------ box


@jit
def _to_box(par, x):
    """``R^T x``: world vector to box frame."""
    return (
        par[6] * x[0] + par[9] * x[1] + par[12] * x[2],
        par[7] * x[0] + par[10] * x[1] + par[13] * x[2],
        par[8] * x[0] + par[11] * x[1] + par[14] * x[2],
    )


@jit
def _to_world(par, x):
    """``R x``: box-frame vector to world."""
    return (
        par[6] * x[0] + par[7] * x[1] + par[8] * x[2],
        par[9] * x[0] + par[10] * x[1] + par[11] * x[2],
        par[12] * x[0] + par[13] * x[1] + par[14] * x[2],
    )


@jit
def _ratio01(num, den):
    """``fmax(fmin(num / den, 1), 0)`` with IEEE semantics at ``den = +-0`` (inf, nan -> 0 or 1).

    numba would raise on a float division by zero; the reference relies on
    ``+inf, nan -> 1`` and ``-inf -> 0``.
    """
    if den == 0.0:
        if num == 0.0:
            return 1.0
        return 1.0 if (num > 0.0) == (math.copysign(1.0, den) > 0.0) else 0.0
    return max(min(num / den, 1.0), 0.0)


@jit
def _signed_over(o, x, n):
    """``copysign(o, x) / n`` componentwise: the outside gradient in the box frame."""
    return (
        math.copysign(o[0], x[0]) / n,
        math.copysign(o[1], x[1]) / n,
        math.copysign(o[2], x[2]) / n,
    )


@jit
def _box_point(par, p):
    """Box: point ``p`` -> (distance, unit gradient)."""
    q = _to_box(par, (p[0] - par[0], p[1] - par[1], p[2] - par[2]))
    d = (abs(q[0]) - par[3], abs(q[1]) - par[4], abs(q[2]) - par[5])
    o = (max(d[0], 0.0), max(d[1], 0.0), max(d[2], 0.0))
    on = math.sqrt(_dot(o, o))
    dist = on + min(max(d[0], d[1], d[2]), 0.0)
    if on > 0:
        g = _signed_over(o, q, on)
    else:  # inside or on the surface: the (first) nearest face
        k = 0
        if d[1] > d[k]:
            k = 1
        if d[2] > d[k]:
            k = 2
        s = math.copysign(1.0, q[k])
        g = (s if k == 0 else 0.0, s if k == 1 else 0.0, s if k == 2 else 0.0)
    return dist, _to_world(par, g)


@jit
def _box_knot(i, q, v, h):
    """Knot ``i`` (0..7) of the outside problem: 0, 1 and the crossings ``x_k(t) = +-h_k``."""
    if i == 0:
        return 0.0
    if i == 1:
        return 1.0
    if i < 5:
        k = i - 2
        return _ratio01(h[k] - q[k], v[k])
    k = i - 5
    return _ratio01(-h[k] - q[k], v[k])


@jit
def _box_slope(t, q, v, h):
    """``Q'(t) / 2 = sum_k v_k copysign(max(|x_k(t)| - h_k, 0), x_k(t))``."""
    s = 0.0
    for k in range(3):
        xk = t * v[k] + q[k]
        s += math.copysign(max(abs(xk) - h[k], 0.0), xk) * v[k]
    return s


@jit
def _box_outside_t(q, v, h):
    """Minimiser in [0, 1] of ``Q(t) = sum_k max(|x_k(t)| - h_k, 0)^2`` (see vgt.distance)."""
    # the reference's masked reductions over the 8 knots, as running max / min
    tl, tr, dl, dr = -np.inf, np.inf, -np.inf, np.inf
    for i in range(8):
        knot = _box_knot(i, q, v, h)
        dq = _box_slope(knot, q, v, h)
        pos = 1.0 if dq > 0 else 0.0
        tl = max(tl, knot - 3.0 * pos)
        tr = min(tr, knot + 3.0 * (1.0 - pos))
        dl = max(dl, dq - 1e300 * pos)
        dr = min(dr, dq + 1e300 * (1.0 - pos))
    if tl >= 0.0 and tr <= 1.0:  # bracketed: dl <= 0 < dr, so dr - dl > 0
        t = tl - dl * (tr - tl) / (dr - dl)
    else:
        t = 1.0 if tl >= 0.0 else 0.0
    return _clip01(t)


@jit
def _box_entering_candidate(i, w, u, h):
    """Candidate ``i`` (0..10) of the entering problem: 0, 1, ``x_k = 0``, line crossings."""
    if i == 0:
        return 0.0
    if i == 1:
        return 1.0
    if i < 5:
        return _ratio01(-w[i - 2], u[i - 2])
    c = (i - 5) // 2  # axis pairs (0, 1), (0, 2), (1, 2)
    j = 0 if c < 2 else 1
    k = 1 if c == 0 else 2
    ws, us, dh = w[j] + w[k], u[j] + u[k], h[j] - h[k]
    if (i - 5) % 2 == 0:
        return _ratio01(-(ws + dh), us)
    return _ratio01(dh - ws, us)


@jit
def _box_line(j, w, u, h):
    """Line ``j`` (0..5) of ``g(t) = max_j alpha_j + beta_j t``: rising then falling."""
    k = j % 3
    if j < 3:
        return w[k] - h[k], u[k]
    return -w[k] - h[k], -u[k]


@jit
def _box_entering(q, v, h):
    """Minimum of ``g(t) = max_k |x_k(t)| - h_k`` on [0, 1]: (value, ``t*``, box-frame gradient)."""
    sgn = (math.copysign(1.0, v[0]), math.copysign(1.0, v[1]), math.copysign(1.0, v[2]))
    w = (sgn[0] * q[0], sgn[1] * q[1], sgn[2] * q[2])
    u = (abs(v[0]), abs(v[1]), abs(v[2]))
    gmin, ts = np.inf, 0.0
    for i in range(11):  # the first smallest, as argmin
        c = _box_entering_candidate(i, w, u, h)
        gv = abs(c * u[0] + w[0]) - h[0]
        gv = max(gv, abs(c * u[1] + w[1]) - h[1])
        gv = max(gv, abs(c * u[2] + w[2]) - h[2])
        if gv < gmin:
            gmin, ts = gv, c
    # dual weights on the active lines of steepest descent and ascent along the
    # segment, making the t-derivative vanish
    scale = max(abs(w[0]), abs(w[1]), abs(w[2])) + max(h[0], h[1], h[2]) + max(u[0], u[1], u[2])
    floor = gmin - 1e-12 * scale
    jmin, jmax, bmin, bmax = 0, 0, np.inf, -np.inf
    for j in range(6):
        alpha, beta = _box_line(j, w, u, h)
        if alpha + beta * ts >= floor:
            if beta < bmin:
                jmin, bmin = j, beta
            if beta > bmax:
                jmax, bmax = j, beta
    smin, smax = _box_line(jmin, w, u, h)[1], _box_line(jmax, w, u, h)[1]
    spread = smax - smin if smax > smin else 1.0
    wmin = 1.0 if smin >= 0 else (0.0 if smax <= 0 else smax / spread)
    lmin = sgn[jmin % 3] if jmin < 3 else -sgn[jmin % 3]  # d(line)/dx_k
    lmax = sgn[jmax % 3] if jmax < 3 else -sgn[jmax % 3]
    g0 = _box_axis_weight(0, jmin, jmax, wmin, lmin, lmax)
    g1 = _box_axis_weight(1, jmin, jmax, wmin, lmin, lmax)
    g2 = _box_axis_weight(2, jmin, jmax, wmin, lmin, lmax)
    return gmin, ts, (g0, g1, g2)


@jit
def _box_axis_weight(k, jmin, jmax, wmin, lmin, lmax):
    """Box-frame gradient component ``k`` from the two dual-weighted active lines."""
    g = wmin * lmin if jmin % 3 == k else 0.0
    if jmax % 3 == k:
        g += (1.0 - wmin) * lmax
    return g


@jit
def _box_segment(par, a, b):
    """Box: segment ``a``-``b`` -> (distance, gradient at the closest point, ``t*``)."""
    h = (par[3], par[4], par[5])
    q = _to_box(par, (a[0] - par[0], a[1] - par[1], a[2] - par[2]))
    v = _to_box(par, _sub(b, a))
    t = _box_outside_t(q, v, h)
    x = (q[0] + t * v[0], q[1] + t * v[1], q[2] + t * v[2])
    o = (max(abs(x[0]) - h[0], 0.0), max(abs(x[1]) - h[1], 0.0), max(abs(x[2]) - h[2], 0.0))
    dist = math.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
    if dist == 0.0:  # the segment enters the box
        dist, t, g = _box_entering(q, v, h)
    else:
        g = _signed_over(o, x, dist)
    return dist, _to_world(par, g), t


# --------------------------------------------------------------------------- entry points


@jit
def segment_distance_core(kind, params, a, b, ga_out, gb_out):
    """Signed distance of one segment to one obstacle, gradients written into the outputs.

    Parameters
    ----------
    kind : int
        :data:`SPHERE`, :data:`CAPSULE` or :data:`BOX`.
    params : float64 array, shape (>= 4, 7 or 15,)
        The obstacle's parameters (:func:`obstacle_code`, or a row of
        :func:`pack_obstacles`).
    a, b : float64 arrays, shape (3,)
        End points, world frame.
    ga_out, gb_out : float64 arrays, shape (3,)
        Overwritten with the gradients w.r.t. ``a`` and ``b``: ``(1 - t*) g``
        and ``t* g`` (see :func:`vgt.distance.segment_distance`).

    Returns
    -------
    float
        The signed distance (length unit of ``params``); NaN (and NaN
        gradients) for an unknown ``kind``.
    """
    if kind == SPHERE:
        d, g, t = _sphere_segment(params, a, b)
    elif kind == CAPSULE:
        d, g, t = _capsule_segment(params, a, b)
    elif kind == BOX:
        d, g, t = _box_segment(params, a, b)
    else:
        ga_out[:] = np.nan
        gb_out[:] = np.nan
        return np.nan
    for i in range(3):
        ga_out[i] = (1.0 - t) * g[i]
        gb_out[i] = t * g[i]
    return d


@jit
def segment_distance_value(kind, params, a, b):
    """Signed distance of one segment to one obstacle, without gradients.

    The distance of :func:`segment_distance_core` (the same computation), for
    end points ``a``, ``b`` given as 3-tuples of floats (world frame): no
    array views or output arrays, which cost more than a sphere's distance
    in a loop over many pairs. NaN for an unknown ``kind``.
    """
    if kind == SPHERE:
        return _sphere_segment(params, a, b)[0]
    if kind == CAPSULE:
        return _capsule_segment(params, a, b)[0]
    if kind == BOX:
        return _box_segment(params, a, b)[0]
    return np.nan


@jit
def point_distance_core(kind, params, p, g_out):
    """Signed distance of one point to one obstacle, its unit gradient written into ``g_out``.

    Parameters
    ----------
    kind, params
        As :func:`segment_distance_core`.
    p : float64 array, shape (3,)
        The point, world frame.
    g_out : float64 array, shape (3,)
        Overwritten with the gradient (see :func:`vgt.distance.point_distance`).

    Returns
    -------
    float
        The signed distance; NaN (and a NaN gradient) for an unknown ``kind``.
    """
    if kind == SPHERE:
        d, g = _sphere_point(params, p)
    elif kind == CAPSULE:
        d, g = _capsule_point(params, p)
    elif kind == BOX:
        d, g = _box_point(params, p)
    else:
        g_out[:] = np.nan
        return np.nan
    for i in range(3):
        g_out[i] = g[i]
    return d


@jit
def point_distance_value(kind, params, p):
    """:func:`point_distance_core`'s distance alone (the same operations), without the gradient.

    For screens that only compare distances; NaN for an unknown ``kind``.
    """
    if kind == SPHERE:
        v = (p[0] - params[0], p[1] - params[1], p[2] - params[2])
        return math.sqrt(_dot(v, v)) - params[3]
    if kind == CAPSULE:
        ca = (params[0], params[1], params[2])
        u = (params[3] - params[0], params[4] - params[1], params[5] - params[2])
        uu = _dot(u, u)
        w = _sub(p, ca)
        t = _clip01(_dot(w, u) / (uu if uu > 0 else 1.0))
        e = (w[0] - t * u[0], w[1] - t * u[1], w[2] - t * u[2])
        return math.sqrt(_dot(e, e)) - params[6]
    if kind == BOX:
        q = _to_box(params, (p[0] - params[0], p[1] - params[1], p[2] - params[2]))
        d = (abs(q[0]) - params[3], abs(q[1]) - params[4], abs(q[2]) - params[5])
        o = (max(d[0], 0.0), max(d[1], 0.0), max(d[2], 0.0))
        return math.sqrt(_dot(o, o)) + min(max(d[0], d[1], d[2]), 0.0)
    return np.nan


@jit
def segment_distances_into(kind, params, a, b, dist, ga, gb):
    """Rows ``a[i]``-``b[i]`` (m, 3) -> ``dist`` (m,), ``ga``, ``gb`` (m, 3), preallocated."""
    for i in range(a.shape[0]):
        dist[i] = segment_distance_core(kind, params, a[i], b[i], ga[i], gb[i])


@jit
def point_distances_into(kind, params, p, dist, g):
    """Rows ``p[i]`` (m, 3) -> ``dist`` (m,), ``g`` (m, 3), preallocated."""
    for i in range(p.shape[0]):
        dist[i] = point_distance_core(kind, params, p[i], g[i])


def _rows(value: ArrayLike, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(name, f"array of shape {arr.shape}", "expected shape (m, 3)")
    return arr


def _code(kind: int, params: ArrayLike) -> tuple[int, np.ndarray]:
    sizes = {SPHERE: 4, CAPSULE: 7, BOX: 15}
    if kind not in sizes:
        raise InputError("kind", kind, f"expected {SPHERE}, {CAPSULE} or {BOX}")
    par = np.ascontiguousarray(params, dtype=np.float64)
    if par.ndim != 1 or par.size < sizes[kind]:
        raise InputError("params", f"array of shape {par.shape}", f"expected >= {sizes[kind]}")
    return int(kind), par


def segment_distances(
    kind: int, params: ArrayLike, a: ArrayLike, b: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distances of segments to one obstacle, with the end-point gradients.

    The compiled :func:`vgt.distance.segment_distance` for an obstacle given
    by :func:`obstacle_code`.

    Parameters
    ----------
    kind : int
        :data:`SPHERE`, :data:`CAPSULE` or :data:`BOX`.
    params : array_like, shape (P,)
        The obstacle's parameters (length unit of the obstacle).
    a, b : array_like, shape (m, 3)
        End points, world frame; finite (not checked).

    Returns
    -------
    dist : ndarray, shape (m,)
        Signed distance of each segment.
    grad_a, grad_b : ndarray, shape (m, 3)
        Its gradients with respect to ``a`` and ``b``.

    Raises
    ------
    InputError
        For an unknown ``kind``, too short ``params``, or ``a``, ``b`` not of
        one shape (m, 3).
    """
    kind, par = _code(kind, params)
    A, B = _rows(a, "a"), _rows(b, "b")
    if A.shape != B.shape:
        raise InputError("b", f"array of shape {B.shape}", f"expected the shape of a {A.shape}")
    m = A.shape[0]
    dist, ga, gb = np.empty(m), np.empty((m, 3)), np.empty((m, 3))
    segment_distances_into(kind, par, A, B, dist, ga, gb)
    return dist, ga, gb


def point_distances(kind: int, params: ArrayLike, p: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of points to one obstacle, with their unit gradients.

    The compiled :func:`vgt.distance.point_distance` for an obstacle given by
    :func:`obstacle_code`.

    Parameters
    ----------
    kind, params
        As :func:`segment_distances`.
    p : array_like, shape (m, 3)
        Points, world frame; finite (not checked).

    Returns
    -------
    dist : ndarray, shape (m,)
        Signed distance of each point.
    grad : ndarray, shape (m, 3)
        Its gradient.

    Raises
    ------
    InputError
        For an unknown ``kind``, too short ``params``, or ``p`` not of shape (m, 3).
    """
    kind, par = _code(kind, params)
    P = _rows(p, "p")
    dist, g = np.empty(P.shape[0]), np.empty((P.shape[0], 3))
    point_distances_into(kind, par, P, dist, g)
    return dist, g
