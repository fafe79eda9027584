# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""A dense strictly convex QP by the dual active-set method of Goldfarb and Idnani.

Imports nothing from ``vgt`` (the bottom layer, below the core).

D. Goldfarb and A. Idnani, *A numerically stable dual method for solving
strictly convex quadratic programs*, Mathematical Programming 27 (1983) 1-33.
Written from the paper's description of the dual algorithm and of its
factorisation updates (not from any other implementation): :func:`solve_qp`
for Python, the ``cdef`` ``_solve`` (``dual_qp.pxd``) for other kernels.

The problem is: minimise ``1/2 x^T G x - a^T x`` subject to ``c_i^T x = b_i``
for the first ``m_eq`` rows and ``c_i^T x >= b_i`` for the others, with
``G`` symmetric positive definite. The method starts at the unconstrained
minimum and adds one violated constraint at a time, each time reaching the
optimum on the constraints taken so far (dropping those whose multiplier
would turn negative), so every iterate is dual feasible and the objective
rises with each constraint taken. It keeps ``J = L^{-T} Q`` (``G = L L^T``, ``Q``
orthogonal) and the upper triangular ``R`` with ``J^T N = [R; 0]`` for the
active constraints' normals ``N``; the step directions are ``z = J_2 J_2^T
n`` (primal) and ``r = R^{-1} J_1^T n`` (dual), and a constraint is added
or dropped by Givens rotations of ``J``'s columns (and ``R``'s rows).

The inequality added is the most violated one relative to its scale
(``|b_i| + sum_j |c_ij x_j| + 1``). Equalities are taken first, in order,
each approached from its violated side, and never dropped. An equality that
is a combination of those already taken is skipped when it holds, and makes
the problem infeasible when it does not. At the end the solution and the
multipliers are recomputed from the final active set (two triangular
solves), free of the rounding that the many steps added up.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, hypot, sqrt
from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc

__all__ = ["INFEASIBLE", "ITERATION_LIMIT", "NOT_CONVEX", "SOLVED", "solve_qp"]

#: Status of :func:`solve_qp`: solved.
SOLVED = QP_SOLVED
#: The constraints are inconsistent (no point meets them all).
INFEASIBLE = QP_INFEASIBLE
#: ``G`` is not positive definite (its Cholesky factorisation failed).
NOT_CONVEX = QP_NOT_CONVEX
#: More than ``10 (n + m) + 100`` additions and drops (a guard against cycling).
ITERATION_LIMIT = QP_ITERATION_LIMIT

#: Relative size below which a primal direction counts as zero: ``z^T n`` against
#: ``|J^T n|^2 = n^T G^{-1} n`` (a constraint dependent on the active ones).
cdef double _DEPENDENT = 1e-12

#: Relative violation a constraint may keep: ``c^T x - b >= -_FEASIBLE (|b| + sum |c_j x_j| + 1)``.
cdef double _FEASIBLE = 1e-12


def solve_qp(G, a, ct, b, meq):
    """Minimise ``1/2 x^T G x - a^T x`` subject to ``ct x >= b``, the first ``meq`` rows equal.

    Parameters
    ----------
    G : array_like, shape (n, n)
        Symmetric positive definite (only its lower triangle is read).
    a : array_like, shape (n,)
    ct : array_like, shape (m, n)
        The constraints' normals, one a row.
    b : array_like, shape (m,)
    meq : int
        The first ``meq`` rows are equalities (``0 <= meq <= m``).

    Returns
    -------
    status : int
        :data:`SOLVED`, :data:`INFEASIBLE`, :data:`NOT_CONVEX` or
        :data:`ITERATION_LIMIT` (then ``x`` and the multipliers are meaningless).
    x : ndarray, shape (n,)
    lagrangian : ndarray, shape (m,)
        The multipliers: ``G x - a = ct^T lagrangian``, ``>= 0`` on the
        inequality rows, zero on the inactive ones.

    Raises
    ------
    ValueError
        Shapes that do not fit (named with the sizes found), or ``meq`` out of range.

    The inputs are converted to C-contiguous float64 (not changed); their
    values are not checked (non-finite ones give a meaningless result).
    """
    cdef const double[:, ::1] vG = np.ascontiguousarray(G, dtype=np.float64)
    cdef const double[::1] va = np.ascontiguousarray(a, dtype=np.float64)
    cdef const double[:, ::1] vct = np.ascontiguousarray(ct, dtype=np.float64)
    cdef const double[::1] vb = np.ascontiguousarray(b, dtype=np.float64)
    cdef Py_ssize_t n = vG.shape[0], m = vct.shape[0], q = meq
    if vG.shape[1] != n:
        raise ValueError(f"G: expected a square matrix, got shape ({n}, {vG.shape[1]})")
    if va.shape[0] != n:
        raise ValueError(f"a: expected {n} values (G's size), got {va.shape[0]}")
    if vct.shape[1] != n:
        raise ValueError(f"ct: expected {n} columns (G's size), got {vct.shape[1]}")
    if vb.shape[0] != m:
        raise ValueError(f"b: expected {m} values (ct's rows), got {vb.shape[0]}")
    if q < 0 or q > m:
        raise ValueError(f"meq: expected 0 <= meq <= {m} (ct's rows), got {meq}")
    x = np.zeros(n)
    lagr = np.zeros(m)
    cdef double[::1] vx = x, vl = lagr
    cdef int status
    with nogil:
        status = _solve(vG, va, vct, vb, q, vx, vl)
    if status < 0:
        raise MemoryError("dual_qp: workspace")
    return status, x, lagr


