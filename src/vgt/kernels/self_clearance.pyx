# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The arm against itself: member x member distances between modules two or more apart.

:func:`self_minimum` with ``gap=1`` measures adjacent modules' members that share
no joint instead (the check from scratch judges those too).

Members are segments of radius ``radius`` between joints (rows of ``ends``
into ``points``); each belongs to a module (``member_module``: ``-1`` for
the base battens, ``0 .. n-1`` for module ``1 .. n``, whose top battens it
owns). Two members are *self pairs* when their modules' indices differ by two
or more: adjacent modules share a plate, and their members meet at its joints.
The surface distance of a pair is the distance between the two segments
minus ``2 radius``.

The screen is exact (distances are 1-Lipschitz): each module's members lie in
a bounding ball (centre the middle of the box of its joints, radius the
largest distance to one), each member in the ball of its chord's midpoint and
half its length. Modules are swept in the order of their balls' lowest ``x``
(a sort and sweep: near-linear in ``n`` for a chain whose far modules are far
apart), and member pairs are measured only between modules whose balls come
within the threshold, and only where the members' own balls do.

The real-time servo's screen is :func:`screened_rows`: a pair of modules ``i``,
``j`` is measured only within a floor plus :func:`pair_reach`'s ``W(i, j)``, a
bound on how fast the pair's distance can change under a step of given
per-actuator sizes, from the lever arms of the modules ``i`` to ``j`` alone (a
distance does not change with the rigid motion the modules below both give
the pair); it returns the pairs' rows too (``vgt.kernels.chain_terms``' joint
rows, weighted by the envelope theorem below).

