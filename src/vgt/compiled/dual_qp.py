"""A dense strictly convex QP by the dual active-set method of Goldfarb and Idnani.

D. Goldfarb and A. Idnani, *A numerically stable dual method for solving
strictly convex quadratic programs*, Mathematical Programming 27 (1983) 1-33.
Written here from the paper's description of the dual algorithm and of its
factorisation updates (not from any other implementation), as one kernel
that other kernels call.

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

from __future__ import annotations

import numpy as np

from ._numba import jit

__all__ = ["INFEASIBLE", "ITERATION_LIMIT", "NOT_CONVEX", "SOLVED", "solve", "solve_qp"]

#: Status of :func:`solve_qp`: solved.
SOLVED = 0
#: The constraints are inconsistent (no point meets them all).
INFEASIBLE = 1
#: ``G`` is not positive definite (its Cholesky factorisation failed).
NOT_CONVEX = 2
#: More than ``10 (n + m) + 100`` additions and drops (a guard against cycling).
ITERATION_LIMIT = 3

#: Relative size below which a primal direction counts as zero: ``z^T n`` against
#: ``|J^T n|^2 = n^T G^{-1} n`` (a constraint dependent on the active ones).
_DEPENDENT = 1e-12

#: Relative violation a constraint may keep: ``c^T x - b >= -_FEASIBLE (|b| + sum |c_j x_j| + 1)``.
_FEASIBLE = 1e-12


@jit
def _rotate_columns(J, i, k, c, s):
    """Columns ``i, k`` of ``J`` become ``c J_i + s J_k`` and ``-s J_i + c J_k``."""
    for row in range(J.shape[0]):
        u, v = J[row, i], J[row, k]
        J[row, i] = c * u + s * v
        J[row, k] = -s * u + c * v


@jit
def _givens(u, v):
    """``(c, s, h)`` with ``c u + s v = h = hypot(u, v)`` and ``-s u + c v = 0``."""
    h = np.hypot(u, v)
    if h == 0.0:
        return 1.0, 0.0, 0.0
    return u / h, v / h, h


@jit
def _directions(J, R, q, normal, d, z, r):
    """``d = J^T n``, ``z = J_2 d_2`` (n,) and ``r = R^{-1} d_1`` (first ``q``), in place.

    ``q`` rows are active; ``J_1, J_2`` are ``J``'s first ``q`` and last ``n - q`` columns.
    """
    n = J.shape[0]
    d[:] = 0.0
    for row in range(n):  # by rows, skipping the normal's zeros (a bound row has one entry)
        v = normal[row]
        if v != 0.0:
            for j in range(n):
                d[j] += J[row, j] * v
    for row in range(n):
        acc = 0.0
        for j in range(q, n):
            acc += J[row, j] * d[j]
        z[row] = acc
    for i in range(q - 1, -1, -1):
        acc = d[i]
        for k in range(i + 1, q):
            acc -= R[i, k] * r[k]
        r[i] = acc / R[i, i]


@jit
def _add(J, R, q, d):
    """Take the constraint with ``d = J^T n`` into the factors (``q`` rows active before).

    Rotations of columns ``n-1 .. q`` of ``J`` zero ``d`` below entry ``q``;
    ``d[:q+1]`` is then ``R``'s new column ``q``.
    """
    n = J.shape[0]
    for j in range(n - 1, q, -1):
        if d[j] == 0.0:
            continue
        c, s, h = _givens(d[j - 1], d[j])
        _rotate_columns(J, j - 1, j, c, s)
        d[j - 1], d[j] = h, 0.0
    for i in range(q + 1):
        R[i, q] = d[i]


@jit
def _drop(J, R, q, k):
    """Remove active row ``k`` of ``q`` from the factors: ``R``'s column ``k`` out, then rotations.

    Shifting the later columns left leaves ``R`` upper Hessenberg from
    column ``k``; rotations of rows ``j, j+1`` (and of ``J``'s columns
    ``j, j+1``) restore the triangle.
    """
    for col in range(k, q - 1):
        for i in range(q):
            R[i, col] = R[i, col + 1]
    for i in range(q):
        R[i, q - 1] = 0.0
    for j in range(k, q - 1):
        c, s, h = _givens(R[j, j], R[j + 1, j])
        if s == 0.0:
            continue
        R[j, j], R[j + 1, j] = h, 0.0
        for col in range(j + 1, q - 1):
            u, v = R[j, col], R[j + 1, col]
            R[j, col] = c * u + s * v
            R[j + 1, col] = -s * u + c * v
        _rotate_columns(J, j, j + 1, c, s)


@jit
def _slack(ct, b, i, x, sign):
    """``sign (c_i^T x - b_i)`` and its scale ``|b_i| + sum_j |c_ij x_j| + 1``."""
    acc, scale = -b[i], abs(b[i]) + 1.0
    for j in range(x.shape[0]):
        v = ct[i, j] * x[j]
        acc += v
        scale += abs(v)
    return sign * acc, scale


@jit
def solve_qp(G, a, ct, b, meq):
    """Minimise ``1/2 x^T G x - a^T x`` subject to ``ct x >= b``, the first ``meq`` rows equal.

    Parameters
    ----------
    G : array, shape (n, n)
        Symmetric positive definite (only its lower triangle is read).
    a : array, shape (n,)
    ct : array, shape (m, n)
        The constraints' normals, one a row.
    b : array, shape (m,)
    meq : int
        The first ``meq`` rows are equalities.

    Returns
    -------
    status : int
        :data:`SOLVED`, :data:`INFEASIBLE`, :data:`NOT_CONVEX` or
        :data:`ITERATION_LIMIT` (then ``x`` and the multipliers are meaningless).
    x : array, shape (n,)
    lagrangian : array, shape (m,)
        The multipliers: ``G x - a = ct^T lagrangian``, ``>= 0`` on the
        inequality rows, zero on the inactive ones.

    The inputs are not changed.
    """
    return solve(G, a, ct, b, meq)


@jit
def solve(G, a, ct, b, meq):
    """:func:`solve_qp` for other kernels to call (the same arguments and results).

    Kernels call this one, and Python :func:`solve_qp`: numba (0.68) fails to
    box the arrays a cached kernel returns to Python when that kernel was
    first loaded from its disk cache as another kernel's callee.
    """
    n, m = G.shape[0], ct.shape[0]
    x = np.zeros(n)
    lagr = np.zeros(m)
    J = np.zeros((n, n))
    if not _start(G, a, J, x):
        return NOT_CONVEX, x, lagr
    R = np.zeros((n, n))
    active = np.empty(n + 1, dtype=np.int64)  # constraint index of each active row
    signs = np.empty(n + 1)  # -1 for an equality taken from its upper side
    u = np.zeros(n + 1)  # multipliers of the active rows, and of the one being added
    q = 0
    normal = np.empty(n)
    d, z, r = np.empty(n), np.empty(n), np.empty(n)
    budget = 10 * (n + m) + 100
    taken = np.zeros(m, dtype=np.bool_)
    next_eq = 0
    while True:
        # the constraint to add: the next equality, else the most violated inequality
        if next_eq < meq:
            p, sign = next_eq, 1.0
            next_eq += 1
            sp, scale = _slack(ct, b, p, x, 1.0)
            if sp > 0.0:
                sign, sp = -1.0, -sp
        else:
            p, sign = _most_violated(ct, b, x, meq, taken), 1.0
            if p < 0:
                break
            sp, scale = _slack(ct, b, p, x, 1.0)
        for j in range(n):
            normal[j] = sign * ct[p, j]
        u[q] = 0.0
        while True:  # the partial and full steps towards constraint p
            budget -= 1
            if budget < 0:
                return ITERATION_LIMIT, x, lagr
            _directions(J, R, q, normal, d, z, r)
            dd = 0.0
            for j in range(n):
                dd += d[j] * d[j]
            zn = 0.0
            for j in range(n):
                zn += z[j] * normal[j]
            full = zn > _DEPENDENT * dd
            t1, k_drop = np.inf, -1  # the dual (partial) step: an inequality's multiplier to zero
            for k in range(q):
                if active[k] >= meq and r[k] > 0.0:
                    ratio = u[k] / r[k]
                    if ratio < t1:
                        t1, k_drop = ratio, k
            t2 = -sp / zn if full else np.inf
            if p < meq and not full:  # an equality dependent on the active rows
                if sp >= -_FEASIBLE * scale:
                    break  # it holds: skipped
                if k_drop < 0:
                    return INFEASIBLE, x, lagr
            if not full and k_drop < 0:
                return INFEASIBLE, x, lagr
            t = min(t1, t2)
            if full:
                for j in range(n):
                    x[j] += t * z[j]
                sp += t * zn
            for k in range(q):
                u[k] -= t * r[k]
            u[q] += t
            if full and t2 <= t1:
                _add(J, R, q, d)
                active[q], signs[q] = p, sign
                taken[p] = True
                q += 1
                break
            # drop the active row k_drop (its multiplier is zero) and step again
            taken[active[k_drop]] = False
            _drop(J, R, q, k_drop)
            for k in range(k_drop, q):
                active[k] = active[k + 1]
                signs[k] = signs[k + 1]
                u[k] = u[k + 1]
            q -= 1
    _active_set_solution(J, R, q, active, signs, ct, b, a, x, u)
    for k in range(q):
        lagr[active[k]] = signs[k] * u[k]
    return SOLVED, x, lagr


@jit
def _start(G, a, J, x):
    """``J = L^{-T}`` (``G = L L^T``) and ``x = G^{-1} a``, in place; False if ``G`` is not PD.

    ``J`` is upper triangular, built column by column of ``L^{-1}``'s rows; ``x``
    is the unconstrained minimum ``J J^T a``.
    """
    n = G.shape[0]
    L = np.zeros((n, n))
    for j in range(n):  # Cholesky G = L L^T, failing on a non-positive pivot
        acc = G[j, j]
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:
            return False
        L[j, j] = np.sqrt(acc)
        for i in range(j + 1, n):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    for col in range(n):
        J[col, col] = 1.0 / L[col, col]
        for i in range(col - 1, -1, -1):
            acc = 0.0
            for k in range(i + 1, col + 1):
                acc += L[k, i] * J[k, col]
            J[i, col] = -acc / L[i, i]
    w = np.zeros(n)
    for j in range(n):
        for k in range(j + 1):
            w[j] += J[k, j] * a[k]
    for i in range(n):
        x[i] = 0.0
        for j in range(i, n):
            x[i] += J[i, j] * w[j]
    return True


@jit
def _most_violated(ct, b, x, meq, taken):
    """The inequality not yet taken that is most violated relative to its scale, or -1."""
    worst, p = 0.0, -1
    for i in range(meq, ct.shape[0]):
        if taken[i]:
            continue
        si, scale_i = _slack(ct, b, i, x, 1.0)
        if si < -_FEASIBLE * scale_i and si / scale_i < worst:
            worst, p = si / scale_i, i
    return p


@jit
def _active_set_solution(J, R, q, active, signs, ct, b, a, x, u):
    """``x`` and ``u[:q]`` recomputed from the final active set, in place.

    The iterates add up many steps (of the size of the largest multiplier);
    the optimum on the active rows is, with ``x = J w``,
    ``w_1 = R^{-T} b_A``, ``w_2 = J_2^T a`` and ``u = R^{-1} (w_1 - J_1^T a)``,
    one triangular solve each, free of that accumulated rounding.
    """
    n = J.shape[0]
    w = np.zeros(n)
    ja = np.zeros(n)
    for j in range(n):
        acc = 0.0
        for row in range(n):
            acc += J[row, j] * a[row]
        ja[j] = acc
    for i in range(q):  # R^T w_1 = b_A (forward substitution)
        acc = signs[i] * b[active[i]]
        for k in range(i):
            acc -= R[k, i] * w[k]
        w[i] = acc / R[i, i]
    for j in range(q, n):
        w[j] = ja[j]
    for row in range(n):
        acc = 0.0
        for j in range(n):
            acc += J[row, j] * w[j]
        x[row] = acc
    for i in range(q - 1, -1, -1):  # R u = w_1 - J_1^T a (back substitution)
        acc = w[i] - ja[i]
        for k in range(i + 1, q):
            acc -= R[i, k] * u[k]
        u[i] = acc / R[i, i]
