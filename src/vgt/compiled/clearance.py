r"""Compiled member x obstacle clearances: the screen, and the curvature of weighted clearances.

The numpy reference is ``ChainModel._clearance`` and ``ChainModel.clearance_terms``
(``vgt.planning.physical.chain_model``, whose docstring states why the
screen is exact). Obstacles are packed by :func:`vgt.compiled.distance.pack_obstacles`
(``kinds`` (k,), ``params`` (k, P)); members are the moving ones
(``member_index`` (m, 2) joint indices, ``member_module`` (m,)).
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_terms import point_jacobians
from .distance import point_distance_core, point_distance_value, segment_distance_core

__all__ = ["clearance_world", "own_block", "pair_hessian", "screen_pairs"]


@jit
def _module_spheres(points, member_index, member_module, nodes):
    """Bounding sphere of each module's members: centres (n, 3), radii (n,).

    The centre is the midpoint of the module's base and top centres, the
    radius the distance to the farthest end of its members (a segment lies in
    every ball that holds its ends).
    """
    n = nodes.shape[0]
    centre = np.zeros((n, 3))
    for j in range(n):
        for i in range(3):
            below = nodes[j - 1, i] if j > 0 else 0.0
            centre[j, i] = 0.5 * (below + nodes[j, i])
    far = np.zeros(n)  # squared
    for e in range(member_index.shape[0]):
        j = member_module[e]
        for end in range(2):
            p = member_index[e, end]
            s = 0.0
            for i in range(3):
                s += (points[p, i] - centre[j, i]) ** 2
            if s > far[j]:
                far[j] = s
    return centre, np.sqrt(far)


@jit
def _near_modules(k, ob_centre, ob_radius, m_centre, m_rad, within, near):
    """Modules whose bounding sphere comes within ``within`` of obstacle ``k``'s; any of them."""
    any_near = False
    for j in range(m_centre.shape[0]):
        s = 0.0
        for i in range(3):
            s += (ob_centre[k, i] - m_centre[j, i]) ** 2
        near[j] = np.sqrt(s) - ob_radius[k] - m_rad[j] < within
        any_near = any_near or near[j]
    return any_near


@jit
def screen_pairs(
    points, member_index, member_module, nodes, kinds, params, ob_centre, ob_radius, within
):
    """The member x obstacle pairs closer than ``within``, measured exactly.

    Three screens, each a lower bound of a pair's distance, so only pairs
    that cannot come closer than ``within`` are dropped: whole modules
    (bounding spheres) against the obstacles' bounding spheres; then each
    member ``a``-``b`` by ``(d(a) + d(b) - |b - a|) / 2``, ``d`` the point
    distance of its ends (the signed distance is 1-Lipschitz; each joint is
    measured once per obstacle); then the exact segment distance.

    Returns
    -------
    pairs : int64 (r, 2)
        ``(obstacle, member)``, by obstacle then member.
    dist : (r,)
        Signed distance of each pair's segment to the obstacle surface.
    ga, gb : (r, 3)
        Its gradient w.r.t. the segment's two end points.
    """
    k_count = kinds.shape[0]
    m_count = member_index.shape[0]
    cap = k_count * m_count
    pairs = np.empty((cap, 2), dtype=np.int64)
    dist = np.empty(cap)
    ga = np.empty((cap, 3))
    gb = np.empty((cap, 3))
    if k_count == 0:
        return pairs, dist, ga, gb
    m_centre, m_rad = _module_spheres(points, member_index, member_module, nodes)
    near = np.zeros(nodes.shape[0], dtype=np.bool_)
    joint_d = np.empty(points.shape[0])
    g_a = np.zeros(3)
    g_b = np.zeros(3)
    r = 0
    for k in range(k_count):
        if not _near_modules(k, ob_centre, ob_radius, m_centre, m_rad, within, near):
            continue
        joint_d[:] = np.nan  # not measured yet
        for e in range(m_count):
            if not near[member_module[e]]:
                continue
            a, b = member_index[e, 0], member_index[e, 1]
            for p in (a, b):
                if joint_d[p] != joint_d[p]:
                    joint_d[p] = point_distance_value(kinds[k], params[k], points[p])
            length = 0.0
            for i in range(3):
                length += (points[b, i] - points[a, i]) ** 2
            if not 0.5 * (joint_d[a] + joint_d[b] - np.sqrt(length)) < within:
                continue
            d = segment_distance_core(kinds[k], params[k], points[a], points[b], g_a, g_b)
            if not d < within:
                continue
            pairs[r, 0] = k
            pairs[r, 1] = e
            dist[r] = d
            ga[r] = g_a
            gb[r] = g_b
            r += 1
    return pairs[:r], dist[:r], ga[:r], gb[:r]


@jit
def _distance_curvature(kind, params, c, h, out):
    """Symmetrised central-difference Hessian (3, 3) of the point distance at ``c``."""
    probe = np.zeros(3)
    gp = np.zeros(3)
    gm = np.zeros(3)
    for i in range(3):
        for m in range(3):
            probe[m] = c[m]
        probe[i] = c[i] + h
        point_distance_core(kind, params, probe, gp)
        probe[i] = c[i] - h
        point_distance_core(kind, params, probe, gm)
        for m in range(3):
            out[m, i] = (gp[m] - gm[m]) / (2.0 * h)
    for i in range(3):
        for m in range(i + 1, 3):
            v = 0.5 * (out[i, m] + out[m, i])
            out[i, m] = v
            out[m, i] = v


