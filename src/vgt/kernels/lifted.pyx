# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The structured SQP's QP lifted to the module frames: banded, solved in O(n).

Imports nothing from ``vgt`` but its sibling kernels (a bottom layer).

The condensed QP of ``vgt.planning.physical.structured_sqp`` has the step
``d`` (3n,) of the scaled actuators as its only variables; its Hessian and
rows are dense (every clearance and the tip depend on every module below
them), so a QP solver's factorisation costs O(n^3). Here the same QP gets,
per module boundary ``k = 1..n``, the first-order motion of frame ``k``

.. math::  s_k = (\theta_k, a_k) = \sum_{j < k} B_j d_j \in \mathbb{R}^6,

as variables, linked stage by stage by ``s_{k+1} = s_k + B_k d_k`` (``s_0 =
0``): ``theta_k`` is the frame's small rotation and ``a_k`` its translation
at the world origin, so a point ``p`` carried rigidly by modules ``j < k``
moves by ``a_k + theta_k x p``, and a joint of module ``m`` by that plus its
own-module rate times ``d_m``. Every row and every curvature term then
touches one stage: the clearance rows ``s_k, s_{k+1}, d_k``, the tip rows
``s_n``, the chain curvature's cross terms ``theta_m . C_m d_m`` (the strictly
block-triangular part of ``vgt.kernels.chain_terms.weighted_hessian``,
``H_rs = omega_r . c_s``), the obstacle curvature of a pair its two ends.
On the null space of the linking rows the lifted Hessian equals the condensed
one exactly, so the lifted QP has the condensed QP's solution and multipliers.

