r"""Compiled chain terms of the structured planner: Jacobian rows and weighted Hessians.

The numpy reference is ``vgt.planning.physical.chain_model.ChainModel``
(its docstring derives every formula). Joint indices follow
:func:`vgt.truss.world_joints`: ``3 (n + 1)`` frame vertices, then the ``3 n``
middle joints ``G``, then the ``3 n`` top-half joints ``H``. Each joint has a
*level* (modules ``j < level`` carry it rigidly) and a *local* module (-1:
none) whose own actuators move it through its face angles.

Shapes: ``n`` modules, ``3 n`` actuators; a module's rates are world-frame
``w_pos[j]`` (velocity of ``O_{j+1}`` per unit rate of actuator ``k``, column
``k``) and ``w_rot[j]`` (angular velocity), each (n, 3, 3).
"""

from __future__ import annotations

import numpy as np

from ._numba import jit

__all__ = [
    "diagonal_block",
    "frame_rates",
    "pair_rows",
    "point_jacobians",
    "term_sums",
    "tip_normal_jacobians",
    "tip_normal_terms",
    "weighted_hessian",
]


@jit
def frame_rates(parent, dtop, om_loc):
    """World rates ``w_pos = R_{j} dOt_j``, ``w_rot = R_j omega_j``, each (n, 3, 3)."""
    n = parent.shape[0]
    w_pos = np.zeros((n, 3, 3))
    w_rot = np.zeros((n, 3, 3))
    for j in range(n):
        for i in range(3):
            for k in range(3):
                sp = 0.0
                sr = 0.0
                for m in range(3):
                    sp += parent[j, i, m] * dtop[j, m, k]
                    sr += parent[j, i, m] * om_loc[j, m, k]
                w_pos[j, i, k] = sp
                w_rot[j, i, k] = sr
    return w_pos, w_rot


@jit
def tip_normal_jacobians(w_pos, w_rot, nodes, tip, normal):
    """``(tip_jacobian, omega, normal_jacobian)``, each (3, 3n).

    ``d tip / d l_jk = v_jk + omega_jk x (tip - O_{j+1})``, ``d n / d l_jk = omega_jk x n``.
    """
    n = nodes.shape[0]
    jt = np.zeros((3, 3 * n))
    om = np.zeros((3, 3 * n))
    jn = np.zeros((3, 3 * n))
    for j in range(n):
        l0 = tip[0] - nodes[j, 0]
        l1 = tip[1] - nodes[j, 1]
        l2 = tip[2] - nodes[j, 2]
        for k in range(3):
            c = 3 * j + k
            w0, w1, w2 = w_rot[j, 0, k], w_rot[j, 1, k], w_rot[j, 2, k]
            om[0, c], om[1, c], om[2, c] = w0, w1, w2
            jt[0, c] = w_pos[j, 0, k] + w1 * l2 - w2 * l1
            jt[1, c] = w_pos[j, 1, k] + w2 * l0 - w0 * l2
            jt[2, c] = w_pos[j, 2, k] + w0 * l1 - w1 * l0
            jn[0, c] = w1 * normal[2] - w2 * normal[1]
            jn[1, c] = w2 * normal[0] - w0 * normal[2]
            jn[2, c] = w0 * normal[1] - w1 * normal[0]
    return jt, om, jn


@jit
def _local_rate(idx, module, n, parent, dg, dh, out):
    """World ``d p / d l_module`` (3, 3) of middle joint ``idx`` into ``out``."""
    base = 3 * (n + 1)
    node = (idx - base) % (3 * n) % 3
    is_h = idx >= base + 3 * n
    for i in range(3):
        for k in range(3):
            s = 0.0
            for m in range(3):
                d = dh[module, node, m, k] if is_h else dg[module, node, m, k]
                s += parent[module, i, m] * d
            out[i, k] = s


