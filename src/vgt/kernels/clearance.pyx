# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Member x obstacle clearances: the screen, and the curvature of weighted clearances.

Imports nothing from ``vgt`` (the bottom layer, below the core).

The numpy reference is the tests' ``ChainModel._clearance`` and
``ChainModel.clearance_terms`` (tests/support/chain_model_oracle.py, whose
docstring states why the screen is exact). Obstacles are packed as ``vgt.kernels.distance`` takes them
(``kinds`` int64 (k,), ``params`` (k, PARAM_SIZE)); members are the moving
ones (``member_index`` int64 (m, 2) joint indices, ``member_module`` (m,)).
Joints, levels and module rates as in ``vgt.kernels.chain_terms``.

The distances are ``vgt.kernels.distance``'s cores; the small matrix products
are BLAS calls (scipy's ``cython_blas``), as numpy's ``@`` makes them.
"""

import numpy as np

from libc.math cimport INFINITY, NAN, fabs, sqrt
from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc
from scipy.linalg.cython_blas cimport dgemm, dgemv

from .chain_terms cimport _check_indices, _check_rates, _point_jacobians
from .distance cimport _check_packed, _check_rows, _point, _segment
from .self_clearance cimport _segments


# ------------------------------------------------------- the products, as numpy's @ makes them
cdef inline void _mm(const double* x, bint x_f, int m, int k, const double* y, bint y_f, int n,
                     double* out) noexcept nogil:
    """``out (m, n) C = x (m, k) @ y (k, n)``; ``x_f``/``y_f``: the operand is F-ordered.

    One dgemm call, as ``x @ y`` (m, n > 1) into a C array.
    """
    cdef char ta = c't' if y_f else c'n'
    cdef char tb = c't' if x_f else c'n'
    cdef int lda = k if y_f else n
    cdef int ldb = m if x_f else k
    cdef int ldc = n
    cdef double one = 1.0, zero = 0.0
    dgemm(&ta, &tb, &n, &m, &k, &one, <double*>y, &lda, <double*>x, &ldb, &zero, out, &ldc)


cdef inline void _mv(const double* a, bint a_f, int rows, int cols, const double* v,
                     double* out) noexcept nogil:
    """``out (rows,) = a (rows, cols) @ v``, one dgemv call (F or C ``a``)."""
    cdef char tr
    cdef int m, n, lda, inc = 1
    cdef double one = 1.0, zero = 0.0
    if a_f:
        tr = c'n'; m = rows; n = cols; lda = rows
    else:
        tr = c't'; m = cols; n = rows; lda = cols
    dgemv(&tr, &m, &n, &one, <double*>a, &lda, <double*>v, &inc, &zero, out, &inc)


# ---------------------------------------------------------------------------- screen
cdef void _module_spheres(const double[:, ::1] points, const int64_t[:, ::1] member_index,
                          const int64_t[::1] member_module, const double[:, ::1] nodes,
                          double* centre, double* rad) noexcept nogil:
    """Bounding sphere of each module's members: centres (n, 3) row-major, radii (n,).

    The centre is the midpoint of the module's base and top centres, the
    radius the distance to the farthest end of its members (a segment lies in
    every ball that holds its ends).
    """
    cdef Py_ssize_t n = nodes.shape[0], j, i, e, end
    cdef int64_t p
    cdef double below, s, d
    for j in range(n):
        for i in range(3):
            below = nodes[j - 1, i] if j > 0 else 0.0
            centre[3 * j + i] = 0.5 * (below + nodes[j, i])
        rad[j] = 0.0  # squared until the end
    for e in range(member_index.shape[0]):
        j = member_module[e]
        for end in range(2):
            p = member_index[e, end]
            s = 0.0
            for i in range(3):
                d = points[p, i] - centre[3 * j + i]
                s += d * d
            if s > rad[j]:
                rad[j] = s
    for j in range(n):
        rad[j] = sqrt(rad[j])


cdef bint _near_modules(Py_ssize_t k, const double[:, ::1] ob_centre,
                        const double[::1] ob_radius, const double* m_centre,
                        const double* m_rad, Py_ssize_t n, double within,
                        unsigned char* near) noexcept nogil:
    """Modules whose bounding sphere comes within ``within`` of obstacle ``k``'s; any of them."""
    cdef bint any_near = False
    cdef Py_ssize_t j, i
    cdef double s, d
    for j in range(n):
        s = 0.0
        for i in range(3):
            d = ob_centre[k, i] - m_centre[3 * j + i]
            s += d * d
        near[j] = sqrt(s) - ob_radius[k] - m_rad[j] < within
        any_near = any_near or near[j]
    return any_near


cdef Py_ssize_t _screen_pairs(const double[:, ::1] points, const int64_t[:, ::1] member_index,
                              const int64_t[::1] member_module, const double[:, ::1] nodes,
                              const int64_t[::1] kinds, const double[:, ::1] params,
                              const double[:, ::1] ob_centre, const double[::1] ob_radius,
                              double within, int64_t[:, ::1] pairs, double[::1] dist,
                              double[:, ::1] ga, double[:, ::1] gb) except -1:
    cdef Py_ssize_t k_count = kinds.shape[0], m_count = member_index.shape[0]
    cdef Py_ssize_t n = nodes.shape[0], r = 0, k, e, i, end
    if k_count == 0:
        return 0
    cdef Py_ssize_t n_joints = points.shape[0]
    # scratch: module centres (n, 3), radii (n,), joint distances (J,), near flags (n,)
    cdef double* work = <double*>malloc((4 * n + n_joints) * sizeof(double) + n)
    if work == NULL:
        raise MemoryError()
    cdef double* m_centre = work
    cdef double* m_rad = work + 3 * n
    cdef double* joint_d = work + 4 * n
    cdef unsigned char* near = <unsigned char*>(work + 4 * n + n_joints)
    cdef double g[3]
    cdef double t, d, length, dd
    cdef int64_t a, b, p
    with nogil:
        _module_spheres(points, member_index, member_module, nodes, m_centre, m_rad)
        for k in range(k_count):
            if not _near_modules(k, ob_centre, ob_radius, m_centre, m_rad, n, within, near):
                continue
            for i in range(n_joints):
                joint_d[i] = NAN  # not measured yet
            for e in range(m_count):
                if not near[member_module[e]]:
                    continue
                a = member_index[e, 0]
                b = member_index[e, 1]
                for end in range(2):
                    p = a if end == 0 else b
                    if joint_d[p] != joint_d[p]:
                        joint_d[p] = _point(kinds[k], &params[k, 0], &points[p, 0], g)
                length = 0.0
                for i in range(3):
                    dd = points[b, i] - points[a, i]
                    length += dd * dd
                if not 0.5 * (joint_d[a] + joint_d[b] - sqrt(length)) < within:
                    continue
                d = _segment(kinds[k], &params[k, 0], &points[a, 0], &points[b, 0], g, &t)
                if not d < within:
                    continue
                pairs[r, 0] = k
                pairs[r, 1] = e
                dist[r] = d
                for i in range(3):
                    ga[r, i] = (1.0 - t) * g[i]
                    gb[r, i] = t * g[i]
                r += 1
    free(work)
    return r


# ------------------------------------------------------------------------- curvature
cdef void _distance_curvature(int64_t kind, const double* par, const double* c, double h,
                              double* out) noexcept nogil:
    """Symmetrised central-difference Hessian (3 x 3) of the point distance at ``c``."""
    cdef double probe[3]
    cdef double gp[3]
    cdef double gm[3]
    cdef int i, m
    cdef double v
    for i in range(3):
        for m in range(3):
            probe[m] = c[m]
        probe[i] = c[i] + h
        _point(kind, par, probe, gp)
        probe[i] = c[i] - h
        _point(kind, par, probe, gm)
        for m in range(3):
            out[3 * m + i] = (gp[m] - gm[m]) / (2.0 * h)
    for i in range(3):
        for m in range(i + 1, 3):
            v = 0.5 * (out[3 * i + m] + out[3 * m + i])
            out[3 * i + m] = v
            out[3 * m + i] = v


cdef void _segment_hessian(const double* kmat, double t, const double* s, const double* grad,
                           double* h6) noexcept nogil:
    """Hessian (6 x 6) w.r.t. the end points of ``min_t phi(a + t (b - a))``.

    The numpy twin is the tests' ``_segment_hessian`` (tests/support/chain_model_oracle.py).
    """
    cdef double wts[18]  # (3, 6), C order
    cdef double tk[18]  # wts^T @ kmat, (6, 3)
    cdef double ks[3]
    cdef double fzt[6]
    cdef int i, m
    for i in range(18):
        wts[i] = 0.0
    for i in range(3):
        wts[6 * i + i] = 1.0 - t
        wts[6 * i + 3 + i] = t
    # wts.T is the F-ordered (6, 3) view of wts
    _mm(wts, True, 6, 3, kmat, False, 3, tk)
    _mm(tk, False, 6, 3, wts, False, 6, h6)
    _mv(kmat, False, 3, 3, s, ks)
    cdef double ftt = 0.0, ss = 0.0, kmax = 0.0
    for i in range(3):
        ftt += s[i] * ks[i]
        ss += s[i] * s[i]
        for m in range(3):
            kmax = max(kmax, fabs(kmat[3 * i + m]))
    if 0.0 < t < 1.0 and ftt > 1e-12 * max(1.0, ss) * kmax:
        _mv(wts, True, 6, 3, ks, fzt)
        for i in range(3):
            fzt[i] -= grad[i]
            fzt[3 + i] += grad[i]
        for i in range(6):
            for m in range(6):
                h6[6 * i + m] -= fzt[i] * fzt[m] / ftt


cdef void _pair_hessian(const double* a, const double* b, const double* ga, const double* gb,
                        int64_t kind, const double* par, double h, double* h6) noexcept nogil:
    cdef double na = sqrt(ga[0] * ga[0] + ga[1] * ga[1] + ga[2] * ga[2])
    cdef double nb = sqrt(gb[0] * gb[0] + gb[1] * gb[1] + gb[2] * gb[2])
    cdef double t = nb / (na + nb) if na + nb > 0 else 0.5
    cdef double s[3]
    cdef double c[3]
    cdef double grad[3]
    cdef double kmat[9]
    cdef int i
    for i in range(3):
        s[i] = b[i] - a[i]
        c[i] = a[i] + t * s[i]
        grad[i] = ga[i] + gb[i]
    _distance_curvature(kind, par, c, h, kmat)
    _segment_hessian(kmat, t, s, grad, h6)


cdef int64_t _own_block(int64_t idx, const double* mu, Py_ssize_t n,
                        const double[:, :, ::1] parent, const double[:, :, :, :, ::1] d2g,
                        const double[:, :, :, :, ::1] d2h, const int64_t[::1] local,
                        double* blk) noexcept nogil:
    cdef int64_t m = local[idx]
    if m < 0:
        return m
    cdef int64_t base = 3 * (n + 1)
    cdef int64_t node = (idx - base) % (3 * n) % 3
    cdef bint is_h = idx >= base + 3 * n
    cdef double raw[9]
    cdef int a, b, c, d
    cdef double v, sec
    for a in range(3):
        for b in range(3):
            v = 0.0
            for c in range(3):
                for d in range(3):
                    sec = d2h[m, a, node, d, b] if is_h else d2g[m, a, node, d, b]
                    v += mu[c] * parent[m, c, d] * sec
            raw[3 * a + b] = v
    for a in range(3):
        for b in range(3):
            blk[3 * a + b] = 0.5 * (raw[3 * a + b] + raw[3 * b + a])
    return m


cdef void _add_sandwich(const double* hk, int k, double[:, ::1] jz, double[:, ::1] hz,
                        double[:, ::1] term, double we, double[:, ::1] world) noexcept nogil:
    """``world += we (jz^T @ (hk @ jz))``, ``hk`` (k, k), ``jz`` (k, n3), ``world`` (n3, n3).

    ``hz`` (k, n3) and ``term`` (n3, n3) are scratch; ``jz^T`` is the F-ordered view of ``jz``.
    """
    cdef int n3 = <int>world.shape[0]
    cdef Py_ssize_t i, j
    _mm(hk, False, k, k, &jz[0, 0], False, n3, &hz[0, 0])
    _mm(&jz[0, 0], True, n3, k, &hz[0, 0], False, n3, &term[0, 0])
    for i in range(n3):
        for j in range(n3):
            world[i, j] = world[i, j] + we * term[i, j]


cdef int _clearance_world(const double[:, ::1] points, const int64_t[::1] ia,
                          const int64_t[::1] ib, const int64_t[::1] obs, const double[:, ::1] ga,
                          const double[:, ::1] gb, const double[::1] w, const int64_t[::1] kinds,
                          const double[:, ::1] params, double h, const double[:, ::1] nodes,
                          const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                          const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                          const double[:, :, :, ::1] dh, const double[:, :, :, :, ::1] d2g,
                          const double[:, :, :, :, ::1] d2h, const int64_t[::1] level,
                          const int64_t[::1] local, double[:, ::1] world,
                          double[:, :, ::1] jab) except -1:
    cdef Py_ssize_t n = nodes.shape[0], n3 = 3 * n, r = ia.shape[0], q, e, i, j, a, b
    cdef int64_t[::1] idx = np.empty(2 * r, dtype=np.int64)
    cdef double[:, ::1] jz = np.empty((6, n3))
    cdef double[:, ::1] hz = np.empty((6, n3))
    cdef double[:, ::1] term = np.empty((n3, n3))
    cdef double h6[36]
    cdef int64_t o
    with nogil:
        for q in range(r):
            idx[q] = ia[q]
            idx[r + q] = ib[q]
        _point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local, jab)
        for i in range(n3):
            for j in range(n3):
                world[i, j] = 0.0
        _own_blocks(idx, ga, gb, w, parent, d2g, d2h, local, world)
        for e in range(r):
            o = obs[e]
            _pair_hessian(&points[ia[e], 0], &points[ib[e], 0], &ga[e, 0], &gb[e, 0], kinds[o],
                          &params[o, 0], h, h6)
            for i in range(3):
                for j in range(n3):
                    jz[i, j] = jab[e, i, j]
                    jz[3 + i, j] = jab[r + e, i, j]
            _add_sandwich(h6, 6, jz, hz, term, w[e], world)
    return 0


