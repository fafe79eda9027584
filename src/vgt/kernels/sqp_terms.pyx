# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Compiled pieces of one iteration of the structured SQP (scaled units).

Imports nothing from ``vgt`` (the bottom layer, below the core).

The tests' numpy oracle is ``tests/support/structured_oracle.py``
(``objective``, ``constraints``, ``objective_value``, ``constraint_values``,
``kkt``); the formulas and their units are documented there. Here each is one kernel
call on the arrays of a ``vgt.planning.physical.chain_model.ChainPoint``:

- :func:`linearisation`: objective value, gradient and (optionally) Hessian,
  the tip rows, the inequality rows and their scaled Jacobians;
- :func:`merit_terms`: the objective value and the summed row violation of a
  trial point (values only);
- :func:`kkt_residual`: the KKT residual with given multipliers;
- :func:`convexify`: the QP Hessian made positive definite (candidates
  ``h``, ``h + 10^k s A^T A``, the same with the unit rows of the variables
  on a bound (:func:`at_bound`) added to ``A``, then ``+ tau I``) with a Cholesky test
  (LAPACK ``dpotrf``);
- :func:`pair_weights`: the previous QP's multipliers matched to the pairs
  measured now; :func:`hessian_weights`: the Lagrangian's weights of the QP Hessian;
  :func:`min_norm_lstsq`: numpy's ``lstsq`` (LAPACK ``dgelsd``) in a kernel;
- :func:`elastic_qp`: the matrices of the elastic QP step, for PIQP and for the
  dual active-set method (``vgt.kernels.dual_qp``);
  :func:`qp_row_values`: the inequality rows' values as the QP takes them;
  :func:`dense_qp`: that QP in the trust box in the dual active-set form;
- :func:`lagrangian_curvature`: the chain's part of the Lagrangian's Hessian
  (tip, normal and weighted clearance pairs) in one call; :func:`qp_hessian`:
  the QP Hessian from the point's terms and the previous QP's multipliers;
- :func:`trust_box`, :func:`step_summary`, :func:`active_rows`: the small
  vector bookkeeping around one QP step; :func:`step_terms`: the KKT
  residual and the step summary; :func:`dense_step`: the QP, its dual
  active-set solve and :func:`step_terms` in one call;
