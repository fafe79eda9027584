# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Detour search in actuator space, compiled: validity, edge certificates, RRT-Connect.

Imports nothing from ``vgt`` but the cdef cores of ``kinematics``, ``distance``
and ``self_clearance`` (cimported through their ``.pxd``).

*Margin of a configuration* (as ``vgt.motion.clearance.margin``): the chain's
forward kinematics from the cold start, its joints, every member (rows of
``ends``) against every packed obstacle, ``m = min d - radius - need``, and
the members of modules two or more apart against each other, ``sigma``
(surface distance); the margin is ``min(m, (sigma - need_self) / 2)``.

*Edge certificate* (the bound of ``vgt.motion.clearance.certify_segment``,
the same breakpoints): on ``q(s) = q_a + s (q_b - q_a)`` the margin ``m`` and
the largest member end-point speed ``v = |dP/ds|`` (central differences with
the step ``1e-3 / max |q_b - q_a|``) are measured at breakpoints; an interval
``[s_0, s_1]`` is clear when ``(m_0 + m_1 - safety max(v_0, v_1) (s_1 - s_0)) / 2 >= 0``;
one that is not, or whose end speeds differ by more than ``speed_ratio``, is
halved while it is longer than ``min_step``. A breakpoint with ``m < 0`` is a
collision. The margins may be taken less a ``buffer`` (the search keeps that
much room; the final certificates use ``buffer = 0``). The intervals are
visited depth first, left to right, and the search stops at the first that
fails; the rule depends only on an interval's own ends, so a certified edge
gets exactly the breakpoints of the breadth-first subdivision.

*Search* (:meth:`Checker.plan`): RRT-Connect (Kuffner and LaValle, 2000) in
the box of strokes, Euclidean nearest neighbours and steps of at most
``step``, every tree edge certified with the buffer; seeded (splitmix64), so
deterministic for a seed. Then random shortcuts between points of the path
(kept when the max-norm length drops and the new edge is certified), vertex
removal, and a few sweeps that pull each vertex towards the closest point
that adds nothing to the max-norm length of its two edges (the duration of a
motion that does not stop is about that length over the velocity limit),
by halving steps, each move kept only with both new edges certified.

*Capped margins with their Jacobians, batched* (:func:`capped_margin_jacobians`):
per configuration the chain model's passes on the cdef cores (as
``vgt.kernels.chain_point``'s values and rates: the chain state from the
symmetric start, the member x obstacle pairs screened within the cap by
``clearance``, and, where a pair is within it, the modules' derivatives, the
frame rates and the pairs' exact Jacobian rows of ``chain_terms``), in
scratch arrays allocated once; per obstacle the closest pair's value and
row: the waypoint optimisation's constraints at all its samples in one call.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, isfinite, sqrt
from libc.stdint cimport int64_t, uint64_t
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy, memmove
from posix.time cimport CLOCK_MONOTONIC, clock_gettime, timespec

from .chain_terms cimport _frame_rates, _pair_rows
from .clearance cimport _screen_pairs
from .distance cimport _check_packed, _check_rows, _segment
from .kinematics cimport (
    _chain_derivatives_core,
    _chain_fk_one,
    _chain_joints_one,
    _chain_state_core,
    _check_p,
)
from .self_clearance cimport _self_minimum

#: Reasons of :meth:`Checker.certify` (as ``SegmentCertificate.reason``).
CERTIFIED = 0
COLLISION = 1
UNDECIDED = 2
STROKE = 3
ASSEMBLY = 4
REASONS = ("certified", "collision", "undecided", "stroke", "assembly")

#: Statuses of :meth:`Checker.plan`.
PLAN_FOUND = 0
PLAN_NOT_FOUND = 1  # RRT-Connect met no connection within its nodes
PLAN_BAD_END = 2  # start or goal has less margin than the buffer

cdef double _FD_STEP = 1e-3  # actuator-space step (length unit) of the speed differences
cdef enum:
    _STACK = 256  # intervals pending in one certificate (initial + depth, depth <= ~60)
    _TRAPPED = 0
    _ADVANCED = 1
    _REACHED = 2


cdef double _now() noexcept nogil:
    cdef timespec ts
    clock_gettime(CLOCK_MONOTONIC, &ts)
    return ts.tv_sec + 1e-9 * ts.tv_nsec


cdef inline uint64_t _next(uint64_t* state) noexcept nogil:
    """splitmix64 (Steele, Lea and Flood, 2014)."""
    cdef uint64_t z
    state[0] += <uint64_t>0x9E3779B97F4A7C15
    z = state[0]
    z = (z ^ (z >> 30)) * <uint64_t>0xBF58476D1CE4E5B9
    z = (z ^ (z >> 27)) * <uint64_t>0x94D049BB133111EB
    return z ^ (z >> 31)


cdef inline double _uniform(uint64_t* state) noexcept nogil:
    return (_next(state) >> 11) * (1.0 / 9007199254740992.0)


cdef inline double _maxnorm(const double* a, const double* b, Py_ssize_t d) noexcept nogil:
    cdef double out = 0.0, x
    cdef Py_ssize_t j
    for j in range(d):
        x = fabs(b[j] - a[j])
        out = x if x > out else out
    return out


cdef inline void _push(double* stack, Py_ssize_t top, double s0, double m0, double v0, double s1,
                       double m1, double v1) noexcept nogil:
    cdef double* row = &stack[6 * top]
    row[0], row[1], row[2], row[3], row[4], row[5] = s0, m0, v0, s1, m1, v1


cdef struct Record:
    Py_ssize_t count
    Py_ssize_t size
    double* s       # breakpoints
    double* m       # margins there
    double* v       # speeds there
    double* lb      # lower bound of the interval ending there (NaN at the first)


cdef int _record(Record* r, double s, double m, double v, double lb) except -1:
    cdef Py_ssize_t size
    if r.count == r.size:
        size = 2 * r.size + 64
        r.s = <double*>realloc(r.s, size * sizeof(double))
        r.m = <double*>realloc(r.m, size * sizeof(double))
        r.v = <double*>realloc(r.v, size * sizeof(double))
        r.lb = <double*>realloc(r.lb, size * sizeof(double))
        if r.s == NULL or r.m == NULL or r.v == NULL or r.lb == NULL:
            raise MemoryError()
        r.size = size
    r.s[r.count] = s
    r.m[r.count] = m
    r.v[r.count] = v
    r.lb[r.count] = lb
    r.count += 1
    return 0


cdef struct Path:
    Py_ssize_t count
    Py_ssize_t size
    double* q       # (count, dim)