cdef void _own_blocks(const int64_t[::1] idx, const double[:, ::1] ga, const double[:, ::1] gb,
                      const double[::1] w, const double[:, :, ::1] parent,
                      const double[:, :, :, :, ::1] d2g, const double[:, :, :, :, ::1] d2h,
                      const int64_t[::1] local, double[:, ::1] world) noexcept nogil:
    """``world +=`` each end point's own-module second derivatives weighted by ``w_e g``.

    The end points ``idx`` (2r,) are the pairs' ``a`` ends, then their ``b`` ends.
    """
    cdef Py_ssize_t n = parent.shape[0], r = w.shape[0], q, e, i, a, b
    cdef double mu[3]
    cdef double blk[9]
    cdef const double* grad
    cdef int64_t m
    for q in range(2 * r):
        e = q % r
        grad = &ga[e, 0] if q < r else &gb[e, 0]
        for i in range(3):
            mu[i] = w[e] * grad[i]
        m = _own_block(idx[q], mu, n, parent, d2g, d2h, local, blk)
        if m >= 0:
            for a in range(3):
                for b in range(3):
                    world[3 * m + a, 3 * m + b] += blk[3 * a + b]


cdef void _self_hessian(const double* a0, const double* a1, const double* b0, const double* b1,
                        double h, double* h12) noexcept nogil:
    """Hessian (12, 12) of a segment distance w.r.t. ``a0, a1, b0, b1``: central differences.

    Of its exact gradient ``((1-s) u, s u, -(1-t) u, -t u)``
    (``vgt.kernels.self_clearance``), step ``h`` (length), symmetrised.
    """
    cdef double p[12]
    cdef double gp[12]
    cdef double gm[12]
    cdef double st[2]
    cdef double u[3]
    cdef int i, j, side
    for i in range(3):
        p[i] = a0[i]
        p[3 + i] = a1[i]
        p[6 + i] = b0[i]
        p[9 + i] = b1[i]
    cdef double* g
    for j in range(12):
        for side in range(2):
            p[j] += h if side == 0 else -2.0 * h
            _segments(&p[0], &p[3], &p[6], &p[9], st, u)
            g = &gp[0] if side == 0 else &gm[0]
            for i in range(3):
                g[i] = (1.0 - st[0]) * u[i]
                g[3 + i] = st[0] * u[i]
                g[6 + i] = -(1.0 - st[1]) * u[i]
                g[9 + i] = -st[1] * u[i]
        p[j] += h
        for i in range(12):
            h12[12 * i + j] = (gp[i] - gm[i]) / (2.0 * h)
    for i in range(12):
        for j in range(i):
            h12[12 * i + j] = h12[12 * j + i] = 0.5 * (h12[12 * i + j] + h12[12 * j + i])