- fused, one call per step of an iteration on the compiled chain model
  (its tuples of arrays: ``vgt.kernels.chain_point``):
  :func:`iteration_terms` (rates, second derivatives, :func:`linearisation`
  and :func:`qp_hessian`; :func:`iteration_point` its first steps) and
  :func:`line_search` (its trials: :func:`trial_point`, a trial's actuators,
  chain values and merit terms, and :func:`tip_correction`, the
  second-order correction's step). Their reference is the structured SQP's
  step-by-step path (the tests' ``StepwiseProblem``, tests/support/stepwise_sqp.py,
  and ``structured_sqp._stepwise_line_search``), which calls the kernels above one at a time.

LAPACK and BLAS are called through ``scipy.linalg.cython_lapack`` / ``cython_blas``.

Shapes: ``n`` modules, ``nv = 3 n`` scaled actuators ``y``, ``r`` measured
member x obstacle pairs, ``m_in = r`` (+1 with a hard normal row). Inputs
are converted to C-contiguous float64 (int64 for pairs and indices); their
values are not checked.
"""

import numpy as np

from libc.float cimport DBL_EPSILON
from libc.math cimport fabs, isfinite
from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy, memset
from scipy.linalg.cython_blas cimport dgemm
from scipy.linalg.cython_lapack cimport dgelsd, dpotrf

from .chain_point cimport (
    _packed_second,
    point_rates,
    point_values,
    second_views,
    tip_jacobian,
)
from .chain_terms cimport _tip_normal_terms, _weighted_hessian
from .clearance cimport _clearance_world, _self_world
from .dual_qp cimport _solve as _dual_solve

__all__ = [
    "BOUND_TOL",
    "ELASTIC_ACTIVE",
    "ELASTIC_PENALTY",
    "SEARCH_ACCEPTED",
    "SEARCH_FAILED",
    "SEARCH_FALLBACK",
    "UNCHANGEABLE_ROW",
    "active_rows",
    "at_bound",
    "convexify",
    "dense_qp",
    "dense_step",
    "elastic_qp",
    "hessian_weights",
    "iteration_point",
    "iteration_terms",
    "kkt_residual",
    "lagrangian_curvature",
    "line_search",
    "linearisation",
    "merit_terms",
    "min_norm_lstsq",
    "pair_weights",
    "qp_hessian",
    "qp_row_values",
    "step_summary",
    "step_terms",
    "tip_correction",
    "trial_point",
    "trust_box",
]

#: Cost per unit of each elastic slack of the SQP's QP (the tip rows' and the inequality
#: rows' shared one): the QP's multipliers are at most about this.
ELASTIC_PENALTY = 1e6

#: Sum of a QP's inequality multipliers from which its shared slack counts as active. The
#: slack's optimality makes the sum ``ELASTIC_PENALTY + s`` when the slack ``s`` is
#: positive, and at most ``ELASTIC_PENALTY`` when it is zero; the rows' own multipliers
#: are far smaller (scaled units: summed, at most 12 and in the median 3e-3 at the 199
#: converged solves of 198 benchmark scenes, 3-10 module mixed and sphere ones and narrow
#: passages).
#: An active slack's multipliers measure its cost, not the rows: weighting the rows'
#: curvature by them made the QP Hessian's eigenvalues 1e4 to 1e14 and its steps
#: vanish (1e-8), so that 29 % of the exact solves from the start on 3-6 module mixed
#: scenes failed; their curvature is then left out (:func:`hessian_weights`).
ELASTIC_ACTIVE = 0.1 * ELASTIC_PENALTY

#: The value a violated inequality row that the step cannot change (its Jacobian row all
#: zero) takes in the QP: met, so inactive (:func:`qp_row_values`).
UNCHANGEABLE_ROW = 1.0

cdef double C_ELASTIC_ACTIVE = ELASTIC_ACTIVE
cdef double C_UNCHANGEABLE_ROW = UNCHANGEABLE_ROW
cdef double C_VAR_BOUND = 1e6  # the slacks' upper bound in the elastic QP


# ---------------------------------------------------------------- conversions and helpers
_ascontiguous = np.ascontiguousarray
_FLOAT64 = np.float64
_INT64 = np.int64


cdef inline object _f64(object a):
    """``a`` as a C-contiguous float64 array: ``a`` itself (no copy) when it is one."""
    return _ascontiguous(a, _FLOAT64)


cdef inline object _i64(object a):
    """``a`` as a C-contiguous int64 array: ``a`` itself (no copy) when it is one."""
    return _ascontiguous(a, _INT64)


cdef const int64_t[:, ::1] _pairs(object a) except *:
    """Pairs (r, 2) int64 (an empty array of any shape is none)."""
    cdef const int64_t[:, ::1] v
    try:
        v = a
    except (ValueError, TypeError):
        v = np.ascontiguousarray(a, dtype=np.int64).reshape(-1, 2)
    return v


cdef inline double _max(double a, double b) noexcept nogil:
    """Python's ``max(a, b)``: ``b`` if ``b > a``, else ``a``."""
    return b if b > a else a


cdef inline double _min(double a, double b) noexcept nogil:
    """Python's ``min(a, b)``: ``b`` if ``b < a``, else ``a``."""
    return b if b < a else a


cdef double _amax_abs_p(const double* a, Py_ssize_t size) noexcept nogil:
    """``max |a[:size]|`` with NaN propagated (as numpy's), 0 for an empty array."""
    cdef double out = 0.0, v
    cdef Py_ssize_t i
    for i in range(size):
        v = a[i]
        if v != v:
            return v
        out = _max(out, fabs(v))
    return out


cdef inline double _amax_abs(const double[::1] a) noexcept nogil:
    return _amax_abs_p(&a[0], a.shape[0]) if a.shape[0] else 0.0


cdef void* _alloc(Py_ssize_t nbytes) except NULL nogil:
    cdef void* p = malloc(nbytes if nbytes > 0 else 1)
    if p == NULL:
        with gil:
            raise MemoryError("sqp_terms: workspace")
    return p


cdef double _violation_c(const double[::1] c_eq, const double[::1] c_in) noexcept nogil:
    """``sum |c_eq| + sum max(-c_in, 0)``, NaN propagated (the l1 merit's penalty term)."""
    cdef double viol = 0.0
    cdef Py_ssize_t e
    for e in range(c_eq.shape[0]):
        viol += fabs(c_eq[e])
    for e in range(c_in.shape[0]):
        viol += _max(-c_in[e], 0.0)
    return viol


# ---------------------------------------------------------------- objective and rows
cdef double _chord_value(const double[:, ::1] chords, const double[::1] k) noexcept nogil:
    """``sum_i k_i |Ot_i|^2`` (length^2)."""
    cdef double val = 0.0
    cdef Py_ssize_t i
    for i in range(chords.shape[0]):
        val += k[i] * (chords[i, 0] * chords[i, 0] + chords[i, 1] * chords[i, 1]
                       + chords[i, 2] * chords[i, 2])
    return val


cdef void _chord_hessian(const double[:, ::1] chords, const double[:, :, ::1] chord_jac,
                         const double[:, :, :, ::1] d2top, const double[::1] k, double factor,
                         double tie, double[:, ::1] h) noexcept nogil:
    """``h = factor * (block-diagonal chord Hessian) + tie * h`` on the diagonal blocks."""
    cdef double blk[3][3]
    cdef double s, v
    cdef Py_ssize_t i, a, b, c, row, col
    for i in range(chords.shape[0]):
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += chord_jac[i, c, a] * chord_jac[i, c, b] + chords[i, c] * d2top[i, a, c, b]
                blk[a][b] = 2.0 * k[i] * s
        for a in range(3):
            for b in range(3):
                v = 0.5 * (blk[a][b] + blk[b][a])
                row = 3 * i + a
                col = 3 * i + b
                h[row, col] = v * factor + tie * h[row, col]


cdef double _secondary(const double[::1] x, const double[::1] start, double width, double length,
                       const double[:, ::1] chords, const double[:, :, ::1] chord_jac,
                       const double[:, :, :, ::1] d2top, const double[::1] k,
                       const double[::1] opts, const double[::1] normal,
                       const double[:, ::1] normal_jac, const double[::1] ng, double[::1] g,
                       double[:, ::1] h, double[::1] mu_n, bint hessian) noexcept nogil:
    """Secondary objective: value returned, gradient into ``g``, Hessian into ``h``, ``mu_n``.

    ``opts``: (paper, normal weight, tie break). ``h`` is zeroed by the caller.
    """
    cdef bint paper = opts[0] > 0.5
    cdef double nw = opts[1], tie = opts[2], f = 0.0, dx, lsq, s
    cdef Py_ssize_t nv = x.shape[0], c, i, a, m
    for c in range(nv):
        dx = (x[c] - start[c]) / width
        f += dx * dx
        g[c] = dx
    f *= 0.5
    if hessian:
        for c in range(nv):
            h[c, c] = 1.0
    if paper:
        lsq = length * length
        f = _chord_value(chords, k) / lsq + tie * f
        for i in range(chords.shape[0]):
            for a in range(3):
                s = 0.0
                for m in range(3):
                    s += chords[i, m] * chord_jac[i, m, a]
                g[3 * i + a] = 2.0 * k[i] * s * width / lsq + tie * g[3 * i + a]
        if hessian:
            _chord_hessian(chords, chord_jac, d2top, k, width * width / lsq, tie, h)
    if nw > 0.0:
        f += nw * (1.0 - (normal[0] * ng[0] + normal[1] * ng[1] + normal[2] * ng[2]))
        for c in range(nv):
            s = ng[0] * normal_jac[0, c] + ng[1] * normal_jac[1, c] + ng[2] * normal_jac[2, c]
            g[c] = g[c] - nw * s * width
        for i in range(3):
            mu_n[i] = -nw * ng[i]
    return f


cdef double _reach_objective(double f, const double[::1] tip, const double[:, ::1] tip_jac,
                             const double[::1] goal, double width, double length, double reg,
                             double gn_beyond, double[::1] g, double[:, ::1] h,
                             double[::1] mu_t, double[::1] mu_n, bint hessian) noexcept nogil:
    """The reach phase's ``1/2 |r|^2 + reg * f``: value returned, ``g``, ``h``, ``mu_*`` updated."""
    cdef Py_ssize_t nv = g.shape[0], c, i, a, b
    cdef double r[3]
    cdef double rr, sc, s
    for i in range(3):
        r[i] = (tip[i] - goal[i]) / length
    rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    sc = width / length
    for c in range(nv):
        s = 0.0
        for i in range(3):
            s += tip_jac[i, c] * sc * r[i]
        g[c] = s + reg * g[c]
    if hessian:
        for a in range(nv):
            for b in range(nv):
                s = 0.0
                for i in range(3):
                    s += (tip_jac[i, a] * sc) * (tip_jac[i, b] * sc)
                h[a, b] = s + reg * h[a, b]
    for i in range(3):
        mu_t[i] = r[i] / length if rr <= gn_beyond * gn_beyond else 0.0
        mu_n[i] = reg * mu_n[i]
    return 0.5 * rr + reg * f


cdef double _linearisation(const double[::1] x, const double[::1] lower,
                           const double[::1] start, const double[::1] scales,
                           const double[:, ::1] chords, const double[:, :, ::1] chord_jac,
                           const double[:, :, :, ::1] d2top, const double[::1] k,
                           const double[::1] opts, const double[::1] tip,
                           const double[:, ::1] tip_jac, const double[::1] normal,
                           const double[:, ::1] normal_jac, const double[::1] ng,
                           const double[::1] goal, const double[::1] clearance,
                           const double[:, ::1] clear_jac, bint hessian, bint exact, bint hard,
                           double[::1] g, double[:, ::1] h, double[::1] c_eq,
                           double[:, ::1] j_eq, double[::1] c_in, double[:, ::1] j_in,
                           double[::1] y, double[::1] mu_t, double[::1] mu_n,
                           double* violation) except? -1.0 nogil:
    """:func:`linearisation` into the caller's arrays (``h``, ``mu_t``, ``mu_n`` zeroed;
    ``c_eq, j_eq`` 3 rows when ``exact``, else 0; ``c_in, j_in`` ``r`` (+1 if ``hard``) rows);
    returns ``f``, the violation into ``violation``."""
    cdef double width = scales[0], length = scales[1], required = scales[2], cos = scales[3]
    cdef Py_ssize_t nv = x.shape[0], m_eq = 3 if exact else 0, r = clearance.shape[0]
    cdef Py_ssize_t i, c, e
    cdef double f, sc, s
    f = _secondary(x, start, width, length, chords, chord_jac, d2top, k, opts, normal,
                   normal_jac, ng, g, h, mu_n, hessian)
    if not exact:
        f = _reach_objective(f, tip, tip_jac, goal, width, length, scales[5], scales[6],
                             g, h, mu_t, mu_n, hessian)
    sc = width / length
    for i in range(m_eq):
        c_eq[i] = (tip[i] - goal[i]) / length
        for c in range(nv):
            j_eq[i, c] = tip_jac[i, c] * sc
    for e in range(r):
        c_in[e] = (clearance[e] - required) / length
        for c in range(nv):
            j_in[e, c] = clear_jac[e, c] * sc
    if hard:
        c_in[r] = (normal[0] * ng[0] + normal[1] * ng[1] + normal[2] * ng[2]) - cos
        for c in range(nv):
            s = ng[0] * normal_jac[0, c] + ng[1] * normal_jac[1, c] + ng[2] * normal_jac[2, c]
            j_in[r, c] = s * width
    for c in range(nv):
        y[c] = (x[c] - lower[c]) / width
    violation[0] = _violation_c(c_eq, c_in)
    return f


def linearisation(x, lower, start, scales, chords, chord_jac, d2top, k, opts, tip, tip_jac,
                  normal, normal_jac, ng, goal, clearance, clear_jac, hessian, exact, hard):
    """Objective, gradient, Hessian, tip and inequality rows at one point (scaled units).

    ``x, lower, start`` (nv,) mm; ``chords`` (n, 3) and ``chord_jac`` (n, 3, 3),
    ``d2top`` (n, 3, 3, 3) the modules' chords and their derivatives; ``k`` (n,)
    the chord weights; ``tip`` (3,), ``tip_jac`` (3, nv); ``normal``, ``ng`` (3,),
    ``normal_jac`` (3, nv); ``goal`` (3,); ``clearance`` (r,) and ``clear_jac`` (r, nv).
    ``scales``: (width, batten L, required clearance, normal cos, tie break,
    reach regularisation, Gauss-Newton-only distance); ``opts``: (paper,
    normal weight, tie break). ``hessian`` False: ``h`` is (0, 0).

    Returns ``f, g (nv,), h (nv, nv), c_eq (3 or 0,), j_eq (3 or 0, nv),
    c_in (m_in,), j_in (m_in, nv), y (nv,), mu_t (3,), mu_n (3,), violation``
    (``sum |c_eq| + sum max(-c_in, 0)``).
    """
    return _linearise(_f64(x), _f64(lower), _f64(start), _f64(scales), _f64(chords),
                      _f64(chord_jac), _f64(d2top), _f64(k), _f64(opts), _f64(tip), _f64(tip_jac),
                      _f64(normal), _f64(normal_jac), _f64(ng), _f64(goal), _f64(clearance),
                      _f64(clear_jac), hessian, exact, hard)


cdef tuple _linearise(const double[::1] x, const double[::1] lower, const double[::1] start,
                      const double[::1] scales, const double[:, ::1] chords,
                      const double[:, :, ::1] chord_jac, const double[:, :, :, ::1] d2top,
                      const double[::1] k, const double[::1] opts, const double[::1] tip,
                      const double[:, ::1] tip_jac, const double[::1] normal,
                      const double[:, ::1] normal_jac, const double[::1] ng,
                      const double[::1] goal, const double[::1] clearance,
                      const double[:, ::1] clear_jac, bint hessian, bint exact, bint hard):
    """:func:`linearisation`'s results, in fresh arrays."""
    cdef Py_ssize_t nv = x.shape[0], m_eq = 3 if exact else 0
    cdef Py_ssize_t m_in = clearance.shape[0] + (1 if hard else 0)
    cdef double f, viol = 0.0
    g = np.empty(nv)
    h = np.zeros((nv, nv)) if hessian else np.zeros((0, 0))
    c_eq = np.empty(m_eq)
    j_eq = np.empty((m_eq, nv))
    c_in = np.empty(m_in)
    j_in = np.empty((m_in, nv))
    y = np.empty(nv)
    mu_t = np.zeros(3)
    mu_n = np.zeros(3)
    f = _linearisation(x, lower, start, scales, chords, chord_jac, d2top, k, opts, tip, tip_jac,
                       normal, normal_jac, ng, goal, clearance, clear_jac, hessian, exact, hard,
                       g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, &viol)
    return f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, viol


cdef double _merit_terms(const double[::1] x, const double[::1] start, const double[::1] scales,
                         const double[:, ::1] chords, const double[::1] k,
                         const double[::1] opts, const double[::1] tip,
                         const double[::1] normal, const double[::1] ng,
                         const double[::1] goal, const double[::1] clearance, bint exact,
                         bint hard, double* violation) noexcept nogil:
    """:func:`merit_terms`: ``f`` returned, the violation into ``violation``."""
    cdef double width = scales[0], length = scales[1], required = scales[2], cos = scales[3]
    cdef bint paper = opts[0] > 0.5
    cdef double nw = opts[1], tie = opts[2], f = 0.0, dx, dot, viol = 0.0, rr = 0.0, ri
    cdef Py_ssize_t c, i, e
    for c in range(x.shape[0]):
        dx = (x[c] - start[c]) / width
        f += dx * dx
    f *= 0.5
    if paper:
        f = _chord_value(chords, k) / (length * length) + tie * f
    dot = normal[0] * ng[0] + normal[1] * ng[1] + normal[2] * ng[2]
    if nw > 0.0:
        f += nw * (1.0 - dot)
    for i in range(3):
        ri = (tip[i] - goal[i]) / length
        rr += ri * ri
        if exact:
            viol += fabs(ri)
    if not exact:
        f = 0.5 * rr + scales[5] * f
    for e in range(clearance.shape[0]):
        viol += _max(-((clearance[e] - required) / length), 0.0)
    if hard:
        viol += _max(-(dot - cos), 0.0)
    violation[0] = viol
    return f


def merit_terms(x, start, scales, chords, k, opts, tip, normal, ng, goal, clearance, exact, hard):
    """``(f, violation)`` of a trial point: the objective value and the summed row violation.

    Arguments as :func:`linearisation` (values only).
    """
    cdef double viol = 0.0
    cdef double f = _merit_terms(_f64(x), _f64(start), _f64(scales), _f64(chords), _f64(k),
                                 _f64(opts), _f64(tip), _f64(normal), _f64(ng), _f64(goal),
                                 _f64(clearance), exact, hard, &viol)
    return f, viol


# ---------------------------------------------------------------- KKT residual, step bookkeeping
cdef int _kkt_residual(const double[::1] g, const double[:, ::1] j_eq, const double[::1] lam_eq,
                       const double[:, ::1] j_in, const double[::1] lam_in,
                       const double[::1] c_eq, const double[::1] c_in, const double[::1] y,
                       double tol, double* out, double[::1] mu) except -1 nogil:
    """:func:`kkt_residual`: ``out`` (4,) stationarity, primal, dual, complementarity; ``mu`` (nv,)."""
    cdef Py_ssize_t nv = g.shape[0], i, c, e
    cdef double* r = <double*>_alloc(2 * nv * sizeof(double))
    cdef double* rin = r + nv
    cdef double primal, dual = 0.0, comp = 0.0, lo_c, lo_l, stat = 0.0, yc, at
    for c in range(nv):
        r[c] = g[c]
        rin[c] = 0.0
    for i in range(j_eq.shape[0]):
        for c in range(nv):
            r[c] -= j_eq[i, c] * lam_eq[i]
    for e in range(j_in.shape[0]):
        for c in range(nv):
            rin[c] += j_in[e, c] * lam_in[e]
    for c in range(nv):
        r[c] -= rin[c]
    primal = _amax_abs(c_eq)
    if c_in.shape[0]:
        lo_c = c_in[0]
        lo_l = lam_in[0]
        for e in range(c_in.shape[0]):
            lo_c = _min(lo_c, c_in[e])
            lo_l = _min(lo_l, lam_in[e])
            comp = _max(comp, fabs(lam_in[e] * c_in[e]))
        primal = _max(primal, _max(-lo_c, 0.0))
        dual = _max(-lo_l, 0.0)
    for c in range(nv):
        mu[c] = 0.0
        yc = _min(_max(y[c], 0.0), 1.0)
        if yc >= 1.0 - tol:
            at = _max(-r[c], 0.0)
            mu[c] = 0.0 - at
            comp = _max(comp, at * (1.0 - yc))
        elif yc <= tol:
            at = _max(r[c], 0.0)
            mu[c] = at
            comp = _max(comp, at * yc)
        stat = _max(stat, fabs(r[c] - mu[c]))
    free(r)
    out[0] = stat
    out[1] = primal
    out[2] = dual
    out[3] = comp
    return 0


def kkt_residual(g, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol):
    """``(stationarity, primal, dual, complementarity, bound multipliers (nv,))``.

    ``g, y`` (nv,); ``j_eq`` (m_eq, nv), ``lam_eq, c_eq`` (m_eq,); ``j_in``
    (m_in, nv), ``lam_in, c_in`` (m_in,). The bound multipliers are recovered
    at the active bounds of ``clip(y, 0, 1)`` (within ``tol``) from the sign
    of the reduced gradient ``g - J^T lambda``.
    """
    cdef const double[::1] vg = _f64(g)
    cdef double out[4]
    mu = np.zeros(vg.shape[0])
    _kkt_residual(vg, _f64(j_eq), _f64(lam_eq), _f64(j_in), _f64(lam_in), _f64(c_eq), _f64(c_in),
                  _f64(y), tol, out, mu)
    return out[0], out[1], out[2], out[3], mu


cdef void _step_summary(const double[::1] g, const double[::1] d, const double[::1] lam_eq,
                        const double[::1] lam_in, double* out) noexcept nogil:
    """:func:`step_summary` into ``out`` (3,)."""
    cdef double a = _amax_abs(lam_eq), b = _amax_abs(lam_in), lam, gd = 0.0
    cdef Py_ssize_t c
    lam = a if (a != a or a >= b) else b  # a NaN wins, as in numpy's max
    if b != b:
        lam = b
    for c in range(d.shape[0]):
        gd += g[c] * d[c]
    out[0] = _amax_abs(d)
    out[1] = lam
    out[2] = gd


def step_summary(g, d, lam_eq, lam_in):
    """``(max |d|, max |lambda| (0 if none), g . d)`` of a step ``d`` (nv,) and its multipliers."""
    cdef double out[3]
    _step_summary(_f64(g), _f64(d), _f64(lam_eq), _f64(lam_in), out)
    return out[0], out[1], out[2]


cdef int _step_terms(const double[::1] g, const double[::1] d, const double[:, ::1] j_eq,
                     const double[::1] lam_eq, const double[:, ::1] j_in,
                     const double[::1] lam_in, const double[::1] c_eq, const double[::1] c_in,
                     const double[::1] y, double tol, double* out, double[::1] mu) except -1 nogil:
    """:func:`step_terms`: ``out`` (7,) the KKT residual's four and the summary's three; ``mu``."""
    _kkt_residual(g, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol, out, mu)
    _step_summary(g, d, lam_eq, lam_in, out + 4)
    return 0


def step_terms(g, d, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol):
    """:func:`kkt_residual` with the QP's multipliers, then :func:`step_summary` of its step ``d``.

    Returns ``stationarity, primal, dual, complementarity, bound multipliers
    (nv,), max |d|, max |lambda|, g . d``.
    """
    cdef const double[::1] vg = _f64(g)
    cdef double out[7]
    mu = np.zeros(vg.shape[0])
    _step_terms(vg, _f64(d), _f64(j_eq), _f64(lam_eq), _f64(j_in), _f64(lam_in), _f64(c_eq),
                _f64(c_in), _f64(y), tol, out, mu)
    return out[0], out[1], out[2], out[3], mu, out[4], out[5], out[6]


cdef void _trust_box(const double[::1] y, double radius, double[::1] lo,
                     double[::1] hi) noexcept nogil:
    cdef Py_ssize_t c
    for c in range(y.shape[0]):
        lo[c] = _max(-y[c], -radius)
        hi[c] = _min(1.0 - y[c], radius)


def trust_box(y, radius):
    """Bounds ``lo = max(-y, -radius)``, ``hi = min(1 - y, radius)`` (nv,) of the step."""
    cdef const double[::1] vy = _f64(y)
    lo = np.empty(vy.shape[0])
    hi = np.empty(vy.shape[0])
    _trust_box(vy, radius, lo, hi)
    return lo, hi


cdef Py_ssize_t _active_count(const double[:, ::1] j_eq, const double[:, ::1] j_in,
                              const double[::1] weights, bint with_normal) noexcept nogil:
    """The number of rows of :func:`active_rows`."""
    cdef Py_ssize_t e, m = j_eq.shape[0], m_in = j_in.shape[0]
    for e in range(m_in):
        if (e < weights.shape[0] and weights[e] < 0.0) or (with_normal and e == m_in - 1):
            m += 1
    return m


cdef void _active_rows(const double[:, ::1] j_eq, const double[:, ::1] j_in,
                       const double[::1] weights, bint with_normal,
                       double[:, ::1] rows) noexcept nogil:
    """:func:`active_rows` into ``rows`` (:func:`_active_count`, nv)."""
    cdef Py_ssize_t nv = j_eq.shape[1], m_in = j_in.shape[0], q = 0, i, e, c
    for i in range(j_eq.shape[0]):
        for c in range(nv):
            rows[q, c] = j_eq[i, c]
        q += 1
    for e in range(m_in):
        if (e < weights.shape[0] and weights[e] < 0.0) or (with_normal and e == m_in - 1):
            for c in range(nv):
                rows[q, c] = j_in[e, c]
            q += 1


def active_rows(j_eq, j_in, weights, with_normal):
    """The rows (m, nv) of the convexification: tip rows, pairs of negative weight, normal.

    ``weights`` (r,) are the pairs' (``j_in``'s first ``r`` rows); ``with_normal``:
    ``j_in``'s last row too.
    """
    cdef const double[:, ::1] veq = _f64(j_eq)
    cdef const double[:, ::1] vin = _f64(j_in)
    cdef const double[::1] vw = _f64(weights)
    rows = np.empty((_active_count(veq, vin, vw, with_normal), veq.shape[1]))
    _active_rows(veq, vin, vw, with_normal, rows)
    return rows


# ---------------------------------------------------------------- convexification
cdef bint _factorises(const double[:, ::1] m, double* work) noexcept nogil:
    """Whether LAPACK's Cholesky factorisation of ``m`` (nv, nv) succeeds (``work``: nv * nv).

    As ``np.linalg.cholesky``: ``dpotrf`` with ``U`` on the C-ordered
    copy (the lower triangle of ``m``).
    """
    cdef int n = <int>m.shape[0], info = 0
    cdef char uplo = b'U'
    if n == 0:
        return True
    memcpy(work, &m[0, 0], n * n * sizeof(double))
    dpotrf(&uplo, &n, work, &n, &info)
    return info == 0


#: Scaled distance from a bound below which :func:`convexify` counts a variable on it
#: (``vgt.planning.physical.problem.BOUND_ACTIVE_TOL``: the iterates are clipped into the box).
BOUND_TOL = 1e-9
cdef double _BOUND_TOL = 1e-9


cdef Py_ssize_t _at_bound(const double[::1] y, double[::1] out) noexcept nogil:
    """``out[i] = 1`` where ``y[i]`` is on a bound of ``[0, 1]`` (:data:`BOUND_TOL`), else 0.

    Returns how many are.
    """
    cdef Py_ssize_t i, count = 0
    for i in range(y.shape[0]):
        out[i] = 1.0 if (y[i] <= _BOUND_TOL or y[i] >= 1.0 - _BOUND_TOL) else 0.0
        count += <Py_ssize_t>out[i]
    return count


def at_bound(y):
    """The variables on a bound of the scaled box (nv,): 1.0 there, else 0.0 (:func:`convexify`)."""
    cdef const double[::1] vy = _f64(y)
    out = np.empty(vy.shape[0])
    _at_bound(vy, out)
    return out


cdef bint _augmented(const double[:, ::1] h, const double* ata, double scale,
                     double[:, ::1] cand, double* work) noexcept nogil:
    """Whether ``cand = h + rho ata`` factorises for some ``rho`` in 1, 10, ... 1e5 times ``scale``.

    ``ata`` (nv, nv) row-major; ``cand`` holds the last candidate tried.
    """
    cdef Py_ssize_t nv = h.shape[0], a, b, kk
    cdef double f
    for kk in range(1, 7):
        f = (10.0 ** (kk - 1)) * scale
        for a in range(nv):
            for b in range(nv):
                cand[a, b] = h[a, b] + f * ata[a * nv + b]
        if _factorises(cand, work):
            return True
    return False


cdef int _convexify(const double[:, ::1] h, const double[:, ::1] rows,
                    const double[::1] bound, double[:, ::1] cand) except -1 nogil:
    """:func:`convexify` into ``cand`` (nv, nv); ``bound`` (nv,) or empty."""
    cdef Py_ssize_t nv = h.shape[0], a, b, c, j
    cdef int inv = <int>nv, im = <int>rows.shape[0]
    cdef bint bounds = False
    cdef double scale = 1.0, tau, one = 1.0, zero = 0.0
    cdef char tn = b'n', tt = b't'
    cdef double* work = <double*>_alloc((2 * nv * nv + nv) * sizeof(double))
    cdef double* ata = work + nv * nv
    cdef double* base = ata + nv * nv
    for c in range(nv):
        scale = _max(scale, fabs(h[c, c]))
    for a in range(nv):
        for b in range(nv):
            cand[a, b] = h[a, b]
    if _factorises(h, work):
        free(work)
        return 0
    if rows.shape[0]:
        # rows.T @ rows as one BLAS call: (n, t) on the row-major buffers
        dgemm(&tn, &tt, &inv, &inv, &im, &one, <double*>&rows[0, 0], &inv,
              <double*>&rows[0, 0], &inv, &zero, ata, &inv)
    else:
        memset(ata, 0, nv * nv * sizeof(double))
    if rows.shape[0] and _augmented(h, ata, scale, cand, work):
        free(work)
        return 0
    for c in range(bound.shape[0]):
        if bound[c] != 0.0:
            bounds = True
            ata[c * nv + c] += 1.0  # the unit row of a variable on its bound
    if bounds and _augmented(h, ata, scale, cand, work):
        free(work)
        return 0
    for c in range(nv):
        base[c] = cand[c, c]
    tau = 1e-8 * scale
    for j in range(20):
        for c in range(nv):
            cand[c, c] = base[c] + tau
        if _factorises(cand, work):
            free(work)
            return 0
        tau *= 10.0
    for c in range(nv):
        cand[c, c] = base[c] + tau
    free(work)
    return 0


def convexify(h, rows, bound=None):
    """A positive definite QP Hessian from ``h`` (nv, nv) and the rows ``A`` (m, nv).

    The first of ``h``, ``h + 10^(k-1) s A^T A`` (k = 1..6, ``s = max(1, max |diag h|)``),
    then, where ``bound`` (nv,), :func:`at_bound`) marks variables on a bound,
    ``h + 10^(k-1) s (A^T A + E^T E)`` (k = 1..6, ``E`` their unit rows), that
    factorises; else the last of those plus ``tau I``, ``tau = 1e-8 s 10^j``
    (j = 0..19, the first that factorises, or j = 20). A new array.

    The unit rows keep the QP's step where the Hessian is definite on the
    variables off their bounds but not on the tip rows' whole null space (a
    curled chain with half its actuators at a stroke limit): ``tau I`` there
    damps every step, and the exact phase converges linearly.
    """
    cdef const double[:, ::1] vh = _f64(h)
    cdef const double[:, ::1] vr = _f64(rows)
    cdef const double[::1] vb = _NO_BOUND if bound is None else _f64(bound)
    out = np.empty((vh.shape[0], vh.shape[0]))
    _convexify(vh, vr, vb, out)
    return out


# ---------------------------------------------------------------- multipliers and weights
cdef void _pair_weights(const int64_t[:, ::1] prev_pairs, const double[::1] lam_in,
                        const int64_t[:, ::1] pairs, double[::1] out) noexcept nogil:
    cdef Py_ssize_t r = pairs.shape[0], e, q
    cdef Py_ssize_t m = prev_pairs.shape[0]
    if lam_in.shape[0] < m:
        m = lam_in.shape[0]
    for e in range(r):
        out[e] = 0.0
        for q in range(m):
            if prev_pairs[q, 0] == pairs[e, 0] and prev_pairs[q, 1] == pairs[e, 1]:
                out[e] = -lam_in[q]
                break


def pair_weights(prev_pairs, lam_in, pairs):
    """``-lambda`` of the previous QP's row for each pair of ``pairs`` (r, 2), zero if new.

    ``prev_pairs`` (p, 2) are the ``(obstacle, member)`` pairs of ``lam_in``'s first
    ``p`` rows (unique).
    """
    cdef const int64_t[:, ::1] vp = _pairs(pairs)
    out = np.zeros(vp.shape[0])
    _pair_weights(_pairs(prev_pairs), _f64(lam_in), vp, out)
    return out


cdef bint _elastic_active(const double[::1] lam_in) noexcept nogil:
    cdef double total = 0.0
    cdef Py_ssize_t e
    for e in range(lam_in.shape[0]):
        total += lam_in[e]
    return total >= C_ELASTIC_ACTIVE


cdef int _min_norm_lstsq(const double[:, ::1] a, bint transposed, const double[::1] b,
                         double* x) except -1 nogil:
    cdef int m = <int>(a.shape[1] if transposed else a.shape[0])
    cdef int n = <int>(a.shape[0] if transposed else a.shape[1])
    cdef int nrhs = 1, maxmn = m if m > n else n, minmn = m if m < n else n
    cdef int rank = 0, info = 0, lwork = -1, iwork_size = 0, i, j
    cdef double rcond = DBL_EPSILON * maxmn, query = 0.0
    cdef double* acpy
    cdef double* work
    cdef int* iwork
    if m == 0 or n == 0:
        with gil:
            raise np.linalg.LinAlgError("Arrays cannot be empty")
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not isfinite(a[i, j]):
                with gil:
                    raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    for i in range(m):
        if not isfinite(b[i]):
            with gil:
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    # A (m, n) column-major, b padded to max(m, n), the singular values: lstsq's copies
    acpy = <double*>_alloc((m * n + maxmn + minmn) * sizeof(double))
    cdef double* bcpy = acpy + m * n
    cdef double* s = bcpy + maxmn
    if transposed:  # a (n, m) row-major is A column-major
        memcpy(acpy, &a[0, 0], m * n * sizeof(double))
    else:
        for i in range(m):
            for j in range(n):
                acpy[i + j * m] = a[i, j]
    for i in range(m):
        bcpy[i] = b[i]
    dgelsd(&m, &n, &nrhs, acpy, &m, bcpy, &maxmn, s, &rcond, &rank, &query, &lwork,
           &iwork_size, &info)  # the workspace query
    lwork = <int>query
    work = <double*>malloc((lwork if lwork > 0 else 1) * sizeof(double))
    iwork = <int*>malloc((iwork_size if iwork_size > 0 else 1) * sizeof(int))
    if work == NULL or iwork == NULL:
        free(work)
        free(iwork)
        free(acpy)
        with gil:
            raise MemoryError("sqp_terms: workspace")
    dgelsd(&m, &n, &nrhs, acpy, &m, bcpy, &maxmn, s, &rcond, &rank, work, &lwork, iwork, &info)
    free(work)
    free(iwork)
    for i in range(n):
        x[i] = bcpy[i]
    free(acpy)
    if info > 0:
        with gil:
            raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")
    return 0


def min_norm_lstsq(a, b):
    """Minimum-norm least-squares solution (n,) of ``a z = b`` (LAPACK ``gelsd``, numpy's cutoff).

    ``a`` (m, n), ``b`` (m,). Singular values below ``eps * max(a.shape)`` times
    the largest are dropped, as :func:`numpy.linalg.lstsq` with ``rcond=None``.
    Raises :class:`numpy.linalg.LinAlgError` for an empty or non-finite system.
    """
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"a: expected a 2-D array, got shape {arr.shape}")
    cdef bint transposed = not arr.flags.c_contiguous and arr.flags.f_contiguous
    cdef const double[:, ::1] va = np.ascontiguousarray(arr.T if transposed else arr)
    cdef const double[::1] vb = _f64(b)
    cdef Py_ssize_t m = arr.shape[0]
    if vb.shape[0] != m:
        raise ValueError(f"b: expected {m} values (a's rows), got {vb.shape[0]}")
    x = np.empty(arr.shape[1])
    cdef double[::1] vx = x
    if vx.shape[0]:
        _min_norm_lstsq(va, transposed, vb, &vx[0])
    else:
        _min_norm_lstsq(va, transposed, vb, NULL)
    return x