cdef bint _pick_interval(const Path* path, uint64_t* rng, double* u, double* v,
                         Py_ssize_t* iu, Py_ssize_t* iv) noexcept nogil:
    """Two random points of the path, in order: edge ``iu`` at fraction ``u``, edge ``iv``
    at ``v`` (``iv = count - 1``: the last vertex); False when both fall on one edge or the
    first on the last vertex (no shortcut between them)."""
    cdef double a = _uniform(rng) * (path.count - 1)
    cdef double b = _uniform(rng) * (path.count - 1)
    if a > b:
        a, b = b, a
    iu[0] = <Py_ssize_t>a
    iv[0] = <Py_ssize_t>b
    if iu[0] == iv[0] or iu[0] >= path.count - 1:
        return False
    u[0] = a - iu[0]
    v[0] = b - iv[0]
    return True


cdef void _edge_point(const Path* path, Py_ssize_t i, double frac, Py_ssize_t dim,
                      double* out) noexcept nogil:
    """The point (dim,) at ``frac`` along the path's edge ``i`` (its last vertex for
    ``i = count - 1``) into ``out``."""
    cdef Py_ssize_t j
    for j in range(dim):
        if i < path.count - 1:
            out[j] = path.q[i * dim + j] + frac * (path.q[(i + 1) * dim + j] - path.q[i * dim + j])
        else:
            out[j] = path.q[i * dim + j]


cdef int _path_reserve(Path* p, Py_ssize_t count, Py_ssize_t dim) except -1:
    if count > p.size:
        p.size = 2 * count + 16
        p.q = <double*>realloc(p.q, p.size * dim * sizeof(double))
        if p.q == NULL:
            raise MemoryError()
    return 0


cdef struct Tree:
    Py_ssize_t count
    Py_ssize_t size
    double* q           # (size, dim)
    double* s           # (size,): the path parameter of each node
    Py_ssize_t* parent  # (size,), -1 at the root
    bint forward        # edges run from a node to its children (the start's tree)