@jit
def _add_point_row(row, p, grad, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local, wl):
    """``row += grad . d p / d x`` for joint ``idx`` at ``p`` (row (3n,), ``wl`` scratch (3, 3))."""
    n = nodes.shape[0]
    g0, g1, g2 = grad[0], grad[1], grad[2]
    for j in range(level[idx]):
        l0 = p[0] - nodes[j, 0]
        l1 = p[1] - nodes[j, 1]
        l2 = p[2] - nodes[j, 2]
        # grad . (v + w x lever) = grad . v + w . (lever x grad)
        x0 = l1 * g2 - l2 * g1
        x1 = l2 * g0 - l0 * g2
        x2 = l0 * g1 - l1 * g0
        for k in range(3):
            row[3 * j + k] += (
                g0 * w_pos[j, 0, k]
                + g1 * w_pos[j, 1, k]
                + g2 * w_pos[j, 2, k]
                + x0 * w_rot[j, 0, k]
                + x1 * w_rot[j, 1, k]
                + x2 * w_rot[j, 2, k]
            )
    m = local[idx]
    if m >= 0:
        _local_rate(idx, m, n, parent, dg, dh, wl)
        for k in range(3):
            row[3 * m + k] += g0 * wl[0, k] + g1 * wl[1, k] + g2 * wl[2, k]


@jit
def pair_rows(points, ia, ga, ib, gb, nodes, parent, w_pos, w_rot, dg, dh, level, local):
    """Clearance Jacobian rows (r, 3n): ``ga_r . d p_ia / dx + gb_r . d p_ib / dx``."""
    n = nodes.shape[0]
    r = ia.shape[0]
    rows = np.zeros((r, 3 * n))
    wl = np.zeros((3, 3))
    for e in range(r):
        a, b = ia[e], ib[e]
        _add_point_row(
            rows[e], points[a], ga[e], a, nodes, parent, w_pos, w_rot, dg, dh, level, local, wl
        )
        _add_point_row(
            rows[e], points[b], gb[e], b, nodes, parent, w_pos, w_rot, dg, dh, level, local, wl
        )
    return rows


@jit
def point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local):
    """Full Jacobians (r, 3, 3n) of the joints ``idx`` (r,)."""
    n = nodes.shape[0]
    r = idx.shape[0]
    jac = np.zeros((r, 3, 3 * n))
    wl = np.zeros((3, 3))
    for q in range(r):
        p = idx[q]
        for j in range(level[p]):
            l0 = points[p, 0] - nodes[j, 0]
            l1 = points[p, 1] - nodes[j, 1]
            l2 = points[p, 2] - nodes[j, 2]
            for k in range(3):
                w0, w1, w2 = w_rot[j, 0, k], w_rot[j, 1, k], w_rot[j, 2, k]
                c = 3 * j + k
                jac[q, 0, c] = w_pos[j, 0, k] + w1 * l2 - w2 * l1
                jac[q, 1, c] = w_pos[j, 1, k] + w2 * l0 - w0 * l2
                jac[q, 2, c] = w_pos[j, 2, k] + w0 * l1 - w1 * l0
        m = local[p]
        if m >= 0:
            _local_rate(p, m, n, parent, dg, dh, wl)
            for i in range(3):
                for k in range(3):
                    jac[q, i, 3 * m + k] += wl[i, k]
    return jac


@jit
def term_sums(omega, nodes, jacs, pts, is_dir, levels, mus):
    """``c`` (3, 3n) and the per-module sums ``m_d2``, ``q`` (n, 3) and ``mm`` (n, 3, 3)."""
    n = nodes.shape[0]
    c = np.zeros((3, 3 * n))
    m_d2 = np.zeros((n, 3))
    q = np.zeros((n, 3))
    mm = np.zeros((n, 3, 3))
    for t in range(jacs.shape[0]):
        u0, u1, u2 = mus[t, 0], mus[t, 1], mus[t, 2]
        for col in range(3 * n):
            a0, a1, a2 = jacs[t, 0, col], jacs[t, 1, col], jacs[t, 2, col]
            c[0, col] += a1 * u2 - a2 * u1
            c[1, col] += a2 * u0 - a0 * u2
            c[2, col] += a0 * u1 - a1 * u0
        for j in range(min(levels[t], n)):
            if is_dir[t]:
                l0, l1, l2 = pts[t, 0], pts[t, 1], pts[t, 2]
            else:
                l0 = pts[t, 0] - nodes[j, 0]
                l1 = pts[t, 1] - nodes[j, 1]
                l2 = pts[t, 2] - nodes[j, 2]
                m_d2[j, 0] += u0
                m_d2[j, 1] += u1
                m_d2[j, 2] += u2
            q[j, 0] += l1 * u2 - l2 * u1
            q[j, 1] += l2 * u0 - l0 * u2
            q[j, 2] += l0 * u1 - l1 * u0
            lv = (l0, l1, l2)
            uv = (u0, u1, u2)
            for i in range(3):
                for k in range(3):
                    mm[j, i, k] += uv[i] * lv[k]
    return c, m_d2, q, mm