cdef int _tip_weights(const double[::1] mu_t, const double[::1] lam_eq,
                      const double[:, ::1] j_eq, const double[::1] g, double length,
                      double[::1] out) except -1 nogil:
    """``mu_t - lambda_h / L`` into ``out`` (3,): the tip rows' weight in the Lagrangian's Hessian.

    ``lambda_h`` is the QP's ``lam_eq``, or the least-squares estimate when
    ``lam_eq`` exceeds 10 and ten times that estimate (a long step through a
    near-singular tip Jacobian: see ``structured_sqp._lagrangian_hessian``).
    """
    cdef double lam_ls[3]
    cdef double top, est
    cdef bint use_ls = False
    cdef Py_ssize_t i
    for i in range(3):
        out[i] = mu_t[i]
    if lam_eq.shape[0] == 0:
        return 0
    top = _amax_abs(lam_eq)
    if top > 10.0:
        _min_norm_lstsq(j_eq, True, g, lam_ls)
        est = _amax_abs_p(lam_ls, 3)
        if top > 10.0 * (est if est > 1.0 else 1.0):  # Python's max(1.0, est)
            use_ls = True
    for i in range(3):
        out[i] = mu_t[i] - (lam_ls[i] if use_ls else lam_eq[i]) / length
    return 0