cdef class Checker:
    """Margins, edge certificates and the detour search of one scene.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
        The packed geometry (``vgt.kernels.kinematics``).
    n : int
        Modules.
    ends : array of int64, shape (m, 2)
        Every member's end points, rows into the ``9 n + 3`` joints.
    member_module : array of int64, shape (m,)
        Each member's module (``-1``: the base battens).
    kinds, params : arrays, shapes (b,) int64 and (b, PARAM_SIZE) float64
        The packed obstacles (``vgt.kernels.distance``); ``b = 0``: none.
    ob_centre, ob_radius : arrays, shapes (b, 3) and (b,)
        A ball holding each obstacle (the screen of the margin; ``inf``: none).
    radius : float
        The members' radius (length unit).
    need, need_self : float
        The required clearance to the obstacles and between members (length unit).
    lo, hi : float
        The stroke (length unit).
    """

    cdef double[::1] p
    cdef Py_ssize_t n, dim, npt
    cdef int64_t[:, ::1] ends
    cdef int64_t[::1] module
    cdef int64_t[::1] kinds
    cdef double[:, ::1] params, ob_centre
    cdef double[::1] ob_radius
    cdef double radius, need, need_self, lo, hi
    cdef bint has_self
    cdef double[:, ::1] theta, nodes, points, hi_pts, lo_pts
    cdef double[:, :, ::1] rots, parent
    cdef unsigned char[::1] status
    cdef double[::1] q, dq
    #: Configurations evaluated (margins), and those for speeds only, since construction.
    cdef public Py_ssize_t evaluations
    cdef public Py_ssize_t speed_evaluations

    def __init__(self, const double[::1] p, Py_ssize_t n, const int64_t[:, ::1] ends,
                 const int64_t[::1] member_module, const int64_t[::1] kinds,
                 const double[:, ::1] params, const double[:, ::1] ob_centre,
                 const double[::1] ob_radius, double radius, double need, double need_self,
                 double lo, double hi):
        cdef Py_ssize_t e, m = ends.shape[0], b = kinds.shape[0]
        _check_p(p)
        _check_packed(kinds, params)
        _check_rows("ob_centre", ob_centre.shape[0], b)
        _check_rows("ob_radius", ob_radius.shape[0], b)
        if ob_centre.shape[1] != 3:
            raise ValueError(f"ob_centre: expected 3 columns, got {ob_centre.shape[1]}")
        if n < 1:
            raise ValueError(f"n: expected at least one module, got {n}")
        self.npt = 9 * n + 3
        if ends.shape[1] != 2:
            raise ValueError(f"ends: expected 2 columns, got {ends.shape[1]}")
        if member_module.shape[0] != m:
            raise ValueError(f"member_module: expected {m} entries, got {member_module.shape[0]}")
        for e in range(m):
            if not (0 <= ends[e, 0] < self.npt and 0 <= ends[e, 1] < self.npt):
                raise ValueError(f"ends: row {e} indexes outside the {self.npt} joints")
            if not (-1 <= member_module[e] < n):
                raise ValueError(f"member_module: entry {e} is {member_module[e]}")
        if not (lo < hi):
            raise ValueError(f"lo, hi: expected lo < hi, got {lo}, {hi}")
        self.p = np.array(p)
        self.n, self.dim = n, 3 * n
        self.ends = np.array(ends)
        self.module = np.array(member_module)
        self.kinds = np.array(kinds)
        self.params = np.array(params)
        self.ob_centre = np.array(ob_centre)
        self.ob_radius = np.array(ob_radius)
        self.radius, self.need, self.need_self = radius, need, need_self
        self.lo, self.hi = lo, hi
        self.has_self = n >= 2
        self.theta = np.empty((n, 3))
        self.nodes = np.empty((n, 3))
        self.rots = np.empty((n, 3, 3))
        self.parent = np.empty((n, 3, 3))
        self.status = np.empty(n, dtype=np.uint8)
        self.points = np.empty((self.npt, 3))
        self.hi_pts = np.empty((self.npt, 3))
        self.lo_pts = np.empty((self.npt, 3))
        self.q = np.empty(self.dim)
        self.dq = np.empty(self.dim)
        self.evaluations = 0
        self.speed_evaluations = 0

    # ------------------------------------------------------------------ one configuration

    cdef bint _joints(self, const double* act, double[:, ::1] out) noexcept:
        """Forward kinematics and joints into ``out``; False if a module does not assemble."""
        cdef double residual
        if _chain_fk_one(&self.p[0], act, act, True, self.n, &self.theta[0, 0],
                         &self.nodes[0, 0], &self.rots[0, 0, 0], &residual,
                         &self.status[0]) >= 0:
            return False
        _chain_joints_one(&self.p[0], &self.theta[0, 0], &self.nodes[0, 0],
                          &self.rots[0, 0, 0], self.n, &out[0, 0], &self.parent[0, 0, 0])
        return True

    cdef double _obstacle_clearance(self, double below) noexcept:
        """The least member x obstacle clearance (distance less the radius) of the joints in
        ``self.points`` if it is below ``below``, else ``below`` (``+inf`` without obstacles).

        A pair is measured only if the distance of the member's ball (centre
        its midpoint) to the obstacle's bounding ball, less the radius, is
        below the least clearance met so far: a lower bound, since the signed
        distance to a set is at least that to a ball holding it.
        """
        cdef double best = below, d, half, gap, t, x
        cdef double g[3]
        cdef Py_ssize_t o, e, k
        cdef const double* a
        cdef const double* b
        for o in range(self.kinds.shape[0]):
            for e in range(self.ends.shape[0]):
                a = &self.points[self.ends[e, 0], 0]
                b = &self.points[self.ends[e, 1], 0]
                half = 0.0
                gap = 0.0
                for k in range(3):
                    x = 0.5 * (b[k] - a[k])
                    half += x * x
                    x = a[k] + x - self.ob_centre[o, k]
                    gap += x * x
                if sqrt(gap) - sqrt(half) - self.ob_radius[o] - self.radius >= best:
                    continue
                d = _segment(self.kinds[o], &self.params[o, 0], a, b, g, &t) - self.radius
                if d < best or d != d:
                    best = d
        return best

    cdef double _own_clearance(self, double below) except? -2e300:
        """The least self-clearance of the joints in ``self.points`` if below ``below``, else
        ``below`` (``+inf`` for one module)."""
        cdef Py_ssize_t pair[2]
        if not self.has_self:
            return INFINITY
        return _self_minimum(self.points, self.ends, self.module, self.radius, below, pair)

    cdef double _point_margin(self, double cap) except? -2e300:
        """``min(margin, cap)`` of the joints in ``self.points``, exactly (``cap = inf``: the
        margin); the arm against itself is measured only below the self-clearance that would
        set the margin."""
        cdef double mo = cap, ms = INFINITY, limit
        if self.kinds.shape[0] > 0:
            mo = self._obstacle_clearance(cap + self.need) - self.need
            mo = mo if mo < cap else cap
        if self.has_self:
            limit = 2.0 * mo + self.need_self if isfinite(mo) else INFINITY
            ms = 0.5 * (self._own_clearance(limit) - self.need_self)
        return mo if mo < ms else ms

    cdef int _margin(self, const double* act, double cap, double* m) except -1:
        """``m`` := ``min(margin, cap)`` of ``act`` (3n,); returns 1 if it does not assemble."""
        self.evaluations += 1
        if not self._joints(act, self.points):
            return 1
        m[0] = self._point_margin(cap)
        return 0

    cdef int _sample(self, const double* qa, const double* dq, double s, double h, double cap,
                     double* m, double* v) except -1:
        """``min(margin, cap)`` and the largest end-point speed at ``qa + s dq``; 1 if it does
        not assemble."""
        cdef Py_ssize_t j
        for j in range(self.dim):
            self.q[j] = qa[j] + s * dq[j]
        if self._margin(&self.q[0], cap, m):
            return 1
        if h <= 0.0:
            v[0] = 0.0
            return 0
        self.speed_evaluations += 2
        for j in range(self.dim):
            self.q[j] = qa[j] + (s + h) * dq[j]
        if not self._joints(&self.q[0], self.hi_pts):
            return 1
        for j in range(self.dim):
            self.q[j] = qa[j] + (s - h) * dq[j]
        if not self._joints(&self.q[0], self.lo_pts):
            return 1
        v[0] = self._end_speed(2.0 * h)
        return 0

    cdef double _end_speed(self, double width) noexcept:
        """The largest member end-point speed ``|hi - lo| / width`` of the joints in
        ``self.hi_pts`` and ``self.lo_pts``, ``width`` apart in the path parameter."""
        cdef Py_ssize_t e, k, j, idx
        cdef double d, x, best = 0.0
        for e in range(self.ends.shape[0]):
            for k in range(2):
                idx = self.ends[e, k]
                d = 0.0
                for j in range(3):
                    x = (self.hi_pts[idx, j] - self.lo_pts[idx, j]) / width
                    d += x * x
                best = d if d > best else best
        return sqrt(best)

    cdef bint _in_stroke(self, const double* q) noexcept:
        cdef Py_ssize_t j
        for j in range(self.dim):
            if q[j] < self.lo or q[j] > self.hi:
                return False
        return True

    # ------------------------------------------------------------------ one straight move

    cdef int _certify(self, const double* qa, const double* qb, double buffer, double safety,
                      double speed_ratio, Py_ssize_t initial, double min_step,
                      Py_ssize_t max_evals, double cap, Record* rec, double* low) except -1:
        """The certificate of ``qa -> qb`` (module docstring): a reason code, ``low`` := the
        least lower bound met; with ``rec`` the breakpoints visited (all of them on success).
        The margins are capped at ``cap`` (a lower bound: still a certificate; ``inf``: the
        certificate of ``certify_segment``)."""
        cdef double* dq = &self.dq[0]
        cdef double stack[_STACK * 6]
        cdef double norm = 0.0, h, s0, m0, v0, s1, m1, v1, sm, mm, vm, ds, big, lb, x
        cdef Py_ssize_t top = 0, i, j, evals = 0
        cdef bint finite = False
        low[0] = INFINITY
        sm = mm = vm = 0.0
        if not (self._in_stroke(qa) and self._in_stroke(qb)):
            return STROKE
        for j in range(self.dim):
            dq[j] = qb[j] - qa[j]
            x = fabs(dq[j])
            norm = x if x > norm else norm
        h = _FD_STEP / norm if norm > 0 else 0.0
        if initial < 1:
            initial = 1
        if initial + 1 > _STACK:
            initial = _STACK - 1
        # the initial breakpoints, right to left onto the stack (popped left to right)
        for i in range(initial, -1, -1):
            s1 = 1.0 if i == initial else i * (1.0 / initial)
            if self._sample(qa, dq, s1, h, cap, &m1, &v1):
                return ASSEMBLY
            evals += 1
            m1 -= buffer
            finite = finite or isfinite(m1)
            if m1 < 0:
                return COLLISION
            if i < initial:
                _push(stack, top, s1, m1, v1, sm, mm, vm)
                top += 1
            sm, mm, vm = s1, m1, v1
        if rec != NULL:
            _record(rec, sm, mm, vm, INFINITY)
        if not finite:  # nothing to come near: no obstacle and a single module
            while top > 0:
                top -= 1
                if rec != NULL:
                    _record(rec, stack[6 * top + 3], stack[6 * top + 4], stack[6 * top + 5],
                            INFINITY)
            return CERTIFIED
        while top > 0:  # intervals (s0, m0, v0, s1, m1, v1), the leftmost on top
            top -= 1
            s0, m0, v0 = stack[6 * top], stack[6 * top + 1], stack[6 * top + 2]
            s1, m1, v1 = stack[6 * top + 3], stack[6 * top + 4], stack[6 * top + 5]
            ds = s1 - s0
            big = v0 if v0 > v1 else v1
            lb = 0.5 * (m0 + m1 - safety * big * ds)
            x = v1 if v0 > v1 else v0
            if (lb < 0 or big > speed_ratio * x + 1e-12) and ds > min_step:
                if evals > max_evals or top + 2 > _STACK:
                    return UNDECIDED
                sm = 0.5 * (s0 + s1)
                if self._sample(qa, dq, sm, h, cap, &mm, &vm):
                    return ASSEMBLY
                evals += 1
                mm -= buffer
                if mm < 0:
                    return COLLISION
                _push(stack, top, sm, mm, vm, s1, m1, v1)
                _push(stack, top + 1, s0, m0, v0, sm, mm, vm)
                top += 2
                continue
            if lb < 0:
                return UNDECIDED
            low[0] = lb if lb < low[0] else low[0]
            if rec != NULL:
                _record(rec, s1, m1, v1, lb)
        return CERTIFIED

    cdef bint _clear(self, const double* qa, const double* qb, const double* opts) except -1:
        """The search's edge test: certified with ``opts`` (buffer, safety, speed_ratio,
        initial, min_step, max_evals, cap)."""
        cdef double low
        return self._certify(qa, qb, opts[0], opts[1], opts[2], <Py_ssize_t>opts[3], opts[4],
                             <Py_ssize_t>opts[5], opts[6], NULL, &low) == CERTIFIED

    # ------------------------------------------------------------------ Python entries

    def margins(self, const double[:, :, ::1] act):
        """The margin of each configuration (k, n, 3), shape (k,); NaN where one does not assemble."""
        cdef Py_ssize_t c
        cdef double m
        if act.shape[1] != self.n or act.shape[2] != 3:
            raise ValueError(f"act: expected shape (k, {self.n}, 3)")
        out = np.empty(act.shape[0])
        cdef double[::1] o = out
        for c in range(act.shape[0]):
            o[c] = np.nan if self._margin(&act[c, 0, 0], INFINITY, &m) else m
        return out

    def margin_speeds(self, const double[:, :, ::1] act, const double[:, :, ::1] hi,
                      const double[:, :, ::1] lo, const double[::1] width):
        """Margins and largest member end-point speeds along a path, as :meth:`certify`'s.

        Parameters
        ----------
        act : array, shape (k, n, 3)
            Configurations (length unit) whose margins are measured.
        hi, lo : array, shape (k, n, 3)
            Configurations a little after and before each of ``act`` on the path.
        width : array, shape (k,)
            Their path-parameter distance (> 0).

        Returns
        -------
        (array, array), shapes (k,)
            The margin of each configuration (NaN where one does not assemble)
            and ``max |P(hi) - P(lo)| / width`` over the member end points ``P``
            (NaN where ``hi`` or ``lo`` does not assemble).
        """
        cdef Py_ssize_t c, k = act.shape[0]
        cdef double m
        for name, arr in (("act", act), ("hi", hi), ("lo", lo)):
            if arr.shape[0] != k or arr.shape[1] != self.n or arr.shape[2] != 3:
                raise ValueError(f"{name}: expected shape ({k}, {self.n}, 3)")
        if width.shape[0] != k:
            raise ValueError(f"width: expected {k} entries, got {width.shape[0]}")
        margin, speed = np.empty(k), np.empty(k)
        cdef double[::1] om = margin
        cdef double[::1] ov = speed
        for c in range(k):
            om[c] = np.nan if self._margin(&act[c, 0, 0], INFINITY, &m) else m
            self.speed_evaluations += 2
            if (self._joints(&hi[c, 0, 0], self.hi_pts)
                    and self._joints(&lo[c, 0, 0], self.lo_pts)):
                ov[c] = self._end_speed(width[c])
            else:
                ov[c] = np.nan
        return margin, speed

    def clearances(self, const double[:, :, ::1] act):
        """Obstacle clearance and self-clearance of each configuration (k, n, 3), exactly.

        As ``vgt.motion.clearance.sample_clearances``: the least member
        surface distance to any obstacle (``inf`` without obstacles) and
        between members of modules two or more apart (``inf`` for one
        module). Returns two arrays of shape (k,); NaN where one does not assemble.
        """
        cdef Py_ssize_t c
        if act.shape[1] != self.n or act.shape[2] != 3:
            raise ValueError(f"act: expected shape (k, {self.n}, 3)")
        clear, own = np.empty(act.shape[0]), np.empty(act.shape[0])
        cdef double[::1] oc = clear
        cdef double[::1] os = own
        for c in range(act.shape[0]):
            self.evaluations += 1
            if not self._joints(&act[c, 0, 0], self.points):
                oc[c] = os[c] = np.nan
                continue
            oc[c] = self._obstacle_clearance(INFINITY)
            os[c] = self._own_clearance(INFINITY)
        return clear, own

    def certify(self, const double[:, ::1] qa, const double[:, ::1] qb, double buffer=0.0,
                double safety=1.5, double speed_ratio=1.25, Py_ssize_t initial=8,
                double min_step=1e-6, Py_ssize_t max_evaluations=200_000):
        """The certificate of the straight move ``qa -> qb`` (both (n, 3)).

        Returns
        -------
        (int, array, array, array, array, int)
            The reason code (:data:`REASONS`), the breakpoints ``s``, the
            margins there less ``buffer``, the lower bounds of the intervals
            (one fewer), the speeds, and the configurations evaluated.
            On success every breakpoint; otherwise those up to the failure.
        """
        cdef Record rec
        cdef double low
        cdef Py_ssize_t before = self.evaluations, i
        if qa.shape[0] != self.n or qa.shape[1] != 3 or qb.shape[0] != self.n or qb.shape[1] != 3:
            raise ValueError(f"qa, qb: expected shape ({self.n}, 3)")
        rec.count = rec.size = 0
        rec.s = rec.m = rec.v = rec.lb = NULL
        try:
            code = self._certify(&qa[0, 0], &qb[0, 0], buffer, safety, speed_ratio, initial,
                                 min_step, max_evaluations, INFINITY, &rec, &low)
            s, m, v = np.empty(rec.count), np.empty(rec.count), np.empty(rec.count)
            lb = np.empty(max(rec.count - 1, 0))
            for i in range(rec.count):
                s[i], m[i], v[i] = rec.s[i], rec.m[i], rec.v[i]
                if i > 0:
                    lb[i - 1] = rec.lb[i]
            return code, s, m, lb, v, self.evaluations - before
        finally:
            free(rec.s)
            free(rec.m)
            free(rec.v)
            free(rec.lb)

    # ------------------------------------------------------------------ the search

    cdef bint _reaches(self, double s0, const double* q0, double s1, const double* q1,
                       double speed) noexcept:
        """``(s1, q1)`` is within the cone of ``(s0, q0)``: ``|q1 - q0|_inf <= speed (s1 - s0)``."""
        if speed == INFINITY:
            return True
        return s1 >= s0 and _maxnorm(q0, q1, self.dim) <= speed * (s1 - s0) * (1.0 + 1e-12)

    cdef Py_ssize_t _nearest(self, const Tree* t, double s, const double* q,
                             double speed) noexcept:
        """The node of ``t`` nearest ``q`` (Euclidean) among those joined to ``(s, q)`` within
        the cone (forward from the node for the start's tree, backward for the goal's); -1."""
        cdef Py_ssize_t i, j, best = -1
        cdef double d, x, least = INFINITY
        cdef const double* p
        for i in range(t.count):
            p = &t.q[i * self.dim]
            if t.forward:
                if not self._reaches(t.s[i], p, s, q, speed):
                    continue
            elif not self._reaches(s, q, t.s[i], p, speed):
                continue
            d = 0.0
            for j in range(self.dim):
                x = p[j] - q[j]
                d += x * x
            if d < least:
                least, best = d, i
        return best

    cdef int _extend(self, Tree* t, double s, const double* target, double step, double speed,
                     const double* opts, Path* edges) except -1:
        """One RRT step of ``t`` towards ``(s, target)``: _TRAPPED, _ADVANCED or _REACHED."""
        cdef Py_ssize_t near = self._nearest(t, s, target, speed), j, dim = self.dim
        cdef double d = 0.0, x, f
        cdef double* a
        cdef double* new
        if near < 0 or t.count == t.size:
            return _TRAPPED
        a = &t.q[near * dim]
        for j in range(dim):
            x = target[j] - a[j]
            d += x * x
        d = sqrt(d)
        if d <= 0.0:
            return _REACHED
        new = &t.q[t.count * dim]
        f = step / d if d > step else 1.0
        for j in range(dim):
            new[j] = a[j] + f * (target[j] - a[j])
        t.s[t.count] = t.s[near] + f * (s - t.s[near])  # on the chord: inside both cones
        edges.count += 1
        if not self._clear(a, new, opts):
            return _TRAPPED
        t.parent[t.count] = near
        t.count += 1
        return _REACHED if f == 1.0 else _ADVANCED

    cdef bint _sample_cone(self, uint64_t* rng, const double* qa, const double* qb,
                           double speed, double* s, double* q) noexcept:
        """A uniform ``s`` in [0, 1] and ``q`` uniform in the stroke's box within both cones
        (``|q - qa|_inf <= speed s``, ``|qb - q|_inf <= speed (1 - s)``); False if empty."""
        cdef Py_ssize_t j
        cdef double lo, hi, x
        s[0] = _uniform(rng)
        for j in range(self.dim):
            lo, hi = self.lo, self.hi
            if speed != INFINITY:
                x = qa[j] - speed * s[0]
                lo = x if x > lo else lo
                x = qb[j] - speed * (1.0 - s[0])
                lo = x if x > lo else lo
                x = qa[j] + speed * s[0]
                hi = x if x < hi else hi
                x = qb[j] + speed * (1.0 - s[0])
                hi = x if x < hi else hi
            if lo > hi:
                return False
            q[j] = lo + (hi - lo) * _uniform(rng)
        return True

    cdef int _rrt_connect(self, Tree* ta, Tree* tb, uint64_t* rng, double step, double speed,
                          Py_ssize_t max_nodes, const double* opts, Path* edges,
                          Path* out) except -1:
        """Grow ``ta`` (from the start, ``s = 0``) and ``tb`` (from the goal, ``s = 1``) until
        they meet, every node within the cones of ``speed``; the path into ``out``;
        returns 1 if found, 0 if the nodes ran out."""
        cdef Tree* grow = ta
        cdef Tree* other = tb
        cdef Tree* swap
        cdef double* rand_q = <double*>malloc(self.dim * sizeof(double))
        cdef double rand_s
        cdef Py_ssize_t j, i, k, k_a, na, nb, dim = self.dim, draws = 0
        cdef int r
        if rand_q == NULL:
            raise MemoryError()
        try:
            while ta.count + tb.count < max_nodes and draws < 50 * max_nodes:
                draws += 1
                if not self._sample_cone(rng, ta.q, tb.q, speed, &rand_s, rand_q):
                    continue
                r = self._extend(grow, rand_s, rand_q, step, speed, opts, edges)
                if r != _TRAPPED:
                    r = _ADVANCED
                    while r == _ADVANCED:  # connect the other tree to the new node
                        r = self._extend(other, grow.s[grow.count - 1],
                                         &grow.q[(grow.count - 1) * dim], step, speed, opts,
                                         edges)
                    if r == _REACHED:
                        na = ta.count - 1
                        nb = tb.count - 1
                        # the start tree's branch, reversed, then the goal tree's (their
                        # last nodes are the same point: the repeat is dropped later)
                        k_a = 0
                        i = na
                        while i >= 0:
                            k_a += 1
                            i = ta.parent[i]
                        k = k_a
                        i = nb
                        while i >= 0:
                            k += 1
                            i = tb.parent[i]
                        _path_reserve(out, k, dim)
                        out.count = k
                        i, j = na, k_a - 1
                        while i >= 0:
                            memcpy(&out.q[j * dim], &ta.q[i * dim], dim * sizeof(double))
                            j -= 1
                            i = ta.parent[i]
                        i, j = nb, k_a
                        while i >= 0:
                            memcpy(&out.q[j * dim], &tb.q[i * dim], dim * sizeof(double))
                            j += 1
                            i = tb.parent[i]
                        return 1
                swap = grow
                grow = other
                other = swap
            return 0
        finally:
            free(rand_q)

    cdef void _drop_repeats(self, Path* path) noexcept:
        """Remove vertices equal to the one before (zero-length edges)."""
        cdef Py_ssize_t i, k = 1, dim = self.dim
        for i in range(1, path.count):
            if _maxnorm(&path.q[(k - 1) * dim], &path.q[i * dim], dim) > 0.0 or i == path.count - 1:
                if i != k:
                    memcpy(&path.q[k * dim], &path.q[i * dim], dim * sizeof(double))
                k += 1
        if k >= 2 and _maxnorm(&path.q[(k - 2) * dim], &path.q[(k - 1) * dim], dim) == 0.0:
            memcpy(&path.q[(k - 2) * dim], &path.q[(k - 1) * dim], dim * sizeof(double))
            k -= 1
        path.count = k

    cdef int _shortcut(self, Path* path, uint64_t* rng, Py_ssize_t tries, const double* opts,
                       Path* edges, Path* work) except -1:
        """Random shortcuts between points of the path's edges (module docstring)."""
        cdef Py_ssize_t it, iu, iv, k, j, dim = self.dim, count
        cdef double u, v, x, before, after
        cdef double* pu = <double*>malloc(2 * dim * sizeof(double))
        cdef double* pv
        if pu == NULL:
            raise MemoryError()
        pv = &pu[dim]
        try:
            for it in range(tries):
                if path.count < 3:
                    break
                if not _pick_interval(path, rng, &u, &v, &iu, &iv):
                    continue
                _edge_point(path, iu, u, dim, pu)
                _edge_point(path, iv, v, dim, pv)
                before = _maxnorm(pu, &path.q[(iu + 1) * dim], dim)
                for k in range(iu + 1, iv):
                    before += _maxnorm(&path.q[k * dim], &path.q[(k + 1) * dim], dim)
                before += _maxnorm(&path.q[iv * dim], pv, dim)
                after = _maxnorm(pu, pv, dim)
                if after >= before * (1.0 - 1e-9):
                    continue
                edges.count += 1
                if not self._clear(pu, pv, opts):
                    continue
                # path[:iu + 1] + pu + pv + path[iv + 1:]
                count = (iu + 1) + 2 + (path.count - iv - 1)
                _path_reserve(work, count, dim)
                memcpy(work.q, path.q, (iu + 1) * dim * sizeof(double))
                memcpy(&work.q[(iu + 1) * dim], pu, dim * sizeof(double))
                memcpy(&work.q[(iu + 2) * dim], pv, dim * sizeof(double))
                memcpy(&work.q[(iu + 3) * dim], &path.q[(iv + 1) * dim],
                       (path.count - iv - 1) * dim * sizeof(double))
                work.count = count
                _path_reserve(path, count, dim)
                memcpy(path.q, work.q, count * dim * sizeof(double))
                path.count = count
                self._drop_repeats(path)
        finally:
            free(pu)
        return 0

    cdef int _partial(self, Path* path, uint64_t* rng, Py_ssize_t tries, const double* opts,
                      Path* edges, Path* work) except -1:
        """Partial shortcuts (Geraerts and Overmars, 2007): between two random points of the
        path, one actuator or one module's three made linear in the path's max-norm arc
        length, the others kept; kept when the max-norm length drops and every new edge is
        certified."""
        cdef Py_ssize_t it, iu, iv, k, j, c, first, width, dim = self.dim, count, inner
        cdef double u, v, before, after, arc, total
        cdef double* sub
        cdef bint ok
        for it in range(tries):
            if path.count < 3:
                break
            if not _pick_interval(path, rng, &u, &v, &iu, &iv):
                continue
            c = <Py_ssize_t>(_next(rng) % <uint64_t>(dim + self.n))
            first, width = (c, 1) if c < dim else (3 * (c - dim), 3)
            inner = iv - iu  # vertices iu + 1 .. iv, between pu and pv
            _path_reserve(work, inner + 2, dim)
            sub = work.q
            _edge_point(path, iu, u, dim, sub)
            _edge_point(path, iv, v, dim, &sub[(inner + 1) * dim])
            memcpy(&sub[dim], &path.q[(iu + 1) * dim], inner * dim * sizeof(double))
            before = 0.0
            for k in range(inner + 1):
                before += _maxnorm(&sub[k * dim], &sub[(k + 1) * dim], dim)
            if before <= 0.0:
                continue
            arc = 0.0
            for k in range(1, inner + 1):  # the arc length at each vertex, as it was
                arc += _maxnorm(&sub[0] if k == 1 else &path.q[(iu + k - 1) * dim],
                                &path.q[(iu + k) * dim], dim)
                for j in range(first, first + width):
                    sub[k * dim + j] = sub[j] + (arc / before) * (sub[(inner + 1) * dim + j]
                                                                  - sub[j])
            after = 0.0
            for k in range(inner + 1):
                after += _maxnorm(&sub[k * dim], &sub[(k + 1) * dim], dim)
            if after >= before * (1.0 - 1e-9):
                continue
            ok = True
            for k in range(inner + 1):
                edges.count += 1
                if not self._clear(&sub[k * dim], &sub[(k + 1) * dim], opts):
                    ok = False
                    break
            if not ok:
                continue
            # path[:iu + 1] + sub + path[iv + 1:]
            count = (iu + 1) + (inner + 2) + (path.count - iv - 1)
            _path_reserve(path, count + 1, dim)
            memmove(&path.q[(iu + 1 + inner + 2) * dim], &path.q[(iv + 1) * dim],
                    (path.count - iv - 1) * dim * sizeof(double))
            memcpy(&path.q[(iu + 1) * dim], sub, (inner + 2) * dim * sizeof(double))
            path.count = count
            self._drop_repeats(path)
        return 0

    cdef int _remove_vertices(self, Path* path, const double* opts, Path* edges) except -1:
        """From each vertex, the farthest later vertex it sees directly; those between go."""
        cdef Py_ssize_t i = 0, j, dim = self.dim, gone
        while i < path.count - 2:
            j = path.count - 1
            while j > i + 1:
                edges.count += 1
                if self._clear(&path.q[i * dim], &path.q[j * dim], opts):
                    gone = j - i - 1
                    memcpy(&path.q[(i + 1) * dim], &path.q[j * dim],
                           (path.count - j) * dim * sizeof(double))
                    path.count -= gone
                    break
                j -= 1
            i += 1
        return 0

    cdef int _pull(self, Path* path, Py_ssize_t sweeps, const double* opts,
                   Path* edges) except -1:
        """Pull each vertex towards the closest point adding nothing to its edges' max-norm
        length (module docstring), by halving steps; kept with both edges certified."""
        cdef Py_ssize_t sweep, i, j, half, dim = self.dim
        cdef double la, lb, d, t, lo_j, hi_j, x, alpha
        cdef double* a
        cdef double* b
        cdef double* w
        cdef double* target = <double*>malloc(2 * dim * sizeof(double))
        cdef double* trial
        cdef bint moved
        if target == NULL:
            raise MemoryError()
        trial = &target[dim]
        try:
            for sweep in range(sweeps):
                moved = False
                for i in range(1, path.count - 1):
                    a, w, b = &path.q[(i - 1) * dim], &path.q[i * dim], &path.q[(i + 1) * dim]
                    la, lb, d = _maxnorm(a, w, dim), _maxnorm(w, b, dim), _maxnorm(a, b, dim)
                    if la + lb <= d * (1.0 + 1e-9):
                        continue
                    t = la / (la + lb)
                    for j in range(dim):
                        lo_j = a[j] - t * d
                        x = b[j] - (1.0 - t) * d
                        lo_j = x if x > lo_j else lo_j
                        hi_j = a[j] + t * d
                        x = b[j] + (1.0 - t) * d
                        hi_j = x if x < hi_j else hi_j
                        x = w[j]
                        target[j] = lo_j if x < lo_j else (hi_j if x > hi_j else x)
                    alpha = 1.0
                    for half in range(4):
                        for j in range(dim):
                            trial[j] = w[j] + alpha * (target[j] - w[j])
                        alpha *= 0.5
                        edges.count += 2
                        if self._clear(a, trial, opts) and self._clear(trial, b, opts):
                            memcpy(w, trial, dim * sizeof(double))
                            moved = True
                            break
                if not moved:
                    break
        finally:
            free(target)
        return 0

    def plan(self, const double[:, ::1] start, const double[:, ::1] goal, uint64_t seed=0, *,
             double step=50.0, factors=(1.0, 1.1, 1.25, 1.6, 2.5, INFINITY),
             Py_ssize_t max_nodes=400, double buffer=0.0,
             Py_ssize_t shortcuts=30, Py_ssize_t partials=60, Py_ssize_t sweeps=4,
             double safety=1.5,
             double speed_ratio=1.25, Py_ssize_t initial=2, double min_step=1e-6,
             Py_ssize_t max_evaluations=20_000, double cap=INFINITY):
        """A polyline ``start -> goal`` whose every edge is certified with ``buffer``.

        RRT-Connect, shortcuts, vertex removal, pulls (module docstring).

        Parameters
        ----------
        start, goal : array, shape (n, 3)
            Actuator lengths (length unit) in the stroke.
        seed : int
            Seed of the samples and of the shortcuts.
        step : float
            Largest tree edge, Euclidean in actuator space (length unit).
        factors : sequence of float
            The cones tried in turn: RRT-Connect in ``(s, q)``, ``s`` in [0, 1],
            every node within ``|q - start|_inf <= c s`` and
            ``|goal - q|_inf <= c (1 - s)`` and every edge within the same
            slope, ``c = factor * |goal - start|_inf``: the path's max-norm
            length is then at most ``c``. ``inf``: no cone (plain RRT-Connect).
        max_nodes : int
            Nodes of both trees together before a factor is given up.
        buffer : float
            Margin kept on every edge (length unit, >= 0).
        shortcuts : int
            Random shortcut tries.
        partials : int
            Random partial shortcut tries (one actuator or one module).
        sweeps : int
            Largest number of pull sweeps.
        safety, speed_ratio, initial, min_step, max_evaluations
            The search's edge certificates (:meth:`certify`).
        cap : float
            The search's margins are capped there (length unit): the same
            certificate on a lower bound, measured faster (fewer pairs).

        Returns
        -------
        (int, array, dict)
            :data:`PLAN_FOUND` (or ``PLAN_NOT_FOUND``, ``PLAN_BAD_END``), the
            waypoints (K + 2, n, 3) (start and goal only when not found), and
            counts and stage times: ``nodes``, ``edges`` (edge certificates
            asked), ``evaluations`` (margins), ``speed_evaluations``,
            ``rrt_s``, ``shortcut_s``, ``pull_s``, ``rrt_vertices``, ``factor``
            (the cone's factor that found the path; NaN if none).
        """
        cdef Tree ta, tb
        cdef Path path, work, edges
        cdef uint64_t rng = seed
        cdef double opts[7]
        cdef double t0, t1, t2, t3, m
        cdef Py_ssize_t dim = self.dim, size, e0 = self.evaluations, s0 = self.speed_evaluations
        cdef Py_ssize_t rrt_vertices = 0, nodes = 0
        cdef double reach, found_factor = np.nan
        cdef int status = PLAN_NOT_FOUND
        if (start.shape[0] != self.n or start.shape[1] != 3 or goal.shape[0] != self.n
                or goal.shape[1] != 3):
            raise ValueError(f"start, goal: expected shape ({self.n}, 3)")
        if not (step > 0):
            raise ValueError(f"step: expected > 0, got {step}")
        if not (buffer >= 0):
            raise ValueError(f"buffer: expected >= 0, got {buffer}")
        opts[0], opts[1], opts[2] = buffer, safety, speed_ratio
        opts[3], opts[4], opts[5], opts[6] = initial, min_step, max_evaluations, cap
        size = max_nodes + 2
        ta.q = <double*>malloc(size * dim * sizeof(double))
        tb.q = <double*>malloc(size * dim * sizeof(double))
        ta.parent = <Py_ssize_t*>malloc(size * sizeof(Py_ssize_t))
        tb.parent = <Py_ssize_t*>malloc(size * sizeof(Py_ssize_t))
        ta.s = <double*>malloc(size * sizeof(double))
        tb.s = <double*>malloc(size * sizeof(double))
        ta.forward, tb.forward = True, False
        path.count = path.size = work.count = work.size = edges.count = edges.size = 0
        path.q = work.q = edges.q = NULL
        t0 = t1 = t2 = t3 = _now()
        try:
            if (ta.q == NULL or tb.q == NULL or ta.parent == NULL or tb.parent == NULL
                    or ta.s == NULL or tb.s == NULL):
                raise MemoryError()
            ta.count = tb.count = 1
            ta.size = tb.size = size
            ta.parent[0] = tb.parent[0] = -1
            ta.s[0], tb.s[0] = 0.0, 1.0
            memcpy(ta.q, &start[0, 0], dim * sizeof(double))
            memcpy(tb.q, &goal[0, 0], dim * sizeof(double))
            if (self._margin(ta.q, cap, &m) or not m >= buffer or not self._in_stroke(ta.q)
                    or self._margin(tb.q, cap, &m) or not m >= buffer
                    or not self._in_stroke(tb.q)):
                status = PLAN_BAD_END
            else:
                # the straight move first: a detour is only searched when it is not clear
                edges.count += 1
                if self._clear(ta.q, tb.q, opts):
                    _path_reserve(&path, 2, dim)
                    memcpy(path.q, ta.q, dim * sizeof(double))
                    memcpy(&path.q[dim], tb.q, dim * sizeof(double))
                    path.count = 2
                    status = PLAN_FOUND
                else:
                    reach = _maxnorm(ta.q, tb.q, dim)
                    for factor in factors:
                        ta.count = tb.count = 1
                        if self._rrt_connect(&ta, &tb, &rng, step, float(factor) * reach,
                                             max_nodes, opts, &edges, &path):
                            status = PLAN_FOUND
                            found_factor = float(factor)
                        nodes += ta.count + tb.count
                        if status == PLAN_FOUND:
                            break
                t1 = _now()
                if status == PLAN_FOUND and path.count > 2:
                    rrt_vertices = path.count
                    self._drop_repeats(&path)
                    self._shortcut(&path, &rng, shortcuts, opts, &edges, &work)
                    self._partial(&path, &rng, partials, opts, &edges, &work)
                    self._remove_vertices(&path, opts, &edges)
                t2 = _now()
                if status == PLAN_FOUND and path.count > 2:
                    self._pull(&path, sweeps, opts, &edges)
                    self._remove_vertices(&path, opts, &edges)
                t3 = _now()
            if status == PLAN_FOUND:
                out = np.empty((path.count, self.n, 3))
                for i in range(path.count):
                    for j in range(dim):
                        out[i, j // 3, j % 3] = path.q[i * dim + j]
                out[0], out[path.count - 1] = start, goal
            else:
                out = np.stack([np.asarray(start), np.asarray(goal)])
            info = {
                "nodes": nodes,
                "factor": found_factor,
                "edges": edges.count,
                "evaluations": self.evaluations - e0,
                "speed_evaluations": self.speed_evaluations - s0,
                "rrt_vertices": rrt_vertices,
                "rrt_s": t1 - t0,
                "shortcut_s": t2 - t1,
                "pull_s": t3 - t2,
            }
            return status, out, info
        finally:
            free(ta.q)
            free(tb.q)
            free(ta.parent)
            free(tb.parent)
            free(ta.s)
            free(tb.s)
            free(path.q)
            free(work.q)


def capped_margin_jacobians(tuple model, const double[:, ::1] act, double need, double rho,
                            double cap, double[:, ::1] out, grad):
    """Per configuration and obstacle ``min(m_o, cap)`` and its gradient, by the chain model.

    ``m_o`` is the least clearance of the members to obstacle ``o`` less
    ``need``; only the pairs within ``cap`` of ``need`` are measured (the
    model's screen), the others leave ``cap`` and a zero gradient. The
    gradient is the closest pair's exact row (``d m_o / d act``; a one-sided
    derivative where two pairs tie).

    Parameters
    ----------
    model : tuple
        The chain model tuple (``vgt.kernels.chain_point``); its self entry is
        not used.
    act : array, shape (k, 3 n)
        Actuator lengths of ``k`` configurations (length unit).
    need : float
        The required clearance (length unit).
    rho : float
        The members' radius (length unit).
    cap : float
        The cap (length unit, > 0).
    out : array, shape (k, b)
        Output: the capped margins (``b`` obstacles of the model).
    grad : array, shape (k, b, 3 n), or None
        Output (overwritten): their gradients (dimensionless); None: values only.

    Returns
    -------
    array of int64
        The configurations whose Newton from the symmetric start failed (their
        rows of ``out`` and ``grad`` are left at ``cap`` and zero): the caller
        decides them (continuation).
    """
    cdef Py_ssize_t k = act.shape[0], d = act.shape[1], n = d // 3, b, c, e, o, r, nb, cap_rows, v_i
    cdef double within = need + rho + cap, v, residual = 0.0
    cdef bint with_grad = grad is not None, ok
    cdef const double[::1] p = model[0]
    cdef const int64_t[:, ::1] members = model[1]
    cdef const int64_t[::1] member_module = model[2]
    cdef const int64_t[::1] kinds = model[3]
    cdef const double[:, ::1] params = model[4]
    cdef const double[:, ::1] ob_centre = model[5]
    cdef const double[::1] ob_radius = model[6]
    cdef const int64_t[::1] level = model[7]
    cdef const int64_t[::1] local = model[8]
    cdef double[:, :, ::1] g
    b = kinds.shape[0]
    if out.shape[0] != k or out.shape[1] != b:
        raise ValueError(f"out: expected shape ({k}, {b})")
    if d % 3 or d == 0:
        raise ValueError("act: expected shape (k, 3 n), n >= 1")
    if with_grad:
        g = grad
        if g.shape[0] != k or g.shape[1] != b or g.shape[2] != d:
            raise ValueError(f"grad: expected shape ({k}, {b}, {d})")
        g[:, :, :] = 0.0
    out[:, :] = cap
    cap_rows = b * members.shape[0]
    # scratch, once for every configuration (the shapes of chain_point's values and rates)
    cdef double[:, ::1] theta = np.empty((n, 3))
    cdef double[:, ::1] theta0 = np.zeros((n, 3))  # unused: the symmetric start
    cdef double[:, ::1] nodes = np.empty((n, 3))
    cdef double[:, :, ::1] rots = np.empty((n, 3, 3))
    cdef double[:, :, ::1] parent = np.empty((n, 3, 3))
    cdef double[:, ::1] points = np.empty((9 * n + 3, 3))
    cdef int64_t[:, ::1] pairs = np.empty((cap_rows, 2), dtype=np.int64)
    cdef double[::1] dist = np.empty(cap_rows)
    cdef double[:, ::1] ga = np.empty((cap_rows, 3))
    cdef double[:, ::1] gb = np.empty((cap_rows, 3))
    cdef double[:, :, ::1] dtop = np.empty((n, 3, 3))
    cdef double[:, :, ::1] om = np.empty((n, 3, 3))
    cdef double[:, :, :, ::1] dg = np.empty((n, 3, 3, 3))
    cdef double[:, :, :, ::1] dh = np.empty((n, 3, 3, 3))
    cdef double[:, :, ::1] w_pos = np.empty((n, 3, 3))
    cdef double[:, :, ::1] w_rot = np.empty((n, 3, 3))
    cdef int64_t[::1] best = np.empty(b, dtype=np.int64)
    cdef int64_t[::1] ia = np.empty(b, dtype=np.int64)
    cdef int64_t[::1] ib = np.empty(b, dtype=np.int64)
    cdef int64_t[::1] which = np.empty(b, dtype=np.int64)
    cdef double[:, ::1] sga = np.empty((b, 3))
    cdef double[:, ::1] sgb = np.empty((b, 3))
    cdef double[:, ::1] rows = np.empty((b, d))
    failed = []
    for c in range(k):
        with nogil:
            ok = _chain_state_core(&p[0], &act[c, 0], &theta0[0, 0], True, n, &theta[0, 0],
                                   &nodes[0, 0], &rots[0, 0, 0], &parent[0, 0, 0],
                                   &points[0, 0], &residual)
        if not ok:
            failed.append(c)
            continue
        r = _screen_pairs(points, members, member_module, nodes, kinds, params, ob_centre,
                          ob_radius, within, pairs, dist, ga, gb)
        if r == 0:
            continue
        with nogil:
            for o in range(b):
                best[o] = -1
            for e in range(r):
                o = pairs[e, 0]
                v = dist[e] - rho - need
                if v < out[c, o]:
                    out[c, o] = v
                    best[o] = e
            if with_grad:
                nb = 0
                for o in range(b):
                    e = best[o]
                    if e >= 0:
                        which[nb] = o
                        ia[nb] = members[pairs[e, 1], 0]
                        ib[nb] = members[pairs[e, 1], 1]
                        for v_i in range(3):
                            sga[nb, v_i] = ga[e, v_i]
                            sgb[nb, v_i] = gb[e, v_i]
                        nb += 1
                if nb > 0:
                    _chain_derivatives_core(&p[0], &act[c, 0], &theta[0, 0], n, &dtop[0, 0, 0],
                                            &om[0, 0, 0], &dg[0, 0, 0, 0], &dh[0, 0, 0, 0])
                    _frame_rates(parent, dtop, om, w_pos, w_rot)
                    _pair_rows(points, ia[:nb], sga[:nb], ib[:nb], sgb[:nb], nodes, parent,
                               w_pos, w_rot, dg, dh, level, local, rows[:nb])
                    for e in range(nb):
                        for v_i in range(d):
                            g[c, which[e], v_i] = rows[e, v_i]
    return np.array(failed, dtype=np.int64)
