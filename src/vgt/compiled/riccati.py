r"""An interior point for stage-structured QPs whose Newton systems a Riccati recursion solves.

The QP has the stage structure of an optimal control problem: per stage ``k
= 0..N`` a state ``x_k`` (``nx[k]``) and a control ``u_k`` (``nu[k]``, none
at stage ``N``), linked by ``x_{k+1} = A_k x_k + B_k u_k`` (``x_0`` free),
the cost ``1/2 [x; u]^T [[Q, S^T], [S, R]] [x; u] + q^T x + r^T u`` per
stage, box rows on all of ``u_k`` and on some entries of ``x_k``, general
rows ``lg <= C_k x_k + D_k u_k (<= ug)`` and, on some general rows of the
last stage, elastic slacks at a linear cost per unit (such a row is an
equality ``C x = lg`` whose violation ``|C x - lg|`` costs that much per
unit). The input layout is
:func:`block_offsets`'s (as :mod:`.lifted_ocp` writes it).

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
and the shared slack, 3 actuators): the products are written as loops, which
numba compiles without the call overhead of BLAS on tiny matrices.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba import jit

__all__ = ["MU_FLOOR", "STEP_TO_BOUNDARY", "block_offsets", "solve_ocp"]

#: Fraction of the largest feasible step taken (the slacks and multipliers stay positive).
STEP_TO_BOUNDARY = 0.995

#: The corrector's complementarity target is at least this fraction of the tolerance.
MU_FLOOR = 0.1


@jit
def block_offsets(nx, nu, nbx, ng, ns):
    """Offsets (N + 2, 8) int64 of each stage's blocks in :func:`solve_ocp`'s flat arrays.

    Columns: the dynamics ``A, B`` (``nx[k+1] x nx[k]``, ``nx[k+1] x nu[k]``,
    none at the last stage) and ``b``, the cost ``Q, S, R`` and ``q, r``, the
    rows ``C, D`` (``ng x nx``, ``ng x nu``), the row vectors (``lg, ug,
    ug_mask``: ``ng``), the ``x`` boxes (``nbx``) and the soft rows (``ns``),
    each column's own flat array; row ``k`` is stage ``k``'s start, row
    ``N + 1`` the total sizes.
    """
    n_stages = nx.shape[0]
    out = np.zeros((n_stages + 1, 8), dtype=np.int64)
    for k in range(n_stages):
        nx1 = nx[k + 1] if k + 1 < n_stages else 0
        sizes = (nx1 * (nx[k] + nu[k]), nx1, nx[k] * nx[k] + nu[k] * nx[k] + nu[k] * nu[k],
                 nx[k] + nu[k], ng[k] * (nx[k] + nu[k]), ng[k], nbx[k], ns[k])  # fmt: skip
        for c in range(8):
            out[k + 1, c] = out[k, c] + sizes[c]
    return out


@jit
def _stages(dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask, box_u, xbox, soft):
    """The QP as padded dense stage arrays over ``w_k = (x_k, u_k)`` with rows ``G w >= l``.

    Returns ``(nx, nu, ng, A, B, b, H, h, G, l, src)``: per stage its sizes
    (``nu`` of the last stage: its elastic slacks), the dynamics (N, mx, mx),
    (N, mx, mu), (N, mx), the Hessian (N + 1, mw, mw) and gradient (N + 1, mw),
    the rows (N + 1, mg, mw) and bounds (N + 1, mg); ``src`` (N + 1, mg, 2)
    each row's origin: ``(0, j)`` general row ``j`` of the stage's lower bound,
    ``(1, j)`` its upper bound, ``(2, j)`` a box row.
    """
    nx0, nu0, nbx, nbu, ng0, ns = dims[0], dims[1], dims[2], dims[3], dims[4], dims[5]
    n1 = nx0.shape[0]
    big_n = n1 - 1
    off = block_offsets(nx0, nu0, nbx, ng0, ns)
    nx = nx0.copy()
    nu = nu0.copy()
    nu[big_n] += ns[big_n]  # the last stage's elastic slacks as its controls
    ng = np.zeros(n1, dtype=np.int64)
    for k in range(n1):
        up = 0
        g0 = off[k, 5]
        for j in range(ng0[k]):
            up += row_hi_mask[g0 + j] != 0.0
        ng[k] = ng0[k] + up + 2 * nbu[k] + 2 * nbx[k]
    mx, mu, mg = max(1, nx.max()), max(1, nu.max()), max(1, ng.max())
    mw = mx + mu
    a = np.zeros((max(1, big_n), mx, mx))
    b = np.zeros((max(1, big_n), mx, mu))
    bv = np.zeros((max(1, big_n), mx))
    hh = np.zeros((n1, mw, mw))
    hg = np.zeros((n1, mw))
    gg = np.zeros((n1, mg, mw))
    ll = np.zeros((n1, mg))
    src = np.zeros((n1, mg, 2), dtype=np.int64)
    iu = 0
    for k in range(n1):
        nxk, nuk = nx0[k], nu0[k]
        if k < big_n:
            a0, rk = off[k, 0], nx0[k + 1]
            for j in range(nxk):
                for i in range(rk):
                    a[k, i, j] = dyn[a0 + j * rk + i]
            b0 = a0 + rk * nxk
            for j in range(nuk):
                for i in range(rk):
                    b[k, i, j] = dyn[b0 + j * rk + i]
            for i in range(rk):
                bv[k, i] = vec_b[off[k, 1] + i]
        c0 = off[k, 2]
        for j in range(nxk):
            for i in range(nxk):
                hh[k, i, j] = cost[c0 + j * nxk + i]
        s0 = c0 + nxk * nxk
        for j in range(nxk):
            for i in range(nuk):
                hh[k, nxk + i, j] = cost[s0 + j * nuk + i]
                hh[k, j, nxk + i] = cost[s0 + j * nuk + i]
        r0 = s0 + nuk * nxk
        for j in range(nuk):
            for i in range(nuk):
                hh[k, nxk + i, nxk + j] = cost[r0 + j * nuk + i]
        for i in range(nxk + nuk):
            hg[k, i] = lin[off[k, 3] + i]
        # rows: general lower, general upper (masked), u boxes, x boxes, elastic pairs
        e = 0
        gr0, g0 = off[k, 4], off[k, 5]
        soft_of = np.full(ng0[k], -1, dtype=np.int64)
        if k == big_n:
            for j in range(ns[k]):
                soft_of[int(soft[0, off[k, 7] + j])] = j
        for j in range(ng0[k]):
            sj = soft_of[j]
            for side in range(2):
                if side == 1 and row_hi_mask[g0 + j] == 0.0 and sj < 0:
                    continue
                sign = 1.0 if side == 0 else -1.0
                for c in range(nxk):
                    gg[k, e, c] = sign * rows[gr0 + c * ng0[k] + j]
                for c in range(nuk):
                    gg[k, e, nxk + c] = sign * rows[gr0 + (nxk + c) * ng0[k] + j]
                ll[k, e] = row_lo[g0 + j] if side == 0 else -row_hi[g0 + j]
                if sj >= 0:  # the elastic slack of this equality row takes up either side
                    gg[k, e, nxk + nuk + sj] = 1.0
                src[k, e, 0], src[k, e, 1] = side, j
                e += 1
        for c in range(nbu[k]):
            gg[k, e, nxk + c], ll[k, e] = 1.0, box_u[0, iu + c]
            gg[k, e + 1, nxk + c], ll[k, e + 1] = -1.0, -box_u[1, iu + c]
            src[k, e, 0], src[k, e + 1, 0] = 2, 2
            e += 2
        for c in range(nbx[k]):
            bi = off[k, 6] + c
            ix = int(xbox[0, bi])
            gg[k, e, ix], ll[k, e] = 1.0, xbox[1, bi]
            gg[k, e + 1, ix], ll[k, e + 1] = -1.0, -xbox[2, bi]
            src[k, e, 0], src[k, e + 1, 0] = 2, 2
            e += 2
        if k == big_n:
            for j in range(ns[k]):  # the slacks' costs per unit
                hg[k, nxk + nuk + j] = soft[1, off[k, 7] + j]
        iu += nuk
    return nx, nu, ng, a, b, bv, hh, hg, gg, ll, src


#: A Cholesky pivot below this fraction of its diagonal entry is roundoff: the barrier's
#: weights (up to 1e12 near the end) cancel in it. Within :data:`ROUNDOFF_NEGATIVE` below zero
#: it is replaced by :data:`HUGE_PIVOT` (that component of the step is taken as zero, as in
#: Wright's modified Cholesky for interior points); further below the matrix is indefinite.
TINY_PIVOT, ROUNDOFF_NEGATIVE, HUGE_PIVOT = 1e-13, 1e-9, 1e64


@jit
def _chol(m, n):
    """Cholesky factor (lower) of ``m[:n, :n]`` in place; False if not positive definite."""
    for j in range(n):
        d0 = abs(m[j, j])
        s = m[j, j]
        for p in range(j):
            s -= m[j, p] * m[j, p]
        if not s > TINY_PIVOT * d0:
            if not s > -ROUNDOFF_NEGATIVE * d0:  # (also NaN)
                return False
            s = HUGE_PIVOT
        s = math.sqrt(s)
        m[j, j] = s
        for i in range(j + 1, n):
            t = m[i, j]
            for p in range(j):
                t -= m[i, p] * m[j, p]
            m[i, j] = t / s
        for i in range(j):
            m[i, j] = 0.0
    return True


@jit
def _chol_solve(lo, n, v):
    """``v[:n] <- (L L^T)^{-1} v[:n]`` for the factor ``lo`` of :func:`_chol`."""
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


@jit
def _factorise(nx, nu, ng, a, b, hh, gg, dg, pm, lm, km, sm, work):
    """Backward Riccati recursion on ``H + G^T diag(dg) G``: ``P_k``, ``chol(R_u)``, ``K``, ``S_u``.

    Returns False where a stage's control block (or stage 0's ``P_0``) is not
    positive definite.
    """
    big_n = nx.shape[0] - 1
    for k in range(big_n, -1, -1):
        nxk, nuk, nw = nx[k], nu[k], nx[k] + nu[k]
        m = work
        for i in range(nw):
            for j in range(nw):
                m[i, j] = hh[k, i, j]
        for e in range(ng[k]):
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
            n1 = nx[k + 1]
            ab = np.zeros((n1, nw))
            for i in range(n1):
                for j in range(nxk):
                    ab[i, j] = a[k, i, j]
                for j in range(nuk):
                    ab[i, nxk + j] = b[k, i, j]
            pab = np.zeros((n1, nw))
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
        wm = np.zeros((nuk, nxk))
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
                pm[k, i, j] = pm[k, j, i] = t
    if nx[0]:  # x_0 is free: P_0 must be definite (its factor kept in work)
        for i in range(nx[0]):
            for j in range(nx[0]):
                work[i, j] = pm[0, i, j]
        if not _chol(work, nx[0]):
            return False
    return True


@jit
def _solve(nx, nu, a, b, resid, grad, pm, lm, km, sm, p0, dw, pi):
    """The LQ step ``dw`` (N + 1, mw) and dynamics multipliers ``pi`` (N, mx) for gradient ``grad``.

    ``resid`` (N, mx): the dynamics' residual ``A x + B u + b - x_{k+1}``, which
    the step removes (``dx_{k+1} = A dx + B du + resid``); ``p0`` the factor of
    ``P_0`` from :func:`_factorise`.
    """
    big_n = nx.shape[0] - 1
    mx = pm.shape[1]
    pv = np.zeros((big_n + 1, mx))
    kv = np.zeros((big_n + 1, lm.shape[1]))
    for k in range(big_n, -1, -1):
        nxk, nuk = nx[k], nu[k]
        qx = np.zeros(nxk)
        ru = np.zeros(nuk)
        for i in range(nxk):
            qx[i] = grad[k, i]
        for i in range(nuk):
            ru[i] = grad[k, nxk + i]
        if k < big_n:
            n1 = nx[k + 1]
            v = np.zeros(n1)  # P_{k+1} resid + p_{k+1}
            for i in range(n1):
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
        kk = ru.copy()
        _chol_solve(lm[k], nuk, kk)
        for i in range(nuk):
            kv[k, i] = -kk[i]
        for i in range(nxk):  # p_k = q_x + S_u^T kv
            t = qx[i]
            for p in range(nuk):
                t += sm[k, p, i] * kv[k, p]
            pv[k, i] = t
    x = np.zeros(mx)
    for i in range(nx[0]):
        x[i] = -pv[0, i]
    _chol_solve(p0, nx[0], x)
    for k in range(big_n + 1):
        nxk, nuk = nx[k], nu[k]
        for i in range(nxk):
            dw[k, i] = x[i]
        for i in range(nuk):
            t = kv[k, i]
            for j in range(nxk):
                t += km[k, i, j] * x[j]
            dw[k, nxk + i] = t
        if k < big_n:
            n1 = nx[k + 1]
            xn = np.zeros(mx)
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
            x = xn


@jit
def _rows(nx, nu, ng, gg, ll, w, out):
    """``out[k, e] = G_k w_k - l_k`` per stage and row."""
    for k in range(nx.shape[0]):
        nw = nx[k] + nu[k]
        for e in range(ng[k]):
            t = -ll[k, e]
            for j in range(nw):
                t += gg[k, e, j] * w[k, j]
            out[k, e] = t


@jit
def _residuals(nx, nu, ng, a, b, bv, hh, hg, gg, ll, w, pi, lam, sig, r_d, r_e, r_g):
    """Stationarity ``r_d``, dynamics ``r_e`` and row ``r_g`` residuals; their max norms (3,)."""
    big_n = nx.shape[0] - 1
    out = np.zeros(3)
    _rows(nx, nu, ng, gg, ll, w, r_g)
    for k in range(big_n + 1):
        nxk, nuk, nw = nx[k], nu[k], nx[k] + nu[k]
        for i in range(nw):
            t = hg[k, i]
            for j in range(nw):
                t += hh[k, i, j] * w[k, j]
            for e in range(ng[k]):
                t -= gg[k, e, i] * lam[k, e]
            r_d[k, i] = t
    for k in range(big_n + 1):
        nxk, nuk = nx[k], nu[k]
        if k < big_n:
            n1 = nx[k + 1]
            for i in range(n1):
                t = bv[k, i] - w[k + 1, i]
                for j in range(nxk):
                    t += a[k, i, j] * w[k, j]
                for j in range(nuk):
                    t += b[k, i, j] * w[k, nxk + j]
                r_e[k, i] = t
                out[1] = max(out[1], abs(t))
                for j in range(nxk):  # + A^T pi_k on x_k, B^T pi_k on u_k
                    r_d[k, j] += a[k, i, j] * pi[k, i]
                for j in range(nuk):
                    r_d[k, nxk + j] += b[k, i, j] * pi[k, i]
                r_d[k + 1, i] -= pi[k, i]
        for e in range(ng[k]):
            r_g[k, e] -= sig[k, e]
            out[2] = max(out[2], abs(r_g[k, e]))
    for k in range(big_n + 1):
        for i in range(nx[k] + nu[k]):
            out[0] = max(out[0], abs(r_d[k, i]))
    return out


@jit
def _direction(nx, nu, ng, a, b, gg, r_d, r_e, r_g, r_c, lam, sig, pi, hw, pm, lm, km, sm, p0,
               dw, dpi, dsig, dlam):  # fmt: skip
    """One Newton direction for the complementarity target ``sigma lambda - r_c = 0``.

    ``hw`` (N + 1, mw) is ``H w + h - G^T lambda`` (the gradient without the
    dynamics' multipliers); the direction of ``pi`` is the new multiplier
    minus ``pi``.
    """
    big_n = nx.shape[0] - 1
    grad = hw.copy()
    for k in range(big_n + 1):
        nw = nx[k] + nu[k]
        for e in range(ng[k]):
            c = (r_c[k, e] + lam[k, e] * r_g[k, e]) / sig[k, e]
            for j in range(nw):
                grad[k, j] += gg[k, e, j] * c
    _solve(nx, nu, a, b, r_e, grad, pm, lm, km, sm, p0, dw, dpi)
    for k in range(big_n):
        for i in range(nx[k + 1]):
            dpi[k, i] -= pi[k, i]
    for k in range(big_n + 1):
        nw = nx[k] + nu[k]
        for e in range(ng[k]):
            t = r_g[k, e]
            for j in range(nw):
                t += gg[k, e, j] * dw[k, j]
            dsig[k, e] = t
            dlam[k, e] = -(r_c[k, e] + lam[k, e] * t) / sig[k, e]


@jit
def _max_step(ng, v, dv):
    """The largest ``alpha <= 1`` with ``v + alpha dv >= 0``."""
    alpha = 1.0
    for k in range(ng.shape[0]):
        for e in range(ng[k]):
            if dv[k, e] < 0.0:
                alpha = min(alpha, -v[k, e] / dv[k, e])
    return alpha


@jit
def solve_ocp(dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask, box_u, xbox, soft,
              iter_max, tol):  # fmt: skip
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
    nx, nu, ng, a, b, bv, hh, hg, gg, ll, src = _stages(
        dims, dyn, vec_b, cost, lin, rows, row_lo, row_hi, row_hi_mask, box_u, xbox, soft
    )
    big_n = nx.shape[0] - 1
    n1, mw, mg = big_n + 1, hh.shape[1], gg.shape[1]
    mx, mu = a.shape[1], b.shape[2]
    w = np.zeros((n1, mw))
    pi = np.zeros((max(1, big_n), mx))
    # start: controls at their boxes' centres (bounded ones), the states by the dynamics,
    # each row's slack its value pushed to at least 1, its multiplier 1
    g0 = 0
    for k in range(n1):
        for e in range(ng[k]):
            if src[k, e, 0] == 2:
                for j in range(nx[k], nx[k] + nu[k]):
                    if gg[k, e, j] != 0.0:
                        w[k, j] += 0.5 * ll[k, e] * gg[k, e, j]  # (lo + hi) / 2 over both rows
    for k in range(big_n):
        for i in range(nx[k + 1]):
            t = bv[k, i]
            for j in range(nx[k]):
                t += a[k, i, j] * w[k, j]
            for j in range(nu[k]):
                t += b[k, i, j] * w[k, nx[k] + j]
            w[k + 1, i] = t
    sig = np.zeros((n1, mg))
    lam = np.zeros((n1, mg))
    _rows(nx, nu, ng, gg, ll, w, sig)
    m_rows = 0
    for k in range(n1):
        m_rows += ng[k]
        for e in range(ng[k]):
            sig[k, e] = max(sig[k, e], 1.0)
            lam[k, e] = 1.0
    r_d, r_e, r_g = np.zeros((n1, mw)), np.zeros((max(1, big_n), mx)), np.zeros((n1, mg))
    pm = np.zeros((n1, mx, mx))
    lm = np.zeros((n1, mu, mu))
    km = np.zeros((n1, mu, mx))
    sm = np.zeros((n1, mu, mx))
    work = np.zeros((mw, mw))
    dw, dpi = np.zeros((n1, mw)), np.zeros((max(1, big_n), mx))
    dsig, dlam = np.zeros((n1, mg)), np.zeros((n1, mg))
    dg = np.zeros((n1, mg))
    res = np.zeros(4)
    status, it = 1, 0
    while True:
        r3 = _residuals(nx, nu, ng, a, b, bv, hh, hg, gg, ll, w, pi, lam, sig, r_d, r_e, r_g)
        comp, mu_now = 0.0, 0.0
        for k in range(n1):
            for e in range(ng[k]):
                comp = max(comp, sig[k, e] * lam[k, e])
                mu_now += sig[k, e] * lam[k, e]
        mu_now /= max(1, m_rows)
        res[0], res[1], res[2], res[3] = r3[0], r3[1], r3[2], comp
        if not np.all(np.isfinite(res)):
            status = 3
            break
        if res[0] <= tol[0] and res[1] <= tol[1] and res[2] <= tol[2] and res[3] <= tol[3]:
            status = 0
            break
        if it >= iter_max:
            status = 1
            break
        for k in range(n1):
            for e in range(ng[k]):
                dg[k, e] = lam[k, e] / sig[k, e]
        if not _factorise(nx, nu, ng, a, b, hh, gg, dg, pm, lm, km, sm, work):
            # before any step: the reduced Hessian is not definite; later: the barrier's
            # weights (up to 1e12 near the end) cost the factorisation its last pivots
            status = 3 if it == 0 else 2
            break
        p0 = work.copy()
        hw = r_d.copy()  # H w + h - G^T lambda: r_d without the dynamics' multipliers
        for k in range(big_n):
            for i in range(nx[k + 1]):
                for j in range(nx[k]):
                    hw[k, j] -= a[k, i, j] * pi[k, i]
                for j in range(nu[k]):
                    hw[k, nx[k] + j] -= b[k, i, j] * pi[k, i]
                hw[k + 1, i] += pi[k, i]
        # predictor: the affine direction (target sigma lambda = 0)
        r_c = sig * lam
        _direction(nx, nu, ng, a, b, gg, r_d, r_e, r_g, r_c, lam, sig, pi, hw, pm, lm, km, sm,
                   p0, dw, dpi, dsig, dlam)  # fmt: skip
        alpha = min(_max_step(ng, sig, dsig), _max_step(ng, lam, dlam))
        mu_aff = 0.0
        for k in range(n1):
            for e in range(ng[k]):
                mu_aff += (sig[k, e] + alpha * dsig[k, e]) * (lam[k, e] + alpha * dlam[k, e])
        mu_aff /= max(1, m_rows)
        centre = (mu_aff / mu_now) ** 3 if mu_now > 0.0 else 0.0
        # corrector: second-order term and centring, the same factorisation; the target no
        # lower than MU_FLOOR of the complementarity tolerance (below it the barrier's
        # weights only grow, until the factorisation loses its digits, while the
        # stationarity residual waits at its roundoff)
        target = max(centre * mu_now, MU_FLOOR * tol[3])
        for k in range(n1):
            for e in range(ng[k]):
                r_c[k, e] = sig[k, e] * lam[k, e] + dsig[k, e] * dlam[k, e] - target
        _direction(nx, nu, ng, a, b, gg, r_d, r_e, r_g, r_c, lam, sig, pi, hw, pm, lm, km, sm,
                   p0, dw, dpi, dsig, dlam)  # fmt: skip
        alpha = STEP_TO_BOUNDARY * min(_max_step(ng, sig, dsig), _max_step(ng, lam, dlam))
        alpha = min(alpha, 1.0)
        it += 1
        if alpha < 1e-12:
            status = 2
            break
        w += alpha * dw
        pi += alpha * dpi
        sig += alpha * dsig
        lam += alpha * dlam
    # back to the input's layout
    x = np.zeros(dims[0].sum())
    u = np.zeros(dims[1].sum())
    lam_lg = np.zeros(dims[4].sum())
    lam_ug = np.zeros(dims[4].sum())
    ix = iu = 0
    for k in range(n1):
        for i in range(dims[0, k]):
            x[ix + i] = w[k, i]
        for i in range(dims[1, k]):
            u[iu + i] = w[k, nx[k] + i]
        for e in range(ng[k]):
            side, j = src[k, e, 0], src[k, e, 1]
            if side == 0:
                lam_lg[g0 + j] += lam[k, e]
            elif side == 1:
                lam_ug[g0 + j] += lam[k, e]
        ix += dims[0, k]
        iu += dims[1, k]
        g0 += dims[4, k]
    return status, it, res, x, u, lam_lg, lam_ug