cdef inline void _rotate_columns(double* J, Py_ssize_t n, Py_ssize_t i, Py_ssize_t k, double c,
                                 double s) noexcept nogil:
    """Columns ``i, k`` of ``J`` (n, n) become ``c J_i + s J_k`` and ``-s J_i + c J_k``."""
    cdef Py_ssize_t row
    cdef double u, v
    for row in range(n):
        u = J[row * n + i]
        v = J[row * n + k]
        J[row * n + i] = c * u + s * v
        J[row * n + k] = -s * u + c * v


cdef inline void _givens(double u, double v, double* c, double* s, double* h) noexcept nogil:
    """``(c, s, h)`` with ``c u + s v = h = hypot(u, v)`` and ``-s u + c v = 0``."""
    h[0] = hypot(u, v)
    if h[0] == 0.0:
        c[0] = 1.0
        s[0] = 0.0
        return
    c[0] = u / h[0]
    s[0] = v / h[0]


cdef void _directions(const double* J, const double* R, Py_ssize_t n, Py_ssize_t q,
                      const double* normal, double* d, double* z, double* r) noexcept nogil:
    """``d = J^T n``, ``z = J_2 d_2`` (n,) and ``r = R^{-1} d_1`` (first ``q``), in place.

    ``q`` rows are active; ``J_1, J_2`` are ``J``'s first ``q`` and last ``n - q`` columns.
    """
    cdef Py_ssize_t row, j, i, k
    cdef double v, acc
    for j in range(n):
        d[j] = 0.0
    for row in range(n):  # by rows, skipping the normal's zeros (a bound row has one entry)
        v = normal[row]
        if v != 0.0:
            for j in range(n):
                d[j] += J[row * n + j] * v
    for row in range(n):
        acc = 0.0
        for j in range(q, n):
            acc += J[row * n + j] * d[j]
        z[row] = acc
    for i in range(q - 1, -1, -1):
        acc = d[i]
        for k in range(i + 1, q):
            acc -= R[i * n + k] * r[k]
        r[i] = acc / R[i * n + i]


cdef void _add(double* J, double* R, Py_ssize_t n, Py_ssize_t q, double* d) noexcept nogil:
    """Take the constraint with ``d = J^T n`` into the factors (``q`` rows active before).

    Rotations of columns ``n-1 .. q`` of ``J`` zero ``d`` below entry ``q``;
    ``d[:q+1]`` is then ``R``'s new column ``q``.
    """
    cdef Py_ssize_t j, i
    cdef double c, s, h
    for j in range(n - 1, q, -1):
        if d[j] == 0.0:
            continue
        _givens(d[j - 1], d[j], &c, &s, &h)
        _rotate_columns(J, n, j - 1, j, c, s)
        d[j - 1] = h
        d[j] = 0.0
    for i in range(q + 1):
        R[i * n + q] = d[i]


cdef void _drop(double* J, double* R, Py_ssize_t n, Py_ssize_t q, Py_ssize_t k) noexcept nogil:
    """Remove active row ``k`` of ``q`` from the factors: ``R``'s column ``k`` out, then rotations.

    Shifting the later columns left leaves ``R`` upper Hessenberg from
    column ``k``; rotations of rows ``j, j+1`` (and of ``J``'s columns
    ``j, j+1``) restore the triangle.
    """
    cdef Py_ssize_t col, i, j
    cdef double c, s, h, u, v
    for col in range(k, q - 1):
        for i in range(q):
            R[i * n + col] = R[i * n + col + 1]
    for i in range(q):
        R[i * n + q - 1] = 0.0
    for j in range(k, q - 1):
        _givens(R[j * n + j], R[(j + 1) * n + j], &c, &s, &h)
        if s == 0.0:
            continue
        R[j * n + j] = h
        R[(j + 1) * n + j] = 0.0
        for col in range(j + 1, q - 1):
            u = R[j * n + col]
            v = R[(j + 1) * n + col]
            R[j * n + col] = c * u + s * v
            R[(j + 1) * n + col] = -s * u + c * v
        _rotate_columns(J, n, j, j + 1, c, s)