Closest points of two segments as in Ericson, *Real-Time Collision Detection*
(2005), 5.1.9. The gradient of the distance ``d`` with respect to the four end
points follows from the envelope theorem: with ``u`` the unit vector from
the closest point on ``b`` to that on ``a`` and ``s, t`` their parameters,
``dd/da0 = (1 - s) u``, ``dd/da1 = s u``, ``dd/db0 = -(1 - t) u``,
``dd/db1 = -t u``.
"""

import numpy as np

from libc.math cimport INFINITY, fmax, fmin, sqrt
from libc.stdint cimport int64_t
from libc.stdlib cimport calloc, free, malloc, qsort, realloc

from .chain_terms cimport _add_point_row, _check_rates


cdef inline double _clamp01(double x) noexcept nogil:
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


cdef double _segments(const double* a0, const double* a1, const double* b0, const double* b1,
                      double* st, double* u) noexcept nogil:
    """Distance of segments a0-a1 and b0-b1; ``st`` gets ``(s, t)``, ``u`` the unit direction."""
    cdef double d1[3]
    cdef double d2[3]
    cdef double r[3]
    cdef double c1[3]
    cdef double aa = 0.0, ee = 0.0, ff = 0.0, cc = 0.0, bb = 0.0, den, s, t, dist
    cdef int k
    for k in range(3):
        d1[k] = a1[k] - a0[k]
        d2[k] = b1[k] - b0[k]
        r[k] = a0[k] - b0[k]
        aa += d1[k] * d1[k]
        ee += d2[k] * d2[k]
        ff += d2[k] * r[k]
        cc += d1[k] * r[k]
        bb += d1[k] * d2[k]
    if aa <= 0.0 and ee <= 0.0:
        s = 0.0
        t = 0.0
    elif aa <= 0.0:
        s = 0.0
        t = _clamp01(ff / ee)
    elif ee <= 0.0:
        t = 0.0
        s = _clamp01(-cc / aa)
    else:
        den = aa * ee - bb * bb
        s = _clamp01((bb * ff - cc * ee) / den) if den > 1e-14 * aa * ee else 0.0
        t = (bb * s + ff) / ee
        if t < 0.0:
            t = 0.0
            s = _clamp01(-cc / aa)
        elif t > 1.0:
            t = 1.0
            s = _clamp01((bb - cc) / aa)
    dist = 0.0
    for k in range(3):
        c1[k] = (a0[k] + s * d1[k]) - (b0[k] + t * d2[k])
        dist += c1[k] * c1[k]
    dist = sqrt(dist)
    st[0] = s
    st[1] = t
    if dist > 0.0:
        for k in range(3):
            u[k] = c1[k] / dist
    else:  # touching: the common normal of the two directions (zero if parallel)
        u[0] = d1[1] * d2[2] - d1[2] * d2[1]
        u[1] = d1[2] * d2[0] - d1[0] * d2[2]
        u[2] = d1[0] * d2[1] - d1[1] * d2[0]
        den = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        for k in range(3):
            u[k] = u[k] / den if den > 0.0 else 0.0
    return dist


cdef struct Groups:
    Py_ssize_t count        # modules, base plate included
    Py_ssize_t* start       # CSR offsets into member (count + 1)
    Py_ssize_t* member      # members grouped by module
    int64_t* module         # each group's module index
    double* ball            # (count, 4): centre, radius
    double* mball           # (m, 4): each member's centre and half length
    Py_ssize_t* order       # groups by their ball's lowest x


cdef double* _sort_keys = NULL


cdef int _by_key(const void* x, const void* y) noexcept nogil:
    cdef double a = _sort_keys[(<const Py_ssize_t*>x)[0]]
    cdef double b = _sort_keys[(<const Py_ssize_t*>y)[0]]
    return -1 if a < b else (1 if a > b else 0)


cdef int _check_inputs(const double[:, ::1] points, const int64_t[:, ::1] ends,
                       const int64_t[::1] member_module) except -1:
    cdef Py_ssize_t e, npt = points.shape[0]
    if points.shape[1] != 3:
        raise ValueError(f"points: expected 3 columns, got {points.shape[1]}")
    if ends.shape[1] != 2:
        raise ValueError(f"ends: expected 2 columns, got {ends.shape[1]}")
    if member_module.shape[0] != ends.shape[0]:
        raise ValueError(f"member_module: expected {ends.shape[0]} entries, "
                         f"got {member_module.shape[0]}")
    for e in range(ends.shape[0]):
        if not (0 <= ends[e, 0] < npt and 0 <= ends[e, 1] < npt):
            raise ValueError(f"ends: row {e} indexes outside the {npt} joints")
        if member_module[e] < -1:
            raise ValueError(f"member_module: entry {e} is {member_module[e]}, expected >= -1")
    return 0


cdef int _groups(const double[:, ::1] points, const int64_t[:, ::1] ends,
                 const int64_t[::1] member_module, Groups* g) except -1:
    """Group the members by module and bound each group and member by a ball."""
    cdef Py_ssize_t m = ends.shape[0], e, q, j, k, top = 0, slot
    cdef double lo[3]
    cdef double hi[3]
    cdef double c, dx, rad
    cdef const double* p
    for e in range(m):
        if member_module[e] + 2 > top:
            top = member_module[e] + 2  # slots 0 .. top-1 for modules -1 .. top-2
    g.count = top
    g.start = <Py_ssize_t*>malloc((top + 1) * sizeof(Py_ssize_t))
    g.member = <Py_ssize_t*>malloc((m + 1) * sizeof(Py_ssize_t))
    g.module = <int64_t*>malloc((top + 1) * sizeof(int64_t))
    g.ball = <double*>malloc((4 * top + 1) * sizeof(double))
    g.mball = <double*>malloc((4 * m + 1) * sizeof(double))
    g.order = <Py_ssize_t*>malloc((top + 1) * sizeof(Py_ssize_t))
    if (g.start == NULL or g.member == NULL or g.module == NULL or g.ball == NULL
            or g.mball == NULL or g.order == NULL):
        raise MemoryError()
    for slot in range(top + 1):
        g.start[slot] = 0
    for e in range(m):
        g.start[member_module[e] + 2] += 1
    for slot in range(top):
        g.start[slot + 1] += g.start[slot]
    for e in range(m):  # stable: members keep their order within a module
        slot = member_module[e] + 1
        g.member[g.start[slot]] = e
        g.start[slot] += 1
    for slot in range(top, 0, -1):
        g.start[slot] = g.start[slot - 1]
    g.start[0] = 0
    for e in range(m):
        rad = 0.0
        for k in range(3):
            c = 0.5 * (points[ends[e, 0], k] + points[ends[e, 1], k])
            g.mball[4 * e + k] = c
            dx = points[ends[e, 0], k] - c
            rad += dx * dx
        g.mball[4 * e + 3] = sqrt(rad)
    for slot in range(top):
        g.module[slot] = slot - 1
        for k in range(3):
            lo[k] = INFINITY
            hi[k] = -INFINITY
        for q in range(g.start[slot], g.start[slot + 1]):
            e = g.member[q]
            for j in range(2):
                p = &points[ends[e, j], 0]
                for k in range(3):
                    lo[k] = p[k] if p[k] < lo[k] else lo[k]
                    hi[k] = p[k] if p[k] > hi[k] else hi[k]
        rad = 0.0
        for k in range(3):
            g.ball[4 * slot + k] = 0.5 * (lo[k] + hi[k]) if lo[k] <= hi[k] else 0.0
        for q in range(g.start[slot], g.start[slot + 1]):
            e = g.member[q]
            for j in range(2):
                p = &points[ends[e, j], 0]
                c = 0.0
                for k in range(3):
                    dx = p[k] - g.ball[4 * slot + k]
                    c += dx * dx
                rad = c if c > rad else rad
        g.ball[4 * slot + 3] = sqrt(rad)
    return 0


cdef inline void _no_groups(Groups* g) noexcept nogil:
    # every buffer NULL, so that _free may run whether or not _groups got to allocate
    g.start = g.member = g.order = NULL
    g.module = NULL
    g.ball = g.mball = NULL


cdef void _free(Groups* g) noexcept:
    free(g.start)
    free(g.member)
    free(g.module)
    free(g.ball)
    free(g.mball)
    free(g.order)


cdef void _sort(Groups* g) noexcept:
    global _sort_keys
    cdef Py_ssize_t slot
    cdef double* keys = <double*>malloc((g.count + 1) * sizeof(double))
    for slot in range(g.count):
        g.order[slot] = slot
        keys[slot] = g.ball[4 * slot] - g.ball[4 * slot + 3]
    _sort_keys = keys
    qsort(g.order, g.count, sizeof(Py_ssize_t), _by_key)
    _sort_keys = NULL
    free(keys)


cdef inline double _ball_gap(const double* x, const double* y) noexcept nogil:
    cdef double d = 0.0, dx
    cdef int k
    for k in range(3):
        dx = x[k] - y[k]
        d += dx * dx
    return sqrt(d) - x[3] - y[3]


cdef inline bint _balls_apart(const double* x, const double* y, double gap) noexcept nogil:
    """Whether the balls x, y (centre, radius) are more than ``gap`` apart: ``_ball_gap``
    without its square root."""
    cdef double d = 0.0, dx, reach = x[3] + y[3] + gap
    cdef int k
    if reach < 0.0:
        return True
    for k in range(3):
        dx = x[k] - y[k]
        d += dx * dx
    return d > reach * reach


cdef struct Found:
    Py_ssize_t count
    Py_ssize_t size
    int64_t* pair    # (size, 2) members
    double* value    # (size, 3): surface distance, s, t
    double* unit     # (size, 3)


cdef inline void _no_pairs(Found* f) noexcept nogil:
    f.count = f.size = 0
    f.pair = NULL
    f.value = f.unit = NULL


cdef void _free_pairs(Found* f) noexcept:
    free(f.pair)
    free(f.value)
    free(f.unit)


cdef int _push(Found* f, Py_ssize_t a, Py_ssize_t b, double value, const double* st,
               const double* u) except -1:
    cdef Py_ssize_t grow
    if f.count == f.size:
        grow = 2 * f.size + 16
        f.pair = <int64_t*>realloc(f.pair, 2 * grow * sizeof(int64_t))
        f.value = <double*>realloc(f.value, 3 * grow * sizeof(double))
        f.unit = <double*>realloc(f.unit, 3 * grow * sizeof(double))
        if f.pair == NULL or f.value == NULL or f.unit == NULL:
            raise MemoryError()
        f.size = grow
    f.pair[2 * f.count] = a
    f.pair[2 * f.count + 1] = b
    f.value[3 * f.count] = value
    f.value[3 * f.count + 1] = st[0]
    f.value[3 * f.count + 2] = st[1]
    f.unit[3 * f.count] = u[0]
    f.unit[3 * f.count + 1] = u[1]
    f.unit[3 * f.count + 2] = u[2]
    f.count += 1
    return 0


cdef inline bint _share_joint(const int64_t[:, ::1] ends, Py_ssize_t a, Py_ssize_t b) noexcept:
    return (ends[a, 0] == ends[b, 0] or ends[a, 0] == ends[b, 1] or ends[a, 1] == ends[b, 0]
            or ends[a, 1] == ends[b, 1])


cdef double _module_pair(const double[:, ::1] points, const int64_t[:, ::1] ends,
                         const Groups* g, Py_ssize_t gi, Py_ssize_t gj, double radius,
                         double within, Found* found, Py_ssize_t* best_pair,
                         bint skip_shared=False) except? -2.0:
    """Measure the member pairs of groups ``gi``, ``gj`` whose balls come within ``within``.

    With ``found`` NULL, ``within`` shrinks to the least surface distance met
    (returned, with its members in ``best_pair``); otherwise every pair within
    ``within`` is pushed and ``within`` is returned unchanged. ``skip_shared``:
    pairs whose members share a joint are not measured (adjacent modules).
    """
    cdef Py_ssize_t qa, qb, a, b
    cdef double st[2]
    cdef double u[3]
    cdef double v
    for qa in range(g.start[gi], g.start[gi + 1]):
        a = g.member[qa]
        for qb in range(g.start[gj], g.start[gj + 1]):
            b = g.member[qb]
            if skip_shared and _share_joint(ends, a, b):
                continue
            if _balls_apart(&g.mball[4 * a], &g.mball[4 * b], 2.0 * radius + within):
                continue
            v = _segments(&points[ends[a, 0], 0], &points[ends[a, 1], 0],
                          &points[ends[b, 0], 0], &points[ends[b, 1], 0], st, u) - 2.0 * radius
            if found == NULL:
                if v < within:
                    within = v
                    best_pair[0] = a if a < b else b
                    best_pair[1] = b if a < b else a
            elif v <= within:
                if a < b:
                    _push(found, a, b, v, st, u)
                else:
                    st[0], st[1] = st[1], st[0]
                    u[0], u[1], u[2] = -u[0], -u[1], -u[2]
                    _push(found, b, a, v, st, u)
    return within


cdef double _sweep(const double[:, ::1] points, const int64_t[:, ::1] ends, Groups* g,
                   double radius, double within, Found* found,
                   Py_ssize_t* best_pair, Py_ssize_t nearest) except? -2.0:
    """Every pair of groups ``nearest`` (at least two) or more modules apart whose balls come
    within ``within``."""
    cdef Py_ssize_t oi, oj, gi, gj
    cdef double reach
    for oi in range(g.count):
        gi = g.order[oi]
        for oj in range(oi + 1, g.count):
            gj = g.order[oj]
            reach = g.ball[4 * gi] + g.ball[4 * gi + 3] + 2.0 * radius + within
            if g.ball[4 * gj] - g.ball[4 * gj + 3] > reach:
                break  # the rest start farther along x
            if abs(g.module[gi] - g.module[gj]) < nearest:
                continue
            if _ball_gap(&g.ball[4 * gi], &g.ball[4 * gj]) - 2.0 * radius > within:
                continue
            within = _module_pair(points, ends, g, gi, gj, radius, within, found, best_pair)
    return within


cdef tuple _self_pairs(const double[:, ::1] points, const int64_t[:, ::1] ends,
                       const int64_t[::1] member_module, double radius, double within):
    cdef Groups g
    cdef Found f
    cdef Py_ssize_t best[2]
    cdef Py_ssize_t r, k
    _no_groups(&g)
    _no_pairs(&f)
    try:
        _groups(points, ends, member_module, &g)
        _sort(&g)
        _sweep(points, ends, &g, radius, within, &f, best, 2)
        r = f.count
        pairs, distance = np.empty((r, 2), dtype=np.int64), np.empty(r)
        st, unit = np.empty((r, 2)), np.empty((r, 3))
        for k in range(r):
            pairs[k, 0] = f.pair[2 * k]
            pairs[k, 1] = f.pair[2 * k + 1]
            distance[k] = f.value[3 * k]
            st[k, 0] = f.value[3 * k + 1]
            st[k, 1] = f.value[3 * k + 2]
            unit[k, 0] = f.unit[3 * k]
            unit[k, 1] = f.unit[3 * k + 1]
            unit[k, 2] = f.unit[3 * k + 2]
        return pairs, distance, st, unit
    finally:
        _free(&g)
        _free_pairs(&f)


def self_pairs(const double[:, ::1] points, const int64_t[:, ::1] ends,
               const int64_t[::1] member_module, double radius, double within):
    """Every self pair whose surface distance is at most ``within``.

    Parameters
    ----------
    points : array, shape (J, 3)
        World joints.
    ends : array of int64, shape (m, 2)
        Each member's end points (rows of ``points``).
    member_module : array of int64, shape (m,)
        Each member's module (``-1`` the base battens).
    radius : float
        The members' radius (length unit).
    within : float
        Largest surface distance reported (length unit).

    Returns
    -------
    pairs : array of int64, shape (r, 2)
        Members ``a < b`` of each pair.
    distance : array, shape (r,)
        Surface distance (segment distance minus ``2 radius``).
    st : array, shape (r, 2)
        Parameters of the closest points along ``a`` and ``b`` (0 at ``ends[., 0]``).
    unit : array, shape (r, 3)
        Unit vector from the closest point on ``b`` to that on ``a``: the
        distance's gradient with respect to ``a``'s closest point.
    """
    _check_inputs(points, ends, member_module)
    return _self_pairs(points, ends, member_module, radius, within)


cdef double _self_minimum(const double[:, ::1] points, const int64_t[:, ::1] ends,
                         const int64_t[::1] member_module, double radius, double limit,
                         Py_ssize_t* best) except? -2.0:
    """The core of :func:`self_minimum` (inputs already checked): the least surface distance
    if it is below ``limit`` (else ``limit``; ``+inf``: always), its members into
    ``best[0] < best[1]`` (``-1``: none below ``limit``). A finite ``limit`` starts the
    threshold there, so the screen skips more; what is below it is found exactly."""
    return _least(points, ends, member_module, radius, limit, best, 2)


cdef double _least(const double[:, ::1] points, const int64_t[:, ::1] ends,
                   const int64_t[::1] member_module, double radius, double limit,
                   Py_ssize_t* best, Py_ssize_t gap) except? -2.0:
    """:func:`_self_minimum` (``gap`` 2), or over the pairs of adjacent modules (``gap`` 1)
    whose members share no joint."""
    cdef Groups g
    cdef Py_ssize_t slot
    cdef double within = limit
    best[0] = best[1] = -1
    _no_groups(&g)
    try:
        _groups(points, ends, member_module, &g)
        if gap == 1:  # adjacent modules, whole: there are n of them, and no sweep is needed
            for slot in range(g.count - 1):
                within = _module_pair(points, ends, &g, slot, slot + 1, radius, within, NULL,
                                      best, True)
            return within
        # modules two apart first, whole: an upper bound for the sweep, which then skips
        # them (a member pair screened out here was farther than a threshold that only shrank)
        for slot in range(g.count - 2):
            within = _module_pair(points, ends, &g, slot, slot + 2, radius, within, NULL, best)
        _sort(&g)
        return _sweep(points, ends, &g, radius, within, NULL, best, 3)
    finally:
        _free(&g)


def self_minimum(const double[:, ::1] points, const int64_t[:, ::1] ends,
                 const int64_t[::1] member_module, double radius, long gap=2):
    """The least surface distance over every self pair, exactly.

    The threshold starts at the least distance between modules exactly two
    apart (measured whole) and shrinks as the sweep meets closer pairs: the
    screen only skips pairs that provably cannot be closer.

    Parameters
    ----------
    points, ends, member_module, radius
        As :func:`self_pairs`.
    gap : int
        The module gap of the pairs: 2 (default) the self pairs, members of
        modules two or more apart; 1 the members of adjacent modules that
        share no joint (adjacent modules share a plate, and members meeting at
        one of its joints touch by construction), every such pair measured.

    Returns
    -------
    (float, int, int)
        The least surface distance (``+inf`` without such pairs) and its
        members ``a < b`` (``-1, -1`` without such pairs).
    """
    cdef Py_ssize_t best[2]
    cdef double within
    if gap != 1 and gap != 2:
        raise ValueError(f"gap: expected 1 or 2, got {gap}")
    _check_inputs(points, ends, member_module)
    within = _least(points, ends, member_module, radius, INFINITY, best, gap)
    return within, best[0], best[1]


def self_minima(const double[:, :, ::1] points, const int64_t[:, ::1] ends,
                const int64_t[::1] member_module, double radius):
    """:func:`self_minimum` of each of a batch of configurations, in one call.

    Each configuration's threshold starts at the distance of the previous
    configuration's closest pair (measured again here, so an upper bound of
    this one's least distance): along a sampled motion the closest pair
    changes rarely, so the screen skips nearly every pair that is not it.
    What is below that bound is found exactly, as in :func:`self_minimum`;
    the least distance returned is the same.

    Parameters
    ----------
    points : array, shape (b, J, 3)
        World joints of each configuration.
    ends, member_module, radius
        As :func:`self_pairs` (the same members in every configuration).

    Returns
    -------
    distance : array, shape (b,)
        The least surface distance of each configuration (``+inf`` without self pairs).
    pairs : array of int64, shape (b, 2)
        Its members ``a < b`` (``-1, -1`` without self pairs).
    """
    cdef Py_ssize_t nb = points.shape[0], i
    cdef Py_ssize_t best[2]
    cdef Py_ssize_t prev[2]
    cdef double st[2]
    cdef double u[3]
    cdef double limit, v
    distance = np.empty(nb)
    pairs = np.empty((nb, 2), dtype=np.int64)
    cdef double[::1] dist_v = distance
    cdef int64_t[:, ::1] pair_v = pairs
    prev[0] = prev[1] = -1
    if nb > 0:
        _check_inputs(points[0], ends, member_module)  # every configuration has J joints
    for i in range(nb):
        limit = INFINITY
        if prev[0] >= 0:
            limit = _segments(&points[i, ends[prev[0], 0], 0], &points[i, ends[prev[0], 1], 0],
                              &points[i, ends[prev[1], 0], 0], &points[i, ends[prev[1], 1], 0],
                              st, u) - 2.0 * radius
            if not limit == limit:  # NaN joints: no bound (the cold search decides)
                limit = INFINITY
        v = _self_minimum(points[i], ends, member_module, radius, limit, best)
        if best[0] < 0 and prev[0] >= 0:  # nothing below the bound: the previous pair is it
            best[0], best[1] = prev[0], prev[1]
        dist_v[i] = v
        pair_v[i, 0] = best[0]
        pair_v[i, 1] = best[1]
        prev[0], prev[1] = best[0], best[1]
    return distance, pairs


# ------------------------------------------------------------------ the servo's screened rows


cdef inline double _norm3(double x, double y, double z) noexcept nogil:
    return sqrt(x * x + y * y + z * z)


cdef int _reach(const double[:, ::1] points, const int64_t[:, ::1] ends,
                const int64_t[::1] member_module, const double[::1] weights,
                const double[:, ::1] nodes, const double[:, :, ::1] parent,
                const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                const int64_t[::1] level, const int64_t[::1] local, const Groups* g,
                double* reach) except -1:
    r"""``W(i, j)`` of :func:`pair_reach` for every two groups into ``reach`` (count x count).

    ``W(i, j)`` bounds ``sum_c w_c |g_c|``, ``g = u^T (dP_a/dl - dP_b/dl)`` the
    distance's row of every member pair (a in module ``i``, b in module ``j >= i + 2``;
    ``-1`` the base battens), from the modules ``i .. j`` only:

    *Rigid motions do not change a distance.* For any rigid velocity field
    ``R(p) = v + w x p``, ``u^T (R(P_a) - R(P_b)) = u^T (w x (P_a - P_b)) = 0``
    (``P_a - P_b`` is along ``u``), so ``|g_c| <= |dP_a/dl_c - R(P_a)| + |dP_b/dl_c -
    R(P_b)|`` for any ``R`` chosen per column. Let ``T_kc(p) = w_pos[k, :, c] +
    w_rot[k, :, c] x (p - nodes[k])``, the motion of module ``k``'s top frame (its
    rigid rate: ``|T_kc(p)| <= |w_pos_kc| + |w_rot_kc| |p - nodes[k]|``). A joint of
    level ``> k`` moves with column ``c`` of module ``k`` by ``T_kc``, a joint of
    module ``k``'s own middle (local ``k``) by its local rate ``parent[k] dg`` (or
    ``dh``), any other joint not at all; a closest point moves as the affine
    combination of its member's end joints.

    - ``k < i``: both members are carried by ``k``: ``R = T_kc`` leaves 0.
    - ``i < k < j``: ``a`` does not move, ``b`` moves by ``T_kc``: ``R = 0`` leaves
      ``|T_kc(P_b)|``, ``R = T_kc`` leaves ``|T_kc(P_a)|``; the lesser lever arm,
      ``|w_pos_kc| + |w_rot_kc| min(rho_k(i), rho_k(j))`` with ``rho_k(X)`` the
      distance from ``nodes[k]`` to the far side of group ``X``'s bounding ball.
    - ``k = i`` (``a``'s module): ``b`` moves by ``T_ic``: ``R = T_ic`` leaves
      ``alpha_ic``, the most a joint of module ``i`` moves relative to its top
      (``loc_ic + |w_pos_ic| + |w_rot_ic| own_i``: ``loc`` the largest local rate,
      ``own`` the farthest joint of level ``<= i`` from ``nodes[i]``; the top joints
      add nothing); ``R = 0`` leaves ``beta_ic + |w_pos_ic| + |w_rot_ic| rho_i(j)``,
      ``beta_ic = max(loc_ic, |w_pos_ic| + |w_rot_ic| top_i)`` the most a joint of
      module ``i`` moves (``top`` the farthest top joint). The lesser of the two.
    - ``k = j`` (``b``'s module): ``a`` does not move: ``R = 0`` leaves ``beta_jc``,
      ``R = T_jc`` leaves ``alpha_jc + |w_pos_jc| + |w_rot_jc| rho_j(i)``; the lesser.
    - ``k > j``: neither member moves.

    ``W(i, j)`` is the sum over those columns of ``w_c`` times the bound; 0 for groups
    less than two apart. Exact first-order bounds at this configuration (no horizon).
    """
    cdef Py_ssize_t n = nodes.shape[0], count = g.count, k, c, e, q, slot, gi, gj, i, j
    cdef int64_t p
    cdef double lever, dx, s, wsum
    cdef double* vn = <double*>malloc((3 * n + 1) * sizeof(double))
    cdef double* wn = <double*>malloc((3 * n + 1) * sizeof(double))
    cdef double* alpha = <double*>malloc((3 * n + 1) * sizeof(double))
    cdef double* beta = <double*>malloc((3 * n + 1) * sizeof(double))
    cdef double* rho = <double*>malloc((n * count + 1) * sizeof(double))
    cdef double* vsum = <double*>malloc((n + 1) * sizeof(double))
    cdef double* osum = <double*>malloc((n + 1) * sizeof(double))
    cdef double own, top
    cdef double loc[3]
    if (vn == NULL or wn == NULL or alpha == NULL or beta == NULL or rho == NULL
            or vsum == NULL or osum == NULL):
        free(vn)
        free(wn)
        free(alpha)
        free(beta)
        free(rho)
        free(vsum)
        free(osum)
        raise MemoryError()
    try:
        for k in range(n):
            own = 0.0
            top = 0.0
            for c in range(3):
                loc[c] = 0.0
                vn[3 * k + c] = _norm3(w_pos[k, 0, c], w_pos[k, 1, c], w_pos[k, 2, c])
                wn[3 * k + c] = _norm3(w_rot[k, 0, c], w_rot[k, 1, c], w_rot[k, 2, c])
                # the local rates: world parent[k] dg (dh), rotations keep their norms
                for i in range(3):
                    loc[c] = fmax(loc[c], _norm3(dg[k, i, 0, c], dg[k, i, 1, c], dg[k, i, 2, c]))
                    loc[c] = fmax(loc[c], _norm3(dh[k, i, 0, c], dh[k, i, 1, c], dh[k, i, 2, c]))
            slot = k + 1
            for q in range(g.start[slot], g.start[slot + 1]):
                e = g.member[q]
                for i in range(2):
                    p = ends[e, i]
                    lever = 0.0
                    for c in range(3):
                        dx = points[p, c] - nodes[k, c]
                        lever += dx * dx
                    lever = sqrt(lever)
                    if level[p] > k:
                        top = fmax(top, lever)
                    else:
                        own = fmax(own, lever)
            vsum[k] = 0.0
            osum[k] = 0.0
            for c in range(3):
                alpha[3 * k + c] = loc[c] + vn[3 * k + c] + wn[3 * k + c] * own
                beta[3 * k + c] = fmax(loc[c], vn[3 * k + c] + wn[3 * k + c] * top)
                vsum[k] += weights[3 * k + c] * vn[3 * k + c]
                osum[k] += weights[3 * k + c] * wn[3 * k + c]
            for slot in range(count):
                s = 0.0
                for c in range(3):
                    dx = g.ball[4 * slot + c] - nodes[k, c]
                    s += dx * dx
                rho[k * count + slot] = sqrt(s) + g.ball[4 * slot + 3]
        for gi in range(count):
            reach[gi * count + gi] = 0.0
            for gj in range(gi + 1, count):
                i = g.module[gi]
                j = g.module[gj]
                wsum = 0.0
                if j - i >= 2:
                    if i >= 0:
                        for c in range(3):
                            wsum += weights[3 * i + c] * fmin(
                                alpha[3 * i + c], beta[3 * i + c] + vn[3 * i + c]
                                + wn[3 * i + c] * rho[i * count + gj])
                    for k in range(i + 1, j):
                        wsum += vsum[k] + osum[k] * fmin(rho[k * count + gi], rho[k * count + gj])
                    for c in range(3):
                        wsum += weights[3 * j + c] * fmin(
                            beta[3 * j + c], alpha[3 * j + c] + vn[3 * j + c]
                            + wn[3 * j + c] * rho[j * count + gi])
                reach[gi * count + gj] = wsum
                reach[gj * count + gi] = wsum
    finally:
        free(vn)
        free(wn)
        free(alpha)
        free(beta)
        free(rho)
        free(vsum)
        free(osum)
    return 0


cdef int _check_reach_inputs(const double[:, ::1] points, const int64_t[:, ::1] ends,
                             const int64_t[::1] member_module, const double[::1] weights,
                             const double[:, ::1] nodes, const double[:, :, ::1] parent,
                             const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                             const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                             const int64_t[::1] level, const int64_t[::1] local) except -1:
    cdef Py_ssize_t n = _check_rates(points, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    cdef Py_ssize_t e
    _check_inputs(points, ends, member_module)
    if weights.shape[0] != 3 * n:
        raise ValueError(f"weights: expected {3 * n} entries, got {weights.shape[0]}")
    for e in range(member_module.shape[0]):
        if member_module[e] >= n:
            raise ValueError(f"member_module: entry {e} is {member_module[e]}, "
                             f"expected < {n} (the modules)")
    for e in range(3 * n):
        if not weights[e] >= 0.0:
            raise ValueError(f"weights: entry {e} is {weights[e]}, expected >= 0")
    return 0


def pair_reach(const double[:, ::1] points, const int64_t[:, ::1] ends,
               const int64_t[::1] member_module, const double[::1] weights,
               const double[:, ::1] nodes, const double[:, :, ::1] parent,
               const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
               const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
               const int64_t[::1] level, const int64_t[::1] local):
    r"""``W(i, j) >= sum_c weights_c |g_c|`` for the row ``g`` (3n,) of every self pair.

    ``g`` is the distance's rate ``u^T (dP_a/dl - dP_b/dl)`` of a member ``a`` of
    module ``i`` and ``b`` of module ``j`` (``|i - j| >= 2``, ``-1`` the base battens):
    only the columns of the modules from ``i`` to ``j`` count (a distance does not
    change with the motion of the modules below both), each at the lever arm of that
    sub-chain (``_reach`` derives it). With ``weights = |dl| + a`` it bounds
    ``-g . dl + a |g|_1``: the servo leaves such a pair out of its QP wherever its
    rate ``rho gap`` is at least ``W`` (``vgt.kernels.servo.tick_problem``).

    Parameters
    ----------
    points : array, shape (J, 3)
        World joints (``vgt.truss.world_joints``; ``J = 9 n + 3``).
    ends, member_module : arrays of int64, shapes (m, 2), (m,)
        As :func:`self_pairs` (modules ``-1 .. n - 1``).
    weights : array, shape (3 n,)
        A weight per actuator (>= 0; length unit per tick for a rate).
    nodes, parent, w_pos, w_rot, dg, dh, level, local
        The point's module frames and rates, as ``vgt.kernels.chain_terms.point_jacobians``.

    Returns
    -------
    reach : array, shape (n + 1, n + 1)
        ``W`` by group (row and column ``k + 1`` for module ``k``, 0 the base battens);
        symmetric, 0 for groups less than two apart. Units of ``weights`` times length
        per length.
    """
    cdef Groups g
    _no_groups(&g)
    _check_reach_inputs(points, ends, member_module, weights, nodes, parent, w_pos, w_rot,
                        dg, dh, level, local)
    cdef double[:, ::1] out_v
    try:
        _groups(points, ends, member_module, &g)
        out = np.empty((g.count, g.count))
        out_v = out
        _reach(points, ends, member_module, weights, nodes, parent, w_pos, w_rot, dg, dh,
               level, local, &g, &out_v[0, 0])
        return out
    finally:
        _free(&g)


def screened_rows(const double[:, ::1] points, const int64_t[:, ::1] ends,
                  const int64_t[::1] member_module, double radius, double floor,
                  const double[::1] weights, const double[:, ::1] nodes,
                  const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                  const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                  const double[:, :, :, ::1] dh, const int64_t[::1] level,
                  const int64_t[::1] local):
    r"""The self pairs within ``floor + W(i, j)`` (:func:`pair_reach`) and their rows.

    The servo's screen: a pair of modules ``i``, ``j`` is measured where its surface
    distance is at most ``floor + W(i, j)``; with ``weights = 0`` every pair within
    ``floor`` (:func:`self_pairs`' ``within``). Groups are taken in the order of their
    modules (base battens first), members in their order within a module.

    Parameters
    ----------
    points, ends, member_module, weights, nodes, parent, w_pos, w_rot, dg, dh, level, local
        As :func:`pair_reach`.
    radius : float
        The members' radius (length unit).
    floor : float
        The surface distance measured at least (length unit).

    Returns
    -------
    pairs : array of int64, shape (r, 2)
        Members ``a < b`` of each pair.
    distance : array, shape (r,)
        Surface distance.
    rows : array, shape (r, 3 n)
        The rate of each distance: ``u^T ((1 - s) J_a0 + s J_a1 - (1 - t) J_b0 - t J_b1)``
        with the closest points' parameters ``s, t``, ``u`` the unit vector from ``b``'s
        to ``a``'s and ``J`` the end joints' Jacobians (the envelope theorem).
    """
    cdef Groups g
    cdef Found f
    cdef Py_ssize_t best[2]
    cdef Py_ssize_t gi, gj, k, r, count, n
    cdef double within
    cdef double* reach = NULL
    _check_reach_inputs(points, ends, member_module, weights, nodes, parent, w_pos, w_rot,
                        dg, dh, level, local)
    n = nodes.shape[0]
    _no_groups(&g)
    _no_pairs(&f)
    try:
        _groups(points, ends, member_module, &g)
        count = g.count
        reach = <double*>calloc(count * count + 1, sizeof(double))
        if reach == NULL:
            raise MemoryError()
        for k in range(weights.shape[0]):
            if weights[k] != 0.0:  # all zero (a fixed floor, as tracking's step): W = 0
                _reach(points, ends, member_module, weights, nodes, parent, w_pos, w_rot, dg,
                       dh, level, local, &g, reach)
                break
        for gi in range(count):
            for gj in range(gi + 2, count):
                within = floor + reach[gi * count + gj]
                if _ball_gap(&g.ball[4 * gi], &g.ball[4 * gj]) - 2.0 * radius > within:
                    continue
                _module_pair(points, ends, &g, gi, gj, radius, within, &f, best)
        r = f.count
        pairs, distance = np.empty((r, 2), dtype=np.int64), np.empty(r)
        rows = np.zeros((r, 3 * n))
        for k in range(r):
            pairs[k, 0] = f.pair[2 * k]
            pairs[k, 1] = f.pair[2 * k + 1]
            distance[k] = f.value[3 * k]
        _fill_rows(points, ends, &f, nodes, parent, w_pos, w_rot, dg, dh, level, local, rows)
        return pairs, distance, rows
    finally:
        _free(&g)
        free(reach)
        _free_pairs(&f)


cdef void _fill_rows(const double[:, ::1] points, const int64_t[:, ::1] ends, const Found* f,
                     const double[:, ::1] nodes, const double[:, :, ::1] parent,
                     const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                     const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                     const int64_t[::1] level, const int64_t[::1] local,
                     double[:, ::1] rows) noexcept:
    """Each found pair's row (the end joints' rows weighted by the envelope theorem)."""
    cdef Py_ssize_t k, c, e, side
    cdef int64_t joint
    cdef double grad[3]
    cdef double share
    for k in range(f.count):
        for side in range(2):
            e = f.pair[2 * k + side]
            for c in range(2):
                joint = ends[e, c]
                # a's end 0, 1: (1 - s) u, s u; b's: -(1 - t) u, -t u
                share = f.value[3 * k + 1 + side]
                share = (1.0 - share) if c == 0 else share
                if side == 1:
                    share = -share
                grad[0] = share * f.unit[3 * k]
                grad[1] = share * f.unit[3 * k + 1]
                grad[2] = share * f.unit[3 * k + 2]
                _add_point_row(&rows[k, 0], &points[joint, 0], grad, joint, nodes, parent,
                               w_pos, w_rot, dg, dh, level, local)
