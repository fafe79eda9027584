r"""The structured SQP's QP lifted to the module frames: banded, solved in O(n).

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
block-triangular part of :func:`~vgt.compiled.chain_terms.weighted_hessian`,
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
measured pairs; the point's arrays are those of :mod:`.chain_point`.
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_terms import _local_rate, diagonal_block, point_jacobians, term_sums, tip_normal_terms
from .clearance import own_block, pair_hessian
from .sqp_terms import (
    _selected_pairs,
    fill_pair_terms,
    hessian_weights,
    iteration_point,
    weighted_pairs,
)

__all__ = [
    "BANDWIDTH",
    "banded_matrix",
    "lifted_iteration_terms",
    "lifted_qp_terms",
    "reduce_index",
]

#: Super-diagonals of the lifted QP's Hessian plus ``rho A^T A``: stage ``k``'s
#: terms couple ``s_k`` (from ``9 k - 6``) with ``s_{k+1}`` (to ``9 k + 8``).
BANDWIDTH = 14


@jit
def _stage_s(k):
    """First index of ``s_k`` (``k >= 1``)."""
    return 9 * k - 6


@jit
def _point_map(idx, p, level, local, nodes, length, parent, dg, dh, width, cols, coef, k0):
    """The lifted map (3, K) of joint ``idx`` at ``p`` into ``coef[:, k0:]``, ``cols[k0:]``.

    ``delta p = L v_l + theta_l x (p - O_l) + width * (own-module rate) d_m``
    (length units) with ``l = level[idx]``, ``m = local[idx]``, ``O_l`` the
    frame's origin ``nodes[l - 1]``. Returns ``k0 + K`` (K <= 9).
    """
    k = k0
    lv = level[idx]
    if lv >= 1:
        base = _stage_s(lv)
        o = nodes[lv - 1]
        q0, q1, q2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
        for c in range(6):
            cols[k + c] = base + c
            for i in range(3):
                coef[i, k + c] = 0.0
        # theta x q = -[q]x theta
        coef[0, k + 1], coef[0, k + 2] = q2, -q1
        coef[1, k + 0], coef[1, k + 2] = -q2, q0
        coef[2, k + 0], coef[2, k + 1] = q1, -q0
        for i in range(3):
            coef[i, k + 3 + i] = length
        k += 6
    m = local[idx]
    if m >= 0:
        wl = np.empty((3, 3))
        _local_rate(idx, m, nodes.shape[0], parent, dg, dh, wl)
        for c in range(3):
            cols[k + c] = 9 * m + c
            for i in range(3):
                coef[i, k + c] = width * wl[i, c]
        k += 3
    return k


@jit
def _tip_map(tip, nodes, length, cols, coef):
    """The lifted map (3, 6) of the tip (a point carried by every module) on ``s_n``."""
    n = nodes.shape[0]
    lv = np.full(1, n, dtype=np.int64)
    none = np.full(1, -1, dtype=np.int64)
    empty = np.zeros((0, 3, 3, 3))
    _point_map(0, tip, lv, none, nodes, length, np.zeros((0, 3, 3)), empty, empty, 0.0, cols, coef,
               0)  # fmt: skip


@jit
def _add_quadratic(cols, coef, w, k, out_i, out_j, out_v, cnt):
    """Append ``coef^T w coef`` (k, k) on ``cols`` to the COO triplets; returns the new count."""
    rows = coef.shape[0]
    wc = np.zeros((rows, k))
    for i in range(rows):
        for b in range(k):
            v = 0.0
            for m in range(rows):
                v += w[i, m] * coef[m, b]
            wc[i, b] = v
    for a in range(k):
        for b in range(k):
            v = 0.0
            for i in range(rows):
                v += coef[i, a] * wc[i, b]
            out_i[cnt], out_j[cnt], out_v[cnt] = cols[a], cols[b], v
            cnt += 1
    return cnt


@jit
def _add_row(row, cols, coef, k, scale, grad, ptr, rc, rv, cnt):
    """Append the row ``scale * grad . coef`` (on ``cols``) as row ``row`` (CSR); returns count."""
    for a in range(k):
        v = 0.0
        for i in range(3):
            v += grad[i] * coef[i, a]
        rc[cnt], rv[cnt] = cols[a], scale * v
        cnt += 1
    ptr[row + 1] = cnt
    return cnt


@jit
def _linking_rows(n, nodes, w_pos, w_rot, width, length, ptr, rc, rv):
    """Rows ``6 k + i`` (k < n) of ``s_{k+1} = s_k + (lever terms) + B_k d_k``; returns the count.

    ``theta_{k+1} = theta_k + width w_rot_k d_k`` and ``v_{k+1} = v_k + theta_k x
    (O_{k+1} - O_k) / L + (width / L) w_pos_k d_k``: ``v_k`` is the velocity of
    frame ``k``'s origin ``O_k = nodes[k - 1]`` in battens ``L`` (levers of a
    module's size, where the world origin's would be the chain's).
    """
    cnt = 0
    for k in range(n):
        for i in range(6):
            row = 6 * k + i
            rc[cnt], rv[cnt] = _stage_s(k + 1) + i, 1.0
            cnt += 1
            if k >= 1:
                rc[cnt], rv[cnt] = _stage_s(k) + i, -1.0
                cnt += 1
                if i >= 3:  # - (theta_k x D) / L = ([D]x theta_k) / L, D = O_{k+1} - O_k
                    dv = (nodes[k, 0] - nodes[k - 1, 0], nodes[k, 1] - nodes[k - 1, 1],
                          nodes[k, 2] - nodes[k - 1, 2])  # fmt: skip
                    a = i - 3
                    b, c = (a + 1) % 3, (a + 2) % 3
                    # ([D]x theta)_a = D_b theta_c - D_c theta_b
                    rc[cnt], rv[cnt] = _stage_s(k) + c, dv[b] / length
                    rc[cnt + 1], rv[cnt + 1] = _stage_s(k) + b, -dv[c] / length
                    cnt += 2
            for c in range(3):
                if i < 3:
                    coef = width * w_rot[k, i, c]
                else:
                    coef = width * w_pos[k, i - 3, c] / length
                rc[cnt], rv[cnt] = 9 * k + c, -coef
                cnt += 1
            ptr[row + 1] = cnt
    return cnt


@jit
def _hessian_blocks(h, tip_jac, width, length, exact, tip_w, normal_w, weights, pairs, members,
                    points, pair_ga, pair_gb, tip, normal, normal_jac, omega, nodes, parent, w_pos,
                    w_rot, dg, dh, d2g, d2h, level, local, d2top, domega):  # fmt: skip
    """The stage blocks: ``d`` blocks (n, 3, 3), cross blocks ``C`` (n, 3, 3), ``jab``, pairs.

    ``d`` blocks: the objective's diagonal blocks (its reach Gauss-Newton term
    removed: it is lifted on ``s_n``), the chain curvature's and the pairs'
    own-module blocks; ``C_m = width c_m`` (``P[theta_m, d_m]``).
    Also the selected pairs (:func:`~.sqp_terms.weighted_pairs`) and their
    ends' condensed Jacobians ``jab`` (2r, 3, 3n).
    """
    n = nodes.shape[0]
    wsq = width * width
    sel = _selected_pairs(weights)
    ia, ib, obs, ga, gb, w = weighted_pairs(sel, weights, pairs, members, pair_ga, pair_gb)
    r = ia.shape[0]
    count = 2 + 2 * r
    jacs, pts, is_dir, levels, mus, t = tip_normal_terms(
        count, n, tip, tip_jac, tip_w, normal, normal_jac, normal_w
    )
    jab = point_jacobians(points, np.concatenate((ia, ib)), nodes, parent, w_pos, w_rot, dg, dh,
                          level, local)  # fmt: skip
    fill_pair_terms(jacs, pts, levels, mus, t, jab, points, ia, ib, ga, gb, w, level)
    c, m_d2, q, mm = term_sums(omega, nodes, jacs[: t + 2 * r], pts, is_dir, levels, mus)
    dblk = np.zeros((n, 3, 3))
    cross = np.zeros((n, 3, 3))
    blk = np.empty((3, 3))
    sc = width / length
    for j in range(n):
        diagonal_block(j, omega, parent, d2top, domega, m_d2, q, mm, blk)
        for a in range(3):
            for b in range(3):
                gn = 0.0
                if not exact:
                    for i in range(3):
                        gn += tip_jac[i, 3 * j + a] * tip_jac[i, 3 * j + b] * sc * sc
                sym = 0.5 * (blk[a, b] + blk[b, a])
                dblk[j, a, b] = h[3 * j + a, 3 * j + b] - gn + wsq * sym
                cross[j, a, b] = width * c[a, 3 * j + b]
    mu = np.empty(3)
    for qq in range(2 * r):
        e = qq % r
        idx = ia[e] if qq < r else ib[e]
        for i in range(3):
            mu[i] = w[e] * (ga[e, i] if qq < r else gb[e, i])
        m = own_block(idx, mu, n, parent, d2g, d2h, local, blk)
        if m >= 0:
            dblk[m] += wsq * blk
    return dblk, cross, jab, (ia, ib, obs, ga, gb, w)


@jit
def lifted_qp_terms(h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, width, length, hard,
                    ng, exact, fd_step, kinds, params, pairs, members, points, pair_ga, pair_gb,
                    tip, tip_jac, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh,
                    d2g, d2h, level, local, d2top, domega):  # fmt: skip
    """The lifted QP's Hessian and rows at one point, as :func:`~.sqp_terms.qp_hessian` weighs them.

    ``h, g, j_eq, j_in, mu_t, mu_n`` are the point's condensed linearisation
    (:func:`~.sqp_terms.linearisation`; ``h`` only its diagonal blocks are
    read), ``lam_eq, prev_pairs, lam_in`` the previous QP's multipliers.

    Returns ``(pi, pj, pv)`` the lifted Hessian as COO triplets (both
    triangles, duplicates to be summed), ``diag`` (3n,) the condensed
    Hessian's diagonal (the convexification's scale), and three CSR row sets
    ``(ptr, cols, vals)`` over ``z``: the equality rows (the ``6 n`` linking
    rows, then the ``3`` tip rows of an exact phase), the inequality rows
    (the pairs', then the hard normal's) and the convexification's rows (the
    tip rows, the pairs of negative weight, the normal when its multiplier is
    positive: :func:`~.sqp_terms.active_rows`).
    """
    n = nodes.shape[0]
    nv = 3 * n
    tip_w, normal_w, weights = hessian_weights(
        g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, length, hard, ng
    )
    dblk, cross, jab, sel = _hessian_blocks(
        h, tip_jac, width, length, exact, tip_w, normal_w, weights, pairs, members, points,
        pair_ga, pair_gb, tip, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh,
        d2g, d2h, level, local, d2top, domega,
    )  # fmt: skip
    ia, ib, obs, ga, gb, w = sel
    r = ia.shape[0]
    cap = 9 * n + 18 * n + 324 * r + 36
    pi = np.empty(cap, dtype=np.int64)
    pj = np.empty(cap, dtype=np.int64)
    pv = np.empty(cap)
    cnt = 0
    diag = np.empty(nv)
    for j in range(n):
        for a in range(3):
            diag[3 * j + a] = dblk[j, a, a]
            for b in range(3):
                pi[cnt], pj[cnt], pv[cnt] = 9 * j + a, 9 * j + b, dblk[j, a, b]
                cnt += 1
        if j >= 1:
            for a in range(3):
                for b in range(3):
                    ti, dj = _stage_s(j) + a, 9 * j + b
                    pi[cnt], pj[cnt], pv[cnt] = ti, dj, cross[j, a, b]
                    pi[cnt + 1], pj[cnt + 1], pv[cnt + 1] = dj, ti, cross[j, a, b]
                    cnt += 2
    cols = np.empty(18, dtype=np.int64)
    coef = np.zeros((6, 18))
    half = np.zeros((3, 9))
    hcols = np.empty(9, dtype=np.int64)
    wsq = width * width
    for e in range(r):
        h6 = pair_hessian(points[ia[e]], points[ib[e]], ga[e], gb[e], kinds[obs[e]], params[obs[e]],
                          fd_step)  # fmt: skip
        coef[:] = 0.0
        ka = _point_map(
            ia[e], points[ia[e]], level, local, nodes, length, parent, dg, dh, width, hcols, half, 0
        )
        for c in range(ka):
            cols[c] = hcols[c]
            coef[:3, c] = half[:, c]
        kb = _point_map(
            ib[e], points[ib[e]], level, local, nodes, length, parent, dg, dh, width, hcols, half, 0
        )
        for c in range(kb):
            cols[ka + c] = hcols[c]
            coef[3:, ka + c] = half[:, c]
        cnt = _add_quadratic(cols, coef, w[e] * h6, ka + kb, pi, pj, pv, cnt)
        for c in range(nv):  # the condensed diagonal of this term
            v = 0.0
            for i in range(6):
                ji = jab[e, i, c] if i < 3 else jab[r + e, i - 3, c]
                for k in range(6):
                    jk = jab[e, k, c] if k < 3 else jab[r + e, k - 3, c]
                    v += ji * h6[i, k] * jk
            diag[c] += wsq * w[e] * v
    tcols = np.empty(6, dtype=np.int64)
    tcoef = np.zeros((3, 6))
    _tip_map(tip, nodes, length, tcols, tcoef)
    if not exact:  # the reach objective's Gauss-Newton term, on s_n
        gram = np.eye(3) / (length * length)
        cnt = _add_quadratic(tcols, tcoef, gram, 6, pi, pj, pv, cnt)
        sc = width / length
        for c in range(nv):
            for i in range(3):
                diag[c] += (tip_jac[i, c] * sc) ** 2
    rows = _lifted_rows(n, nodes, w_pos, w_rot, width, length, exact, hard, weights, lam_in,
                        normal, ng, pairs, members, points, pair_ga, pair_gb, level, local, parent,
                        dg, dh, tcols, tcoef)  # fmt: skip
    return (pi[:cnt], pj[:cnt], pv[:cnt]), diag, rows


@jit
def _lifted_rows(n, nodes, w_pos, w_rot, width, length, exact, hard, weights, lam_in, normal, ng,
                 pairs, members, points, pair_ga, pair_gb, level, local, parent, dg, dh, tcols,
                 tcoef):  # fmt: skip
    """The three CSR row sets of :func:`lifted_qp_terms` (equality, inequality, convexification)."""
    r = pairs.shape[0]
    m_eq = 3 if exact else 0
    eq_ptr = np.zeros(6 * n + m_eq + 1, dtype=np.int64)
    eq_c = np.empty(36 * n + 18, dtype=np.int64)
    eq_v = np.empty(36 * n + 18)
    cnt = _linking_rows(n, nodes, w_pos, w_rot, width, length, eq_ptr, eq_c, eq_v)
    unit = np.eye(3)
    for i in range(m_eq):
        cnt = _add_row(6 * n + i, tcols, tcoef, 6, 1.0 / length, unit[i], eq_ptr, eq_c, eq_v, cnt)
    eq = (eq_ptr, eq_c[:cnt], eq_v[:cnt])
    m_in = r + (1 if hard else 0)
    in_ptr = np.zeros(m_in + 1, dtype=np.int64)
    in_c = np.empty(18 * r + 3, dtype=np.int64)
    in_v = np.empty(18 * r + 3)
    cols = np.empty(9, dtype=np.int64)
    coef = np.zeros((3, 9))
    cnt = 0
    for e in range(r):
        a, b = members[pairs[e, 1], 0], members[pairs[e, 1], 1]
        k = _point_map(
            a, points[a], level, local, nodes, length, parent, dg, dh, width, cols, coef, 0
        )
        cnt = _add_row(e, cols, coef, k, 1.0 / length, pair_ga[e], in_ptr, in_c, in_v, cnt)
        k = _point_map(
            b, points[b], level, local, nodes, length, parent, dg, dh, width, cols, coef, 0
        )
        cnt = _add_row(e, cols, coef, k, 1.0 / length, pair_gb[e], in_ptr, in_c, in_v, cnt)
    if hard:  # ng . (theta_n x normal) = theta_n . (normal x ng)
        cr = (normal[1] * ng[2] - normal[2] * ng[1], normal[2] * ng[0] - normal[0] * ng[2],
              normal[0] * ng[1] - normal[1] * ng[0])  # fmt: skip
        for i in range(3):
            in_c[cnt], in_v[cnt] = _stage_s(n) + i, cr[i]
            cnt += 1
        in_ptr[r + 1] = cnt
    ineq = (in_ptr, in_c[:cnt], in_v[:cnt])
    with_normal = hard and lam_in.shape[0] > 0 and lam_in[lam_in.shape[0] - 1] > 0.0
    take = np.zeros(m_eq + m_in, dtype=np.bool_)
    for i in range(m_eq):
        take[i] = True
    for e in range(r):
        take[m_eq + e] = weights[e] < 0.0
    if with_normal:
        take[m_eq + m_in - 1] = True
    return eq, ineq, _select_rows(eq, ineq, 6 * n, take)


@jit
def _select_rows(eq, ineq, skip, take):
    """CSR of the rows ``take`` over the tip rows then the inequality rows.

    ``eq``'s first ``skip`` rows (the linking rows) are not counted.
    """
    m_eq = eq[0].shape[0] - 1 - skip
    total = 0
    for q in range(take.shape[0]):
        if take[q]:
            src = eq if q < m_eq else ineq
            row = skip + q if q < m_eq else q - m_eq
            total += src[0][row + 1] - src[0][row]
    ptr = np.zeros(int(take.sum()) + 1, dtype=np.int64)
    cols = np.empty(total, dtype=np.int64)
    vals = np.empty(total)
    cnt = 0
    out = 0
    for q in range(take.shape[0]):
        if not take[q]:
            continue
        src = eq if q < m_eq else ineq
        row = skip + q if q < m_eq else q - m_eq
        for t in range(src[0][row], src[0][row + 1]):
            cols[cnt], vals[cnt] = src[1][t], src[2][t]
            cnt += 1
        out += 1
        ptr[out] = cnt
    return ptr, cols, vals


@jit
def _add_gram(ab, u, rows, first, last, weight):
    """``ab += weight * A^T A`` (banded upper storage) over CSR ``rows[first:last]``."""
    ptr, cols, vals = rows
    for row in range(first, last):
        for s in range(ptr[row], ptr[row + 1]):
            for t in range(ptr[row], ptr[row + 1]):
                i, j = cols[s], cols[t]
                if i <= j:
                    ab[u + i - j, j] += weight * vals[s] * vals[t]


@jit
def banded_matrix(nz, coo, convex, f, tau, linking, n_link, rho):
    """``P + f R^T R + tau I_d + rho A^T A`` in LAPACK's upper banded storage (u + 1, nz).

    ``coo`` the lifted Hessian's triplets, ``convex`` the convexification
    rows ``R``, ``linking`` the equality rows whose first ``n_link`` are
    ``A``; ``tau`` on the ``d`` variables' diagonal only (the condensed
    Hessian's ``tau I``). ``ab[u + i - j, j] = M[i, j]``, ``u`` = :data:`BANDWIDTH`.
    """
    u = BANDWIDTH
    ab = np.zeros((u + 1, nz))
    pi, pj, pv = coo
    for t in range(pi.shape[0]):
        i, j = pi[t], pj[t]
        if i <= j:
            ab[u + i - j, j] += pv[t]
    if f != 0.0:
        _add_gram(ab, u, convex, 0, convex[0].shape[0] - 1, f)
    if rho != 0.0:
        _add_gram(ab, u, linking, 0, n_link, rho)
    if tau != 0.0:
        for j in range(nz // 9 + 1):
            for c in range(3):
                if 9 * j + c < nz:
                    ab[u, 9 * j + c] += tau
    return ab


def reduce_index(n: int) -> np.ndarray:
    """Positions (3n,) int64 of the actuator step ``d`` in the lifted ``z`` (9n,)."""
    return (9 * np.arange(n)[:, None] + np.arange(3)[None, :]).ravel()


@jit
def lifted_iteration_terms(values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs,
                           lam_in, first, exact, hard):  # fmt: skip
    """:func:`~.sqp_terms.iteration_terms` with the lifted QP's terms instead of its Hessian.

    Returns ``lin, coo, diag, (eq, ineq, convex), lam_eq, cache, refreshed``
    (:func:`lifted_qp_terms`; ``lin``, ``lam_eq`` and the cache as there).
    """
    lin, lam_eq, cache, refreshed, point = iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    _, _, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    _, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, _ = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model
    scales, ng = problem[2], problem[5]
    coo, diag, rows = lifted_qp_terms(
        h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[0], scales[1],
        hard, ng, exact, fd_step, kinds, params, pairs, members, points, ga, gb, tip, tip_jac,
        normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local,
        d2top, domega,
    )  # fmt: skip
    return lin, coo, diag, rows, lam_eq, cache, refreshed
