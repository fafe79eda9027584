r"""Compiled pieces of one iteration of the structured SQP (scaled units).

The numpy reference is :class:`vgt.planning.physical.structured_sqp.StructuredProblem`
(``objective``, ``constraints``, ``objective_value``, ``constraint_values``)
and :meth:`~vgt.planning.physical.structured_sqp.Linearisation.reference_kkt`;
the formulas and their units are documented there. Here each is one kernel
call on the arrays of a :class:`~vgt.planning.physical.chain_model.ChainPoint`:

- :func:`linearisation`: objective value, gradient and (optionally) Hessian,
  the tip rows, the inequality rows and their scaled Jacobians;
- :func:`merit_terms`: the objective value and the summed row violation of a
  trial point (values only);
- :func:`kkt_residual`: the KKT residual with given multipliers;
- :func:`convexify`: the QP Hessian made positive definite (candidates
  ``h``, ``h + 10^k s A^T A``, then ``+ tau I``) with a Cholesky test;
- :func:`pair_weights`: the previous QP's multipliers matched to the pairs
  measured now; :func:`min_norm_lstsq`: numpy's ``lstsq`` in a kernel;
- :func:`elastic_qp`: the matrices of the elastic QP step, for PIQP and quadprog;
- :func:`lagrangian_curvature`: the chain's part of the Lagrangian's Hessian
  (tip, normal and weighted clearance pairs) in one call;
- :func:`trust_box`, :func:`step_summary`, :func:`active_rows`: the small
  vector bookkeeping around one QP step.

Shapes: ``n`` modules, ``nv = 3 n`` scaled actuators ``y``, ``r`` measured
member x obstacle pairs, ``m_in = r`` (+1 with a hard normal row).
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_terms import tip_normal_terms, weighted_hessian
from .clearance import clearance_world

__all__ = [
    "active_rows",
    "convexify",
    "elastic_qp",
    "kkt_residual",
    "lagrangian_curvature",
    "linearisation",
    "merit_terms",
    "min_norm_lstsq",
    "pair_weights",
    "step_summary",
    "trust_box",
]


@jit
def _chord_value(chords, k):
    """``sum_i k_i |Ot_i|^2`` (length^2)."""
    val = 0.0
    for i in range(chords.shape[0]):
        val += k[i] * (chords[i, 0] ** 2 + chords[i, 1] ** 2 + chords[i, 2] ** 2)
    return val


@jit
def _secondary(x, start, width, length, chords, chord_jac, d2top, k, opts, normal, normal_jac, ng,
               g, h, mu_n, hessian):  # fmt: skip
    """Secondary objective: value returned, gradient into ``g``, Hessian into ``h``, ``mu_n``.

    ``opts``: (paper, normal weight, tie break). ``h`` is zeroed by the caller.
    """
    paper, nw, tie = opts[0] > 0.5, opts[1], opts[2]
    nv = x.shape[0]
    f = 0.0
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


@jit
def _chord_hessian(chords, chord_jac, d2top, k, factor, tie, h):
    """``h = factor * (block-diagonal chord Hessian) + tie * h`` on the diagonal blocks."""
    blk = np.empty((3, 3))
    for i in range(chords.shape[0]):
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += chord_jac[i, c, a] * chord_jac[i, c, b] + chords[i, c] * d2top[i, a, c, b]
                blk[a, b] = 2.0 * k[i] * s
        for a in range(3):
            for b in range(3):
                v = 0.5 * (blk[a, b] + blk[b, a])
                r, c = 3 * i + a, 3 * i + b
                h[r, c] = v * factor + tie * h[r, c]


@jit
def _reach_objective(f, tip, tip_jac, goal, width, length, reg, gn_beyond, g, h, mu_t, mu_n,
                     hessian):  # fmt: skip
    """The reach phase's ``1/2 |r|^2 + reg * f``: value returned, ``g``, ``h``, ``mu_*`` updated."""
    nv = g.shape[0]
    r = np.empty(3)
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