cdef int _self_world(const double[:, ::1] points, const int64_t[::1] ia, const int64_t[::1] ib,
                     const double[:, ::1] ga, const double[:, ::1] gb, const double[::1] w,
                     double h, const double[:, ::1] nodes, const double[:, :, ::1] parent,
                     const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                     const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                     const double[:, :, :, :, ::1] d2g, const double[:, :, :, :, ::1] d2h,
                     const int64_t[::1] level, const int64_t[::1] local, double[:, ::1] world,
                     double[:, :, ::1] jab) except -1:
    cdef Py_ssize_t n3 = 3 * nodes.shape[0], r = ia.shape[0], s = r // 2, q, e, i, j
    cdef int64_t[::1] idx = np.empty(2 * r, dtype=np.int64)
    cdef double[:, ::1] jz = np.empty((12, n3))
    cdef double[:, ::1] hz = np.empty((12, n3))
    cdef double[:, ::1] term = np.empty((n3, n3))
    cdef double h12[144]
    cdef Py_ssize_t rows[4]
    with nogil:
        for q in range(r):
            idx[q] = ia[q]
            idx[r + q] = ib[q]
        _point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local, jab)
        _own_blocks(idx, ga, gb, w, parent, d2g, d2h, local, world)
        for e in range(s):  # the self pair e: member a is half-pair e, member b half-pair s + e
            rows[0], rows[1], rows[2], rows[3] = e, r + e, s + e, r + s + e
            _self_hessian(&points[idx[rows[0]], 0], &points[idx[rows[1]], 0],
                          &points[idx[rows[2]], 0], &points[idx[rows[3]], 0], h, h12)
            for q in range(4):
                for i in range(3):
                    for j in range(n3):
                        jz[3 * q + i, j] = jab[rows[q], i, j]
            _add_sandwich(h12, 12, jz, hz, term, w[e], world)
    return 0


