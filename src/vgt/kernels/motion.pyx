# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Motion planning kernels: time-optimal path parameterisation by reachability analysis.

*TOPP-RA* (Pham & Pham, "A new approach to time-optimal path parameterization
based on reachability analysis", IEEE T-RO 34(3), 2018). A path ``q(s)`` with
derivatives ``q'(s)``, ``q''(s)`` known at grid points ``s_0 < ... < s_N`` is
timed with the variables ``x_i = s'^2`` at ``s_i`` and ``u_i = s''`` on
``[s_i, s_{i+1}]`` (constant), so ``x_{i+1} = x_i + 2 Delta_i u_i``. Stage
``i`` has the constraints

- velocity: ``0 <= x_i <= min_j (v_ij / |q'_j(s_i)|)^2``;
- acceleration, *interpolated* (the first-order scheme of the paper and the
  ``toppra`` package's default for joint accelerations): at both ends of the
  stage, ``|q'_j(s_i) u + q''_j(s_i) x_i| <= a_j`` and
  ``|q'_j(s_{i+1}) u + q''_j(s_{i+1}) (x_i + 2 Delta_i u)| <= a_j``.

The controllable sets ``K_i`` (the ``x_i`` from which the rest of the path can
be timed to stop at ``s_N``) are computed backwards from ``K_N = {0}``: ``K_i``
is the projection on ``x`` of the stage's polygon in ``(u, x)`` with
``x + 2 Delta_i u`` in ``K_{i+1}``. The projection's two ends are the two
linear programmes ``max x`` and ``min x`` over that polygon, each solved
exactly by Seidel's randomised incremental algorithm in the plane (expected
time linear in the rows; the rows in one fixed pseudo-random order, inside a
box that holds the polygon: ``0 <= x <= x_max`` and the ``u`` those and
``K_{i+1}`` allow). Where the velocity rows give no ``x_max`` the projection
is Fourier-Motzkin elimination of ``u`` instead (each pair of an upper and a
lower bound of ``u`` gives one bound of ``x``; rows free of ``u`` bound ``x``
directly; quadratic in the rows). The forward pass
from ``x_0 = 0`` takes at each stage the largest ``u`` that keeps the stage's
rows and ``x_{i+1}`` in ``K_{i+1}``: the time-optimal profile.

*The dense rate check* of a timed path (:func:`rate_ratios`, and
:func:`cubic_rate_ratios` for a piecewise cubic path, whose derivatives it
evaluates itself): per sample, the largest velocity, acceleration and jerk
over their limits, in one pass over the coordinates.

*Capped margins of many configurations* (:func:`capped_sample_margins`): per
configuration the chain's forward kinematics from the cold start, its
joints, the signed distance of every given member to every obstacle (the
cdef cores of ``kinematics`` and ``distance``), and per obstacle
``min(min_e d - radius - need, cap)``: the values of the detour planners'
sampled constraints in one call.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, fmax, fmin, sqrt
from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc

from .distance cimport _check_packed, _minima, _pair_clearances
from .kinematics cimport _chain_fk_one, _chain_joints_one, _check_p

cdef enum:
    _OK = 0
    _EMPTY_SET = 1
    _START = 2
    _FORWARD = 3

#: Status codes of :func:`reachability_profile`.
PROFILE_OK = _OK
PROFILE_EMPTY_SET = _EMPTY_SET  # a controllable set is empty: no timing within the limits
PROFILE_START = _START  # the start (rest) is not controllable
PROFILE_FORWARD = _FORWARD  # the forward pass found no admissible step (numerical)

cdef double _TINY = 1e-12  # |coefficient of u| below this times the row's scale: a row free of u


cdef Py_ssize_t _stage_rows(const double[::1] grid, const double[:, ::1] q1,
                            const double[:, ::1] q2, const double[::1] amax,
                            const double[:, ::1] vlim, Py_ssize_t i, double klo, double khi,
                            double* c, double* d, double* e) noexcept nogil:
    """Rows ``c u + d x <= e`` of stage ``i`` with ``x + 2 Delta u`` in ``[klo, khi]``."""
    cdef Py_ssize_t j, r = 0, dof = q1.shape[1]
    cdef double delta = grid[i + 1] - grid[i], xmax = INFINITY, v, cu, dx
    for j in range(dof):
        if amax[j] < INFINITY:
            cu = q1[i, j]
            dx = q2[i, j]
            c[r] = cu
            d[r] = dx
            e[r] = amax[j]
            c[r + 1] = -cu
            d[r + 1] = -dx
            e[r + 1] = amax[j]
            cu = q1[i + 1, j] + 2.0 * delta * q2[i + 1, j]
            dx = q2[i + 1, j]
            c[r + 2] = cu
            d[r + 2] = dx
            e[r + 2] = amax[j]
            c[r + 3] = -cu
            d[r + 3] = -dx
            e[r + 3] = amax[j]
            r += 4
        if fabs(q1[i, j]) > 0.0:
            v = vlim[i, j] / fabs(q1[i, j])
            if v * v < xmax:
                xmax = v * v
    c[r] = 0.0
    d[r] = -1.0
    e[r] = 0.0
    r += 1
    if xmax < INFINITY:
        c[r] = 0.0
        d[r] = 1.0
        e[r] = xmax
        r += 1
    c[r] = 2.0 * delta
    d[r] = 1.0
    e[r] = khi
    c[r + 1] = -2.0 * delta
    d[r + 1] = -1.0
    e[r + 1] = -klo
    return r + 2


cdef double _stage_xmax(const double* c, const double* d, const double* e,
                        Py_ssize_t rows) noexcept nogil:
    """The velocity bound ``x <= x_max`` of :func:`_stage_rows`'s rows (``inf`` without one)."""
    # _stage_rows writes x >= 0, then x <= x_max if finite, then the two K rows, last
    if rows >= 4 and c[rows - 3] == 0.0 and d[rows - 3] == 1.0:
        return e[rows - 3]
    return INFINITY


cdef void _project(Py_ssize_t rows, const double* c, const double* d, const double* e,
                   double* lo, double* hi) noexcept nogil:
    """The interval ``[lo, hi]`` of ``x`` for which some ``u`` meets every row (Fourier-Motzkin)."""
    cdef Py_ssize_t p, m
    cdef double scale, a, b, cp, cm
    lo[0] = -INFINITY
    hi[0] = INFINITY
    for p in range(rows):
        scale = fabs(c[p]) + fabs(d[p])
        if fabs(c[p]) <= _TINY * scale:  # free of u: d x <= e
            if d[p] > 0.0:
                hi[0] = e[p] / d[p] if e[p] / d[p] < hi[0] else hi[0]
            elif d[p] < 0.0:
                lo[0] = e[p] / d[p] if e[p] / d[p] > lo[0] else lo[0]
            elif e[p] < 0.0:
                lo[0] = INFINITY
            continue
        if c[p] < 0.0:
            continue
        cp = c[p]
        for m in range(rows):
            scale = fabs(c[m]) + fabs(d[m])
            if c[m] >= -_TINY * scale:
                continue
            cm = c[m]
            # u <= (e_p - d_p x) / c_p and u >= (e_m - d_m x) / c_m
            a = d[p] / cp - d[m] / cm
            b = e[p] / cp - e[m] / cm
            if a > 0.0:
                hi[0] = b / a if b / a < hi[0] else hi[0]
            elif a < 0.0:
                lo[0] = b / a if b / a > lo[0] else lo[0]
            elif b < 0.0:
                lo[0] = INFINITY


cdef bint _seidel_max(Py_ssize_t rows, const double* c, const double* d, const double* e,
                      const Py_ssize_t* order, Py_ssize_t size, double sign, double ubox,
                      double xbox, double* best) noexcept nogil:
    """``max sign x`` over ``c u + d x <= e`` within ``|u| <= ubox``, ``|x| <= xbox`` (Seidel).

    The rows must be scaled to unit ``(c, d)``. ``order`` is a permutation of
    ``0 .. size - 1`` (entries ``>= rows`` are skipped). Returns False where
    the rows are infeasible; ``best`` gets the optimal ``x``.
    """
    cdef Py_ssize_t k, j, p, q
    cdef double vu = 0.0, vx = sign * xbox, pu, px, du, dx, lo, hi, a, b, t, tol
    for k in range(size):
        p = order[k]
        if p >= rows:
            continue
        tol = 1e-12 * (1.0 + fabs(e[p]))
        if c[p] * vu + d[p] * vx <= e[p] + tol:
            continue
        # the optimum is on the line c u + d x = e: p0 + t (du, dx)
        pu = e[p] * c[p]
        px = e[p] * d[p]
        du = -d[p]
        dx = c[p]
        lo = -INFINITY
        hi = INFINITY
        # the box: |pu + t du| <= ubox, |px + t dx| <= xbox
        if fabs(du) > 1e-15:
            a = (ubox - pu) / du
            b = (-ubox - pu) / du
            lo = fmax(lo, a if a < b else b)
            hi = fmin(hi, a if a > b else b)
        elif fabs(pu) > ubox:
            return False
        if fabs(dx) > 1e-15:
            a = (xbox - px) / dx
            b = (-xbox - px) / dx
            lo = fmax(lo, a if a < b else b)
            hi = fmin(hi, a if a > b else b)
        elif fabs(px) > xbox:
            return False
        for j in range(k):
            q = order[j]
            if q >= rows:
                continue
            a = c[q] * du + d[q] * dx
            b = e[q] - c[q] * pu - d[q] * px
            if fabs(a) <= 1e-13:  # parallel: the whole line is in or out of it
                # out of a row facing the other way: the two exclude each other; out of one
                # facing the same way only by rounding (the optimum met it, and broke row p)
                if c[q] * c[p] + d[q] * d[p] < 0.0 and b < -1e-12 * (1.0 + fabs(e[q])):
                    return False
                continue
            t = b / a
            if a > 0.0:
                hi = t if t < hi else hi
            else:
                lo = t if t > lo else lo
        if lo > hi:
            if lo - hi > 1e-12 * (1.0 + fabs(lo) + fabs(hi)):
                return False
            hi = lo
        if sign * dx > 0.0:
            t = hi
        elif sign * dx < 0.0:
            t = lo
        else:
            t = lo
        vu = pu + t * du
        vx = px + t * dx
    best[0] = vx
    return True


cdef bint _project_seidel(Py_ssize_t rows, double* c, double* d, double* e,
                          const Py_ssize_t* order, Py_ssize_t size, double ubox, double xbox,
                          double* lo, double* hi) noexcept nogil:
    """:func:`_project` by two planar LPs (:func:`_seidel_max`); the rows are scaled in place."""
    cdef Py_ssize_t p
    cdef double norm
    for p in range(rows):
        norm = sqrt(c[p] * c[p] + d[p] * d[p])
        if norm > 0.0:
            c[p] /= norm
            d[p] /= norm
            e[p] /= norm
        elif e[p] < 0.0:
            return False
    if not _seidel_max(rows, c, d, e, order, size, 1.0, ubox, xbox, hi):
        return False
    if not _seidel_max(rows, c, d, e, order, size, -1.0, ubox, xbox, lo):
        return False
    return True


cdef double _largest_u(Py_ssize_t rows, const double* c, const double* d, const double* e,
                       double x, double* least) noexcept nogil:
    """The largest ``u`` the rows allow at ``x`` (``least`` gets the smallest)."""
    cdef Py_ssize_t r
    cdef double top = INFINITY, bottom = -INFINITY, scale, v
    for r in range(rows):
        scale = fabs(c[r]) + fabs(d[r])
        if fabs(c[r]) <= _TINY * scale:
            continue
        v = (e[r] - d[r] * x) / c[r]
        if c[r] > 0.0:
            top = v if v < top else top
        else:
            bottom = v if v > bottom else bottom
    least[0] = bottom
    return top


def reachability_profile(const double[::1] grid, const double[:, ::1] q1,
                         const double[:, ::1] q2, const double[:, ::1] vlim,
                         const double[::1] amax, double[::1] sd, double[:, ::1] sets):
    """The time-optimal rest-to-rest path velocity ``s'`` at the grid points (TOPP-RA).

    Parameters
    ----------
    grid : array, shape (N + 1,)
        Increasing path parameters ``s_i``.
    q1, q2 : array, shape (N + 1, d)
        ``q'(s_i)`` and ``q''(s_i)`` (coordinate per unit ``s``, per unit ``s^2``).
    vlim : array, shape (N + 1, d)
        Velocity limit of each coordinate at each grid point (``inf``: none).
    amax : array, shape (d,)
        Acceleration limits (``inf``: none).
    sd : array, shape (N + 1,)
        Output: ``s'`` at the grid points (``s'_0 = s'_N = 0``).
    sets : array, shape (N + 1, 2)
        Output: the controllable sets ``K_i`` of ``s'^2`` (lower, upper).

    Returns
    -------
    int
        ``PROFILE_OK``; ``PROFILE_EMPTY_SET`` (no timing within the limits),
        ``PROFILE_START`` or ``PROFILE_FORWARD``: ``sd`` is then undefined.
    """
    cdef Py_ssize_t n = grid.shape[0] - 1, dof = q1.shape[1], i, rows
    cdef Py_ssize_t size = 4 * dof + 6
    cdef double lo, hi, x, u, least, tol, delta
    cdef int status = _OK
    if (q1.shape[0] != n + 1 or q2.shape[0] != n + 1 or vlim.shape[0] != n + 1
            or q2.shape[1] != dof or vlim.shape[1] != dof or amax.shape[0] != dof
            or sd.shape[0] != n + 1 or sets.shape[0] != n + 1 or sets.shape[1] != 2 or n < 1):
        raise ValueError("reachability_profile: inconsistent shapes")
    cdef double* c = <double*>malloc(3 * size * sizeof(double))
    if c == NULL:
        raise MemoryError()
    cdef double* d = c + size
    cdef double* e = c + 2 * size
    cdef Py_ssize_t* order = <Py_ssize_t*>malloc(size * sizeof(Py_ssize_t))
    cdef Py_ssize_t swap, k
    cdef unsigned long long seed = 88172645463325252ULL
    cdef double xmax, ubox
    if order == NULL:
        free(c)
        raise MemoryError()
    for k in range(size):  # a fixed pseudo-random order of the rows (Fisher-Yates, xorshift)
        order[k] = k
    for k in range(size - 1, 0, -1):
        seed ^= seed << 13
        seed ^= seed >> 7
        seed ^= seed << 17
        swap = <Py_ssize_t>(seed % <unsigned long long>(k + 1))
        order[k], order[swap] = order[swap], order[k]
    try:
        with nogil:
            sets[n, 0] = 0.0
            sets[n, 1] = 0.0
            for i in range(n - 1, -1, -1):
                rows = _stage_rows(grid, q1, q2, amax, vlim, i, sets[i + 1, 0], sets[i + 1, 1],
                                   c, d, e)
                xmax = _stage_xmax(c, d, e, rows)
                if xmax < INFINITY:
                    delta = grid[i + 1] - grid[i]
                    ubox = 2.0 * fmax(fabs(sets[i + 1, 0] - xmax), fabs(sets[i + 1, 1])) / (
                        2.0 * delta) + 1.0
                    if not _project_seidel(rows, c, d, e, order, size, ubox, 2.0 * xmax + 1.0,
                                           &lo, &hi):
                        status = _EMPTY_SET
                        break
                else:
                    _project(rows, c, d, e, &lo, &hi)
                lo = 0.0 if lo < 0.0 else lo
                tol = 1e-12 * (1.0 + fabs(hi))
                if lo > hi + tol:
                    status = _EMPTY_SET
                    break
                sets[i, 0] = lo
                sets[i, 1] = hi if hi > lo else lo
            if status == _OK and sets[0, 0] > 1e-12 * (1.0 + sets[0, 1]):
                status = _START
            x = 0.0
            sd[0] = 0.0
            if status == _OK:
                for i in range(n):
                    delta = grid[i + 1] - grid[i]
                    rows = _stage_rows(grid, q1, q2, amax, vlim, i, sets[i + 1, 0],
                                       sets[i + 1, 1], c, d, e)
                    u = _largest_u(rows, c, d, e, x, &least)
                    tol = 1e-9 * (1.0 + fabs(u) + fabs(least))
                    if not (u >= least - tol) or u == INFINITY:
                        status = _FORWARD
                        break
                    x = x + 2.0 * delta * u
                    # rounding: keep x in the controllable set it was aimed at
                    x = sets[i + 1, 1] if x > sets[i + 1, 1] else x
                    x = sets[i + 1, 0] if x < sets[i + 1, 0] else x
                    sd[i + 1] = sqrt(x)
    finally:
        free(c)
        free(order)
    return status


cdef inline void _ratios(double q1, double q2, double q3, double s1, double s2, double s3,
                         const double* inv, double* acc) noexcept nogil:
    """Raise ``acc`` (4,) to one coordinate's ``|rate| / limit`` (:func:`rate_ratios`).

    ``inv``: that coordinate's ``1 / vmax, 1 / amax, 1 / jmax``.
    """
    cdef double x, bend = q3 * s1 * s1 * s1 + 3.0 * q2 * s1 * s2
    x = fabs(q1 * s1) * inv[0]
    acc[0] = x if x > acc[0] else acc[0]
    x = fabs(q2 * s1 * s1 + q1 * s2) * inv[1]
    acc[1] = x if x > acc[1] else acc[1]
    x = fabs(bend + q1 * s3) * inv[2]
    acc[2] = x if x > acc[2] else acc[2]
    x = fabs(bend) * inv[2]
    acc[3] = x if x > acc[3] else acc[3]


cdef double* _inverse_limits(const double[::1] vmax, const double[::1] amax,
                             const double[::1] jmax) except NULL:
    """``1 / limit`` of each coordinate, (d, 3) row-major, for :func:`_ratios` (free it)."""
    cdef Py_ssize_t d = vmax.shape[0], j
    cdef double* inv = <double*>malloc(3 * (d if d > 0 else 1) * sizeof(double))
    if inv == NULL:
        raise MemoryError()
    for j in range(d):
        inv[3 * j] = 1.0 / vmax[j]
        inv[3 * j + 1] = 1.0 / amax[j]
        inv[3 * j + 2] = 1.0 / jmax[j]
    return inv


def rate_ratios(const double[:, ::1] q1, const double[:, ::1] q2, const double[:, ::1] q3,
                const double[::1] sd, const double[::1] sdd, const double[::1] sddd,
                const double[::1] vmax, const double[::1] amax, const double[::1] jmax,
                double[:, ::1] out):
    """Per sample, the largest actuator rate over its limit along a timed path.

    With ``q1, q2, q3`` the path's derivatives at the samples and ``sd, sdd,
    sddd`` the timing's first three, the rates are ``q1 sd``, ``q2 sd^2 + q1
    sdd`` and ``q3 sd^3 + 3 q2 sd sdd + q1 sddd`` (its first two terms: the
    bends' jerk, which no smoothing window reduces).

    Parameters
    ----------
    q1, q2, q3 : arrays, shape (k, d)
    sd, sdd, sddd : arrays, shape (k,)
    vmax, amax, jmax : arrays, shape (d,)
        Limits (``inf``: none).
    out : array, shape (k, 4)
        Output: per sample the largest ``|rate| / limit`` over the
        coordinates, of the velocity, the acceleration, the jerk and the
        bends' jerk.
    """
    cdef Py_ssize_t k = q1.shape[0], d = q1.shape[1], i, j
    cdef double acc[4]
    cdef double* inv
    if (q2.shape[0] != k or q3.shape[0] != k or q2.shape[1] != d or q3.shape[1] != d
            or sd.shape[0] != k or sdd.shape[0] != k or sddd.shape[0] != k
            or vmax.shape[0] != d or amax.shape[0] != d or jmax.shape[0] != d
            or out.shape[0] != k or out.shape[1] != 4):
        raise ValueError("rate_ratios: inconsistent shapes")
    inv = _inverse_limits(vmax, amax, jmax)
    with nogil:
        for i in range(k):
            acc[0] = acc[1] = acc[2] = acc[3] = 0.0
            for j in range(d):
                _ratios(q1[i, j], q2[i, j], q3[i, j], sd[i], sdd[i], sddd[i], inv + 3 * j, acc)
            for j in range(4):
                out[i, j] = acc[j]
    free(inv)


def cubic_rate_ratios(const double[::1] breaks, const double[:, :, ::1] coeffs,
                      const double[::1] s, const double[::1] sd, const double[::1] sdd,
                      const double[::1] sddd, const double[::1] vmax, const double[::1] amax,
                      const double[::1] jmax, double[:, ::1] out):
    """:func:`rate_ratios` of a piecewise cubic path, its derivatives evaluated here.

    Parameters
    ----------
    breaks : array, shape (K + 1,)
        Increasing breakpoints of the path.
    coeffs : array, shape (4, K, d)
        The pieces in ``scipy.interpolate.PPoly``'s layout: on piece ``p``,
        ``q(s) = sum_m coeffs[m, p] (s - breaks[p])^(3 - m)``.
    s : array, shape (k,)
        Path parameters of the samples (clipped to the breaks).
    sd, sdd, sddd, vmax, amax, jmax, out
        As :func:`rate_ratios`.
    """
    cdef Py_ssize_t k = s.shape[0], npiece = coeffs.shape[1], d = coeffs.shape[2], i, j, lo, hi, mid
    cdef double x, h, c0, c1, c2
    cdef double acc[4]
    cdef double* inv
    if (coeffs.shape[0] != 4 or breaks.shape[0] != npiece + 1 or npiece < 1
            or sd.shape[0] != k or sdd.shape[0] != k or sddd.shape[0] != k
            or vmax.shape[0] != d or amax.shape[0] != d or jmax.shape[0] != d
            or out.shape[0] != k or out.shape[1] != 4):
        raise ValueError("cubic_rate_ratios: inconsistent shapes")
    inv = _inverse_limits(vmax, amax, jmax)
    with nogil:
        for i in range(k):
            x = fmin(fmax(s[i], breaks[0]), breaks[npiece])
            lo = 0
            hi = npiece - 1
            while lo < hi:  # the last piece whose start is at most x
                mid = (lo + hi + 1) // 2
                if breaks[mid] <= x:
                    lo = mid
                else:
                    hi = mid - 1
            h = x - breaks[lo]
            acc[0] = acc[1] = acc[2] = acc[3] = 0.0
            for j in range(d):
                c0 = coeffs[0, lo, j]
                c1 = coeffs[1, lo, j]
                c2 = coeffs[2, lo, j]
                _ratios((3.0 * c0 * h + 2.0 * c1) * h + c2, 6.0 * c0 * h + 2.0 * c1, 6.0 * c0,
                        sd[i], sdd[i], sddd[i], inv + 3 * j, acc)
            for j in range(4):
                out[i, j] = acc[j]
    free(inv)


def capped_sample_margins(const double[::1] p, const double[:, :, ::1] act,
                          const int64_t[:, ::1] ends, const int64_t[::1] kinds,
                          const double[:, ::1] params, double radius, double need, double cap,
                          double[:, ::1] out):
    """Per configuration and obstacle, ``min(least member clearance - need, cap)``.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
        The packed geometry (``vgt.kernels.kinematics``).
    act : array, shape (k, n, 3)
        Actuator lengths of ``k`` configurations.
    ends : array of int64, shape (m, 2)
        The members measured: rows into the ``9 n + 3`` joints.
    kinds, params : arrays, shapes (b,) int64 and (b, PARAM_SIZE) float64
        The packed obstacles (``vgt.kernels.distance``).
    radius : float
        The members' radius (length unit).
    need : float
        The required clearance, subtracted (length unit).
    cap : float
        The cap of every value (length unit).
    out : array, shape (k, b)
        Output.

    Returns
    -------
    (int, int)
        ``(-1, -1)``, or the first configuration that cannot be assembled and
        its first such module (``out`` is then filled only before it).
    """
    cdef Py_ssize_t k = act.shape[0], n = act.shape[1], b = kinds.shape[0]
    cdef Py_ssize_t m = ends.shape[0], npt, c, e, o, first = -1
    cdef double residual, best
    _check_p(p)
    _check_packed(kinds, params)
    if act.shape[2] != 3 or n < 1:
        raise ValueError("act: expected shape (k, n, 3) with n >= 1")
    if out.shape[0] != k or out.shape[1] != b:
        raise ValueError(f"out: expected shape ({k}, {b})")
    npt = 9 * n + 3
    if ends.shape[1] != 2:
        raise ValueError(f"ends: expected 2 columns, got {ends.shape[1]}")
    for e in range(m):
        if not (0 <= ends[e, 0] < npt and 0 <= ends[e, 1] < npt):
            raise ValueError(f"ends: row {e} indexes outside the {npt} joints")
    cdef double[:, ::1] theta = np.empty((n, 3))
    cdef double[:, ::1] nodes = np.empty((n, 3))
    cdef double[:, :, ::1] rots = np.empty((n, 3, 3))
    cdef double[:, ::1] points = np.empty((npt, 3))
    cdef double[:, :, ::1] parent = np.empty((n, 3, 3))
    cdef unsigned char[::1] status = np.empty(n, dtype=np.uint8)
    cdef double[:, ::1] clear = np.empty((b, m))
    cdef double[::1] per_member = np.empty(m)
    cdef double[::1] per_obstacle = np.empty(b)
    with nogil:
        for c in range(k):
            first = _chain_fk_one(&p[0], &act[c, 0, 0], &act[c, 0, 0], True, n, &theta[0, 0],
                                  &nodes[0, 0], &rots[0, 0, 0], &residual, &status[0])
            if first >= 0:
                break
            _chain_joints_one(&p[0], &theta[0, 0], &nodes[0, 0], &rots[0, 0, 0], n,
                              &points[0, 0], &parent[0, 0, 0])
            _pair_clearances(points, ends, kinds, params, radius, clear)
            best = _minima(clear, per_member, per_obstacle)[0]
            for o in range(b):
                out[c, o] = per_obstacle[o] - need if per_obstacle[o] - need < cap else cap
    if first >= 0:
        return c, first
    return -1, -1