@jit
def linearisation(x, lower, start, scales, chords, chord_jac, d2top, k, opts, tip, tip_jac,
                  normal, normal_jac, ng, goal, clearance, clear_jac, hessian, exact,
                  hard):  # fmt: skip
    """Objective, gradient, Hessian, tip and inequality rows at one point (scaled units).

    ``scales``: (width, batten L, required clearance, normal cos, tie break,
    reach regularisation, Gauss-Newton-only distance); ``opts``: (paper,
    normal weight, tie break). ``hessian`` False: ``h`` is (0, 0).

    Returns ``f, g (nv,), h (nv, nv), c_eq (3 or 0,), j_eq (3 or 0, nv),
    c_in (m_in,), j_in (m_in, nv), y (nv,), mu_t (3,), mu_n (3,)``.
    """
    width, length, required, cos = scales[0], scales[1], scales[2], scales[3]
    nv = x.shape[0]
    g = np.empty(nv)
    h = np.zeros((nv, nv)) if hessian else np.zeros((0, 0))
    mu_t = np.zeros(3)
    mu_n = np.zeros(3)
    f = _secondary(x, start, width, length, chords, chord_jac, d2top, k, opts, normal,
                   normal_jac, ng, g, h, mu_n, hessian)  # fmt: skip
    if not exact:
        f = _reach_objective(f, tip, tip_jac, goal, width, length, scales[5], scales[6],
                             g, h, mu_t, mu_n, hessian)  # fmt: skip
    m_eq = 3 if exact else 0
    c_eq = np.empty(m_eq)
    j_eq = np.empty((m_eq, nv))
    sc = width / length
    for i in range(m_eq):
        c_eq[i] = (tip[i] - goal[i]) / length
        for c in range(nv):
            j_eq[i, c] = tip_jac[i, c] * sc
    r = clearance.shape[0]
    m_in = r + (1 if hard else 0)
    c_in = np.empty(m_in)
    j_in = np.empty((m_in, nv))
    for e in range(r):
        c_in[e] = (clearance[e] - required) / length
        for c in range(nv):
            j_in[e, c] = clear_jac[e, c] * sc
    if hard:
        c_in[r] = (normal[0] * ng[0] + normal[1] * ng[1] + normal[2] * ng[2]) - cos
        for c in range(nv):
            s = ng[0] * normal_jac[0, c] + ng[1] * normal_jac[1, c] + ng[2] * normal_jac[2, c]
            j_in[r, c] = s * width
    y = np.empty(nv)
    for c in range(nv):
        y[c] = (x[c] - lower[c]) / width
    return f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n


@jit
def merit_terms(x, start, scales, chords, k, opts, tip, normal, ng, goal, clearance, exact, hard):
    """``(f, violation)`` of a trial point: the objective value and the summed row violation.

    Arguments as :func:`linearisation` (values only).
    """
    width, length, required, cos = scales[0], scales[1], scales[2], scales[3]
    paper, nw, tie = opts[0] > 0.5, opts[1], opts[2]
    f = 0.0
    for c in range(x.shape[0]):
        dx = (x[c] - start[c]) / width
        f += dx * dx
    f *= 0.5
    if paper:
        f = _chord_value(chords, k) / (length * length) + tie * f
    dot = normal[0] * ng[0] + normal[1] * ng[1] + normal[2] * ng[2]
    if nw > 0.0:
        f += nw * (1.0 - dot)
    viol = 0.0
    rr = 0.0
    for i in range(3):
        ri = (tip[i] - goal[i]) / length
        rr += ri * ri
        if exact:
            viol += abs(ri)
    if not exact:
        f = 0.5 * rr + scales[5] * f
    for e in range(clearance.shape[0]):
        viol += max(-((clearance[e] - required) / length), 0.0)
    if hard:
        viol += max(-(dot - cos), 0.0)
    return f, viol


@jit
def _amax_abs(a):
    """``max |a|`` with NaN propagated (as numpy's), 0 for an empty array."""
    out = 0.0
    for v in a:
        if v != v:
            return v
        out = max(out, abs(v))
    return out