cdef int _hessian_weights(const double[::1] g, const double[:, ::1] j_eq,
                          const double[:, ::1] j_in, const double[::1] mu_t,
                          const double[::1] mu_n, const double[::1] lam_eq,
                          const int64_t[:, ::1] prev_pairs, const double[::1] lam_in,
                          const int64_t[:, ::1] pairs, double length, bint hard,
                          const double[::1] ng, double[::1] tip_w, double[::1] normal_w,
                          double[::1] weights) except -1 nogil:
    cdef Py_ssize_t m_in = j_in.shape[0], i, e
    _tip_weights(mu_t, lam_eq, j_eq, g, length, tip_w)
    for i in range(3):
        normal_w[i] = mu_n[i]
    if _elastic_active(lam_in):
        for e in range(pairs.shape[0]):
            weights[e] = 0.0
        return 0
    if hard and lam_in.shape[0] == m_in and m_in:
        for i in range(3):
            normal_w[i] = mu_n[i] - lam_in[m_in - 1] * ng[i]
    _pair_weights(prev_pairs, lam_in, pairs, weights)
    for e in range(pairs.shape[0]):
        weights[e] = weights[e] / length
    return 0


def hessian_weights(g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, length, hard,
                    ng):
    """The Lagrangian's weights of the QP Hessian: ``tip_w, normal_w`` (3,), the pairs' (r,).

    The tip rows ``mu_t - lambda_h / L`` (``lambda_h`` the QP's ``lam_eq``, or
    the least-squares estimate where ``lam_eq`` exceeds 10 and ten times it),
    the hard normal row ``mu_n - lambda_normal n_goal`` (when ``lam_in`` has
    the current row count), the pairs ``-lambda / L`` of the previous QP
    (:func:`pair_weights`); neither the normal row's nor the pairs' multipliers
    where the previous QP's inequality slack was active (they sum to :data:`ELASTIC_ACTIVE`
    or more).
    """
    cdef const int64_t[:, ::1] vp = _pairs(pairs)
    tip_w = np.empty(3)
    normal_w = np.empty(3)
    weights = np.empty(vp.shape[0])
    _hessian_weights(_f64(g), _f64(j_eq), _f64(j_in), _f64(mu_t), _f64(mu_n), _f64(lam_eq),
                     _pairs(prev_pairs), _f64(lam_in), vp, length, hard, _f64(ng),
                     tip_w, normal_w, weights)
    return tip_w, normal_w, weights