# --------------------------------------------------------------------- def entry points
def screen_pairs(const double[:, ::1] points, const int64_t[:, ::1] member_index,
                 const int64_t[::1] member_module, const double[:, ::1] nodes,
                 const int64_t[::1] kinds, const double[:, ::1] params,
                 const double[:, ::1] ob_centre, const double[::1] ob_radius, double within):
    """The member x obstacle pairs closer than ``within``, measured exactly.

    Three screens, each a lower bound of a pair's distance, so only pairs
    that cannot come closer than ``within`` are dropped: whole modules
    (bounding spheres) against the obstacles' bounding spheres
    (``ob_centre`` (k, 3), ``ob_radius`` (k,)); then each member ``a``-``b``
    by ``(d(a) + d(b) - |b - a|) / 2``, ``d`` the point distance of its ends
    (the signed distance is 1-Lipschitz; each joint is measured once per
    obstacle); then the exact segment distance.

    Parameters
    ----------
    points : array, shape (J, 3)
        The joints, world frame.
    member_index, member_module : int64 arrays, shapes (m, 2), (m,)
        The members' joint indices and modules.
    nodes : array, shape (n, 3)
        The module tops ``O_{j+1}``.
    kinds, params, ob_centre, ob_radius
        The packed obstacles and their bounding spheres.
    within : float
        Distance (length) below which a pair is kept.

    Returns
    -------
    pairs : int64 (r, 2)
        ``(obstacle, member)``, by obstacle then member.
    dist : (r,)
        Signed distance of each pair's segment to the obstacle surface.
    ga, gb : (r, 3)
        Its gradient w.r.t. the segment's two end points.
    """
    cdef Py_ssize_t cap = kinds.shape[0] * member_index.shape[0], k = kinds.shape[0]
    _check_packed(kinds, params)
    _check_rows("ob_centre", ob_centre.shape[0], k)
    _check_rows("ob_radius", ob_radius.shape[0], k)
    _check_rows("member_index (columns)", member_index.shape[1], 2)
    _check_rows("member_module", member_module.shape[0], member_index.shape[0])
    cdef Py_ssize_t e, end
    for e in range(member_index.shape[0]):
        for end in range(2):
            if not 0 <= member_index[e, end] < points.shape[0]:
                raise ValueError(f"member_index: row {e} indexes outside the "
                                 f"{points.shape[0]} points")
    _check_indices("member_module", member_module, nodes.shape[0])
    pairs = np.empty((cap, 2), dtype=np.int64)
    dist = np.empty(cap)
    ga = np.empty((cap, 3))
    gb = np.empty((cap, 3))
    r = _screen_pairs(points, member_index, member_module, nodes, kinds, params, ob_centre,
                      ob_radius, within, pairs, dist, ga, gb)
    return pairs[:r], dist[:r], ga[:r], gb[:r]