Variables ``z`` (9n,) in stage order ``d_0, s_1, d_1, s_2, ..., d_{n-1}, s_n``:
``d_k`` at ``9 k``, ``s_k`` at ``9 k - 6`` (``theta`` first). The lifted
Hessian's off-null-space part is not positive definite (the cross terms have
no ``theta theta`` block); its convexification is tested on ``P + rho A^T A``
with ``A`` the linking rows (zero on the feasible set; positive definite for
``rho`` large enough when the reduced Hessian is, by Finsler's lemma), whose
bandwidth is :data:`BANDWIDTH`: a banded Cholesky factorisation (LAPACK
``pbtrf``) tests it in O(n). ``vgt.kernels.riccati`` writes the QP as an optimal-control QP
and solves it.

Units as the condensed QP: ``d`` in stroke units, ``s`` in the geometry's
length unit per stroke unit, rows in battens. Shapes: ``n`` modules, ``r``
measured pairs; the point's arrays are those of ``vgt.kernels.chain_point``
(the *values*, *rates*, *model* and *problem* tuples).
"""

import numpy as np

from libc.stdint cimport int64_t

from .chain_terms cimport (
    _diagonal_block,
    _local_rate,
    _point_jacobians,
    _term_sums,
    _tip_normal_terms,
)
from .clearance cimport _own_block, _pair_hessian
from .sqp_terms cimport (
    _fill_pair_terms,
    _hessian_weights,
    _selected_pairs,
    _weighted_pairs,
    iteration_point,
)

#: Super-diagonals of the lifted QP's Hessian plus ``rho A^T A``: stage ``k``'s
#: terms couple ``s_k`` (from ``9 k - 6``) with ``s_{k+1}`` (to ``9 k + 8``).
BANDWIDTH = 14
cdef Py_ssize_t _BANDWIDTH = 14


cdef inline Py_ssize_t _stage_s(Py_ssize_t k) noexcept nogil:
    """First index of ``s_k`` (``k >= 1``)."""
    return 9 * k - 6


cdef Py_ssize_t _point_map(int64_t lv, int64_t m, int64_t idx, const double* p,
                           const double[:, ::1] nodes, double length,
                           const double[:, :, ::1] parent, const double[:, :, :, ::1] dg,
                           const double[:, :, :, ::1] dh, double width, int64_t* cols,
                           double* coef, Py_ssize_t ld, Py_ssize_t k0) noexcept nogil:
    """The lifted map (3, K) of joint ``idx`` at ``p`` into ``coef[:, k0:]``, ``cols[k0:]``.

    ``delta p = L v_l + theta_l x (p - O_l) + width * (own-module rate) d_m``
    (length units) with ``l = lv`` (the joint's level), ``m`` its own module
    (-1: none), ``O_l`` the frame's origin ``nodes[l - 1]``. ``coef`` is (3, ld)
    row-major. Returns ``k0 + K`` (K <= 9).
    """
    cdef Py_ssize_t k = k0, base
    cdef double q0, q1, q2
    cdef double wl[9]
    cdef int c, i
    if lv >= 1:
        base = _stage_s(lv)
        q0 = p[0] - nodes[lv - 1, 0]; q1 = p[1] - nodes[lv - 1, 1]; q2 = p[2] - nodes[lv - 1, 2]
        for c in range(6):
            cols[k + c] = base + c
            for i in range(3):
                coef[i * ld + k + c] = 0.0
        # theta x q = -[q]x theta
        coef[k + 1] = q2; coef[k + 2] = -q1
        coef[ld + k] = -q2; coef[ld + k + 2] = q0
        coef[2 * ld + k] = q1; coef[2 * ld + k + 1] = -q0
        for i in range(3):
            coef[i * ld + k + 3 + i] = length
        k += 6
    if m >= 0:
        _local_rate(idx, m, nodes.shape[0], parent, dg, dh, wl)
        for c in range(3):
            cols[k + c] = 9 * m + c
            for i in range(3):
                coef[i * ld + k + c] = width * wl[3 * i + c]
        k += 3
    return k


cdef Py_ssize_t _add_quadratic(const int64_t* cols, const double* coef, Py_ssize_t rows,
                               Py_ssize_t ld, const double* w, Py_ssize_t k, int64_t[::1] out_i,
                               int64_t[::1] out_j, double[::1] out_v,
                               Py_ssize_t cnt) noexcept nogil:
    """Append ``coef^T w coef`` (k, k) on ``cols`` to the COO triplets; returns the new count.

    ``coef`` (rows, ld) and ``w`` (rows, rows) row-major, rows <= 6.
    """
    cdef double wc[6 * 18]
    cdef double v
    cdef Py_ssize_t i, a, b, m
    for i in range(rows):
        for b in range(k):
            v = 0.0
            for m in range(rows):
                v += w[i * rows + m] * coef[m * ld + b]
            wc[i * 18 + b] = v
    for a in range(k):
        for b in range(k):
            v = 0.0
            for i in range(rows):
                v += coef[i * ld + a] * wc[i * 18 + b]
            out_i[cnt] = cols[a]; out_j[cnt] = cols[b]; out_v[cnt] = v
            cnt += 1
    return cnt


cdef Py_ssize_t _add_row(Py_ssize_t row, const int64_t* cols, const double* coef, Py_ssize_t ld,
                         Py_ssize_t k, double scale, const double* grad, int64_t[::1] ptr,
                         int64_t[::1] rc, double[::1] rv, Py_ssize_t cnt) noexcept nogil:
    """Append the row ``scale * grad . coef`` (on ``cols``) as row ``row`` (CSR); returns count."""
    cdef Py_ssize_t a
    cdef double v
    cdef int i
    for a in range(k):
        v = 0.0
        for i in range(3):
            v += grad[i] * coef[i * ld + a]
        rc[cnt] = cols[a]; rv[cnt] = scale * v
        cnt += 1
    ptr[row + 1] = cnt
    return cnt


cdef Py_ssize_t _linking_rows(Py_ssize_t n, const double[:, ::1] nodes,
                              const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                              double width, double length, int64_t[::1] ptr, int64_t[::1] rc,
                              double[::1] rv) noexcept nogil:
    """Rows ``6 k + i`` (k < n) of ``s_{k+1} = s_k + (lever terms) + B_k d_k``; returns the count.

    ``theta_{k+1} = theta_k + width w_rot_k d_k`` and ``v_{k+1} = v_k + theta_k x
    (O_{k+1} - O_k) / L + (width / L) w_pos_k d_k``: ``v_k`` is the velocity of
    frame ``k``'s origin ``O_k = nodes[k - 1]`` in battens ``L`` (levers of a
    module's size, where the world origin's would be the chain's).
    """
    cdef Py_ssize_t cnt = 0, k, row
    cdef double dv[3]
    cdef double coef
    cdef int i, a, b, c
    for k in range(n):
        for i in range(6):
            row = 6 * k + i
            rc[cnt] = _stage_s(k + 1) + i; rv[cnt] = 1.0
            cnt += 1
            if k >= 1:
                rc[cnt] = _stage_s(k) + i; rv[cnt] = -1.0
                cnt += 1
                if i >= 3:  # - (theta_k x D) / L = ([D]x theta_k) / L, D = O_{k+1} - O_k
                    for c in range(3):
                        dv[c] = nodes[k, c] - nodes[k - 1, c]
                    a = i - 3
                    b = (a + 1) % 3; c = (a + 2) % 3
                    # ([D]x theta)_a = D_b theta_c - D_c theta_b
                    rc[cnt] = _stage_s(k) + c; rv[cnt] = dv[b] / length
                    rc[cnt + 1] = _stage_s(k) + b; rv[cnt + 1] = -dv[c] / length
                    cnt += 2
            for c in range(3):
                if i < 3:
                    coef = width * w_rot[k, i, c]
                else:
                    coef = width * w_pos[k, i - 3, c] / length
                rc[cnt] = 9 * k + c; rv[cnt] = -coef
                cnt += 1
            ptr[row + 1] = cnt
    return cnt


cdef _hessian_blocks(const double[:, ::1] h, const double[:, ::1] tip_jac, double width,
                    double length, bint exact, const double[::1] tip_w,
                    const double[::1] normal_w, const double[::1] weights,
                    const int64_t[:, ::1] pairs, const int64_t[:, ::1] members,
                    const double[:, ::1] points, const double[:, ::1] pair_ga,
                    const double[:, ::1] pair_gb, const double[::1] tip,
                    const double[::1] normal, const double[:, ::1] normal_jac,
                    const double[:, ::1] omega, const double[:, ::1] nodes,
                    const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                    const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                    const double[:, :, :, ::1] dh, const double[:, :, :, :, ::1] d2g,
                    const double[:, :, :, :, ::1] d2h, const int64_t[::1] level,
                    const int64_t[::1] local, const double[:, :, :, ::1] d2top,
                    const double[:, :, :, ::1] domega):
    """The stage blocks: ``d`` blocks (n, 3, 3), cross blocks ``C`` (n, 3, 3), ``jab``, pairs.

    ``d`` blocks: the objective's diagonal blocks (its reach Gauss-Newton term
    removed: it is lifted on ``s_n``), the chain curvature's and the pairs'
    own-module blocks; ``C_m = width c_m`` (``P[theta_m, d_m]``).
    Also the selected pairs (``vgt.kernels.sqp_terms.weighted_pairs``) and their
    ends' condensed Jacobians ``jab`` (2r, 3, 3n).
    """
    cdef Py_ssize_t n = nodes.shape[0], nv = 3 * n, r, count, t, j, qq, e, m, i
    cdef double wsq = width * width, sc = width / length, gn, sym
    cdef double blk[9]
    cdef double mu[3]
    cdef int a, b
    cdef int64_t idx
    sel_arr = np.empty(weights.shape[0], dtype=np.int64)
    cdef int64_t[::1] sel = sel_arr
    r = _selected_pairs(weights, sel)
    ia_arr, ib_arr, obs_arr = (np.empty(r, dtype=np.int64) for _ in range(3))
    cdef int64_t[::1] obs = obs_arr
    ga_arr, gb_arr, w_arr = np.empty((r, 3)), np.empty((r, 3)), np.empty(r)
    cdef int64_t[::1] ia = ia_arr
    cdef int64_t[::1] ib = ib_arr
    cdef double[:, ::1] ga = ga_arr
    cdef double[:, ::1] gb = gb_arr
    cdef double[::1] w = w_arr
    _weighted_pairs(sel[:r], weights, pairs, members, pair_ga, pair_gb, ia, ib, obs, ga, gb, w)
    count = 2 + 2 * r
    cdef double[:, :, ::1] jacs = np.empty((count, 3, nv))
    cdef double[:, ::1] pts = np.empty((count, 3))
    cdef unsigned char[::1] is_dir = np.zeros(count, dtype=np.uint8)
    cdef int64_t[::1] levels = np.empty(count, dtype=np.int64)
    cdef double[:, ::1] mus = np.empty((count, 3))
    t = _tip_normal_terms(n, tip, tip_jac, tip_w, normal, normal_jac, normal_w, jacs, pts,
                          is_dir, levels, mus)
    jab_arr = np.empty((2 * r, 3, nv))
    cdef double[:, :, ::1] jab = jab_arr
    _point_jacobians(points, np.concatenate((ia_arr, ib_arr)), nodes, parent, w_pos, w_rot, dg,
                     dh, level, local, jab)
    _fill_pair_terms(jacs, pts, levels, mus, t, jab, points, ia, ib, ga, gb, w, level)
    cdef double[:, ::1] c = np.empty((3, nv))
    cdef double[:, ::1] m_d2 = np.empty((n, 3))
    cdef double[:, ::1] q = np.empty((n, 3))
    cdef double[:, :, ::1] mm = np.empty((n, 3, 3))
    _term_sums(omega, nodes, jacs[: t + 2 * r], pts, is_dir, levels, mus, c, m_d2, q, mm)
    dblk_arr, cross_arr = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
    cdef double[:, :, ::1] dblk = dblk_arr
    cdef double[:, :, ::1] cross = cross_arr
    for j in range(n):
        _diagonal_block(j, omega, parent, d2top, domega, m_d2, q, mm, blk)
        for a in range(3):
            for b in range(3):
                gn = 0.0
                if not exact:
                    for i in range(3):
                        gn += tip_jac[i, 3 * j + a] * tip_jac[i, 3 * j + b] * sc * sc
                sym = 0.5 * (blk[3 * a + b] + blk[3 * b + a])
                dblk[j, a, b] = h[3 * j + a, 3 * j + b] - gn + wsq * sym
                cross[j, a, b] = width * c[a, 3 * j + b]
    for qq in range(2 * r):
        e = qq % r
        idx = ia[e] if qq < r else ib[e]
        for i in range(3):
            mu[i] = w[e] * (ga[e, i] if qq < r else gb[e, i])
        m = _own_block(idx, mu, n, parent, d2g, d2h, local, blk)
        if m >= 0:
            for a in range(3):
                for b in range(3):
                    dblk[m, a, b] += wsq * blk[3 * a + b]
    return dblk_arr, cross_arr, jab_arr, (ia_arr, ib_arr, obs_arr, ga_arr, gb_arr, w_arr)


def lifted_qp_terms(const double[:, ::1] h, const double[::1] g, const double[:, ::1] j_eq,
                    const double[:, ::1] j_in, const double[::1] mu_t, const double[::1] mu_n,
                    const double[::1] lam_eq, const int64_t[:, ::1] prev_pairs,
                    const double[::1] lam_in, double width, double length, bint hard,
                    const double[::1] ng, bint exact, double fd_step, const int64_t[::1] kinds,
                    const double[:, ::1] params, const int64_t[:, ::1] pairs,
                    const int64_t[:, ::1] members, const double[:, ::1] points,
                    const double[:, ::1] pair_ga, const double[:, ::1] pair_gb,
                    const double[::1] tip, const double[:, ::1] tip_jac, const double[::1] normal,
                    const double[:, ::1] normal_jac, const double[:, ::1] omega,
                    const double[:, ::1] nodes, const double[:, :, ::1] parent,
                    const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                    const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                    const double[:, :, :, :, ::1] d2g, const double[:, :, :, :, ::1] d2h,
                    const int64_t[::1] level, const int64_t[::1] local,
                    const double[:, :, :, ::1] d2top, const double[:, :, :, ::1] domega):
    """The lifted QP's Hessian and rows at one point, as ``sqp_terms.qp_hessian`` weighs them.

    ``h, g, j_eq, j_in, mu_t, mu_n`` are the point's condensed linearisation
    (``vgt.kernels.sqp_terms.linearisation``; ``h`` (3n, 3n) only its diagonal
    blocks are read), ``lam_eq, prev_pairs, lam_in`` the previous QP's
    multipliers; the rest the point's values, rates and model entries
    (``vgt.kernels.chain_point``) and its second derivatives.

    Returns ``(pi, pj, pv)`` the lifted Hessian as COO triplets (both
    triangles, duplicates to be summed), ``diag`` (3n,) the condensed
    Hessian's diagonal (the convexification's scale), and three CSR row sets
    ``(ptr, cols, vals)`` over ``z``: the equality rows (the ``6 n`` linking
    rows, then the ``3`` tip rows of an exact phase), the inequality rows
    (the pairs', then the hard normal's) and the convexification's rows (the
    tip rows, the pairs of negative weight, the normal when its multiplier is
    positive: ``vgt.kernels.sqp_terms.active_rows``).
    """
    cdef const double[:, ::1] tjac = tip_jac
    cdef const double[:, ::1] pts = points
    cdef const double[:, ::1] par = params
    cdef const int64_t[::1] kd = kinds
    cdef const int64_t[::1] lev = level
    cdef const int64_t[::1] loc = local
    cdef const double[:, ::1] nds = nodes
    cdef const double[:, :, ::1] prt = parent
    cdef const double[:, :, :, ::1] dgv = dg
    cdef const double[:, :, :, ::1] dhv = dh
    cdef const double[::1] tipv = tip
    cdef Py_ssize_t n = nds.shape[0], nv = 3 * n, r, cap, cnt = 0, j, e, c, i, k, ka, kb
    cdef int a, b
    cdef double wsq = width * width, v, sc
    cdef double jv[6]
    cdef double h6[36]
    cdef double wh6[36]
    cdef double gram[9]
    cdef int64_t cols[18]
    cdef double coef[6 * 18]
    cdef double half[3 * 9]
    cdef int64_t hcols[9]
    cdef int64_t tcols[6]
    cdef double tcoef[3 * 6]
    cdef double[::1] tip_w = np.empty(3)
    cdef double[::1] normal_w = np.empty(3)
    weights_arr = np.empty(pairs.shape[0])
    cdef double[::1] weights = weights_arr
    _hessian_weights(g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, length, hard,
                     ng, tip_w, normal_w, weights)
    dblk_arr, cross_arr, jab_arr, sel = _hessian_blocks(
        h, tip_jac, width, length, exact, tip_w, normal_w, weights, pairs, members,
        points, pair_ga, pair_gb, tip, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg,
        dh, d2g, d2h, level, local, d2top, domega)
    cdef const double[:, :, ::1] dblk = dblk_arr
    cdef const double[:, :, ::1] cross = cross_arr
    cdef const double[:, :, ::1] jab = jab_arr
    cdef const int64_t[::1] ia = sel[0]
    cdef const int64_t[::1] ib = sel[1]
    cdef const int64_t[::1] obs = sel[2]
    cdef const double[:, ::1] ga = sel[3]
    cdef const double[:, ::1] gb = sel[4]
    cdef const double[::1] w = sel[5]
    r = ia.shape[0]
    cap = 9 * n + 18 * n + 324 * r + 36
    pi_arr, pj_arr = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
    pv_arr, diag_arr = np.empty(cap), np.empty(nv)
    cdef int64_t[::1] pi = pi_arr
    cdef int64_t[::1] pj = pj_arr
    cdef double[::1] pv = pv_arr
    cdef double[::1] diag = diag_arr
    for j in range(n):
        for a in range(3):
            diag[3 * j + a] = dblk[j, a, a]
            for b in range(3):
                pi[cnt] = 9 * j + a; pj[cnt] = 9 * j + b; pv[cnt] = dblk[j, a, b]
                cnt += 1
        if j >= 1:
            for a in range(3):
                for b in range(3):
                    pi[cnt] = _stage_s(j) + a; pj[cnt] = 9 * j + b; pv[cnt] = cross[j, a, b]
                    pi[cnt + 1] = 9 * j + b; pj[cnt + 1] = _stage_s(j) + a
                    pv[cnt + 1] = cross[j, a, b]
                    cnt += 2
    for e in range(r):
        _pair_hessian(&pts[ia[e], 0], &pts[ib[e], 0], &ga[e, 0], &gb[e, 0], kd[obs[e]],
                      &par[obs[e], 0], fd_step, h6)
        for i in range(6 * 18):
            coef[i] = 0.0
        ka = _point_map(lev[ia[e]], loc[ia[e]], ia[e], &pts[ia[e], 0], nds, length, prt, dgv, dhv,
                        width, hcols, half, 9, 0)
        for c in range(ka):
            cols[c] = hcols[c]
            for i in range(3):
                coef[i * 18 + c] = half[i * 9 + c]
        kb = _point_map(lev[ib[e]], loc[ib[e]], ib[e], &pts[ib[e], 0], nds, length, prt, dgv, dhv,
                        width, hcols, half, 9, 0)
        for c in range(kb):
            cols[ka + c] = hcols[c]
            for i in range(3):
                coef[(3 + i) * 18 + ka + c] = half[i * 9 + c]
        for i in range(36):
            wh6[i] = w[e] * h6[i]
        cnt = _add_quadratic(cols, coef, 6, 18, wh6, ka + kb, pi, pj, pv, cnt)
        for c in range(nv):  # the condensed diagonal of this term
            for i in range(3):
                jv[i] = jab[e, i, c]; jv[3 + i] = jab[r + e, i, c]
            v = 0.0
            for i in range(6):
                for k in range(6):
                    v += jv[i] * h6[6 * i + k] * jv[k]
            diag[c] += wsq * w[e] * v
    # the tip: a point carried by every module, on s_n
    _point_map(n, -1, 0, &tipv[0], nds, length, prt, dgv, dhv, 0.0, tcols, tcoef, 6, 0)
    if not exact:  # the reach objective's Gauss-Newton term, on s_n
        for i in range(9):
            gram[i] = (1.0 if i % 4 == 0 else 0.0) / (length * length)
        cnt = _add_quadratic(tcols, tcoef, 3, 6, gram, 6, pi, pj, pv, cnt)
        sc = width / length
        for c in range(nv):
            for i in range(3):
                v = tjac[i, c] * sc
                diag[c] += v * v
    rows = _lifted_rows(n, nodes, w_pos, w_rot, width, length, exact, hard, weights, lam_in,
                        normal, ng, pairs, members, points, pair_ga, pair_gb, level, local, parent,
                        dg, dh, tcols, tcoef)
    return (pi_arr[:cnt], pj_arr[:cnt], pv_arr[:cnt]), diag_arr, rows


cdef _lifted_rows(Py_ssize_t n, const double[:, ::1] nodes, const double[:, :, ::1] w_pos,
                  const double[:, :, ::1] w_rot, double width, double length, bint exact,
                  bint hard, const double[::1] weights, const double[::1] lam_in,
                  const double[::1] normal, const double[::1] ng, const int64_t[:, ::1] pairs,
                  const int64_t[:, ::1] members, const double[:, ::1] points,
                  const double[:, ::1] pair_ga, const double[:, ::1] pair_gb,
                  const int64_t[::1] level, const int64_t[::1] local,
                  const double[:, :, ::1] parent, const double[:, :, :, ::1] dg,
                  const double[:, :, :, ::1] dh, const int64_t* tcols, const double* tcoef):
    """The three CSR row sets of :func:`lifted_qp_terms` (equality, inequality, convexification)."""
    cdef Py_ssize_t r = pairs.shape[0], m_eq = 3 if exact else 0, m_in, cnt, e, k, i
    cdef double unit[9]
    cdef int64_t cols[9]
    cdef double coef[3 * 9]
    cdef double cr[3]
    cdef int64_t a, b
    eq_ptr_arr = np.zeros(6 * n + m_eq + 1, dtype=np.int64)
    eq_c_arr, eq_v_arr = np.empty(36 * n + 18, dtype=np.int64), np.empty(36 * n + 18)
    cdef int64_t[::1] eq_ptr = eq_ptr_arr
    cdef int64_t[::1] eq_c = eq_c_arr
    cdef double[::1] eq_v = eq_v_arr
    cnt = _linking_rows(n, nodes, w_pos, w_rot, width, length, eq_ptr, eq_c, eq_v)
    for i in range(9):
        unit[i] = 1.0 if i % 4 == 0 else 0.0
    for i in range(m_eq):
        cnt = _add_row(6 * n + i, tcols, tcoef, 6, 6, 1.0 / length, &unit[3 * i], eq_ptr, eq_c,
                       eq_v, cnt)
    eq = (eq_ptr_arr, eq_c_arr[:cnt], eq_v_arr[:cnt])
    m_in = r + (1 if hard else 0)
    in_ptr_arr = np.zeros(m_in + 1, dtype=np.int64)
    in_c_arr, in_v_arr = np.empty(18 * r + 3, dtype=np.int64), np.empty(18 * r + 3)
    cdef int64_t[::1] in_ptr = in_ptr_arr
    cdef int64_t[::1] in_c = in_c_arr
    cdef double[::1] in_v = in_v_arr
    for i in range(27):
        coef[i] = 0.0
    cnt = 0
    for e in range(r):
        a = members[pairs[e, 1], 0]; b = members[pairs[e, 1], 1]
        k = _point_map(level[a], local[a], a, &points[a, 0], nodes, length, parent, dg, dh, width,
                       cols, coef, 9, 0)
        cnt = _add_row(e, cols, coef, 9, k, 1.0 / length, &pair_ga[e, 0], in_ptr, in_c, in_v, cnt)
        k = _point_map(level[b], local[b], b, &points[b, 0], nodes, length, parent, dg, dh, width,
                       cols, coef, 9, 0)
        cnt = _add_row(e, cols, coef, 9, k, 1.0 / length, &pair_gb[e, 0], in_ptr, in_c, in_v, cnt)
    if hard:  # ng . (theta_n x normal) = theta_n . (normal x ng)
        cr[0] = normal[1] * ng[2] - normal[2] * ng[1]
        cr[1] = normal[2] * ng[0] - normal[0] * ng[2]
        cr[2] = normal[0] * ng[1] - normal[1] * ng[0]
        for i in range(3):
            in_c[cnt] = _stage_s(n) + i; in_v[cnt] = cr[i]
            cnt += 1
        in_ptr[r + 1] = cnt
    ineq = (in_ptr_arr, in_c_arr[:cnt], in_v_arr[:cnt])
    with_normal = hard and lam_in.shape[0] > 0 and lam_in[lam_in.shape[0] - 1] > 0.0
    take = np.zeros(m_eq + m_in, dtype=np.uint8)
    for i in range(m_eq):
        take[i] = 1
    for e in range(r):
        take[m_eq + e] = weights[e] < 0.0
    if with_normal:
        take[m_eq + m_in - 1] = 1
    return eq, ineq, _select_rows(eq, ineq, 6 * n, take)


cdef _select_rows(eq, ineq, Py_ssize_t skip, const unsigned char[::1] take):
    """CSR of the rows ``take`` over the tip rows then the inequality rows.

    ``eq``'s first ``skip`` rows (the linking rows) are not counted.
    """
    cdef const int64_t[::1] e_ptr = eq[0]
    cdef const int64_t[::1] e_c = eq[1]
    cdef const double[::1] e_v = eq[2]
    cdef const int64_t[::1] i_ptr = ineq[0]
    cdef const int64_t[::1] i_c = ineq[1]
    cdef const double[::1] i_v = ineq[2]
    cdef Py_ssize_t m_eq = e_ptr.shape[0] - 1 - skip, total = 0, rows = 0, q, row, t
    cdef Py_ssize_t cnt = 0, out = 0
    for q in range(take.shape[0]):
        if take[q]:
            rows += 1
            if q < m_eq:
                row = skip + q
                total += e_ptr[row + 1] - e_ptr[row]
            else:
                row = q - m_eq
                total += i_ptr[row + 1] - i_ptr[row]
    ptr_arr = np.zeros(rows + 1, dtype=np.int64)
    cols_arr, vals_arr = np.empty(total, dtype=np.int64), np.empty(total)
    cdef int64_t[::1] ptr = ptr_arr
    cdef int64_t[::1] cols = cols_arr
    cdef double[::1] vals = vals_arr
    for q in range(take.shape[0]):
        if not take[q]:
            continue
        if q < m_eq:
            row = skip + q
            for t in range(e_ptr[row], e_ptr[row + 1]):
                cols[cnt] = e_c[t]; vals[cnt] = e_v[t]
                cnt += 1
        else:
            row = q - m_eq
            for t in range(i_ptr[row], i_ptr[row + 1]):
                cols[cnt] = i_c[t]; vals[cnt] = i_v[t]
                cnt += 1
        out += 1
        ptr[out] = cnt
    return ptr_arr, cols_arr, vals_arr


cdef void _add_gram(double[:, ::1] ab, Py_ssize_t u, const int64_t[::1] ptr,
                    const int64_t[::1] cols, const double[::1] vals, Py_ssize_t first,
                    Py_ssize_t last, double weight) noexcept nogil:
    """``ab += weight * A^T A`` (banded upper storage) over CSR rows ``first .. last - 1``."""
    cdef Py_ssize_t row, s, t
    cdef int64_t i, j
    for row in range(first, last):
        for s in range(ptr[row], ptr[row + 1]):
            for t in range(ptr[row], ptr[row + 1]):
                i = cols[s]; j = cols[t]
                if i <= j:
                    ab[u + i - j, j] += weight * vals[s] * vals[t]


def banded_matrix(Py_ssize_t nz, coo, convex, double f, double tau, linking, Py_ssize_t n_link,
                  double rho):
    """``P + f R^T R + tau I_d + rho A^T A`` in LAPACK's upper banded storage (u + 1, nz).

    ``coo`` the lifted Hessian's triplets ``(pi, pj, pv)``, ``convex`` the
    convexification rows ``R`` (CSR ``(ptr, cols, vals)``), ``linking`` the
    equality rows whose first ``n_link`` are ``A``; ``tau`` on the ``d``
    variables' diagonal only (the condensed Hessian's ``tau I``).
    ``ab[u + i - j, j] = M[i, j]``, ``u`` = :data:`BANDWIDTH`.
    """
    cdef Py_ssize_t u = _BANDWIDTH, t, j, c
    ab_arr = np.zeros((u + 1, nz))
    cdef double[:, ::1] ab = ab_arr
    cdef const int64_t[::1] pi = coo[0]
    cdef const int64_t[::1] pj = coo[1]
    cdef const double[::1] pv = coo[2]
    cdef const int64_t[::1] c_ptr = convex[0]
    cdef const int64_t[::1] l_ptr = linking[0]
    cdef int64_t i, jj
    for t in range(pi.shape[0]):
        i = pi[t]; jj = pj[t]
        if i <= jj:
            ab[u + i - jj, jj] += pv[t]
    if f != 0.0:
        _add_gram(ab, u, c_ptr, convex[1], convex[2], 0, c_ptr.shape[0] - 1, f)
    if rho != 0.0:
        _add_gram(ab, u, l_ptr, linking[1], linking[2], 0, n_link, rho)
    if tau != 0.0:
        for j in range(nz // 9 + 1):
            for c in range(3):
                if 9 * j + c < nz:
                    ab[u, 9 * j + c] += tau
    return ab_arr


def reduce_index(n: int) -> np.ndarray:
    """Positions (3n,) int64 of the actuator step ``d`` in the lifted ``z`` (9n,)."""
    return (9 * np.arange(n)[:, None] + np.arange(3)[None, :]).ravel()


def lifted_iteration_terms(values, cache, double refresh_tol, model, problem, goal, lam_eq,
                           prev_pairs, lam_in, bint first, bint exact, bint hard):
    """``sqp_terms.iteration_terms`` with the lifted QP's terms instead of its Hessian.

    Returns ``lin, coo, diag, (eq, ineq, convex), lam_eq, cache, refreshed``
    (:func:`lifted_qp_terms`; ``lin``, ``lam_eq`` and the cache as there), at
    the point ``vgt.kernels.sqp_terms.iteration_point`` completes. ``values``,
    ``model`` and ``problem`` are the tuples of ``vgt.kernels.chain_point`` and
    ``sqp_terms``. A point with self pairs is refused (ValueError): a self row couples
    two distant stages, so its QP is the condensed one (``sqp_terms.iteration_terms``).
    """
    cdef const int64_t[:, ::1] vp = values[8]
    if vp.shape[0] and vp[vp.shape[0] - 1, 0] < 0:
        raise ValueError("values: a point with self pairs has no lifted QP (use the condensed one)")
    lin, lam_eq, cache, refreshed, point = iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    _, _, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    _, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, _ = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model[:10]
    scales, ng = problem[2], problem[5]
    coo, diag, rows = lifted_qp_terms(
        h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[0], scales[1],
        hard, ng, exact, fd_step, kinds, params, pairs, members, points, ga, gb, tip, tip_jac,
        normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local,
        d2top, domega,
    )
    return lin, coo, diag, rows, lam_eq, cache, refreshed