# ---------------------------------------------------------------- the pairs of the curvature
cdef Py_ssize_t _selected_pairs(const double[::1] weights, int64_t[::1] sel) noexcept nogil:
    cdef double scale = 0.0
    cdef Py_ssize_t e, r = 0
    for e in range(weights.shape[0]):
        scale = _max(scale, fabs(weights[e]))
    if scale > 0:
        for e in range(weights.shape[0]):
            if fabs(weights[e]) > 1e-9 * scale:
                sel[r] = e
                r += 1
    return r


cdef void _weighted_pairs(const int64_t[::1] sel, const double[::1] weights,
                          const int64_t[:, ::1] pairs, const int64_t[:, ::1] members,
                          const double[:, ::1] pair_ga, const double[:, ::1] pair_gb,
                          int64_t[::1] ia, int64_t[::1] ib, int64_t[::1] obs,
                          double[:, ::1] ga, double[:, ::1] gb, double[::1] w) noexcept nogil:
    cdef Py_ssize_t q, e, i
    for q in range(sel.shape[0]):
        e = sel[q]
        ia[q] = members[pairs[e, 1], 0]
        ib[q] = members[pairs[e, 1], 1]
        obs[q] = pairs[e, 0]
        for i in range(3):
            ga[q, i] = pair_ga[e, i]
            gb[q, i] = pair_gb[e, i]
        w[q] = weights[e]


cdef void _fill_pair_terms(double[:, :, ::1] jacs, double[:, ::1] pts, int64_t[::1] levels,
                           double[:, ::1] mus, Py_ssize_t t, const double[:, :, ::1] jab,
                           const double[:, ::1] points, const int64_t[::1] ia,
                           const int64_t[::1] ib, const double[:, ::1] ga,
                           const double[:, ::1] gb, const double[::1] w,
                           const int64_t[::1] level) noexcept nogil:
    """Rows ``t ..`` of the term arrays of ``chain_terms``' weighted Hessian: one per pair end.

    ``jab`` (2r, 3, 3n) are the end points' Jacobians, ``a`` ends first; an
    end's weight is ``w_e`` times its distance gradient.
    """
    cdef Py_ssize_t r = ia.shape[0], q, e, i, c
    cdef int64_t idx
    for q in range(2 * r):
        e = q % r
        idx = ia[e] if q < r else ib[e]
        for i in range(3):
            for c in range(jab.shape[2]):
                jacs[t + q, i, c] = jab[q, i, c]
            pts[t + q, i] = points[idx, i]
        levels[t + q] = level[idx]
        for i in range(3):
            mus[t + q, i] = w[e] * (ga[e, i] if q < r else gb[e, i])


# ---------------------------------------------------------------- the elastic QP and its step
cdef void _elastic_qp(const double[:, ::1] h, const double[::1] g, const double[:, ::1] j_eq,
                      const double[::1] c_eq, const double[:, ::1] j_in,
                      const double[::1] c_in, const double[::1] lo, const double[::1] hi,
                      double penalty, bint with_rows, double[:, ::1] P, double[::1] q,
                      double[::1] lb, double[::1] ub, double[:, ::1] A, double[:, ::1] G,
                      double[:, ::1] ct, double[::1] cb) noexcept nogil:
    """:func:`elastic_qp` into zeroed ``P, q, lb, A, G, ct, cb`` (any ``ub``)."""
    cdef Py_ssize_t nv = g.shape[0], m_eq = c_eq.shape[0], m_in = c_in.shape[0]
    cdef Py_ssize_t nt = P.shape[0], k = nv + (1 if m_in else 0), a, b, i, c, e, base
    for a in range(nt):
        ub[a] = C_VAR_BOUND
    for a in range(nv):
        for b in range(nv):
            P[a, b] = h[a, b]
        q[a] = g[a]
        lb[a] = lo[a]
        ub[a] = hi[a]
    for a in range(nv, nt):
        P[a, a] = 1.0
        q[a] = penalty
    for i in range(m_eq):
        for c in range(nv):
            A[i, c] = j_eq[i, c]
        A[i, k + i] = 1.0
        A[i, k + m_eq + i] = -1.0
    for e in range(m_in):
        for c in range(nv):
            G[e, c] = -j_in[e, c]
        G[e, nv] = -1.0
    if with_rows:
        for i in range(m_eq):
            for c in range(nt):
                ct[i, c] = -A[i, c]
            cb[i] = c_eq[i]
        for e in range(m_in):
            for c in range(nt):
                ct[m_eq + e, c] = -G[e, c]
            cb[m_eq + e] = -c_in[e]
        base = m_eq + m_in
        for a in range(nt):
            ct[base + a, a] = 1.0
            cb[base + a] = lb[a]
            ct[base + nt + a, a] = -1.0
            cb[base + nt + a] = -ub[a]


def elastic_qp(h, g, j_eq, c_eq, j_in, c_in, lo, hi, penalty, with_rows):
    """The elastic QP of the structured SQP's step in the solvers' forms.

    Variables ``(d (nv,), s (1 if m_in else 0), p (m_eq,), q (m_eq,))``:
    minimise ``1/2 d^T h d + g^T d + 1/2 |(s, p, q)|^2 + penalty * sum (s, p, q)``
    with ``J_eq d + p - q = -c_eq``, ``J_in d + s >= -c_in``, ``lo <= d <= hi``,
    ``0 <= s, p, q <= 1e6``.

    Returns ``P (nt, nt), q, lb, ub (nt,), A (m_eq, nt), G (m_in, nt)`` (PIQP's
    ``A x = -c_eq``, ``G x <= c_in``) and, with ``with_rows``, every
    constraint as a row of ``C^T`` (m_eq + m_in + 2 nt, nt) and ``b`` (the form
    of ``vgt.kernels.dual_qp.solve_qp``, ``C^T x >= b``, the equalities
    first): the negated ``A`` and ``G`` rows, then the lower and upper
    variable bounds; else those two are empty.
    """
    cdef const double[::1] vg = _f64(g)
    cdef const double[::1] veq = _f64(c_eq)
    cdef const double[::1] vin = _f64(c_in)
    cdef Py_ssize_t nv = vg.shape[0], m_eq = veq.shape[0], m_in = vin.shape[0]
    cdef Py_ssize_t nt = nv + (1 if m_in else 0) + 2 * m_eq
    cdef Py_ssize_t rows = m_eq + m_in + 2 * nt if with_rows else 0
    P = np.zeros((nt, nt))
    q = np.zeros(nt)
    lb = np.zeros(nt)
    ub = np.empty(nt)
    A = np.zeros((m_eq, nt))
    G = np.zeros((m_in, nt))
    ct = np.zeros((rows, nt))
    cb = np.zeros(rows)
    _elastic_qp(_f64(h), vg, _f64(j_eq), veq, _f64(j_in), vin, _f64(lo), _f64(hi), penalty,
                with_rows, P, q, lb, ub, A, G, ct, cb)
    return P, q, lb, ub, A, G, ct, cb


cdef void _qp_row_values(const double[:, ::1] j_in, const double[::1] c_in,
                         double[::1] out) noexcept nogil:
    cdef Py_ssize_t e, c
    cdef bint flat
    for e in range(c_in.shape[0]):
        out[e] = c_in[e]
        if c_in[e] < 0.0:
            flat = True
            for c in range(j_in.shape[1]):
                if j_in[e, c] != 0.0:
                    flat = False
                    break
            if flat:
                out[e] = C_UNCHANGEABLE_ROW


def qp_row_values(j_in, c_in):
    """``c_in`` (m,) as the QP takes it: a violated row whose ``j_in`` row is zero is met.

    Such a row (a member through a thin slab's mid-plane, where the signed
    distance is flat) does not depend on the step, and, sharing the one
    elastic slack with every other row, it would set that slack's floor:
    the rows violated by less would then cost the QP nothing, and the SQP
    could not move them. It takes the value :data:`UNCHANGEABLE_ROW` instead
    (the KKT residual and the merit keep its own value). A copy; ``c_in``
    itself is not changed.
    """
    cdef const double[::1] vc = _f64(c_in)
    out = np.empty(vc.shape[0])
    _qp_row_values(_f64(j_in), vc, out)
    return out