def clearance_world(const double[:, ::1] points, const int64_t[::1] ia, const int64_t[::1] ib,
                    const int64_t[::1] obs, const double[:, ::1] ga, const double[:, ::1] gb,
                    const double[::1] w, const int64_t[::1] kinds, const double[:, ::1] params,
                    double h, const double[:, ::1] nodes, const double[:, :, ::1] parent,
                    const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                    const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                    const double[:, :, :, :, ::1] d2g, const double[:, :, :, :, ::1] d2h,
                    const int64_t[::1] level, const int64_t[::1] local):
    """World part of the curvature of ``sum_e w_e d_e`` over the pairs ``e`` (3n, 3n).

    ``sum_e w_e J_c^T K_e J_c`` through the segment Hessian (closest point
    ``c = a + t (b - a)``, ``K_e`` the point distance's Hessian there by
    central differences of step ``h``), plus each end point's own-module
    second derivatives weighted by ``w_e g``. The pairs are their end joints
    ``ia``, ``ib`` (r,), obstacles ``obs`` (r,), gradients ``ga``, ``gb`` (r, 3)
    and weights ``w`` (r,). Also returns the end points' Jacobians (2r, 3, 3n)
    (pairs' ``a`` ends first), which the chain part of the curvature
    (:func:`vgt.kernels.chain_terms.weighted_hessian`) needs.
    """
    cdef Py_ssize_t n = _check_rates(points, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    cdef Py_ssize_t n3 = 3 * n, r = ia.shape[0]
    _check_packed(kinds, params)
    for name, got in (("ib", ib.shape[0]), ("obs", obs.shape[0]), ("ga", ga.shape[0]),
                      ("gb", gb.shape[0]), ("w", w.shape[0])):
        _check_rows(name, got, r)
    _check_rows("d2g (modules)", d2g.shape[0], n)
    _check_rows("d2h (modules)", d2h.shape[0], n)
    _check_indices("ia", ia, points.shape[0])
    _check_indices("ib", ib, points.shape[0])
    _check_indices("obs", obs, kinds.shape[0])
    world = np.empty((n3, n3))
    jab = np.empty((2 * r, 3, n3))
    _clearance_world(points, ia, ib, obs, ga, gb, w, kinds, params, h, nodes, parent, w_pos,
                     w_rot, dg, dh, d2g, d2h, level, local, world, jab)
    return world, jab