@jit
def kkt_residual(g, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol):
    """``(stationarity, primal, dual, complementarity, bound multipliers (nv,))``.

    The bound multipliers are recovered at the active bounds of ``clip(y, 0, 1)``
    (within ``tol``) from the sign of the reduced gradient ``g - J^T lambda``.
    """
    nv = g.shape[0]
    r = g.copy()
    for i in range(j_eq.shape[0]):
        for c in range(nv):
            r[c] -= j_eq[i, c] * lam_eq[i]
    rin = np.zeros(nv)
    for e in range(j_in.shape[0]):
        for c in range(nv):
            rin[c] += j_in[e, c] * lam_in[e]
    for c in range(nv):
        r[c] -= rin[c]
    primal = _amax_abs(c_eq)
    dual = 0.0
    comp = 0.0
    if c_in.shape[0]:
        lo_c, lo_l = c_in[0], lam_in[0]
        for e in range(c_in.shape[0]):
            lo_c = min(lo_c, c_in[e])
            lo_l = min(lo_l, lam_in[e])
            comp = max(comp, abs(lam_in[e] * c_in[e]))
        primal = max(primal, max(-lo_c, 0.0))
        dual = max(-lo_l, 0.0)
    mu = np.zeros(nv)
    stat = 0.0
    for c in range(nv):
        yc = min(max(y[c], 0.0), 1.0)
        if yc >= 1.0 - tol:
            at = max(-r[c], 0.0)
            mu[c] = 0.0 - at
            comp = max(comp, at * (1.0 - yc))
        elif yc <= tol:
            at = max(r[c], 0.0)
            mu[c] = at
            comp = max(comp, at * yc)
        stat = max(stat, abs(r[c] - mu[c]))
    return stat, primal, dual, comp, mu


@jit
def _factorises(m):
    """Whether LAPACK's Cholesky factorisation (``potrf``, lower triangle) of ``m`` succeeds."""
    try:
        np.linalg.cholesky(m)
    except Exception:  # numba's LinAlgError: not positive definite
        return False
    return True


@jit
def convexify(h, rows):
    """A positive definite QP Hessian from ``h`` (nv, nv) and the rows ``A`` (m, nv).

    The first of ``h``, ``h + 10^(k-1) s A^T A`` (k = 1..6, ``s = max(1, max |diag h|)``)
    that factorises; else the last of those plus ``tau I``, ``tau = 1e-8 s 10^j``
    (j = 0..19, the first that factorises, or j = 20).
    """
    nv = h.shape[0]
    scale = 1.0
    for c in range(nv):
        scale = max(scale, abs(h[c, c]))
    if _factorises(h):
        return h.copy()
    cand = h.copy()
    if rows.shape[0]:
        ata = rows.T @ rows
        for k in range(1, 7):
            f = (10.0 ** (k - 1)) * scale
            for a in range(nv):
                for b in range(nv):
                    cand[a, b] = h[a, b] + f * ata[a, b]
            if _factorises(cand):
                return cand
    base = np.empty(nv)
    for c in range(nv):
        base[c] = cand[c, c]
    tau = 1e-8 * scale
    for _ in range(20):
        for c in range(nv):
            cand[c, c] = base[c] + tau
        if _factorises(cand):
            return cand
        tau *= 10.0
    for c in range(nv):
        cand[c, c] = base[c] + tau
    return cand


@jit
def pair_weights(prev_pairs, lam_in, pairs):
    """``-lambda`` of the previous QP's row for each pair of ``pairs`` (r, 2), zero if new.

    ``prev_pairs`` (p, 2) are the ``(obstacle, member)`` pairs of ``lam_in``'s first
    ``p`` rows (unique).
    """
    r = pairs.shape[0]
    out = np.zeros(r)
    m = min(prev_pairs.shape[0], lam_in.shape[0])
    for e in range(r):
        for q in range(m):
            if prev_pairs[q, 0] == pairs[e, 0] and prev_pairs[q, 1] == pairs[e, 1]:
                out[e] = -lam_in[q]
                break
    return out


@jit
def min_norm_lstsq(a, b):
    """Minimum-norm least-squares solution of ``a z = b`` (LAPACK ``gelsd``, numpy's cutoff).

    Singular values below ``eps * max(a.shape)`` times the largest are dropped,
    as :func:`numpy.linalg.lstsq` with ``rcond=None``.
    """
    rcond = np.finfo(np.float64).eps * max(a.shape[0], a.shape[1])
    return np.linalg.lstsq(a, b, rcond=rcond)[0]