cdef class _DenseQP:
    """The arrays of one dense elastic QP (:func:`dense_qp`'s form), zeroed where needed."""
    cdef object P, q, lb, ub, A, G, ct, cb, lo, hi
    cdef Py_ssize_t nt


cdef _DenseQP _dense_qp_arrays(const double[:, ::1] h, const double[::1] g,
                               const double[:, ::1] j_eq, const double[::1] c_eq,
                               const double[:, ::1] j_in, const double[::1] c_in,
                               const double[::1] y, double radius, double penalty):
    """:func:`dense_qp`'s ``P, q, C^T, b`` (and the rest of :func:`elastic_qp`) in new arrays."""
    cdef Py_ssize_t nv = g.shape[0], m_eq = c_eq.shape[0], m_in = c_in.shape[0]
    cdef _DenseQP qp = _DenseQP()
    cdef Py_ssize_t nt = nv + (1 if m_in else 0) + 2 * m_eq, rows = m_eq + m_in + 2 * nt
    qp.nt = nt
    qp.lo = np.empty(nv)
    qp.hi = np.empty(nv)
    qp.P = np.zeros((nt, nt))
    qp.q = np.zeros(nt)
    qp.lb = np.zeros(nt)
    qp.ub = np.empty(nt)
    qp.A = np.zeros((m_eq, nt))
    qp.G = np.zeros((m_in, nt))
    qp.ct = np.zeros((rows, nt))
    qp.cb = np.zeros(rows)
    _trust_box(y, radius, qp.lo, qp.hi)
    _elastic_qp(h, g, j_eq, c_eq, j_in, c_in, qp.lo, qp.hi, penalty, True, qp.P, qp.q, qp.lb,
                qp.ub, qp.A, qp.G, qp.ct, qp.cb)
    return qp


def dense_qp(h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty):
    """The elastic QP of :func:`elastic_qp` in the trust box as ``G, a, C^T, b``.

    The box is :func:`trust_box` ``(y, radius)``. The form is that of
    ``vgt.kernels.dual_qp.solve_qp``: minimise ``1/2 x^T G x - a^T x``
    with ``C^T x >= b`` (the ``m_eq`` tip rows first, as equalities):
    ``G = P`` (nt, nt), ``a = -q`` (nt,), ``C^T`` (m_eq + m_in + 2 nt, nt)
    and ``b`` as :func:`elastic_qp` returns them.
    """
    cdef _DenseQP qp = _dense_qp_arrays(_f64(h), _f64(g), _f64(j_eq), _f64(c_eq), _f64(j_in),
                                        _f64(c_in), _f64(y), radius, penalty)
    return qp.P, -qp.q, qp.ct, qp.cb


def dense_step(h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, tol):
    """The QP step in one call: :func:`dense_qp`, its solve, :func:`step_terms`.

    The QP takes the rows' values :func:`qp_row_values`, the KKT residual their own.

    The solve is the dual active-set method of ``vgt.kernels.dual_qp`` (its
    cdef core), ``tol`` the bound tolerance of :func:`kkt_residual`. The step
    is the solution's first ``nv`` entries, the multipliers ``-lagrangian`` of
    the tip rows and ``lagrangian`` of the inequality rows (as
    ``structured_sqp._dense_step``).

    Returns ``(solved, d (nv,), lam_eq, lam_in)`` and :func:`step_terms`'s
    eight results for them; not ``solved`` (the rest then empty or zero)
    where the solve failed or its solution is not finite.
    """
    cdef const double[:, ::1] vh = _f64(h)
    cdef const double[::1] vg = _f64(g)
    cdef const double[:, ::1] veq = _f64(j_eq)
    cdef const double[::1] vceq = _f64(c_eq)
    cdef const double[:, ::1] vin = _f64(j_in)
    cdef const double[::1] vcin = _f64(c_in)
    cdef const double[::1] vy = _f64(y)
    cdef Py_ssize_t nv = vg.shape[0], m_eq = vceq.shape[0], m_in = vcin.shape[0], i
    cdef double out[7]
    c_qp = np.empty(m_in)
    _qp_row_values(vin, vcin, c_qp)
    cdef _DenseQP qp = _dense_qp_arrays(vh, vg, veq, vceq, vin, c_qp, vy, radius, penalty)
    cdef double[::1] a = qp.q
    for i in range(qp.nt):
        a[i] = -a[i]
    x = np.zeros(qp.nt)
    lagr = np.zeros(qp.cb.shape[0])
    cdef double[::1] vx = x
    cdef double[::1] vl = lagr
    cdef int status
    cdef bint finite = True
    cdef const double[:, ::1] vP = qp.P
    cdef const double[:, ::1] vct = qp.ct
    cdef const double[::1] vcb = qp.cb
    with nogil:
        status = _dual_solve(vP, a, vct, vcb, m_eq, vx, vl)
    if status < 0:
        raise MemoryError("dual_qp: workspace")
    for i in range(qp.nt):
        if not isfinite(vx[i]):
            finite = False
    if status != 0 or not finite:
        empty = np.zeros(0)
        return False, empty, empty, empty, 0.0, 0.0, 0.0, 0.0, empty, 0.0, 0.0, 0.0
    d = x[:nv]
    lam_eq = -lagr[:m_eq]
    lam_in = lagr[m_eq : m_eq + m_in]
    mu = np.zeros(nv)
    _step_terms(vg, d, veq, lam_eq, vin, lam_in, vceq, vcin, vy, tol, out, mu)
    return True, d, lam_eq, lam_in, out[0], out[1], out[2], out[3], mu, out[4], out[5], out[6]


# ---------------------------------------------------------------- the chain's curvature (fused)
cdef int _lagrangian_curvature(const double[::1] mu_t, const double[::1] mu_n,
                               const double[::1] weights, const int64_t[:, ::1] pairs,
                               const int64_t[:, ::1] members, const double[:, ::1] points,
                               const double[:, ::1] pair_ga, const double[:, ::1] pair_gb,
                               const int64_t[::1] kinds, const double[:, ::1] params,
                               double fd_step, const double[::1] tip,
                               const double[:, ::1] tip_jac, const double[::1] normal,
                               const double[:, ::1] normal_jac, const double[:, ::1] omega,
                               const double[:, ::1] nodes, const double[:, :, ::1] parent,
                               const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                               const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                               const double[:, :, :, :, ::1] d2g,
                               const double[:, :, :, :, ::1] d2h, const int64_t[::1] level,
                               const int64_t[::1] local, const double[:, :, :, ::1] d2top,
                               const double[:, :, :, ::1] domega,
                               const int64_t[:, ::1] ends, double[:, ::1] out) except -1:
    """:func:`lagrangian_curvature` into ``out`` (3n, 3n)."""
    cdef Py_ssize_t n = nodes.shape[0], n3 = 3 * n, r, count, t, a, b, rs = 0, q, e
    # the temporaries are held as typed views, so that passing them on acquires nothing
    cdef int64_t[::1] sel_all = np.empty(weights.shape[0], dtype=np.int64)
    r = _selected_pairs(weights, sel_all)
    # the self pairs (first entry < 0, after the obstacles' in ``pairs``) among them
    while rs < r and pairs[sel_all[r - 1 - rs], 0] < 0:
        rs += 1
    r -= rs
    if rs and ends.shape[0] == 0:
        raise ValueError("ends: the self pairs' members are needed (got none)")
    cdef bint with_tip = mu_t[0] != 0.0 or mu_t[1] != 0.0 or mu_t[2] != 0.0
    cdef bint with_normal = mu_n[0] != 0.0 or mu_n[1] != 0.0 or mu_n[2] != 0.0
    count = <Py_ssize_t>with_tip + <Py_ssize_t>with_normal + 2 * r + 4 * rs
    if count == 0:
        for a in range(n3):
            for b in range(n3):
                out[a, b] = 0.0
        return 0
    cdef int64_t[::1] ia = np.empty(r, dtype=np.int64)
    cdef int64_t[::1] ib = np.empty(r, dtype=np.int64)
    cdef int64_t[::1] obs = np.empty(r, dtype=np.int64)
    cdef double[:, ::1] ga = np.empty((r, 3))
    cdef double[:, ::1] gb = np.empty((r, 3))
    cdef double[::1] w = np.empty(r)
    _weighted_pairs(sel_all[:r], weights, pairs, members, pair_ga, pair_gb, ia, ib, obs, ga, gb, w)
    cdef double[:, :, ::1] jacs = np.empty((count, 3, n3))
    cdef double[:, ::1] pts = np.empty((count, 3))
    cdef unsigned char[::1] is_dir = np.empty(count, dtype=np.uint8)
    cdef int64_t[::1] levels = np.empty(count, dtype=np.int64)
    cdef double[:, ::1] mus = np.empty((count, 3))
    t = _tip_normal_terms(n, tip, tip_jac, mu_t, normal, normal_jac, mu_n, jacs, pts, is_dir,
                          levels, mus)
    cdef double[:, ::1] world = np.zeros((n3, n3))
    cdef double[:, :, ::1] jab = np.zeros((2 * r, 3, n3))
    if r:
        _clearance_world(points, ia, ib, obs, ga, gb, w, kinds, params, fd_step, nodes, parent,
                         w_pos, w_rot, dg, dh, d2g, d2h, level, local, world, jab)
    _fill_pair_terms(jacs, pts, levels, mus, t, jab, points, ia, ib, ga, gb, w, level)
    # each self pair as two half-pairs (member a's ends, member b's), weighted by its
    # distance's gradient at those ends: their chain terms as the obstacle pairs' ends, and
    # the segment distance's own curvature (vgt.kernels.clearance)
    cdef int64_t[::1] ha = np.empty(2 * rs, dtype=np.int64)
    cdef int64_t[::1] hb = np.empty(2 * rs, dtype=np.int64)
    cdef double[:, ::1] hga = np.empty((2 * rs, 3))
    cdef double[:, ::1] hgb = np.empty((2 * rs, 3))
    cdef double[::1] hw = np.empty(2 * rs)
    cdef double[:, :, ::1] hjab = np.zeros((4 * rs, 3, n3))
    cdef double f0, f1
    cdef int64_t mem
    if rs:
        for q in range(rs):
            e = sel_all[r + q]
            for a in range(2):  # half-pair q: member a; rs + q: member b
                mem = -1 - pairs[e, 0] if a == 0 else pairs[e, 1]
                ha[a * rs + q] = ends[mem, 0]
                hb[a * rs + q] = ends[mem, 1]
                f1 = pair_gb[e, a]  # s or t
                f0 = 1.0 - f1
                for b in range(3):
                    hga[a * rs + q, b] = (f0 if a == 0 else -f0) * pair_ga[e, b]
                    hgb[a * rs + q, b] = (f1 if a == 0 else -f1) * pair_ga[e, b]
                hw[a * rs + q] = weights[e]
        _self_world(points, ha, hb, hga, hgb, hw, fd_step, nodes, parent, w_pos, w_rot, dg, dh,
                    d2g, d2h, level, local, world, hjab)
        _fill_pair_terms(jacs, pts, levels, mus, t + 2 * r, hjab, points, ha, hb, hga, hgb, hw,
                         level)
    cdef double[:, ::1] hess = np.empty((n3, n3))
    _weighted_hessian(omega, nodes, parent, d2top, domega, jacs, pts, is_dir, levels, mus, hess)
    for a in range(n3):
        for b in range(n3):
            out[a, b] = hess[a, b] + world[a, b]
    return 0