@jit
def _segment_hessian(kmat, t, s, grad):
    """Hessian (6, 6) w.r.t. the end points of ``min_t phi(a + t (b - a))``.

    The numpy twin is ``chain_model._segment_hessian``.
    """
    wts = np.zeros((3, 6))
    for i in range(3):
        wts[i, i] = 1.0 - t
        wts[i, 3 + i] = t
    h6 = wts.T @ kmat @ wts
    ks = kmat @ s
    ftt = 0.0
    ss = 0.0
    kmax = 0.0
    for i in range(3):
        ftt += s[i] * ks[i]
        ss += s[i] * s[i]
        for m in range(3):
            kmax = max(kmax, abs(kmat[i, m]))
    if 0.0 < t < 1.0 and ftt > 1e-12 * max(1.0, ss) * kmax:
        fzt = wts.T @ ks
        for i in range(3):
            fzt[i] -= grad[i]
            fzt[3 + i] += grad[i]
        for i in range(6):
            for m in range(6):
                h6[i, m] -= fzt[i] * fzt[m] / ftt
    return h6


@jit
def pair_hessian(a, b, ga, gb, kind, params, h):
    """Hessian (6, 6) of a member's distance w.r.t. its end points ``a``, ``b`` (3,) each.

    ``ga``, ``gb`` are the distance's gradients at the ends; the closest point
    ``c = a + t (b - a)`` takes ``t`` from their norms, the point distance's
    Hessian there central differences of step ``h`` (:func:`_segment_hessian`).
    """
    na = np.sqrt(ga[0] ** 2 + ga[1] ** 2 + ga[2] ** 2)
    nb = np.sqrt(gb[0] ** 2 + gb[1] ** 2 + gb[2] ** 2)
    t = nb / (na + nb) if na + nb > 0 else 0.5
    s = np.empty(3)
    c = np.empty(3)
    grad = np.empty(3)
    for i in range(3):
        s[i] = b[i] - a[i]
        c[i] = a[i] + t * s[i]
        grad[i] = ga[i] + gb[i]
    kmat = np.zeros((3, 3))
    _distance_curvature(kind, params, c, h, kmat)
    return _segment_hessian(kmat, t, s, grad)


@jit
def own_block(idx, mu, n, parent, d2g, d2h, local, blk):
    """``mu . d^2 p / dl_m^2`` (3, 3, symmetrised) of joint ``idx`` into ``blk``; returns ``m``.

    ``m`` is the joint's own module (-1, ``blk`` untouched: a frame vertex has none).
    """
    m = local[idx]
    if m < 0:
        return m
    base = 3 * (n + 1)
    node = (idx - base) % (3 * n) % 3
    is_h = idx >= base + 3 * n
    raw = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            v = 0.0
            for c in range(3):
                for d in range(3):
                    sec = d2h[m, a, node, d, b] if is_h else d2g[m, a, node, d, b]
                    v += mu[c] * parent[m, c, d] * sec
            raw[a, b] = v
    for a in range(3):
        for b in range(3):
            blk[a, b] = 0.5 * (raw[a, b] + raw[b, a])
    return m


@jit
def _own_block(hess, idx, mu, n, parent, d2g, d2h, local):
    """Add :func:`own_block` of joint ``idx`` to its module's block of ``hess`` (3n, 3n)."""
    blk = np.empty((3, 3))
    m = own_block(idx, mu, n, parent, d2g, d2h, local, blk)
    if m < 0:
        return
    for a in range(3):
        for b in range(3):
            hess[3 * m + a, 3 * m + b] += blk[a, b]


@jit
def clearance_world(
    points, ia, ib, obs, ga, gb, w, kinds, params, h, nodes, parent, w_pos, w_rot, dg, dh,
    d2g, d2h, level, local,
):  # fmt: skip
    """World part of the curvature of ``sum_e w_e d_e`` over the pairs ``e`` (3n, 3n).

    ``sum_e w_e J_c^T K_e J_c`` through the segment Hessian (closest point
    ``c = a + t (b - a)``, ``K_e`` the point distance's Hessian there by
    central differences of step ``h``), plus each end point's own-module
    second derivatives weighted by ``w_e g``. Also returns the end points'
    Jacobians (2r, 3, 3n) (pairs' ``a`` ends first), which the chain part of
    the curvature (:func:`~vgt.compiled.chain_terms.weighted_hessian`) needs.
    """
    n = nodes.shape[0]
    r = ia.shape[0]
    idx = np.concatenate((ia, ib))
    jab = point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    world = np.zeros((3 * n, 3 * n))
    mu = np.zeros(3)
    for q in range(2 * r):
        e = q % r
        grad = ga[e] if q < r else gb[e]
        for i in range(3):
            mu[i] = w[e] * grad[i]
        _own_block(world, idx[q], mu, n, parent, d2g, d2h, local)
    jz = np.zeros((6, 3 * n))
    for e in range(r):
        h6 = pair_hessian(points[ia[e]], points[ib[e]], ga[e], gb[e], kinds[obs[e]], params[obs[e]],
                          h)  # fmt: skip
        jz[:3] = jab[e]
        jz[3:] = jab[r + e]
        world += w[e] * (jz.T @ (h6 @ jz))
    return world, jab