@jit
def elastic_qp(h, g, j_eq, c_eq, j_in, c_in, lo, hi, penalty, for_quadprog):
    """The elastic QP of the structured SQP's step in the solvers' forms.

    Variables ``(d (nv,), s (1 if m_in else 0), p (m_eq,), q (m_eq,))``:
    minimise ``1/2 d^T h d + g^T d + 1/2 |(s, p, q)|^2 + penalty * sum (s, p, q)``
    with ``J_eq d + p - q = -c_eq``, ``J_in d + s >= -c_in``, ``lo <= d <= hi``,
    ``0 <= s, p, q <= 1e6``.

    Returns ``P (nt, nt), q, lb, ub (nt,), A (m_eq, nt), G (m_in, nt)`` (PIQP's
    ``A x = -c_eq``, ``G x <= c_in``) and, with ``for_quadprog``, quadprog's
    ``C^T`` (m_eq + m_in + 2 nt, nt) and ``b``: the negated ``A`` and ``G``
    rows, then the lower and upper variable bounds (``C^T x >= b``); else
    those two are empty.
    """
    nv, m_eq, m_in = g.shape[0], c_eq.shape[0], c_in.shape[0]
    ns = (1 if m_in else 0) + 2 * m_eq
    nt = nv + ns
    k = nv + (1 if m_in else 0)  # first tip slack
    P = np.zeros((nt, nt))
    q = np.zeros(nt)
    lb = np.zeros(nt)
    ub = np.full(nt, 1e6)
    for a in range(nv):
        for b in range(nv):
            P[a, b] = h[a, b]
        q[a], lb[a], ub[a] = g[a], lo[a], hi[a]
    for a in range(nv, nt):
        P[a, a] = 1.0
        q[a] = penalty
    A = np.zeros((m_eq, nt))
    for i in range(m_eq):
        for c in range(nv):
            A[i, c] = j_eq[i, c]
        A[i, k + i] = 1.0
        A[i, k + m_eq + i] = -1.0
    G = np.zeros((m_in, nt))
    for e in range(m_in):
        for c in range(nv):
            G[e, c] = -j_in[e, c]
        G[e, nv] = -1.0
    rows = m_eq + m_in + 2 * nt if for_quadprog else 0
    ct = np.zeros((rows, nt))
    cb = np.zeros(rows)
    if for_quadprog:
        for i in range(m_eq):
            ct[i] = -A[i]
            cb[i] = c_eq[i]
        for e in range(m_in):
            ct[m_eq + e] = -G[e]
            cb[m_eq + e] = -c_in[e]
        base = m_eq + m_in
        for a in range(nt):
            ct[base + a, a] = 1.0
            cb[base + a] = lb[a]
            ct[base + nt + a, a] = -1.0
            cb[base + nt + a] = -ub[a]
    return P, q, lb, ub, A, G, ct, cb


@jit
def _selected_pairs(weights):
    """Indices of the pairs whose weight counts: ``|w| > 1e-9 max |w|`` (none if all zero)."""
    scale = 0.0
    for v in weights:
        scale = max(scale, abs(v))
    sel = np.empty(weights.shape[0], dtype=np.int64)
    r = 0
    if scale > 0:
        for e in range(weights.shape[0]):
            if abs(weights[e]) > 1e-9 * scale:
                sel[r] = e
                r += 1
    return sel[:r]