def lagrangian_curvature(mu_t, mu_n, weights, pairs, members, points, pair_ga, pair_gb, kinds,
                         params, fd_step, tip, tip_jac, normal, normal_jac, omega, nodes, parent,
                         w_pos, w_rot, dg, dh, d2g, d2h, level, local, d2top, domega, ends=None):
    """Hessian (3n, 3n) w.r.t. ``x`` of ``mu_t . tip + mu_n . n_t + sum_e w_e d_e``.

    The chain part (``vgt.kernels.chain_terms``' weighted Hessian with the
    tip, the normal and both end points of each weighted pair) plus the world
    part of the pairs (``vgt.kernels.clearance``' clearance curvature), as
    ``CompiledChainModel.weighted_hessian(pt, mu_t, mu_n, second, extra) + world``
    with ``extra, world = CompiledChainModel.clearance_terms(pt, weights)``.
    ``mu_t, mu_n`` (3,) and ``weights`` (r,) the weights; ``pairs`` (r, 2) are
    ``(obstacle, member)``, ``members`` (M, 2) the members' joint indices; the
    rest are the point's arrays (the values, rates and model tuples' entries
    and the second derivatives, as ``vgt.kernels.chain_point`` names them).
    """
    cdef const double[:, ::1] vnodes = _f64(nodes)
    out = np.empty((3 * vnodes.shape[0], 3 * vnodes.shape[0]))
    _lagrangian_curvature(_f64(mu_t), _f64(mu_n), _f64(weights), _pairs(pairs), _pairs(members),
                          _f64(points), _f64(pair_ga), _f64(pair_gb), _i64(kinds), _f64(params),
                          fd_step, _f64(tip), _f64(tip_jac), _f64(normal), _f64(normal_jac),
                          _f64(omega), vnodes, _f64(parent), _f64(w_pos), _f64(w_rot), _f64(dg),
                          _f64(dh), _f64(d2g), _f64(d2h), _i64(level), _i64(local), _f64(d2top),
                          _f64(domega), _ends(ends), out)
    return out


#: No members' ends (a model without self pairs).
_NO_ENDS = np.zeros((0, 2), dtype=np.int64)
_NO_BOUND = np.zeros(0)


cdef const int64_t[:, ::1] _ends(object ends) except *:
    """The members' ends (M, 2) of the self pairs, int64 (none: an empty table)."""
    return _NO_ENDS if ends is None else _pairs(ends)


cpdef tuple qp_hessian(h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, length,
                       width_sq, hard, ng, max_convexify, pairs, members, points, pair_ga,
                       pair_gb, kinds, params, fd_step, tip, tip_jac, normal, normal_jac, omega,
                       nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local, d2top, domega,
                       ends=None, y=None):
    """The QP's Hessian (nv, nv) of the structured SQP in one call.

    ``h + width^2 * lagrangian_curvature(...)`` made positive definite
    (:func:`convexify`), with the weights of :func:`hessian_weights`
    (``_lagrangian_hessian`` of ``vgt.planning.physical.structured_sqp``, the
    reference).

    ``h, g, j_eq, j_in, mu_t, mu_n`` are the point's :func:`linearisation`;
    ``lam_eq``, ``prev_pairs`` (p, 2) and ``lam_in`` the previous QP's
    multipliers and the pairs of its first rows; ``pairs`` .. ``domega`` the
    point's arrays, as :func:`lagrangian_curvature` takes them; ``y`` (nv,)
    the scaled point, whose variables on a bound :func:`convexify` takes.

    Returns ``(hessian, rows, convexified)``: above ``max_convexify``
    variables the Hessian is not convexified here (``convexified`` False)
    and ``rows`` are those the caller's convexification needs (:func:`active_rows`).

    The point's arrays are taken as the kernels return them (C-contiguous float64, int64
    indices: ``ValueError`` otherwise, no copy); the multipliers, pairs, ``ng`` and ``y``
    are converted.
    """
    cdef const double[:, ::1] vh = h
    cdef const double[:, ::1] veq = j_eq
    cdef const double[:, ::1] vin = j_in
    cdef const double[::1] vlam_in = _f64(lam_in)
    cdef const int64_t[:, ::1] vpairs = _pairs(pairs)
    cdef Py_ssize_t nv = vh.shape[0], a, b
    cdef double wsq = width_sq
    tip_w = np.empty(3)
    normal_w = np.empty(3)
    weights = np.empty(vpairs.shape[0])
    _hessian_weights(g, veq, vin, mu_t, mu_n, _f64(lam_eq), _pairs(prev_pairs), vlam_in, vpairs,
                     length, hard, _f64(ng), tip_w, normal_w, weights)
    hc = np.empty((nv, nv))
    _lagrangian_curvature(tip_w, normal_w, weights, vpairs, _pairs(members), points, pair_ga,
                          pair_gb, kinds, params, fd_step, tip, tip_jac, normal, normal_jac, omega,
                          nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local, d2top,
                          domega, _ends(ends), hc)
    hess = np.empty((nv, nv))
    cdef double[:, ::1] vhess = hess
    cdef const double[:, ::1] vhc = hc
    for a in range(nv):
        for b in range(nv):
            vhess[a, b] = vh[a, b] + vhc[a, b] * wsq
    cdef Py_ssize_t m_in = vlam_in.shape[0]
    cdef bint with_normal = hard and m_in > 0 and vlam_in[m_in - 1] > 0.0
    cdef const double[::1] vw = weights
    rows = np.empty((_active_count(veq, vin, vw, with_normal), nv))
    _active_rows(veq, vin, vw, with_normal, rows)
    if nv > max_convexify:
        return hess, rows, False
    out = np.empty((nv, nv))
    if y is None:
        _convexify(hess, rows, _NO_BOUND, out)
    else:
        bound = np.empty(nv)
        _at_bound(_f64(y), bound)
        _convexify(hess, rows, bound, out)
    return out, rows, True




# ---------------------------------------------------------------- an iteration (fused)
cdef double _moved(const double[::1] x, const double[::1] x_ref) noexcept nogil:
    """``max |x - x_ref|``, NaN propagated (as numpy's ``np.abs(x - x_ref).max()``)."""
    cdef double out = 0.0, v
    cdef Py_ssize_t c
    for c in range(x.shape[0]):
        v = fabs(x[c] - x_ref[c])
        if v != v:
            return v
        out = _max(out, v)
    return out


cpdef tuple iteration_point(tuple values, object cache, double refresh_tol, tuple model,
                            tuple problem, object goal, object lam_eq, bint first, bint exact,
                            bint hard):
    """Steps 1-4 of :func:`iteration_terms`: the linearisation and what its Hessian needs.

    Returns ``lin`` (as :func:`iteration_terms`), ``lam_eq``, the cache and
    whether it is new, and ``(h, mu_t, mu_n, d2top, domega, d2g, d2h, rates)``.
    """
    x, theta, nodes, _, _, chords, tip, normal, _, clearance, _, _ = values
    rates = point_rates(values, model)
    dtop, _, _, _, _, _, tip_jac, _, normal_jac, clear_jac = rates
    p = model[0]
    lower, start, scales, k, opts, ng = problem[:6]
    cdef const double[::1] vx = x
    cdef Py_ssize_t n = vx.shape[0] // 3
    cdef bint refreshed = False
    if exact:
        refreshed = cache.shape[0] == 0 or _moved(vx, second_views(cache, n)[0]) > refresh_tol
    if refreshed:
        cache = _packed_second(p, vx, theta)
    _, d2top, domega, d2g, d2h = second_views(cache, n)
    f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, viol = _linearise(
        vx, lower, start, scales, chords, dtop, d2top, k, opts, tip, tip_jac, normal, normal_jac,
        ng, goal, clearance, clear_jac, True, exact, hard
    )
    cdef double[::1] vlam
    if first and exact:
        lam_eq = np.empty(3)
        vlam = lam_eq
        _min_norm_lstsq(j_eq, True, g, &vlam[0])
    lin = (f, g, c_eq, j_eq, c_in, j_in, y, viol)
    return lin, lam_eq, cache, refreshed, (h, mu_t, mu_n, d2top, domega, d2g, d2h, rates)


def iteration_terms(values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs, lam_in,
                    first, exact, hard):
    """One SQP iteration's terms before its QP, on the compiled chain model, in one call.

    In order, as the tests' step-by-step iteration takes them (the reference,
    tests/support/stepwise_sqp.py):

    1. the point's rates (``vgt.kernels.chain_point.point_rates``);
    2. the modules' exact second derivatives, unless the ``cache``
       (``vgt.kernels.chain_point.second_views``) holds them for
       actuators no farther than ``refresh_tol`` (max norm) from this
       point's, or the phase is not ``exact`` (the cache then holds zeros);
       an empty cache is none;
    3. :func:`linearisation` with the objective's Hessian;
    4. in the first iteration of an exact phase, the tip multipliers' least-squares
       estimate ``lstsq(J_eq^T, g)`` replaces ``lam_eq``;
    5. :func:`qp_hessian`.

    ``values`` and ``model`` are the point's and its model's tuples
    (``vgt.kernels.chain_point``); ``problem = (lower, start, scales, k,
    opts, ng, width_sq, max_convexify)`` the constants of :func:`linearisation`
    and :func:`qp_hessian`; ``lam_eq``, ``prev_pairs``, ``lam_in`` the previous
    QP's multipliers.

    Returns ``lin = (f, g, c_eq, j_eq, c_in, j_in, y, violation)``, then
    ``hessian, rows, convexified`` (:func:`qp_hessian`), ``lam_eq``, the
    cache of the second derivatives used and whether it is new.
    """
    lin, lam_eq, cache, refreshed, point = iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    _, _, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    _, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, _ = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model[:10]
    scales, ng, width_sq, max_convexify = problem[2], problem[5], problem[6], problem[7]
    hess, rows, convexified = qp_hessian(
        h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[1], width_sq, hard, ng,
        max_convexify, pairs, members, points, ga, gb, kinds, params, fd_step, tip, tip_jac,
        normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local,
        d2top, domega, None if len(model) < 11 or model[10] is None else model[10][0],
        lin[6] if exact else None,  # the bound rows in an exact phase only (its docstring)
    )
    return lin, hess, rows, convexified, lam_eq, cache, refreshed