cdef inline double _slack(const double[:, ::1] ct, const double[::1] b, Py_ssize_t i,
                          const double* x, Py_ssize_t n, double* scale) noexcept nogil:
    """``c_i^T x - b_i``, and its scale ``|b_i| + sum_j |c_ij x_j| + 1`` into ``scale``."""
    cdef double acc = -b[i], sc = fabs(b[i]) + 1.0, v
    cdef Py_ssize_t j
    for j in range(n):
        v = ct[i, j] * x[j]
        acc += v
        sc += fabs(v)
    scale[0] = sc
    return acc


cdef int _solve(const double[:, ::1] G, const double[::1] a, const double[:, ::1] ct,
                const double[::1] b, Py_ssize_t meq, double[::1] x,
                double[::1] lagr) noexcept nogil:
    cdef Py_ssize_t n = G.shape[0], m = ct.shape[0], j
    # one block: J, R, L (n, n); u, signs (n + 1); normal, d, z, r, w, ja (n); active (n + 1)
    cdef Py_ssize_t size = 3 * n * n + 2 * (n + 1) + 6 * n
    cdef double* work = <double*>malloc((size + 1) * sizeof(double))
    cdef int64_t* active = <int64_t*>malloc((n + 1) * sizeof(int64_t))
    cdef unsigned char* taken = <unsigned char*>malloc((m + 1) * sizeof(unsigned char))
    cdef int status
    for j in range(n):
        x[j] = 0.0
    for j in range(m):
        lagr[j] = 0.0
    if work == NULL or active == NULL or taken == NULL:
        status = -1
    else:
        for j in range(size):
            work[j] = 0.0
        for j in range(m):
            taken[j] = 0
        status = _solve_in(G, a, ct, b, meq, &x[0] if n else NULL, &lagr[0] if m else NULL,
                           work, active, taken)
    free(work)
    free(active)
    free(taken)
    return status


cdef int _solve_in(const double[:, ::1] G, const double[::1] a, const double[:, ::1] ct,
                   const double[::1] b, Py_ssize_t meq, double* x, double* lagr, double* work,
                   int64_t* active, unsigned char* taken) noexcept nogil:
    """:func:`solve_qp` on zeroed workspace (``work``, ``taken``) and outputs."""
    cdef Py_ssize_t n = G.shape[0], m = ct.shape[0]
    cdef double* J = work
    cdef double* R = J + n * n
    cdef double* L = R + n * n
    cdef double* u = L + n * n  # multipliers of the active rows, and of the one being added
    cdef double* signs = u + (n + 1)  # -1 for an equality taken from its upper side
    cdef double* normal = signs + (n + 1)
    cdef double* d = normal + n
    cdef double* z = d + n
    cdef double* r = z + n
    cdef double* w = r + n
    cdef double* ja = w + n
    cdef Py_ssize_t q = 0, next_eq = 0, p, j, k, k_drop
    cdef long budget = 10 * (n + m) + 100
    cdef double sign, sp, scale, dd, zn, t1, t2, t, ratio
    cdef bint full
    if not _start(G, a, J, L, w, x):
        return QP_NOT_CONVEX
    while True:
        # the constraint to add: the next equality, else the most violated inequality
        if next_eq < meq:
            p = next_eq
            sign = 1.0
            next_eq += 1
            sp = _slack(ct, b, p, x, n, &scale)
            if sp > 0.0:
                sign = -1.0
                sp = -sp
        else:
            p = _most_violated(ct, b, x, meq, taken)
            sign = 1.0
            if p < 0:
                break
            sp = _slack(ct, b, p, x, n, &scale)
        for j in range(n):
            normal[j] = sign * ct[p, j]
        u[q] = 0.0
        while True:  # the partial and full steps towards constraint p
            budget -= 1
            if budget < 0:
                return QP_ITERATION_LIMIT
            _directions(J, R, n, q, normal, d, z, r)
            dd = 0.0
            for j in range(n):
                dd += d[j] * d[j]
            zn = 0.0
            for j in range(n):
                zn += z[j] * normal[j]
            full = zn > _DEPENDENT * dd
            t1 = INFINITY  # the dual (partial) step: an inequality's multiplier to zero
            k_drop = -1
            for k in range(q):
                if active[k] >= meq and r[k] > 0.0:
                    ratio = u[k] / r[k]
                    if ratio < t1:
                        t1 = ratio
                        k_drop = k
            t2 = -sp / zn if full else INFINITY
            if p < meq and not full:  # an equality dependent on the active rows
                if sp >= -_FEASIBLE * scale:
                    break  # it holds: skipped
                if k_drop < 0:
                    return QP_INFEASIBLE
            if not full and k_drop < 0:
                return QP_INFEASIBLE
            t = t2 if t2 < t1 else t1
            if full:
                for j in range(n):
                    x[j] += t * z[j]
                sp += t * zn
            for k in range(q):
                u[k] -= t * r[k]
            u[q] += t
            if full and t2 <= t1:
                _add(J, R, n, q, d)
                active[q] = p
                signs[q] = sign
                taken[p] = 1
                q += 1
                break
            # drop the active row k_drop (its multiplier is zero) and step again
            taken[active[k_drop]] = 0
            _drop(J, R, n, q, k_drop)
            for k in range(k_drop, q):
                active[k] = active[k + 1]
                signs[k] = signs[k + 1]
                u[k] = u[k + 1]
            q -= 1
    _active_set_solution(J, R, n, q, active, signs, ct, b, a, x, u, w, ja)
    for k in range(q):
        lagr[active[k]] = signs[k] * u[k]
    return QP_SOLVED