@jit
def lagrangian_curvature(mu_t, mu_n, weights, pairs, members, points, pair_ga, pair_gb, kinds,
                         params, fd_step, tip, tip_jac, normal, normal_jac, omega, nodes, parent,
                         w_pos, w_rot, dg, dh, d2g, d2h, level, local, d2top,
                         domega):  # fmt: skip
    """Hessian (3n, 3n) w.r.t. ``x`` of ``mu_t . tip + mu_n . n_t + sum_e w_e d_e``.

    The chain part (:func:`~vgt.compiled.chain_terms.weighted_hessian` with the
    tip, the normal and both end points of each weighted pair) plus the world
    part of the pairs (:func:`~vgt.compiled.clearance.clearance_world`), as
    ``CompiledChainModel.weighted_hessian(pt, mu_t, mu_n, second, extra) + world``
    with ``extra, world = CompiledChainModel.clearance_terms(pt, weights)``.
    ``pairs`` (r, 2) are ``(obstacle, member)``, ``members`` (M, 2) the
    members' joint indices; the rest are the point's arrays.
    """
    n = nodes.shape[0]
    n3 = 3 * n
    sel = _selected_pairs(weights)
    r = sel.shape[0]
    with_tip = mu_t[0] != 0.0 or mu_t[1] != 0.0 or mu_t[2] != 0.0
    with_normal = mu_n[0] != 0.0 or mu_n[1] != 0.0 or mu_n[2] != 0.0
    count = int(with_tip) + int(with_normal) + 2 * r
    if count == 0:
        return np.zeros((n3, n3))
    ia = np.empty(r, dtype=np.int64)
    ib = np.empty(r, dtype=np.int64)
    obs = np.empty(r, dtype=np.int64)
    ga = np.empty((r, 3))
    gb = np.empty((r, 3))
    w = np.empty(r)
    for q in range(r):
        e = sel[q]
        ia[q] = members[pairs[e, 1], 0]
        ib[q] = members[pairs[e, 1], 1]
        obs[q] = pairs[e, 0]
        ga[q] = pair_ga[e]
        gb[q] = pair_gb[e]
        w[q] = weights[e]
    jacs, pts, is_dir, levels, mus, t = tip_normal_terms(
        count, n, tip, tip_jac, mu_t, normal, normal_jac, mu_n
    )
    if r:
        world, jab = clearance_world(points, ia, ib, obs, ga, gb, w, kinds, params, fd_step, nodes,
                                     parent, w_pos, w_rot, dg, dh, d2g, d2h, level,
                                     local)  # fmt: skip
    else:
        world, jab = np.zeros((n3, n3)), np.zeros((0, 3, n3))
    for q in range(2 * r):
        e = q % r
        idx = ia[e] if q < r else ib[e]
        jacs[t + q] = jab[q]
        pts[t + q] = points[idx]
        levels[t + q] = level[idx]
        for i in range(3):
            mus[t + q, i] = w[e] * (ga[e, i] if q < r else gb[e, i])
    hess = weighted_hessian(omega, nodes, parent, d2top, domega, jacs, pts, is_dir, levels, mus)
    return hess + world


@jit
def trust_box(y, radius):
    """Bounds ``lo = max(-y, -radius)``, ``hi = min(1 - y, radius)`` (nv,) of the step."""
    nv = y.shape[0]
    lo = np.empty(nv)
    hi = np.empty(nv)
    for c in range(nv):
        lo[c] = max(-y[c], -radius)
        hi[c] = min(1.0 - y[c], radius)
    return lo, hi


@jit
def step_summary(g, d, lam_eq, lam_in):
    """``(max |d|, max |lambda| (0 if none), g . d)``."""
    a, b = _amax_abs(lam_eq), _amax_abs(lam_in)
    lam = a if (a != a or a >= b) else b  # a NaN wins, as in numpy's max
    if b != b:
        lam = b
    gd = 0.0
    for c in range(d.shape[0]):
        gd += g[c] * d[c]
    return _amax_abs(d), lam, gd


@jit
def active_rows(j_eq, j_in, weights, with_normal):
    """The rows (m, nv) of the convexification: tip rows, pairs of negative weight, normal.

    ``weights`` (r,) are the pairs' (``j_in``'s first ``r`` rows); ``with_normal``:
    ``j_in``'s last row too.
    """
    r = weights.shape[0]
    take = np.zeros(j_in.shape[0], dtype=np.bool_)
    for e in range(r):
        take[e] = weights[e] < 0.0
    if with_normal:
        take[j_in.shape[0] - 1] = True
    m = j_eq.shape[0] + int(take.sum())
    rows = np.empty((m, j_eq.shape[1]))
    q = 0
    for i in range(j_eq.shape[0]):
        rows[q] = j_eq[i]
        q += 1
    for e in range(j_in.shape[0]):
        if take[e]:
            rows[q] = j_in[e]
            q += 1
    return rows