@jit
def tip_normal_terms(count, n, tip, tip_jac, mu_t, normal, normal_jac, mu_n):
    """Term arrays of :func:`weighted_hessian` for ``count`` terms, the first rows filled.

    The tip (if ``mu_t`` is not zero), then the normal (if ``mu_n`` is not
    zero) are written; the caller fills the rest from the returned index ``t``.

    Returns
    -------
    jacs (count, 3, 3n), pts (count, 3), is_dir (count,), levels (count,), mus (count, 3), t
    """
    jacs = np.empty((count, 3, 3 * n))
    pts = np.empty((count, 3))
    is_dir = np.zeros(count, dtype=np.bool_)
    levels = np.full(count, n, dtype=np.int64)
    mus = np.empty((count, 3))
    t = 0
    if mu_t[0] != 0.0 or mu_t[1] != 0.0 or mu_t[2] != 0.0:
        jacs[t], pts[t], mus[t] = tip_jac, tip, mu_t
        t += 1
    if mu_n[0] != 0.0 or mu_n[1] != 0.0 or mu_n[2] != 0.0:
        jacs[t], pts[t], mus[t] = normal_jac, normal, mu_n
        is_dir[t] = True
        t += 1
    return jacs, pts, is_dir, levels, mus, t


@jit
def diagonal_block(j, omega, parent, d2top, domega, m_d2, q, mm, out):
    """Module ``j``'s own block (3, 3) of :func:`weighted_hessian`, into ``out`` (not symmetrised).

    ``m_d2``, ``q``, ``mm`` are :func:`term_sums`' per-module sums.
    """
    tr = mm[j, 0, 0] + mm[j, 1, 1] + mm[j, 2, 2]
    for a in range(3):
        for b in range(3):
            v = 0.0
            for i in range(3):
                wd2 = 0.0
                wdo = 0.0
                for m in range(3):
                    wd2 += parent[j, i, m] * d2top[j, a, m, b]
                    wdo += parent[j, i, m] * domega[j, a, m, b]
                v += wd2 * m_d2[j, i] + wdo * q[j, i]
                oa = omega[i, 3 * j + a]
                v -= tr * oa * omega[i, 3 * j + b]
                for k in range(3):
                    v += oa * mm[j, i, k] * omega[k, 3 * j + b]
            out[a, b] = v


@jit
def weighted_hessian(omega, nodes, parent, d2top, domega, jacs, pts, is_dir, levels, mus):
    """Hessian (3n, 3n) of ``sum_t mu_t . F_t`` over weighted terms ``F_t``.

    Each term ``t`` is a point carried by the modules ``j < levels[t]``
    (``is_dir`` False: lever ``pts[t] - O_{j+1}``, e.g. the tip) or a
    direction turned by them (``is_dir`` True: lever ``pts[t]`` itself, e.g.
    the end-plate normal), with Jacobian ``jacs[t]`` (3, 3n) and weight
    ``mus[t]`` (3,). Same formula as ``ChainModel.weighted_hessian``; a
    point's own-module second derivatives (middle joints) are not included.
    """
    n = nodes.shape[0]
    c, m_d2, q, mm = term_sums(omega, nodes, jacs, pts, is_dir, levels, mus)
    n3 = 3 * n
    hess = np.zeros((n3, n3))
    for r in range(n3):
        for s in range((r // 3 + 1) * 3, n3):
            v = omega[0, r] * c[0, s] + omega[1, r] * c[1, s] + omega[2, r] * c[2, s]
            hess[r, s] = v
            hess[s, r] = v
    blk = np.empty((3, 3))
    for j in range(n):
        diagonal_block(j, omega, parent, d2top, domega, m_d2, q, mm, blk)
        for a in range(3):
            for b in range(3):
                hess[3 * j + a, 3 * j + b] += blk[a, b]
    for r in range(n3):
        for s in range(r + 1, n3):
            v = 0.5 * (hess[r, s] + hess[s, r])
            hess[r, s] = v
            hess[s, r] = v
    return hess