cdef bint _start(const double[:, ::1] G, const double[::1] a, double* J, double* L, double* w,
                 double* x) noexcept nogil:
    """``J = L^{-T}`` (``G = L L^T``) and ``x = G^{-1} a``, in place; False if ``G`` is not PD.

    ``J`` is upper triangular, built column by column of ``L^{-1}``'s rows; ``x``
    is the unconstrained minimum ``J J^T a``. ``L`` and ``w`` (n,) are zeroed workspace.
    """
    cdef Py_ssize_t n = G.shape[0], i, j, k, col
    cdef double acc
    for j in range(n):  # Cholesky G = L L^T, failing on a non-positive pivot
        acc = G[j, j]
        for k in range(j):
            acc -= L[j * n + k] * L[j * n + k]
        if not acc > 0.0:
            return False
        L[j * n + j] = sqrt(acc)
        for i in range(j + 1, n):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i * n + k] * L[j * n + k]
            L[i * n + j] = acc / L[j * n + j]
    for col in range(n):
        J[col * n + col] = 1.0 / L[col * n + col]
        for i in range(col - 1, -1, -1):
            acc = 0.0
            for k in range(i + 1, col + 1):
                acc += L[k * n + i] * J[k * n + col]
            J[i * n + col] = -acc / L[i * n + i]
    for j in range(n):
        for k in range(j + 1):
            w[j] += J[k * n + j] * a[k]
    for i in range(n):
        x[i] = 0.0
        for j in range(i, n):
            x[i] += J[i * n + j] * w[j]
    return True


cdef Py_ssize_t _most_violated(const double[:, ::1] ct, const double[::1] b, const double* x,
                               Py_ssize_t meq, const unsigned char* taken) noexcept nogil:
    """The inequality not yet taken that is most violated relative to its scale, or -1."""
    cdef double worst = 0.0, si, scale_i
    cdef Py_ssize_t p = -1, i, n = ct.shape[1]
    for i in range(meq, ct.shape[0]):
        if taken[i]:
            continue
        si = _slack(ct, b, i, x, n, &scale_i)
        if si < -_FEASIBLE * scale_i and si / scale_i < worst:
            worst = si / scale_i
            p = i
    return p


cdef void _active_set_solution(const double* J, const double* R, Py_ssize_t n, Py_ssize_t q,
                               const int64_t* active, const double* signs,
                               const double[:, ::1] ct, const double[::1] b, const double[::1] a,
                               double* x, double* u, double* w, double* ja) noexcept nogil:
    """``x`` and ``u[:q]`` recomputed from the final active set, in place.

    The iterates add up many steps (of the size of the largest multiplier);
    the optimum on the active rows is, with ``x = J w``,
    ``w_1 = R^{-T} b_A``, ``w_2 = J_2^T a`` and ``u = R^{-1} (w_1 - J_1^T a)``,
    one triangular solve each, free of that accumulated rounding. ``w, ja``
    (n,) are workspace.
    """
    cdef Py_ssize_t i, j, k, row
    cdef double acc
    for j in range(n):
        w[j] = 0.0
        acc = 0.0
        for row in range(n):
            acc += J[row * n + j] * a[row]
        ja[j] = acc
    for i in range(q):  # R^T w_1 = b_A (forward substitution)
        acc = signs[i] * b[active[i]]
        for k in range(i):
            acc -= R[k * n + i] * w[k]
        w[i] = acc / R[i * n + i]
    for j in range(q, n):
        w[j] = ja[j]
    for row in range(n):
        acc = 0.0
        for j in range(n):
            acc += J[row * n + j] * w[j]
        x[row] = acc
    for i in range(q - 1, -1, -1):  # R u = w_1 - J_1^T a (back substitution)
        acc = w[i] - ja[i]
        for k in range(i + 1, q):
            acc -= R[i * n + k] * u[k]
        u[i] = acc / R[i * n + i]