# ---------------------------------------------------------------- the line search (fused)
#: :func:`line_search` outcomes.
SEARCH_FAILED = 0  # no trial accepted
SEARCH_ACCEPTED = 1
SEARCH_FALLBACK = 2  # a trial's Newton failed: the numpy forward kinematics must decide


cdef tuple _values_merit(tuple values, tuple merit):
    """:func:`merit_terms` of a values tuple, ``merit`` the rest of its arguments."""
    start, scales, k, opts, ng, goal, exact, hard = merit
    cdef double viol = 0.0
    cdef double f = _merit_terms(values[0], start, scales, values[5], k, opts, values[6],
                                 values[7], ng, goal, values[9], exact, hard, &viol)
    return f, viol


cpdef tuple trial_point(object y, object d, double alpha, object corr, tuple bounds,
                        object theta0, bint symmetric, tuple model, double within, double rho,
                        tuple merit):
    """A line-search trial in one call: its actuators, its values, its merit terms.

    ``x = clip(lower + width (y + alpha d [+ corr]), lower, upper)`` (``corr``
    (nv,) or empty; ``bounds = (lower, upper, width)``), then
    ``vgt.kernels.chain_point.point_values`` at ``x`` (arguments
    ``theta0`` .. ``rho``), then :func:`merit_terms` of that point, whose
    other arguments are ``merit = (start, scales, k, opts, ng, goal, exact, hard)``.

    Returns ``ok, residual, values`` as ``point_values``, then ``f`` and the
    violation (NaN when not ``ok``).
    """
    cdef const double[::1] vy = _f64(y)
    cdef const double[::1] vd = _f64(d)
    cdef const double[::1] vc = _f64(corr)
    cdef const double[::1] lower = _f64(bounds[0])
    cdef const double[::1] upper = _f64(bounds[1])
    cdef double width = bounds[2], yc
    cdef Py_ssize_t nv = vy.shape[0], c
    x = np.empty(nv)
    cdef double[::1] vx = x
    for c in range(nv):
        yc = vy[c] + alpha * vd[c]
        if vc.shape[0]:
            yc = yc + vc[c]
        vx[c] = _min(_max(lower[c] + width * yc, lower[c]), upper[c])
    ok, residual, values = point_values(x, _f64(theta0), symmetric, model, within, rho)
    f, viol = np.nan, np.nan
    if ok:
        f, viol = _values_merit(values, merit)
    return ok, residual, values, f, viol


cdef int _free_lstsq(double[:, ::1] jac, const unsigned char[::1] free, Py_ssize_t count,
                     double scale, double[::1] rhs, double[::1] out) except -1:
    """``out[free] := lstsq(scale J[:, free], rhs)`` (minimum norm), ``out`` 0 elsewhere.

    ``jac`` (3, nv) the tip Jacobian, ``free`` (nv,) which columns take part,
    ``count`` how many do (at least one), ``rhs`` (3,), ``out`` (nv,).
    """
    cdef Py_ssize_t nv = jac.shape[1], i, c, k = 0
    cdef double[:, ::1] sub = np.empty((3, count))
    cdef double[::1] z = np.empty(count)
    for c in range(nv):
        out[c] = 0.0
        if free[c]:
            for i in range(3):
                sub[i, k] = jac[i, c] * scale
            k += 1
    _min_norm_lstsq(sub, False, rhs, &z[0])
    k = 0
    for c in range(nv):
        if free[c]:
            out[c] = z[k]
            k += 1
    return 0


cpdef object tip_correction(tuple values, tuple model, object goal, double width, double length,
                            object bounds=None):
    """The minimum-norm step (nv,) that zeroes the linearised tip error at a point.

    ``-lstsq(J_tip w / L, (tip - goal) / L)`` (:func:`min_norm_lstsq`), with
    the tip Jacobian of ``vgt.kernels.chain_point.tip_jacobian``: the
    line search's second-order correction. With ``bounds = (lower, upper)``
    (nv,), the actuators of the point on a stroke bound that this step pushes
    against that bound (the clip of the trial would hold them there) are held
    (step 0) and the others take the least squares on their columns: the
    correction the clip leaves is then the least-squares one. With none
    pushed so, the full step to the last bit; with every actuator held, zeros.
    """
    cdef const double[::1] tip = values[6]
    cdef const double[::1] vgoal = _f64(goal)
    cdef const double[::1] x = values[0]
    jac = tip_jacobian(values, model)
    cdef double[:, ::1] vj = jac
    cdef double sc = width / length
    cdef double[::1] res = np.empty(3)
    cdef Py_ssize_t i, c, nv = vj.shape[1], count = nv
    cdef const double[::1] lower
    cdef const double[::1] upper
    for i in range(3):
        res[i] = (tip[i] - vgoal[i]) / length
        for c in range(nv):
            vj[i, c] = vj[i, c] * sc
    out = np.zeros(nv)
    cdef double[::1] vout = out
    _min_norm_lstsq(vj, False, res, &vout[0])
    for c in range(nv):
        vout[c] = -vout[c]
    if bounds is None:
        return out
    free_a = np.ones(nv, dtype=np.uint8)
    cdef unsigned char[::1] free = free_a
    lower, upper = _f64(bounds[0]), _f64(bounds[1])
    for c in range(nv):
        if (x[c] <= lower[c] and vout[c] < 0.0) or (x[c] >= upper[c] and vout[c] > 0.0):
            free[c] = 0
            count -= 1
    if count == nv:
        return out
    if count == 0:
        return np.zeros(nv)
    _free_lstsq(vj, free, count, 1.0, res, vout)
    for c in range(nv):
        vout[c] = -vout[c]
    return out


def line_search(y, d, search, bounds, theta0, symmetric, model, within, rho, merit):
    """The structured SQP's line search on the compiled chain model, in one call.

    ``structured_sqp._stepwise_line_search`` (the reference, documented
    there) step for step: Armijo on the l1 merit ``f + nu * violation`` over
    trials ``alpha = 1, 1/2, ...``; after the first, in an exact phase, the
    second-order correction of the tip (:func:`tip_correction`, the actuators
    it pushes against a stroke bound they are on held), repeated from
    the corrected point up to ``soc_steps`` times while each correction at
    least halves the violation and the violation alone refuses the step. The
    accepted point is not completed (:func:`iteration_terms` takes its rates).

    ``search = (nu, phi0, slope, viol0, trials, floor[, soc_steps])``: the
    penalty, the current merit, its predicted slope, the current violation,
    the number of trials, the violation every step may reach and the number
    of tip corrections (default 1). ``bounds``, ``theta0``,
    ``symmetric``, ``model``, ``within``, ``rho``, ``merit`` as :func:`trial_point`
    (each trial's Newton starts from the previous trial's angles, as the
    model's evaluations do).

    Returns ``(outcome, alpha, phi, values, theta, evaluations)``:
    :data:`SEARCH_ACCEPTED` with the step length, the merit and the accepted
    point's values tuple; :data:`SEARCH_FAILED`; or
    :data:`SEARCH_FALLBACK` when a trial's Newton failed (the caller
    repeats the search through the numpy fallback). ``theta`` are the angles of
    the last trial evaluated (the model's next Newton start), ``evaluations``
    the number of trials evaluated.
    """
    cdef double nu = search[0], phi0 = search[1], slope = search[2], viol0 = search[3]
    cdef long trials = search[4]
    cdef double floor = search[5]
    cdef long soc_steps = search[6] if len(search) > 6 else 1, s
    cdef double viol_last
    cdef bint exact = merit[6]
    cdef double cap = _max(2.0 * viol0, floor), alpha = 1.0, phi, phi_s, f, viol
    cdef long count = 0, k
    no_corr = np.zeros(0)
    values = None
    for k in range(trials):
        ok, _, values, f, viol = trial_point(y, d, alpha, no_corr, bounds, theta0, symmetric,
                                              model, within, rho, merit)
        if not ok:
            return SEARCH_FALLBACK, alpha, np.nan, values, theta0, count
        count += 1
        theta0 = values[1]
        symmetric = False
        phi = f + nu * viol
        if not viol > cap and (
            phi <= phi0 + 1e-4 * alpha * _min(slope, 0.0)
            or (slope >= 0 and phi < phi0 - 1e-14 * fabs(phi0))
        ):
            return SEARCH_ACCEPTED, alpha, phi, values, theta0, count
        if k == 0 and exact:
            soc = values
            viol_last = viol
            for s in range(soc_steps):
                step = tip_correction(soc, model, merit[5], bounds[2], merit[1][1], bounds)
                corr = step if s == 0 else corr + step
                ok, _, soc, f_s, viol_s = trial_point(y, d, 1.0, corr, bounds, theta0,
                                                       symmetric, model, within, rho, merit)
                if not ok:
                    return SEARCH_FALLBACK, alpha, np.nan, soc, theta0, count
                count += 1
                theta0 = soc[1]
                phi_s = f_s + nu * viol_s
                if viol_s <= cap and phi_s <= phi0 + 1e-4 * _min(slope, 0.0):
                    return SEARCH_ACCEPTED, 1.0, phi_s, soc, theta0, count
                # one more correction only while the last one at least halved the violation
                # and the tip's violation is what refused the step
                if not (viol_s > cap and viol_s <= 0.5 * viol_last):
                    break
                viol_last = viol_s
        alpha *= 0.5
    return SEARCH_FAILED, alpha, np.nan, values, theta0, count
