# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The long chains' QP: the lifted QP as an optimal-control QP, and its Riccati interior point.

Imports nothing from ``vgt`` (the bottom layer, below the core).

**The stage-structured QP** (:func:`solve_ocp`). Per stage ``k = 0..N`` a
state ``x_k`` (``nx[k]``) and a control ``u_k`` (``nu[k]``, none at stage
``N``), linked by ``x_{k+1} = A_k x_k + B_k u_k`` (``x_0`` free), the cost
``1/2 [x; u]^T [[Q, S^T], [S, R]] [x; u] + q^T x + r^T u`` per stage, box
rows on all of ``u_k`` and on some entries of ``x_k``, general rows ``lg <=
C_k x_k + D_k u_k (<= ug)`` and, on some general rows of the last stage,
elastic slacks at a linear cost per unit (such a row is an equality ``C x =
lg`` whose violation ``|C x - lg|`` costs that much per unit). The input
layout is :func:`block_offsets`'s (as :func:`ocp_qp` writes it).

Method: Mehrotra's predictor-corrector primal-dual interior point on the
rows ``G_k w_k >= l_k`` of each stage's ``w_k = (x_k, u_k)`` (every bound
one row; an elastic equality row two, ``e + C x >= v`` and ``e - C x >=
-v`` with its slack ``e`` a control of the last stage). Eliminating the
rows' slacks and multipliers leaves, per Newton step, an equality-constrained
LQ problem with the stage Hessians ``H_k + G_k^T (Lambda / Sigma) G_k``,
solved by the classical Riccati recursion (backward: ``P_k``, the feedback
``K_k``; forward: the step and the dynamics' multipliers), in time linear in
``N``. The recursion needs only the reduced Hessian (the QP's Hessian on the
dynamics' null space, over the controls and ``x_0``) to be positive
definite, not the stage Hessians (the lifted QP's are not); where a stage's
reduced control block does not factorise at the start, the solve stops
(status 3). The predictor and the corrector share one factorisation.
Small dense per-stage blocks (10 x 10 in the planner's use: 6 frame motions
and the shared slack, 3 actuators), written as loops over padded arrays.

**The lifted QP as such a QP** (:func:`ocp_qp`, :func:`set_slack_costs`,
:func:`ocp_solution`). The lifted QP of ``vgt.kernels.lifted`` has the
variables ``z = (d_0, s_1, d_1, ..., d_{n-1}, s_n)``: each module's actuator
step ``d_k`` (3) and each boundary's frame motion ``s_k`` (6), linked by
``s_{k+1} = A_k s_k + B_k d_k`` (its first ``6 n`` equality rows). Here
stage ``k = 0..n`` has the state ``x_k = (s_k, t)`` (``s_0`` absent; ``t``
the inequality rows' shared elastic slack, present only with inequality
rows, carried unchanged from stage to stage) and the control ``u_k = d_k``
(none at stage ``n``). Every Hessian entry and row of the lifted QP touches
one stage's ``s_k, d_k`` and possibly ``s_{k+1}``. Entries and rows are
given to the lowest stage they touch, and ``s_{k+1}`` there is replaced by
``A_k s_k + B_k d_k``: the quadratic form and the rows are unchanged on the
linking rows' null space, so the optimal-control QP is the lifted QP, and so
the condensed QP of the structured SQP, exactly. An ``s_{k+1}``-only entry is
stage ``k + 1``'s. Rows: the inequality rows ``c_in + J z + t >= 0`` as
general rows with a lower bound; the tip rows (the last ``m_eq`` equality
rows, on ``s_n`` only) as soft general rows of the last stage, ``J z + p - q
= -c_eq`` with the slacks' cost ``pen_eq`` per unit; the trust box ``lo <= d
<= hi`` as control boxes; ``0 <= t <= T_MAX`` with cost ``pen_in`` per unit
as stage 0's state box.

Inputs are float64 arrays (int64 for sizes, pointers and columns), finite
(not checked); failures are status codes, never exceptions.
"""

import numpy as np

from libc.math cimport fabs, isfinite, sqrt
from libc.stdint cimport int64_t

#: Fraction of the largest feasible step taken (the slacks and multipliers stay positive).
STEP_TO_BOUNDARY = 0.995

#: The corrector's complementarity target is at least this fraction of the tolerance.
MU_FLOOR = 0.1

#: Upper bound of the inequality rows' shared slack (as the condensed elastic QP's).
T_MAX = 1e6

#: A Cholesky pivot below this fraction of its diagonal entry is roundoff: the barrier's
#: weights (up to 1e12 near the end) cancel in it. Within :data:`ROUNDOFF_NEGATIVE` below zero
#: it is replaced by :data:`HUGE_PIVOT` (that component of the step is taken as zero, as in
#: Wright's modified Cholesky for interior points); further below the matrix is indefinite.
TINY_PIVOT, ROUNDOFF_NEGATIVE, HUGE_PIVOT = 1e-13, 1e-9, 1e64

cdef double C_STEP_TO_BOUNDARY = STEP_TO_BOUNDARY
cdef double C_MU_FLOOR = MU_FLOOR
cdef double C_TINY_PIVOT = TINY_PIVOT
cdef double C_ROUNDOFF_NEGATIVE = ROUNDOFF_NEGATIVE
cdef double C_HUGE_PIVOT = HUGE_PIVOT

# status of solve_ocp
STATUS_SOLVED = 0
STATUS_ITERATION_CAP = 1
STATUS_NO_PROGRESS = 2
STATUS_FAILED = 3  #: the first factorisation failed (reduced Hessian not definite) or non-finite


def block_offsets(nx, nu, nbx, ng, ns):
    """Offsets (N + 2, 8) int64 of each stage's blocks in :func:`solve_ocp`'s flat arrays.

    ``nx, nu, nbx, ng, ns`` (N + 1,) int64: the stages' sizes (as the rows of
    :func:`solve_ocp`'s ``dims``). Columns: the dynamics ``A, B`` (``nx[k+1]
    x nx[k]``, ``nx[k+1] x nu[k]``, none at the last stage) and ``b``, the
    cost ``Q, S, R`` and ``q, r``, the rows ``C, D`` (``ng x nx``, ``ng x
    nu``), the row vectors (``lg, ug, ug_mask``: ``ng``), the ``x`` boxes
    (``nbx``) and the soft rows (``ns``), each column's own flat array; row
    ``k`` is stage ``k``'s start, row ``N + 1`` the total sizes.
    """
    cdef const int64_t[::1] vx = np.ascontiguousarray(nx, dtype=np.int64)
    cdef const int64_t[::1] vu = np.ascontiguousarray(nu, dtype=np.int64)
    cdef const int64_t[::1] vbx = np.ascontiguousarray(nbx, dtype=np.int64)
    cdef const int64_t[::1] vg = np.ascontiguousarray(ng, dtype=np.int64)
    cdef const int64_t[::1] vs = np.ascontiguousarray(ns, dtype=np.int64)
    out = np.zeros((vx.shape[0] + 1, 8), dtype=np.int64)
    _offsets(vx, vu, vbx, vg, vs, out)
    return out


cdef void _offsets(const int64_t[::1] nx, const int64_t[::1] nu, const int64_t[::1] nbx,
                   const int64_t[::1] ng, const int64_t[::1] ns, int64_t[:, ::1] out) noexcept:
    cdef Py_ssize_t k, c, n_stages = nx.shape[0]
    cdef int64_t nx1
    cdef int64_t sizes[8]
    for k in range(n_stages):
        nx1 = nx[k + 1] if k + 1 < n_stages else 0
        sizes[0] = nx1 * (nx[k] + nu[k])
        sizes[1] = nx1
        sizes[2] = nx[k] * nx[k] + nu[k] * nx[k] + nu[k] * nu[k]
        sizes[3] = nx[k] + nu[k]
        sizes[4] = ng[k] * (nx[k] + nu[k])
        sizes[5] = ng[k]
        sizes[6] = nbx[k]
        sizes[7] = ns[k]
        for c in range(8):
            out[k + 1, c] = out[k, c] + sizes[c]


# ------------------------------------------------------------------ the interior point
cdef class _Stages:
    """The QP as padded dense stage arrays over ``w_k = (x_k, u_k)`` with rows ``G w >= l``.

    Per stage its sizes (``nu`` of the last stage: its elastic slacks), the
    dynamics ``a`` (N, mx, mx), ``b`` (N, mx, mu), ``bv`` (N, mx), the Hessian
    ``hh`` (N + 1, mw, mw) and gradient ``hg`` (N + 1, mw), the rows ``gg``
    (N + 1, mg, mw) and bounds ``ll`` (N + 1, mg); ``src`` (N + 1, mg, 2) each
    row's origin: ``(0, j)`` general row ``j`` of the stage's lower bound,
    ``(1, j)`` its upper bound, ``(2, j)`` a box row.
    """

    cdef int64_t[::1] nx, nu, ng
    cdef double[:, :, ::1] a, b, hh, gg
    cdef double[:, ::1] bv, hg, ll
    cdef int64_t[:, :, ::1] src


cdef _Stages _stages(const int64_t[:, ::1] dims, const double[::1] dyn, const double[::1] vec_b,
                     const double[::1] cost, const double[::1] lin, const double[::1] rows,
                     const double[::1] row_lo, const double[::1] row_hi,
                     const double[::1] row_hi_mask, const double[:, :] box_u,
                     const double[:, :] xbox, const double[:, :] soft):
    cdef const int64_t[:] nx0 = dims[0], nu0 = dims[1], nbx = dims[2], nbu = dims[3]
    cdef const int64_t[:] ng0 = dims[4], ns = dims[5]
    cdef Py_ssize_t n1 = dims.shape[1], big_n = n1 - 1
    cdef int64_t[:, ::1] off = block_offsets(nx0, nu0, nbx, ng0, ns)
    cdef _Stages s = _Stages()
    s.nx = np.array(nx0, dtype=np.int64)
    s.nu = np.array(nu0, dtype=np.int64)
    s.nu[big_n] += ns[big_n]  # the last stage's elastic slacks as its controls
    s.ng = np.zeros(n1, dtype=np.int64)
    cdef Py_ssize_t k, i, j, c, e, g0, gr0, a0, b0, c0, s0, r0, rk, bi, ix, side, sj
    cdef int64_t up, nxk, nuk, mx = 1, mu = 1, mg = 1, iu = 0
    cdef double sign
    for k in range(n1):
        up = 0
        g0 = off[k, 5]
        for j in range(ng0[k]):
            up += row_hi_mask[g0 + j] != 0.0
        s.ng[k] = ng0[k] + up + 2 * nbu[k] + 2 * nbx[k]
        mx = max(mx, s.nx[k])
        mu = max(mu, s.nu[k])
        mg = max(mg, s.ng[k])
    cdef int64_t mw = mx + mu
    s.a = np.zeros((max(1, big_n), mx, mx))
    s.b = np.zeros((max(1, big_n), mx, mu))
    s.bv = np.zeros((max(1, big_n), mx))
    s.hh = np.zeros((n1, mw, mw))
    s.hg = np.zeros((n1, mw))
    s.gg = np.zeros((n1, mg, mw))
    s.ll = np.zeros((n1, mg))
    s.src = np.zeros((n1, mg, 2), dtype=np.int64)
    cdef int64_t[::1] soft_of = np.empty(max(1, np.max(ng0)), dtype=np.int64)
    for k in range(n1):
        nxk, nuk = nx0[k], nu0[k]
        if k < big_n:
            a0, rk = off[k, 0], nx0[k + 1]
            for j in range(nxk):
                for i in range(rk):
                    s.a[k, i, j] = dyn[a0 + j * rk + i]
            b0 = a0 + rk * nxk
            for j in range(nuk):
                for i in range(rk):
                    s.b[k, i, j] = dyn[b0 + j * rk + i]
            for i in range(rk):
                s.bv[k, i] = vec_b[off[k, 1] + i]
        c0 = off[k, 2]
        for j in range(nxk):
            for i in range(nxk):
                s.hh[k, i, j] = cost[c0 + j * nxk + i]
        s0 = c0 + nxk * nxk
        for j in range(nxk):
            for i in range(nuk):
                s.hh[k, nxk + i, j] = cost[s0 + j * nuk + i]
                s.hh[k, j, nxk + i] = cost[s0 + j * nuk + i]
        r0 = s0 + nuk * nxk
        for j in range(nuk):
            for i in range(nuk):
                s.hh[k, nxk + i, nxk + j] = cost[r0 + j * nuk + i]
        for i in range(nxk + nuk):
            s.hg[k, i] = lin[off[k, 3] + i]
        # rows: general lower, general upper (masked), u boxes, x boxes, elastic pairs
        e = 0
        gr0, g0 = off[k, 4], off[k, 5]
        for j in range(ng0[k]):
            soft_of[j] = -1
        if k == big_n:
            for j in range(ns[k]):
                soft_of[<Py_ssize_t>soft[0, off[k, 7] + j]] = j
        for j in range(ng0[k]):
            sj = soft_of[j]
            for side in range(2):
                if side == 1 and row_hi_mask[g0 + j] == 0.0 and sj < 0:
                    continue
                sign = 1.0 if side == 0 else -1.0
                for c in range(nxk):
                    s.gg[k, e, c] = sign * rows[gr0 + c * ng0[k] + j]
                for c in range(nuk):
                    s.gg[k, e, nxk + c] = sign * rows[gr0 + (nxk + c) * ng0[k] + j]
                s.ll[k, e] = row_lo[g0 + j] if side == 0 else -row_hi[g0 + j]
                if sj >= 0:  # the elastic slack of this equality row takes up either side
                    s.gg[k, e, nxk + nuk + sj] = 1.0
                s.src[k, e, 0], s.src[k, e, 1] = side, j
                e += 1
        for c in range(nbu[k]):
            s.gg[k, e, nxk + c], s.ll[k, e] = 1.0, box_u[0, iu + c]
            s.gg[k, e + 1, nxk + c], s.ll[k, e + 1] = -1.0, -box_u[1, iu + c]
            s.src[k, e, 0], s.src[k, e + 1, 0] = 2, 2
            e += 2
        for c in range(nbx[k]):
            bi = off[k, 6] + c
            ix = <Py_ssize_t>xbox[0, bi]
            s.gg[k, e, ix], s.ll[k, e] = 1.0, xbox[1, bi]
            s.gg[k, e + 1, ix], s.ll[k, e + 1] = -1.0, -xbox[2, bi]
            s.src[k, e, 0], s.src[k, e + 1, 0] = 2, 2
            e += 2
        if k == big_n:
            for j in range(ns[k]):  # the slacks' costs per unit
                s.hg[k, nxk + nuk + j] = soft[1, off[k, 7] + j]
        iu += nuk
    return s


cdef bint _chol(double[:, ::1] m, Py_ssize_t n) noexcept:
    """Cholesky factor (lower) of ``m[:n, :n]`` in place; False if not positive definite."""
    cdef Py_ssize_t i, j, p
    cdef double d0, s, t
    for j in range(n):
        d0 = fabs(m[j, j])
        s = m[j, j]
        for p in range(j):
            s -= m[j, p] * m[j, p]
        if not s > C_TINY_PIVOT * d0:
            if not s > -C_ROUNDOFF_NEGATIVE * d0:  # (also NaN)
                return False
            s = C_HUGE_PIVOT
        s = sqrt(s)
        m[j, j] = s
        for i in range(j + 1, n):
            t = m[i, j]
            for p in range(j):
                t -= m[i, p] * m[j, p]
            m[i, j] = t / s
        for i in range(j):
            m[i, j] = 0.0
    return True


cdef void _chol_solve(double[:, ::1] lo, Py_ssize_t n, double[::1] v) noexcept:
    """``v[:n] <- (L L^T)^{-1} v[:n]`` for the factor ``lo`` of :func:`_chol`."""
    cdef Py_ssize_t i, p
    cdef double t
    for i in range(n):
        t = v[i]
        for p in range(i):
            t -= lo[i, p] * v[p]
        v[i] = t / lo[i, i]
    for i in range(n - 1, -1, -1):
        t = v[i]
        for p in range(i + 1, n):
            t -= lo[p, i] * v[p]
        v[i] = t / lo[i, i]


cdef class _Work:
    """The interior point's factorisation and scratch arrays (sizes from :class:`_Stages`)."""

    cdef double[:, :, ::1] pm, lm, km, sm
    cdef double[:, ::1] work, p0, ab, pab, wm, pv, kv
    cdef double[::1] qx, ru, x, xn


cdef _Work _work(Py_ssize_t n1, Py_ssize_t mx, Py_ssize_t mu):
    cdef _Work s = _Work()
    cdef Py_ssize_t mw = mx + mu
    s.pm = np.zeros((n1, mx, mx))
    s.lm = np.zeros((n1, mu, mu))
    s.km = np.zeros((n1, mu, mx))
    s.sm = np.zeros((n1, mu, mx))
    s.work = np.zeros((mw, mw))
    s.p0 = np.zeros((mw, mw))
    s.ab = np.zeros((mx, mw))
    s.pab = np.zeros((mx, mw))
    s.wm = np.zeros((mu, mx))
    s.pv = np.zeros((n1, mx))
    s.kv = np.zeros((n1, mu))
    s.qx = np.zeros(mx)
    s.ru = np.zeros(mu)
    s.x = np.zeros(mx)
    s.xn = np.zeros(mx)
    return s


cdef bint _factorise(_Stages st, const double[:, ::1] dg, _Work wk) noexcept:
    """Backward Riccati recursion on ``H + G^T diag(dg) G``: ``P_k``, ``chol(R_u)``, ``K``, ``S_u``.

    Returns False where a stage's control block (or stage 0's ``P_0``) is not
    positive definite; ``P_0``'s factor is left in ``wk.work``.
    """
    cdef Py_ssize_t big_n = st.nx.shape[0] - 1
    cdef Py_ssize_t k, i, j, p, e, nxk, nuk, nw, n1
    cdef double d, gi, t
    cdef double[:, ::1] m = wk.work
    cdef double[:, :, ::1] pm = wk.pm, lm = wk.lm, km = wk.km, sm = wk.sm
    cdef double[:, ::1] ab = wk.ab, pab = wk.pab, wm = wk.wm
    cdef double[:, :, ::1] hh = st.hh, gg = st.gg, a = st.a, b = st.b
    for k in range(big_n, -1, -1):
        nxk, nuk = st.nx[k], st.nu[k]
        nw = nxk + nuk
        for i in range(nw):
            for j in range(nw):
                m[i, j] = hh[k, i, j]
        for e in range(st.ng[k]):
            d = dg[k, e]
            if d == 0.0:
                continue
            for i in range(nw):
                gi = gg[k, e, i]
                if gi == 0.0:
                    continue
                gi *= d
                for j in range(nw):
                    m[i, j] += gi * gg[k, e, j]
        if k < big_n:  # + [A B]^T P_{k+1} [A B]
            n1 = st.nx[k + 1]
            for i in range(n1):
                for j in range(nxk):
                    ab[i, j] = a[k, i, j]
                for j in range(nuk):
                    ab[i, nxk + j] = b[k, i, j]
                for j in range(nw):
                    pab[i, j] = 0.0
            for i in range(n1):
                for p in range(n1):
                    t = pm[k + 1, i, p]
                    if t != 0.0:
                        for j in range(nw):
                            pab[i, j] += t * ab[p, j]
            for i in range(nw):
                for p in range(n1):
                    t = ab[p, i]
                    if t != 0.0:
                        for j in range(nw):
                            m[i, j] += t * pab[p, j]
        # S_u = m[x.., u..] rows u, columns x; R_u = m[u, u]
        for i in range(nuk):
            for j in range(nxk):
                sm[k, i, j] = m[nxk + i, j]
            for j in range(nuk):
                lm[k, i, j] = m[nxk + i, nxk + j]
        if not _chol(lm[k], nuk):
            return False
        # W = L^{-1} S_u (forward substitution), K = -L^{-T} W, P_k = Q_x - W^T W: symmetric
        # by construction
        for j in range(nxk):
            for i in range(nuk):
                t = sm[k, i, j]
                for p in range(i):
                    t -= lm[k, i, p] * wm[p, j]
                wm[i, j] = t / lm[k, i, i]
            for i in range(nuk - 1, -1, -1):
                t = wm[i, j]
                for p in range(i + 1, nuk):
                    t -= lm[k, p, i] * km[k, p, j]
                km[k, i, j] = t / lm[k, i, i]
            for i in range(nuk):
                km[k, i, j] = -km[k, i, j]
        for i in range(nxk):
            for j in range(i + 1):
                t = m[i, j]
                for p in range(nuk):
                    t -= wm[p, i] * wm[p, j]
                pm[k, i, j] = t
                pm[k, j, i] = t
    if st.nx[0]:  # x_0 is free: P_0 must be definite (its factor kept in work)
        for i in range(st.nx[0]):
            for j in range(st.nx[0]):
                m[i, j] = pm[0, i, j]
        if not _chol(m, st.nx[0]):
            return False
    return True


cdef void _solve(_Stages st, const double[:, ::1] resid, const double[:, ::1] grad, _Work wk,
                 double[:, ::1] dw, double[:, ::1] pi) noexcept:
    """The LQ step ``dw`` (N + 1, mw) and dynamics multipliers ``pi`` (N, mx) for gradient ``grad``.

    ``resid`` (N, mx): the dynamics' residual ``A x + B u + b - x_{k+1}``, which
    the step removes (``dx_{k+1} = A dx + B du + resid``); ``wk.p0`` the factor
    of ``P_0`` from :func:`_factorise`.
    """
    cdef Py_ssize_t big_n = st.nx.shape[0] - 1
    cdef Py_ssize_t k, i, j, p, nxk, nuk, n1
    cdef double t
    cdef double[:, :, ::1] pm = wk.pm, lm = wk.lm, km = wk.km, sm = wk.sm
    cdef double[:, :, ::1] a = st.a, b = st.b
    cdef double[:, ::1] pv = wk.pv, kv = wk.kv
    cdef double[::1] qx = wk.qx, ru = wk.ru, v = wk.xn, x = wk.x, xn = wk.xn
    for k in range(big_n, -1, -1):
        nxk, nuk = st.nx[k], st.nu[k]
        for i in range(nxk):
            qx[i] = grad[k, i]
        for i in range(nuk):
            ru[i] = grad[k, nxk + i]
        if k < big_n:
            n1 = st.nx[k + 1]
            for i in range(n1):  # v = P_{k+1} resid + p_{k+1}
                t = pv[k + 1, i]
                for j in range(n1):
                    t += pm[k + 1, i, j] * resid[k, j]
                v[i] = t
            for j in range(nxk):
                t = 0.0
                for i in range(n1):
                    t += a[k, i, j] * v[i]
                qx[j] += t
            for j in range(nuk):
                t = 0.0
                for i in range(n1):
                    t += b[k, i, j] * v[i]
                ru[j] += t
        _chol_solve(lm[k], nuk, ru)
        for i in range(nuk):
            kv[k, i] = -ru[i]
        for i in range(nxk):  # p_k = q_x + S_u^T kv
            t = qx[i]
            for p in range(nuk):
                t += sm[k, p, i] * kv[k, p]
            pv[k, i] = t
    for i in range(st.nx[0]):
        x[i] = -pv[0, i]
    _chol_solve(wk.p0, st.nx[0], x)
    for k in range(big_n + 1):
        nxk, nuk = st.nx[k], st.nu[k]
        for i in range(nxk):
            dw[k, i] = x[i]
        for i in range(nuk):
            t = kv[k, i]
            for j in range(nxk):
                t += km[k, i, j] * x[j]
            dw[k, nxk + i] = t
        if k < big_n:
            n1 = st.nx[k + 1]
            for i in range(n1):
                t = resid[k, i]
                for j in range(nxk):
                    t += a[k, i, j] * x[j]
                for j in range(nuk):
                    t += b[k, i, j] * dw[k, nxk + j]
                xn[i] = t
            for i in range(n1):  # pi_k = P_{k+1} x_{k+1} + p_{k+1}
                t = pv[k + 1, i]
                for j in range(n1):
                    t += pm[k + 1, i, j] * xn[j]
                pi[k, i] = t
            for i in range(n1):
                x[i] = xn[i]


cdef void _rows(_Stages st, const double[:, ::1] w, double[:, ::1] out) noexcept:
    """``out[k, e] = G_k w_k - l_k`` per stage and row."""
    cdef Py_ssize_t k, e, j, nw
    cdef double t
    for k in range(st.nx.shape[0]):
        nw = st.nx[k] + st.nu[k]
        for e in range(st.ng[k]):
            t = -st.ll[k, e]
            for j in range(nw):
                t += st.gg[k, e, j] * w[k, j]
            out[k, e] = t


cdef void _residuals(_Stages st, const double[:, ::1] w, const double[:, ::1] pi,
                     const double[:, ::1] lam, const double[:, ::1] sig, double[:, ::1] r_d,
                     double[:, ::1] r_e, double[:, ::1] r_g, double* out) noexcept:
    """Stationarity ``r_d``, dynamics ``r_e`` and row ``r_g`` residuals; their max norms (3)."""
    cdef Py_ssize_t big_n = st.nx.shape[0] - 1
    cdef Py_ssize_t k, i, j, e, nxk, nuk, nw, n1
    cdef double t
    cdef double[:, :, ::1] hh = st.hh, gg = st.gg, a = st.a, b = st.b
    out[0] = out[1] = out[2] = 0.0
    _rows(st, w, r_g)
    for k in range(big_n + 1):
        nw = st.nx[k] + st.nu[k]
        for i in range(nw):
            t = st.hg[k, i]
            for j in range(nw):
                t += hh[k, i, j] * w[k, j]
            for e in range(st.ng[k]):
                t -= gg[k, e, i] * lam[k, e]
            r_d[k, i] = t
    for k in range(big_n + 1):
        nxk, nuk = st.nx[k], st.nu[k]
        if k < big_n:
            n1 = st.nx[k + 1]
            for i in range(n1):
                t = st.bv[k, i] - w[k + 1, i]
                for j in range(nxk):
                    t += a[k, i, j] * w[k, j]
                for j in range(nuk):
                    t += b[k, i, j] * w[k, nxk + j]
                r_e[k, i] = t
                out[1] = max(out[1], fabs(t))
                for j in range(nxk):  # + A^T pi_k on x_k, B^T pi_k on u_k
                    r_d[k, j] += a[k, i, j] * pi[k, i]
                for j in range(nuk):
                    r_d[k, nxk + j] += b[k, i, j] * pi[k, i]
                r_d[k + 1, i] -= pi[k, i]
        for e in range(st.ng[k]):
            r_g[k, e] -= sig[k, e]
            out[2] = max(out[2], fabs(r_g[k, e]))
    for k in range(big_n + 1):
        for i in range(st.nx[k] + st.nu[k]):
            out[0] = max(out[0], fabs(r_d[k, i]))


cdef void _direction(_Stages st, const double[:, ::1] r_e, const double[:, ::1] r_g,
                     const double[:, ::1] r_c, const double[:, ::1] lam,
                     const double[:, ::1] sig, const double[:, ::1] pi,
                     const double[:, ::1] hw, double[:, ::1] grad, _Work wk,
                     double[:, ::1] dw, double[:, ::1] dpi, double[:, ::1] dsig,
                     double[:, ::1] dlam) noexcept:
    """One Newton direction for the complementarity target ``sigma lambda - r_c = 0``.

    ``hw`` (N + 1, mw) is ``H w + h - G^T lambda`` (the gradient without the
    dynamics' multipliers); ``grad`` scratch of its shape; the direction of
    ``pi`` is the new multiplier minus ``pi``.
    """
    cdef Py_ssize_t big_n = st.nx.shape[0] - 1
    cdef Py_ssize_t k, i, j, e, nw
    cdef double c, t
    cdef double[:, :, ::1] gg = st.gg
    grad[:, :] = hw
    for k in range(big_n + 1):
        nw = st.nx[k] + st.nu[k]
        for e in range(st.ng[k]):
            c = (r_c[k, e] + lam[k, e] * r_g[k, e]) / sig[k, e]
            for j in range(nw):
                grad[k, j] += gg[k, e, j] * c
    _solve(st, r_e, grad, wk, dw, dpi)
    for k in range(big_n):
        for i in range(st.nx[k + 1]):
            dpi[k, i] -= pi[k, i]
    for k in range(big_n + 1):
        nw = st.nx[k] + st.nu[k]
        for e in range(st.ng[k]):
            t = r_g[k, e]
            for j in range(nw):
                t += gg[k, e, j] * dw[k, j]
            dsig[k, e] = t
            dlam[k, e] = -(r_c[k, e] + lam[k, e] * t) / sig[k, e]


cdef double _max_step(const int64_t[::1] ng, const double[:, ::1] v,
                      const double[:, ::1] dv) noexcept:
    """The largest ``alpha <= 1`` with ``v + alpha dv >= 0``."""
    cdef double alpha = 1.0
    cdef Py_ssize_t k, e
    for k in range(ng.shape[0]):
        for e in range(ng[k]):
            if dv[k, e] < 0.0:
                alpha = min(alpha, -v[k, e] / dv[k, e])
    return alpha


def solve_ocp(dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask, box_u, xbox, soft,
              int iter_max, tol):
    """Solve a stage-structured QP (module docstring) by the Riccati interior point.

    ``dims`` (6, N + 1) int64: ``nx, nu, nbx, nbu, ng, ns`` per stage
    (``nbu`` is ``nu`` or 0: boxes on all of a stage's controls or none;
    ``ns`` only at the last stage). Flat float arrays at
    :func:`block_offsets`: ``dyn`` ``[A, B]`` column-major, ``vec_b`` ``b``,
    ``cost`` ``[Q, S, R]`` (each column-major; ``S`` is ``nu x nx``), ``lin``
    ``[q, r]``, ``rows`` ``[C, D]``, ``row_lo, row_hi, row_hi_mask`` the
    general rows' bounds (mask 0: no upper bound), ``box_u`` (2, total nu)
    the control boxes, ``xbox`` (3, total nbx) the ``x`` boxes (state index,
    lower, upper), ``soft`` (3, total ns) the elastic rows (general-row index
    within the last stage, cost per unit; an elastic row's bounds are equal:
    ``lg = ug``). ``iter_max`` the iteration cap, ``tol`` (4,) the exit
    tolerances on the stationarity, dynamics, rows and complementarity
    (largest ``sigma_i lambda_i``) residuals.

    Returns ``(status, iterations, residuals (4,), x, u, lam_lg, lam_ug)``:
    status 0 solved, 1 iteration cap, 2 no further progress (a step too
    short, or a factorisation lost to roundoff after the first step), 3 the
    first Riccati factorisation failed (the reduced Hessian not definite) or
    a non-finite value; the last iterate's residuals (as ``tol``) and its
    solution stage after stage in flat arrays (``x`` total nx, ``u`` total nu,
    the general rows' lower and upper bound multipliers, total ng; of an
    elastic row, its multiplier's positive part in ``lam_lg``, negative part in
    ``lam_ug``).
    """
    cdef const int64_t[:, ::1] dm = np.ascontiguousarray(dims, dtype=np.int64)
    cdef _Stages st = _stages(dm, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask,
                              box_u, xbox, soft)
    cdef const double[::1] tl = np.ascontiguousarray(tol, dtype=np.float64)
    cdef Py_ssize_t n1 = st.nx.shape[0], big_n = n1 - 1
    cdef Py_ssize_t mw = st.hh.shape[1], mg = st.gg.shape[1]
    cdef Py_ssize_t mx = st.a.shape[1], mu = st.b.shape[2], nb = max(1, big_n)
    cdef Py_ssize_t k, i, j, e, side, m_rows = 0
    cdef int64_t g0 = 0, ix, iu
    cdef double t, comp, mu_now, mu_aff, alpha, centre, target, ratio
    cdef double r3[3]
    cdef double[:, ::1] w = np.zeros((n1, mw)), pi = np.zeros((nb, mx))
    cdef double[:, ::1] sig = np.zeros((n1, mg)), lam = np.zeros((n1, mg))
    cdef double[:, ::1] r_d = np.zeros((n1, mw)), r_e = np.zeros((nb, mx))
    cdef double[:, ::1] r_g = np.zeros((n1, mg)), r_c = np.zeros((n1, mg))
    cdef double[:, ::1] hw = np.zeros((n1, mw)), grad = np.zeros((n1, mw))
    cdef double[:, ::1] dw = np.zeros((n1, mw)), dpi = np.zeros((nb, mx))
    cdef double[:, ::1] dsig = np.zeros((n1, mg)), dlam = np.zeros((n1, mg))
    cdef double[:, ::1] dg = np.zeros((n1, mg))
    cdef _Work wk = _work(n1, mx, mu)
    res_arr = np.zeros(4)
    cdef double[::1] res = res_arr
    cdef int status = 1, it = 0
    # start: controls at their boxes' centres (bounded ones), the states by the dynamics,
    # each row's slack its value pushed to at least 1, its multiplier 1
    for k in range(n1):
        for e in range(st.ng[k]):
            if st.src[k, e, 0] == 2:
                for j in range(st.nx[k], st.nx[k] + st.nu[k]):
                    if st.gg[k, e, j] != 0.0:
                        w[k, j] += 0.5 * st.ll[k, e] * st.gg[k, e, j]  # (lo + hi) / 2
    for k in range(big_n):
        for i in range(st.nx[k + 1]):
            t = st.bv[k, i]
            for j in range(st.nx[k]):
                t += st.a[k, i, j] * w[k, j]
            for j in range(st.nu[k]):
                t += st.b[k, i, j] * w[k, st.nx[k] + j]
            w[k + 1, i] = t
    _rows(st, w, sig)
    for k in range(n1):
        m_rows += st.ng[k]
        for e in range(st.ng[k]):
            sig[k, e] = max(sig[k, e], 1.0)
            lam[k, e] = 1.0
    while True:
        _residuals(st, w, pi, lam, sig, r_d, r_e, r_g, r3)
        comp, mu_now = 0.0, 0.0
        for k in range(n1):
            for e in range(st.ng[k]):
                comp = max(comp, sig[k, e] * lam[k, e])
                mu_now += sig[k, e] * lam[k, e]
        mu_now /= max(1, m_rows)
        res[0], res[1], res[2], res[3] = r3[0], r3[1], r3[2], comp
        if not (isfinite(res[0]) and isfinite(res[1]) and isfinite(res[2])
                and isfinite(res[3])):
            status = 3
            break
        if res[0] <= tl[0] and res[1] <= tl[1] and res[2] <= tl[2] and res[3] <= tl[3]:
            status = 0
            break
        if it >= iter_max:
            status = 1
            break
        for k in range(n1):
            for e in range(st.ng[k]):
                dg[k, e] = lam[k, e] / sig[k, e]
        if not _factorise(st, dg, wk):
            # before any step: the reduced Hessian is not definite; later: the barrier's
            # weights (up to 1e12 near the end) cost the factorisation its last pivots
            status = 3 if it == 0 else 2
            break
        wk.p0[:, :] = wk.work
        hw[:, :] = r_d  # H w + h - G^T lambda: r_d without the dynamics' multipliers
        for k in range(big_n):
            for i in range(st.nx[k + 1]):
                for j in range(st.nx[k]):
                    hw[k, j] -= st.a[k, i, j] * pi[k, i]
                for j in range(st.nu[k]):
                    hw[k, st.nx[k] + j] -= st.b[k, i, j] * pi[k, i]
                hw[k + 1, i] += pi[k, i]
        # predictor: the affine direction (target sigma lambda = 0)
        for k in range(n1):
            for e in range(mg):
                r_c[k, e] = sig[k, e] * lam[k, e]
        _direction(st, r_e, r_g, r_c, lam, sig, pi, hw, grad, wk, dw, dpi, dsig, dlam)
        alpha = min(_max_step(st.ng, sig, dsig), _max_step(st.ng, lam, dlam))
        mu_aff = 0.0
        for k in range(n1):
            for e in range(st.ng[k]):
                mu_aff += (sig[k, e] + alpha * dsig[k, e]) * (lam[k, e] + alpha * dlam[k, e])
        mu_aff /= max(1, m_rows)
        centre = 0.0
        if mu_now > 0.0:
            ratio = mu_aff / mu_now
            centre = ratio * (ratio * ratio)  # (r**3 as r*(r*r): fixed roundings)
        # corrector: second-order term and centring, the same factorisation; the target no
        # lower than MU_FLOOR of the complementarity tolerance (below it the barrier's
        # weights only grow, until the factorisation loses its digits, while the
        # stationarity residual waits at its roundoff)
        target = max(centre * mu_now, C_MU_FLOOR * tl[3])
        for k in range(n1):
            for e in range(st.ng[k]):
                r_c[k, e] = sig[k, e] * lam[k, e] + dsig[k, e] * dlam[k, e] - target
        _direction(st, r_e, r_g, r_c, lam, sig, pi, hw, grad, wk, dw, dpi, dsig, dlam)
        alpha = C_STEP_TO_BOUNDARY * min(_max_step(st.ng, sig, dsig),
                                         _max_step(st.ng, lam, dlam))
        alpha = min(alpha, 1.0)
        it += 1
        if alpha < 1e-12:
            status = 2
            break
        for k in range(n1):
            for j in range(mw):
                w[k, j] += alpha * dw[k, j]
            for e in range(mg):
                sig[k, e] += alpha * dsig[k, e]
                lam[k, e] += alpha * dlam[k, e]
        for k in range(nb):
            for i in range(mx):
                pi[k, i] += alpha * dpi[k, i]
    # back to the input's layout
    x_arr = np.zeros(np.sum(dm[0]))
    u_arr = np.zeros(np.sum(dm[1]))
    lg_arr = np.zeros(np.sum(dm[4]))
    ug_arr = np.zeros(np.sum(dm[4]))
    cdef double[::1] x = x_arr, u = u_arr, lam_lg = lg_arr, lam_ug = ug_arr
    ix = iu = 0
    for k in range(n1):
        for i in range(dm[0, k]):
            x[ix + i] = w[k, i]
        for i in range(dm[1, k]):
            u[iu + i] = w[k, st.nx[k] + i]
        for e in range(st.ng[k]):
            side, j = st.src[k, e, 0], st.src[k, e, 1]
            if side == 0:
                lam_lg[g0 + j] += lam[k, e]
            elif side == 1:
                lam_ug[g0 + j] += lam[k, e]
        ix += dm[0, k]
        iu += dm[1, k]
        g0 += dm[4, k]
    return status, it, res_arr, x_arr, u_arr, lg_arr, ug_arr


# ------------------------------------------------------------- the lifted QP as an OCP
cdef inline void _var(int64_t z, int64_t* st, bint* is_s, int64_t* loc) noexcept:
    """``(stage, is_s, local index)`` of lifted variable ``z``."""
    cdef int64_t q = z // 9, r = z % 9
    if r < 3:
        st[0], is_s[0], loc[0] = q, False, r
    else:
        st[0], is_s[0], loc[0] = q + 1, True, r - 3


cdef inline int64_t _ext(int64_t k, int64_t z) noexcept:
    """Index of lifted variable ``z`` in stage ``k``'s ``(s_k, d_k, s_{k+1})``, or -1."""
    cdef int64_t st, loc
    cdef bint is_s
    _var(z, &st, &is_s, &loc)
    cdef int64_t ns_k = 6 if k >= 1 else 0
    if st == k:
        return loc if is_s else ns_k + loc
    if st == k + 1 and is_s:
        return ns_k + 3 + loc
    return -1


cdef void _dynamics(Py_ssize_t n, const int64_t[::1] ptr, const int64_t[::1] cols,
                    const double[::1] vals, double[:, :, ::1] a, double[:, :, ::1] b) noexcept:
    """``A`` (n, 6, 6), ``B`` (n, 6, 3) of the linking rows ``s_{k+1} = A_k s_k + B_k d_k``."""
    cdef Py_ssize_t k, i, row, t
    cdef int64_t st, loc
    cdef bint is_s
    for k in range(n):
        for i in range(6):
            row = 6 * k + i
            for t in range(ptr[row], ptr[row + 1]):
                _var(cols[t], &st, &is_s, &loc)
                if st == k and is_s:
                    a[k, i, loc] -= vals[t]
                elif st == k and not is_s:
                    b[k, i, loc] -= vals[t]


cdef object _reduction(Py_ssize_t k, Py_ssize_t n, const double[:, :, ::1] a,
                       const double[:, :, ::1] b):
    """``T`` (m, p): stage ``k``'s extended coordinates from its ``(s_k, d_k)``."""
    cdef Py_ssize_t ns_k = 6 if k >= 1 else 0
    cdef Py_ssize_t nu = 3 if k < n else 0
    cdef Py_ssize_t p = ns_k + nu, m = p + (6 if k < n else 0), i, j
    t_arr = np.zeros((m, p))
    cdef double[:, ::1] t = t_arr
    for i in range(p):
        t[i, i] = 1.0
    if k < n:
        for i in range(6):
            for j in range(ns_k):
                t[p + i, j] = a[k, i, j]
            for j in range(3):
                t[p + i, ns_k + j] = b[k, i, j]
    return t_arr


cdef int64_t _row_stage(const int64_t[::1] ptr, const int64_t[::1] cols, Py_ssize_t row) noexcept:
    """The lowest stage a CSR row touches."""
    cdef int64_t lo = 1 << 40, st, loc
    cdef bint is_s
    cdef Py_ssize_t t
    for t in range(ptr[row], ptr[row + 1]):
        _var(cols[t], &st, &is_s, &loc)
        lo = min(lo, st)
    return lo


def ocp_qp(ab, eq, ineq, Py_ssize_t n, g, c_eq, c_in, lo, hi, double pen_eq, double pen_in):
    """The lifted elastic QP as :func:`solve_ocp`'s arguments, and the row order.

    ``ab`` the convexified lifted Hessian in LAPACK's upper banded storage
    (``vgt.kernels.lifted.banded_matrix``, no linking-row penalty), ``eq``,
    ``ineq`` the CSR row sets ``(ptr, cols, vals)`` of
    ``vgt.kernels.lifted.lifted_qp_terms``, ``n`` modules; ``g`` (3n,),
    ``c_eq`` (m_eq,), ``c_in`` (m_in,), the trust box ``lo, hi`` (3n,) and
    the slacks' costs per unit. Returns ``(args, row_of)``: ``args`` the
    tuple ``(dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask,
    box_u, xbox, soft)``; ``row_of`` (total ng,) the QP row of each general
    row in the solver's order (``i >= 0``: inequality row ``i``; ``-1 - j``:
    tip row ``j``).
    """
    cdef const int64_t[::1] eq_ptr = np.ascontiguousarray(eq[0], dtype=np.int64)
    cdef const int64_t[::1] eq_cols = np.ascontiguousarray(eq[1], dtype=np.int64)
    cdef const double[::1] eq_vals = np.ascontiguousarray(eq[2], dtype=np.float64)
    cdef const int64_t[::1] in_ptr = np.ascontiguousarray(ineq[0], dtype=np.int64)
    cdef const int64_t[::1] in_cols = np.ascontiguousarray(ineq[1], dtype=np.int64)
    cdef const double[::1] in_vals = np.ascontiguousarray(ineq[2], dtype=np.float64)
    cdef const double[::1] gv = np.ascontiguousarray(g, dtype=np.float64)
    cdef const double[::1] ceq = np.ascontiguousarray(c_eq, dtype=np.float64)
    cdef const double[::1] cin = np.ascontiguousarray(c_in, dtype=np.float64)
    cdef Py_ssize_t m_eq = ceq.shape[0], m_in = cin.shape[0], ts = 1 if m_in else 0
    cdef Py_ssize_t k, c, e, j, gi
    a_arr, b_arr = np.zeros((n, 6, 6)), np.zeros((n, 6, 3))
    cdef double[:, :, ::1] a = a_arr, b = b_arr
    _dynamics(n, eq_ptr, eq_cols, eq_vals, a, b)
    dims_arr = np.zeros((6, n + 1), dtype=np.int64)
    cdef int64_t[:, ::1] dims = dims_arr
    cdef int64_t[::1] stage_of = np.empty(m_in, dtype=np.int64)
    for e in range(m_in):
        stage_of[e] = _row_stage(in_ptr, in_cols, e)
    for k in range(n + 1):
        dims[0, k] = (6 if k >= 1 else 0) + ts
        dims[1, k] = 3 if k < n else 0
        dims[3, k] = dims[1, k]
    dims[2, 0] = ts
    for e in range(m_in):
        dims[4, stage_of[e]] += 1
    dims[4, n] += m_eq
    dims[5, n] = m_eq
    cdef int64_t[::1] nx = dims[0], nu = dims[1], nbx = dims[2], ng = dims[4], ns = dims[5]
    off_arr = np.zeros((n + 2, 8), dtype=np.int64)
    cdef int64_t[:, ::1] off = off_arr
    _offsets(nx, nu, nbx, ng, ns, off)
    cdef int64_t[:] tot = off[n + 1]
    dyn_arr, vec_b = np.zeros(tot[0]), np.zeros(tot[1])
    cost_arr, lin_arr = np.zeros(tot[2]), np.zeros(tot[3])
    cdef double[::1] lin = lin_arr
    _fill_dynamics(n, ts, a, b, nx, off, dyn_arr)
    _fill_cost(ab, n, ts, a, b, nx, nu, off, cost_arr)
    for k in range(n):
        for c in range(3):
            lin[off[k, 3] + nx[k] + c] = gv[3 * k + c]
    if ts:
        lin[off[0, 3] + nx[0] - 1] = pen_in
    rows_arr = np.zeros(tot[4])
    lo_arr, hi_arr, mask_arr = np.zeros(tot[5]), np.zeros(tot[5]), np.zeros(tot[5])
    row_of_arr = np.empty(tot[5], dtype=np.int64)
    cdef double[::1] row_lo = lo_arr, row_hi = hi_arr, row_hi_mask = mask_arr
    cdef int64_t[::1] row_of = row_of_arr
    cdef int64_t[::1] fill = np.zeros(n + 1, dtype=np.int64)
    for e in range(m_in):
        k = stage_of[e]
        _put_row(in_ptr, in_cols, in_vals, e, k, n, a, b, nx, nu, ng, off, fill[k], ts,
                 rows_arr)
        gi = off[k, 5] + fill[k]
        row_lo[gi], row_of[gi] = -cin[e], e
        fill[k] += 1
    soft_arr = np.zeros((3, tot[7]))
    cdef double[:, ::1] soft = soft_arr
    for j in range(m_eq):
        _put_row(eq_ptr, eq_cols, eq_vals, 6 * n + j, n, n, a, b, nx, nu, ng, off, fill[n], 0,
                 rows_arr)
        gi = off[n, 5] + fill[n]
        row_lo[gi], row_hi[gi], row_hi_mask[gi], row_of[gi] = -ceq[j], -ceq[j], 1.0, -1 - j
        soft[0, off[n, 7] + j], soft[1, off[n, 7] + j] = fill[n], pen_eq
        soft[2, off[n, 7] + j] = pen_eq
        fill[n] += 1
    box_u = np.empty((2, 3 * n))
    box_u[0], box_u[1] = lo, hi
    xbox_arr = np.zeros((3, tot[6]))
    if ts:
        xbox_arr[0, 0], xbox_arr[1, 0], xbox_arr[2, 0] = nx[0] - 1, 0.0, T_MAX
    args = (dims_arr, dyn_arr, vec_b, cost_arr, lin_arr, rows_arr, lo_arr, hi_arr, mask_arr,
            box_u, xbox_arr, soft_arr)
    return args, row_of_arr


def set_slack_costs(args, double pen_eq, double pen_in):
    """Set the slacks' costs per unit of :func:`ocp_qp`'s ``args`` in place (tip, clearance)."""
    dims, lin, soft = args[0], args[4], args[11]
    if dims[0, 0]:  # stage 0's state is the clearance rows' shared slack alone
        lin[0] = pen_in
    soft[1, :] = pen_eq
    soft[2, :] = pen_eq


cdef void _fill_dynamics(Py_ssize_t n, Py_ssize_t ts, const double[:, :, ::1] a,
                         const double[:, :, ::1] b, const int64_t[::1] nx,
                         const int64_t[:, ::1] off, double[::1] dyn) noexcept:
    """``[A_k, B_k]`` column-major per stage: the linking rows, and ``t`` carried."""
    cdef Py_ssize_t k, i, j, rows_k, ns_k, a0, b0
    for k in range(n):
        rows_k, ns_k = nx[k + 1], nx[k] - ts
        a0 = off[k, 0]
        for j in range(ns_k):
            for i in range(6):
                dyn[a0 + j * rows_k + i] = a[k, i, j]
        if ts:
            dyn[a0 + (nx[k] - 1) * rows_k + 6] = 1.0
        b0 = a0 + rows_k * nx[k]
        for j in range(3):
            for i in range(6):
                dyn[b0 + j * rows_k + i] = b[k, i, j]


cdef void _fill_cost(const double[:, :] ab, Py_ssize_t n, Py_ssize_t ts,
                     const double[:, :, ::1] a, const double[:, :, ::1] b,
                     const int64_t[::1] nx, const int64_t[::1] nu, const int64_t[:, ::1] off,
                     double[::1] cost):
    """Each stage's ``Q, S, R``: its share of the banded Hessian, reduced (``T^T E T``)."""
    cdef Py_ssize_t u = ab.shape[0] - 1, nz = ab.shape[1]
    cdef Py_ssize_t i, j, r, k, p, q, m, ns_k, nu_k, nx_k, c0, s0, r0, ii, jj
    cdef int64_t si, sj, loc
    cdef bint is_s
    ext_arr = np.zeros((n + 1, 15, 15))  # stage k's extended coordinates (s_k, d_k, s_{k+1})
    cdef double[:, :, ::1] ext = ext_arr
    cdef double[:, ::1] h
    for j in range(nz):
        for r in range(u + 1):
            i = j + r - u
            if i < 0 or ab[r, j] == 0.0:
                continue
            _var(i, &si, &is_s, &loc)
            _var(j, &sj, &is_s, &loc)
            k = min(si, sj)
            p, q = _ext(k, i), _ext(k, j)
            ext[k, p, q] += ab[r, j]
            if p != q:
                ext[k, q, p] += ab[r, j]
    for k in range(n + 1):
        t = _reduction(k, n, a, b)
        m = t.shape[0]
        h = t.T @ np.ascontiguousarray(ext_arr[k, :m, :m]) @ t
        ns_k, nu_k, nx_k = nx[k] - ts, nu[k], nx[k]
        c0 = off[k, 2]
        for jj in range(ns_k):  # Q (nx x nx), the slack's row and column zero
            for ii in range(ns_k):
                cost[c0 + jj * nx_k + ii] = h[ii, jj]
        s0 = c0 + nx_k * nx_k
        for jj in range(ns_k):  # S (nu x nx)
            for ii in range(nu_k):
                cost[s0 + jj * nu_k + ii] = h[ns_k + ii, jj]
        r0 = s0 + nu_k * nx_k
        for jj in range(nu_k):
            for ii in range(nu_k):
                cost[r0 + jj * nu_k + ii] = h[ns_k + ii, ns_k + jj]


cdef void _put_row(const int64_t[::1] ptr, const int64_t[::1] cols, const double[::1] vals,
                   Py_ssize_t row, Py_ssize_t k, Py_ssize_t n, const double[:, :, ::1] a,
                   const double[:, :, ::1] b, const int64_t[::1] nx, const int64_t[::1] nu,
                   const int64_t[::1] ng, const int64_t[:, ::1] off, Py_ssize_t pos,
                   double slack, double[::1] rows):
    """CSR row ``row`` reduced onto stage ``k`` as its general row ``pos`` (``C``, ``D``).

    ``slack``: the coefficient of the shared slack ``t`` (the state's last entry).
    """
    t = _reduction(k, n, a, b)
    e_arr = np.zeros(t.shape[0])
    cdef double[::1] e = e_arr
    cdef Py_ssize_t q, j, ns_k, r0, g, d0
    for q in range(ptr[row], ptr[row + 1]):
        e[_ext(k, cols[q])] += vals[q]
    cdef double[::1] loc = e_arr @ t
    ns_k = t.shape[1] - nu[k]
    r0, g = off[k, 4], ng[k]
    for j in range(ns_k):
        rows[r0 + j * g + pos] = loc[j]
    if slack:
        rows[r0 + (nx[k] - 1) * g + pos] = slack
    d0 = r0 + g * nx[k]
    for j in range(nu[k]):
        rows[d0 + j * g + pos] = loc[ns_k + j]


def ocp_solution(Py_ssize_t n, Py_ssize_t ts, row_of, Py_ssize_t m_eq, Py_ssize_t m_in, x, u,
                 lam_lg, lam_ug):
    """``(d (3n,), lam_eq (m_eq,), lam_in (m_in,), t)`` of a :func:`solve_ocp` result.

    The multipliers in the condensed QP's signs: ``lam_in`` of ``c_in + J d
    >= 0`` (non-negative), ``lam_eq`` of the tip rows (lower minus upper).
    ``t`` the inequality rows' shared slack (0 without them).
    """
    cdef const int64_t[::1] ro = np.ascontiguousarray(row_of, dtype=np.int64)
    cdef const double[::1] lg = np.ascontiguousarray(lam_lg, dtype=np.float64)
    cdef const double[::1] ug = np.ascontiguousarray(lam_ug, dtype=np.float64)
    d = np.array(u[: 3 * n], dtype=np.float64)
    eq_arr, in_arr = np.zeros(m_eq), np.zeros(m_in)
    cdef double[::1] lam_eq = eq_arr, lam_in = in_arr
    cdef Py_ssize_t gi
    cdef int64_t r
    for gi in range(ro.shape[0]):
        r = ro[gi]
        if r >= 0:
            lam_in[r] = lg[gi]
        else:
            lam_eq[-1 - r] = lg[gi] - ug[gi]
    t = float(x[0]) if ts else 0.0
    return d, eq_arr, in_arr, t
