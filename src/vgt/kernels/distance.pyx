# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Signed distances, with gradients, of points and segments to obstacles: the one source.

Imports nothing from ``vgt`` (the bottom layer, below the core).

The definitions, the gradient conventions and the choices at non-smooth points
are those of :mod:`vgt.distance` (its module docstring), which wraps these
kernels. An obstacle is an integer kind and a float64 parameter vector, world
frame, lengths in the obstacle's unit (built by :func:`vgt.distance.obstacle_code`
and :func:`vgt.distance.pack_obstacles`):

- sphere (``SPHERE``): ``[centre (3), radius]``;
- capsule (``CAPSULE``): ``[a (3), b (3), radius]``;
- box (``BOX``): ``[centre (3), half extents (3), rotation (9)]``, ``R`` (box
  frame to world) row-major, ``R[i, j] = params[6 + 3 i + j]``.

Packed rows are ``PARAM_SIZE`` floats (shorter vectors zero-padded).

Every batch function loops over its rows in C and writes into arrays the caller
allocated (C-contiguous float64, kinds int64). Inputs must be finite (not
checked). An unknown kind gives NaN outputs and a status, never an exception;
only mismatched array shapes raise ``ValueError``.

Methods: sphere and capsule closed form (the capsule: the best of the interior
stationary pair of the segment-segment problem and the four end-point
projections, then one alternating-projection sweep); the box in its own frame:
outside, the root of the monotone piecewise-linear derivative of
``Q(t) = sum_k max(|x_k(t)| - h_k, 0)^2`` bracketed by its knots; entering, the
exact minimum of ``max_k |x_k(t)| - h_k`` among 11 candidates, with the LP-dual
gradient.
"""

from libc.math cimport INFINITY, NAN, copysign, fabs, sqrt
from libc.stdint cimport int64_t

cdef enum:
    K_SPHERE = 0
    K_CAPSULE = 1
    K_BOX = 2
    K_SIZE = 15

SPHERE = K_SPHERE  #: kind of a sphere (parameters: centre, radius)
CAPSULE = K_CAPSULE  #: kind of a capsule (parameters: a, b, radius)
BOX = K_BOX  #: kind of a box (parameters: centre, half extents, row-major rotation)
PARAM_SIZE = K_SIZE  #: length of a packed row (the box's)
#: parameter count of each kind, by kind
KIND_SIZES = (4, 7, 15)

# status of a batch call
STATUS_OK = 0
STATUS_UNKNOWN_KIND = 1  #: a kind without a kernel: its outputs are NaN


# ------------------------------------------------------------- 3-vectors as double[3]
cdef inline double _dot(const double* x, const double* y) noexcept nogil:
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


cdef inline void _set(double* o, double x, double y, double z) noexcept nogil:
    o[0] = x; o[1] = y; o[2] = z


cdef inline void _cross(const double* x, const double* y, double* o) noexcept nogil:
    _set(o, x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])


cdef inline double _clip01(double x) noexcept nogil:
    if x < 0.0:
        x = 0.0
    return 1.0 if x > 1.0 else x


cdef inline double _unit(const double* v, double* o) noexcept nogil:
    """``o = v / |v|``, returns ``|v|``; ``o = 0`` for a zero vector (the caller's fallback)."""
    cdef double n = sqrt(_dot(v, v))
    if n == 0.0:
        _set(o, 0.0, 0.0, 0.0)
    else:
        _set(o, v[0] / n, v[1] / n, v[2] / n)
    return n


cdef inline void _perpendicular(const double* u, double* o) noexcept nogil:
    """A unit vector perpendicular to ``u`` (``e_x`` for ``u = 0``)."""
    cdef int k = 0  # first index of the smallest |u_k|
    cdef double e[3]
    cdef double c[3]
    if fabs(u[1]) < fabs(u[k]):
        k = 1
    if fabs(u[2]) < fabs(u[k]):
        k = 2
    _set(e, 1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
    _cross(u, e, c)
    if _unit(c, o) == 0.0:
        _set(o, 1.0, 0.0, 0.0)


# ------------------------------------------------------------------ sphere, capsule
cdef inline double _sphere_point(const double* par, const double* p, double* g) noexcept nogil:
    cdef double v[3]
    _set(v, p[0] - par[0], p[1] - par[1], p[2] - par[2])
    cdef double n = _unit(v, g)
    if n == 0.0:
        _set(g, 1.0, 0.0, 0.0)
    return n - par[3]


cdef inline double _sphere_segment(const double* par, const double* a, const double* b,
                                   double* g, double* t_out) noexcept nogil:
    cdef double u[3]
    cdef double w[3]
    cdef double d[3]
    _set(u, b[0] - a[0], b[1] - a[1], b[2] - a[2])
    _set(w, par[0] - a[0], par[1] - a[1], par[2] - a[2])
    cdef double uu = _dot(u, u)
    cdef double t = _clip01(_dot(w, u) / (uu if uu > 0 else 1.0))
    _set(d, a[0] + t * u[0] - par[0], a[1] + t * u[1] - par[1], a[2] + t * u[2] - par[2])
    cdef double n = _unit(d, g)
    if n == 0.0:  # through the centre: any normal
        _perpendicular(u, g)
    t_out[0] = t
    return n - par[3]


cdef inline double _capsule_point(const double* par, const double* p, double* g) noexcept nogil:
    cdef double u[3]
    cdef double w[3]
    cdef double e[3]
    _set(u, par[3] - par[0], par[4] - par[1], par[5] - par[2])
    _set(w, p[0] - par[0], p[1] - par[1], p[2] - par[2])
    cdef double uu = _dot(u, u)
    cdef double t = _clip01(_dot(w, u) / (uu if uu > 0 else 1.0))
    _set(e, w[0] - t * u[0], w[1] - t * u[1], w[2] - t * u[2])
    cdef double n = _unit(e, g)
    if n == 0.0:
        _perpendicular(u, g)
    return n - par[6]


cdef inline double _gap(const double* r, const double* d1, const double* d2, double s, double t,
                        double* dd) noexcept nogil:
    """``dd = r + s d1 - t d2``; returns ``|dd|^2``."""
    _set(dd, r[0] + s * d1[0] - t * d2[0], r[1] + s * d1[1] - t * d2[1],
         r[2] + s * d1[2] - t * d2[2])
    return _dot(dd, dd)


cdef double _capsule_segment(const double* par, const double* a, const double* b, double* g,
                             double* t_out) noexcept nogil:
    # closest points of x(s) = a + s d1 and y(t) = cap.a + t d2, s, t in [0, 1]
    cdef double d1[3]
    cdef double d2[3]
    cdef double r[3]
    cdef double dd[3]
    cdef double c[3]
    _set(d1, b[0] - a[0], b[1] - a[1], b[2] - a[2])
    _set(d2, par[3] - par[0], par[4] - par[1], par[5] - par[2])
    _set(r, a[0] - par[0], a[1] - par[1], a[2] - par[2])
    cdef double aa = _dot(d1, d1), ee = _dot(d2, d2), bb = _dot(d1, d2)
    cdef double cc = _dot(d1, r), ff = _dot(r, d2)
    cdef double aa_ = aa if aa > 0 else 1.0
    cdef double ee_ = ee if ee > 0 else 1.0
    cdef double denom = aa * ee - bb * bb
    cdef double proper = 1.0 if denom > 1e-12 * aa * ee else 0.0  # not (nearly) parallel
    cdef double den_ = denom if proper != 0.0 else 1.0
    cdef double best = INFINITY, s = 0.0, t = 0.0, s_j, t_j, q_j
    cdef int j
    # candidates: the interior stationary pair, then the four end-point projections
    for j in range(5):
        if j == 0:
            s_j = (bb * ff - cc * ee) / den_ * proper
            t_j = (aa * ff - bb * cc) / den_ * proper
        elif j == 1:
            s_j = 0.0; t_j = ff / ee_
        elif j == 2:
            s_j = 1.0; t_j = (ff + bb) / ee_
        elif j == 3:
            s_j = -cc / aa_; t_j = 0.0
        else:
            s_j = (bb - cc) / aa_; t_j = 1.0
        s_j = _clip01(s_j)
        t_j = _clip01(t_j)
        q_j = _gap(r, d1, d2, s_j, t_j, dd)
        if j == 0:
            best = q_j; s = s_j; t = t_j
        elif q_j < best:
            # the former numpy code's masked update, kept for identical rounding
            best = q_j; s = s + (s_j - s); t = t + (t_j - t)
    # one alternating-projection sweep: exact 1-D minimisations, never worse
    t = _clip01((bb * s + ff) / ee_)
    s = _clip01((bb * t - cc) / aa_)
    _gap(r, d1, d2, s, t, dd)
    cdef double n = _unit(dd, g)
    if n == 0.0:  # on the axis: the common normal, or for parallel segments any perpendicular
        _cross(d1, d2, c)
        if _unit(c, g) == 0.0:
            _perpendicular(d1, g)
    t_out[0] = s
    return n - par[6]


# ------------------------------------------------------------------------------- box
cdef inline void _to_box(const double* par, const double* x, double* o) noexcept nogil:
    """``o = R^T x``: world vector to box frame."""
    _set(o, par[6] * x[0] + par[9] * x[1] + par[12] * x[2],
         par[7] * x[0] + par[10] * x[1] + par[13] * x[2],
         par[8] * x[0] + par[11] * x[1] + par[14] * x[2])


cdef inline void _to_world(const double* par, const double* x, double* o) noexcept nogil:
    """``o = R x``: box-frame vector to world."""
    _set(o, par[6] * x[0] + par[7] * x[1] + par[8] * x[2],
         par[9] * x[0] + par[10] * x[1] + par[11] * x[2],
         par[12] * x[0] + par[13] * x[1] + par[14] * x[2])


cdef inline double _ratio01(double num, double den) noexcept nogil:
    """``fmax(fmin(num / den, 1), 0)`` with IEEE semantics at ``den = +-0``: inf, nan -> 0 or 1."""
    if den == 0.0:
        if num == 0.0:
            return 1.0
        return 1.0 if (num > 0.0) == (copysign(1.0, den) > 0.0) else 0.0
    return _clip01(num / den)


cdef double _box_point(const double* par, const double* p, double* g) noexcept nogil:
    cdef double v[3]
    cdef double q[3]
    cdef double d[3]
    cdef double o[3]
    cdef double gb[3]
    cdef int k
    _set(v, p[0] - par[0], p[1] - par[1], p[2] - par[2])
    _to_box(par, v, q)
    for k in range(3):
        d[k] = fabs(q[k]) - par[3 + k]
        o[k] = d[k] if d[k] > 0.0 else 0.0
    cdef double on = sqrt(_dot(o, o))
    cdef double dmax = d[0]
    if d[1] > dmax:
        dmax = d[1]
    if d[2] > dmax:
        dmax = d[2]
    if on > 0:
        for k in range(3):
            gb[k] = copysign(o[k], q[k]) / on
    else:  # inside or on the surface: the (first) nearest face
        k = 0
        if d[1] > d[k]:
            k = 1
        if d[2] > d[k]:
            k = 2
        _set(gb, 0.0, 0.0, 0.0)
        gb[k] = copysign(1.0, q[k])
    _to_world(par, gb, g)
    return on + (dmax if dmax < 0.0 else 0.0)


cdef inline double _box_slope(double t, const double* q, const double* v,
                              const double* h) noexcept nogil:
    """``Q'(t) / 2 = sum_k v_k copysign(max(|x_k(t)| - h_k, 0), x_k(t))``."""
    cdef double s = 0.0, xk, ok
    cdef int k
    for k in range(3):
        xk = t * v[k] + q[k]
        ok = fabs(xk) - h[k]
        s += copysign(ok if ok > 0.0 else 0.0, xk) * v[k]
    return s


cdef double _box_outside_t(const double* q, const double* v, const double* h) noexcept nogil:
    """Minimiser in [0, 1] of ``Q(t) = sum_k max(|x_k(t)| - h_k, 0)^2``."""
    # Q' is monotone and linear between the knots (0, 1, |x_k(t)| = h_k): the root
    # is bracketed by the last knot with Q' <= 0 and the first with Q' > 0, and
    # found by one exact linear interpolation
    cdef double tl = -INFINITY, tr = INFINITY, dl = -INFINITY, dr = INFINITY
    cdef double knot, dq
    cdef int i
    for i in range(8):
        if i == 0:
            knot = 0.0
        elif i == 1:
            knot = 1.0
        elif i < 5:
            knot = _ratio01(h[i - 2] - q[i - 2], v[i - 2])
        else:
            knot = _ratio01(-h[i - 5] - q[i - 5], v[i - 5])
        dq = _box_slope(knot, q, v, h)
        if dq > 0:
            if knot < tr:
                tr = knot
            if dq < dr:
                dr = dq
        else:
            if knot > tl:
                tl = knot
            if dq > dl:
                dl = dq
    if tl >= 0.0 and tr <= 1.0:  # bracketed: dl <= 0 < dr, so dr - dl > 0
        return _clip01(tl - dl * (tr - tl) / (dr - dl))
    return 1.0 if tl >= 0.0 else 0.0


cdef inline void _box_line(int j, const double* w, const double* u, const double* h,
                           double* alpha, double* beta) noexcept nogil:
    """Line ``j`` (0..5) of ``g(t) = max_j alpha_j + beta_j t``: rising (j < 3), then falling."""
    cdef int k = j % 3
    if j < 3:
        alpha[0] = w[k] - h[k]; beta[0] = u[k]
    else:
        alpha[0] = -w[k] - h[k]; beta[0] = -u[k]


cdef double _box_entering(const double* q, const double* v, const double* h, double* gb,
                          double* t_out) noexcept nogil:
    """Minimum on [0, 1] of ``g(t) = max_k |x_k(t)| - h_k``; ``gb`` its box-frame gradient."""
    # in oriented coordinates w_k + t u_k (u_k = |v_k|), g is the max of six lines;
    # an interior minimiser is a crossing of a rising and a falling line: the
    # candidates are 0, 1, the crossings x_k = 0 and, per pair of axes j < k,
    # the two rising/falling crossings
    cdef double sgn[3]
    cdef double w[3]
    cdef double u[3]
    cdef int k, i, j, c, ja, ka
    for k in range(3):
        sgn[k] = copysign(1.0, v[k])
        w[k] = sgn[k] * q[k]
        u[k] = fabs(v[k])
    cdef double gmin = INFINITY, ts = 0.0, cand, gv, e, ws, us, dh
    for i in range(11):  # the first smallest
        if i == 0:
            cand = 0.0
        elif i == 1:
            cand = 1.0
        elif i < 5:
            cand = _ratio01(-w[i - 2], u[i - 2])
        else:
            c = (i - 5) // 2  # axis pairs (0, 1), (0, 2), (1, 2)
            ja = 0 if c < 2 else 1
            ka = 1 if c == 0 else 2
            ws = w[ja] + w[ka]; us = u[ja] + u[ka]; dh = h[ja] - h[ka]
            cand = _ratio01(-(ws + dh), us) if (i - 5) % 2 == 0 else _ratio01(dh - ws, us)
        gv = fabs(cand * u[0] + w[0]) - h[0]
        for k in range(1, 3):
            e = fabs(cand * u[k] + w[k]) - h[k]
            if e > gv:
                gv = e
        if gv < gmin:
            gmin = gv; ts = cand
    # gradient: dual weights on the active lines of steepest descent and ascent
    # along the segment, making the t-derivative vanish
    cdef double scale = 0.0, hmax = 0.0, umax = 0.0
    for k in range(3):
        if fabs(w[k]) > scale:
            scale = fabs(w[k])
        if h[k] > hmax:
            hmax = h[k]
        if u[k] > umax:
            umax = u[k]
    cdef double floor = gmin - 1e-12 * (scale + hmax + umax)
    cdef int jmin = 0, jmax = 0
    cdef double bmin = INFINITY, bmax = -INFINITY, alpha, beta
    for j in range(6):
        _box_line(j, w, u, h, &alpha, &beta)
        if alpha + beta * ts >= floor:
            if beta < bmin:
                jmin = j; bmin = beta
            if beta > bmax:
                jmax = j; bmax = beta
    cdef double spread = bmax - bmin if bmax > bmin else 1.0
    cdef double wmin = 1.0 if bmin >= 0 else (0.0 if bmax <= 0 else bmax / spread)
    cdef double lmin = sgn[jmin % 3] if jmin < 3 else -sgn[jmin % 3]  # d(line)/dx_k
    cdef double lmax = sgn[jmax % 3] if jmax < 3 else -sgn[jmax % 3]
    _set(gb, 0.0, 0.0, 0.0)
    gb[jmin % 3] = wmin * lmin
    gb[jmax % 3] += (1.0 - wmin) * lmax
    t_out[0] = ts
    return gmin


cdef double _box_segment(const double* par, const double* a, const double* b, double* g,
                         double* t_out) noexcept nogil:
    cdef double h[3]
    cdef double x[3]
    cdef double q[3]
    cdef double v[3]
    cdef double o[3]
    cdef double gb[3]
    cdef int k
    _set(h, par[3], par[4], par[5])
    _set(x, a[0] - par[0], a[1] - par[1], a[2] - par[2])
    _to_box(par, x, q)
    _set(x, b[0] - a[0], b[1] - a[1], b[2] - a[2])
    _to_box(par, x, v)
    cdef double t = _box_outside_t(q, v, h)
    for k in range(3):
        x[k] = q[k] + t * v[k]
        o[k] = fabs(x[k]) - h[k]
        if o[k] < 0.0:
            o[k] = 0.0
    cdef double dist = sqrt(_dot(o, o))
    if dist == 0.0:  # the segment enters the box
        dist = _box_entering(q, v, h, gb, &t)
    else:
        for k in range(3):
            gb[k] = copysign(o[k], x[k]) / dist
    _to_world(par, gb, g)
    t_out[0] = t
    return dist


# ---------------------------------------------------------------- per pair, by kind
cdef double _segment(int64_t kind, const double* par, const double* a, const double* b,
                     double* g, double* t) noexcept nogil:
    """Signed distance of segment ``a``-``b``, gradient ``g`` at the minimiser ``t``; NaN if unknown."""
    if kind == K_SPHERE:
        return _sphere_segment(par, a, b, g, t)
    if kind == K_CAPSULE:
        return _capsule_segment(par, a, b, g, t)
    if kind == K_BOX:
        return _box_segment(par, a, b, g, t)
    _set(g, NAN, NAN, NAN)
    t[0] = NAN
    return NAN


cdef double _point(int64_t kind, const double* par, const double* p, double* g) noexcept nogil:
    """Signed distance of point ``p`` and its unit gradient ``g``; NaN if ``kind`` is unknown."""
    if kind == K_SPHERE:
        return _sphere_point(par, p, g)
    if kind == K_CAPSULE:
        return _capsule_point(par, p, g)
    if kind == K_BOX:
        return _box_point(par, p, g)
    _set(g, NAN, NAN, NAN)
    return NAN


cdef inline bint _known(int64_t kind) noexcept nogil:
    return kind == K_SPHERE or kind == K_CAPSULE or kind == K_BOX


# ---------------------------------------------------------------- checks of the arguments
cdef int _check_rows(str name, Py_ssize_t got, Py_ssize_t want) except -1:
    if got != want:
        raise ValueError(f"{name}: expected {want} rows, got {got}")
    return 0


cdef int _check_params(int64_t kind, Py_ssize_t size) except -1:
    if _known(kind) and size < KIND_SIZES[kind]:
        raise ValueError(f"params: expected >= {KIND_SIZES[kind]} values, got {size}")
    return 0


cdef int _check_packed(const int64_t[::1] kinds, const double[:, ::1] params) except -1:
    _check_rows("params", params.shape[0], kinds.shape[0])
    if params.shape[1] != K_SIZE:
        raise ValueError(f"params: expected {K_SIZE} columns, got {params.shape[1]}")
    return 0


# -------------------------------------------------------------------- batch entry points
def point_distances(int64_t kind, const double[::1] params, const double[:, ::1] p,
                    double[::1] dist, double[:, ::1] grad):
    """Signed distances of points to one obstacle, with their unit gradients.

    Parameters
    ----------
    kind : int
        ``SPHERE``, ``CAPSULE`` or ``BOX``.
    params : array, shape (>= 4, 7 or 15,)
        The obstacle's parameters (module docstring).
    p : array, shape (m, 3)
        Points, world frame.
    dist : array, shape (m,)
        Output: signed distances (negative inside).
    grad : array, shape (m, 3)
        Output: gradients with respect to the point.

    Returns
    -------
    int
        ``STATUS_OK``, or ``STATUS_UNKNOWN_KIND`` (outputs NaN).
    """
    cdef Py_ssize_t m = p.shape[0], i
    _check_params(kind, params.shape[0])
    _check_rows("dist", dist.shape[0], m)
    _check_rows("grad", grad.shape[0], m)
    with nogil:
        for i in range(m):
            dist[i] = _point(kind, &params[0], &p[i, 0], &grad[i, 0])
    return STATUS_OK if _known(kind) else STATUS_UNKNOWN_KIND


def segment_distances(int64_t kind, const double[::1] params, const double[:, ::1] a,
                      const double[:, ::1] b, double[::1] dist, double[:, ::1] grad_a,
                      double[:, ::1] grad_b):
    """Signed distances of segments ``a[i]``-``b[i]`` to one obstacle, with end-point gradients.

    Parameters
    ----------
    kind, params
        As :func:`point_distances`.
    a, b : arrays, shape (m, 3)
        End points, world frame.
    dist : array, shape (m,)
        Output: signed distances (the minimum over the segment).
    grad_a, grad_b : arrays, shape (m, 3)
        Output: gradients with respect to ``a`` and ``b``, ``(1 - t*) g`` and
        ``t* g``, ``g`` the point gradient at the minimiser ``a + t* (b - a)``.

    Returns
    -------
    int
        ``STATUS_OK``, or ``STATUS_UNKNOWN_KIND`` (outputs NaN).
    """
    cdef Py_ssize_t m = a.shape[0], i
    cdef double g[3]
    cdef double t
    cdef int c
    _check_params(kind, params.shape[0])
    for name, got in (("b", b.shape[0]), ("dist", dist.shape[0]), ("grad_a", grad_a.shape[0]),
                      ("grad_b", grad_b.shape[0])):
        _check_rows(name, got, m)
    with nogil:
        for i in range(m):
            dist[i] = _segment(kind, &params[0], &a[i, 0], &b[i, 0], g, &t)
            for c in range(3):
                grad_a[i, c] = (1.0 - t) * g[c]
                grad_b[i, c] = t * g[c]
    return STATUS_OK if _known(kind) else STATUS_UNKNOWN_KIND


def packed_segment_distances(const int64_t[::1] kinds, const double[:, ::1] params,
                             const double[:, ::1] a, const double[:, ::1] b,
                             double[:, ::1] dist, double[:, :, ::1] grad_a,
                             double[:, :, ::1] grad_b):
    """Signed distances of segments to each of ``k`` packed obstacles, with gradients.

    Parameters
    ----------
    kinds : array of int64, shape (k,)
    params : array, shape (k, PARAM_SIZE)
        The packed obstacles (module docstring).
    a, b : arrays, shape (m, 3)
        End points, world frame.
    dist : array, shape (k, m)
        Output: ``dist[j, i]``, segment ``i`` to obstacle ``j``.
    grad_a, grad_b : arrays, shape (k, m, 3)
        Output: the gradients with respect to ``a`` and ``b`` (as
        :func:`segment_distances`).

    Returns
    -------
    int
        Index of the first obstacle of an unknown kind (its outputs NaN), or -1.
    """
    cdef Py_ssize_t k = kinds.shape[0], m = a.shape[0], j, i, first = -1
    cdef double g[3]
    cdef double t
    cdef int c
    _check_packed(kinds, params)
    _check_rows("b", b.shape[0], m)
    for name, got in (("dist", dist.shape[0]), ("grad_a", grad_a.shape[0]),
                      ("grad_b", grad_b.shape[0])):
        _check_rows(name, got, k)
    for name, got in (("dist", dist.shape[1]), ("grad_a", grad_a.shape[1]),
                      ("grad_b", grad_b.shape[1])):
        _check_rows(name + " (segments)", got, m)
    with nogil:
        for j in range(k):
            if first < 0 and not _known(kinds[j]):
                first = j
            for i in range(m):
                dist[j, i] = _segment(kinds[j], &params[j, 0], &a[i, 0], &b[i, 0], g, &t)
                for c in range(3):
                    grad_a[j, i, c] = (1.0 - t) * g[c]
                    grad_b[j, i, c] = t * g[c]
    return first


def segment_minimisers(int64_t kind, const double[::1] params, const double[:, ::1] a,
                       const double[:, ::1] b, double[::1] dist, double[:, ::1] grad,
                       double[::1] t):
    """:func:`segment_distances` with the point gradient and the minimiser instead.

    Parameters
    ----------
    kind, params, a, b, dist
        As :func:`segment_distances`.
    grad : array, shape (m, 3)
        Output: the point-distance gradient ``g`` at the minimiser.
    t : array, shape (m,)
        Output: the minimiser's parameter ``t*`` in [0, 1] (the point
        ``a + t* (b - a)``).

    Returns
    -------
    int
        ``STATUS_OK``, or ``STATUS_UNKNOWN_KIND`` (outputs NaN).
    """
    cdef Py_ssize_t m = a.shape[0], i
    _check_params(kind, params.shape[0])
    for name, got in (("b", b.shape[0]), ("dist", dist.shape[0]), ("grad", grad.shape[0]),
                      ("t", t.shape[0])):
        _check_rows(name, got, m)
    with nogil:
        for i in range(m):
            dist[i] = _segment(kind, &params[0], &a[i, 0], &b[i, 0], &grad[i, 0], &t[i])
    return STATUS_OK if _known(kind) else STATUS_UNKNOWN_KIND


# ------------------------------------------------------------- members x obstacles (the check)
cdef inline bint _takes_min(double v, double best) noexcept nogil:
    """Whether ``v`` replaces ``best`` in a running numpy-style minimum (NaN wins, first kept)."""
    return best == best and (v < best or v != v)


cdef (double, Py_ssize_t) _minima(const double[:, ::1] clear, double[::1] per_member,
                                  double[::1] per_obstacle) noexcept nogil:
    """Column and row minima of ``clear`` (k, m), and its minimum with the flat index of it."""
    cdef Py_ssize_t k = clear.shape[0], m = clear.shape[1], b, e, worst = -1
    cdef double v, best = INFINITY
    for e in range(m):
        per_member[e] = INFINITY
    for b in range(k):
        per_obstacle[b] = clear[b, 0] if m > 0 else INFINITY
        for e in range(m):
            v = clear[b, e]
            if b == 0 or _takes_min(v, per_member[e]):
                per_member[e] = v
            if _takes_min(v, per_obstacle[b]):
                per_obstacle[b] = v
            if worst < 0 or _takes_min(v, best):
                best = v; worst = b * m + e
    return best, worst


cdef int _check_minima(Py_ssize_t k, Py_ssize_t m, double[::1] per_member,
                       double[::1] per_obstacle) except -1:
    _check_rows("per_member", per_member.shape[0], m)
    _check_rows("per_obstacle", per_obstacle.shape[0], k)
    return 0


cdef void _pair_clearances(const double[:, ::1] points, const int64_t[:, ::1] ends,
                           const int64_t[::1] kinds, const double[:, ::1] params, double radius,
                           double[:, ::1] clear) noexcept nogil:
    """``clear[b, e]``: distance of member ``e`` (rows ``ends[e]`` of ``points``) to ``b``, minus ``radius``."""
    cdef Py_ssize_t b, e
    cdef double g[3]
    cdef double t
    for b in range(kinds.shape[0]):
        for e in range(ends.shape[0]):
            clear[b, e] = _segment(kinds[b], &params[b, 0], &points[ends[e, 0], 0],
                                   &points[ends[e, 1], 0], g, &t) - radius


def clearance_minima(const double[:, ::1] clear, double[::1] per_member,
                     double[::1] per_obstacle):
    """Per member, per obstacle and overall minima of a clearance matrix, as numpy's.

    A minimum is NaN if any of its entries is, and the index of the overall
    minimum is the first one in row-major order (the first NaN, if any), as
    ``np.min`` and ``np.argmin``.

    Parameters
    ----------
    clear : array, shape (k, m)
        ``clear[b, e]``: clearance of member ``e`` to obstacle ``b``.
    per_member : array, shape (m,)
        Output: minimum over the obstacles (``+inf`` for ``k = 0``).
    per_obstacle : array, shape (k,)
        Output: minimum over the members (``+inf`` for ``m = 0``).

    Returns
    -------
    (float, int)
        The smallest entry (``+inf`` without entries) and its flat index (-1
        without entries).
    """
    _check_minima(clear.shape[0], clear.shape[1], per_member, per_obstacle)
    with nogil:
        best, worst = _minima(clear, per_member, per_obstacle)
    return best, worst


def member_clearances(const double[:, ::1] points, const int64_t[:, ::1] ends,
                      const int64_t[::1] kinds, const double[:, ::1] params, double radius,
                      double[:, ::1] clear, double[::1] per_member, double[::1] per_obstacle):
    """Clearance of every member to every packed obstacle, and its minima.

    ``clear[b, e]`` is the signed distance of the segment
    ``points[ends[e, 0]]``-``points[ends[e, 1]]`` to obstacle ``b``, minus
    ``radius``: every pair, no screening. Then :func:`clearance_minima`.

    Parameters
    ----------
    points : array, shape (p, 3)
        The joints, world frame.
    ends : array of int64, shape (m, 2)
        Row indices into ``points`` of each member's end points.
    kinds, params : arrays, shapes (k,) int64 and (k, PARAM_SIZE)
        The packed obstacles.
    radius : float
        Subtracted from every distance (the members' radius).
    clear : array, shape (k, m)
        Output: the clearances (NaN for an obstacle of an unknown kind).
    per_member, per_obstacle : arrays, shapes (m,), (k,)
        Outputs, as :func:`clearance_minima`.

    Returns
    -------
    (float, int)
        As :func:`clearance_minima`.
    """
    cdef Py_ssize_t k = kinds.shape[0], m = ends.shape[0], npt = points.shape[0], e
    _check_packed(kinds, params)
    _check_rows("clear", clear.shape[0], k)
    _check_rows("clear (members)", clear.shape[1], m)
    _check_minima(k, m, per_member, per_obstacle)
    if ends.shape[1] != 2:
        raise ValueError(f"ends: expected 2 columns, got {ends.shape[1]}")
    for e in range(m):
        if not (0 <= ends[e, 0] < npt and 0 <= ends[e, 1] < npt):
            raise ValueError(f"ends: row {e} indexes outside the {npt} points")
    with nogil:
        _pair_clearances(points, ends, kinds, params, radius, clear)
        best, worst = _minima(clear, per_member, per_obstacle)
    return best, worst
