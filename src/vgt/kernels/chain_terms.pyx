# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""Chain terms of the structured planner: Jacobian rows and weighted Hessians.

Imports nothing from ``vgt`` (the bottom layer, below the core).

The numpy reference is the tests' ``ChainModel`` (tests/support/chain_model_oracle.py,
whose docstring derives every formula). Joint indices follow
``vgt.truss.world_joints``: ``3 (n + 1)`` frame vertices, then the ``3 n``
middle joints ``G``, then the ``3 n`` top-half joints ``H``. Each joint has a
*level* (modules ``j < level`` carry it rigidly) and a *local* module (-1:
none) whose own actuators move it through its face angles.

Shapes: ``n`` modules, ``3 n`` actuators; a module's rates are world-frame
``w_pos[j]`` (velocity of ``O_{j+1}`` per unit rate of actuator ``k``, column
``k``) and ``w_rot[j]`` (angular velocity), each (n, 3, 3). Lengths in the
geometry's unit, angles in radians.

The ``def`` functions take and return numpy arrays (C-contiguous float64,
int64 indices, bool ``is_dir``; fresh outputs); the ``cdef`` cores declared
in ``chain_terms.pxd`` write into buffers their caller (another kernel)
owns.
"""

import numpy as np

from libc.stdint cimport int64_t

from .distance cimport _check_rows


# ------------------------------------------------------------------------- cdef cores
cdef void _frame_rates(const double[:, :, ::1] parent, const double[:, :, ::1] dtop,
                       const double[:, :, ::1] om_loc, double[:, :, ::1] w_pos,
                       double[:, :, ::1] w_rot) noexcept nogil:
    cdef Py_ssize_t n = parent.shape[0], j, i, k, m
    cdef double sp, sr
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


cdef void _tip_normal_jacobians(const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                                const double[:, ::1] nodes, const double[::1] tip,
                                const double[::1] normal, double[:, ::1] jt, double[:, ::1] om,
                                double[:, ::1] jn) noexcept nogil:
    cdef Py_ssize_t n = nodes.shape[0], j, k, c
    cdef double l0, l1, l2, w0, w1, w2
    for j in range(n):
        l0 = tip[0] - nodes[j, 0]
        l1 = tip[1] - nodes[j, 1]
        l2 = tip[2] - nodes[j, 2]
        for k in range(3):
            c = 3 * j + k
            w0 = w_rot[j, 0, k]
            w1 = w_rot[j, 1, k]
            w2 = w_rot[j, 2, k]
            om[0, c] = w0
            om[1, c] = w1
            om[2, c] = w2
            jt[0, c] = w_pos[j, 0, k] + w1 * l2 - w2 * l1
            jt[1, c] = w_pos[j, 1, k] + w2 * l0 - w0 * l2
            jt[2, c] = w_pos[j, 2, k] + w0 * l1 - w1 * l0
            jn[0, c] = w1 * normal[2] - w2 * normal[1]
            jn[1, c] = w2 * normal[0] - w0 * normal[2]
            jn[2, c] = w0 * normal[1] - w1 * normal[0]


cdef void _local_rate(int64_t idx, int64_t module, Py_ssize_t n, const double[:, :, ::1] parent,
                      const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                      double* out) noexcept nogil:
    """World ``d p / d l_module`` (3 x 3, row-major) of middle joint ``idx`` into ``out``."""
    cdef int64_t base = 3 * (n + 1)
    cdef int64_t node = (idx - base) % (3 * n) % 3
    cdef bint is_h = idx >= base + 3 * n
    cdef Py_ssize_t i, k, m
    cdef double s, d
    for i in range(3):
        for k in range(3):
            s = 0.0
            for m in range(3):
                d = dh[module, node, m, k] if is_h else dg[module, node, m, k]
                s += parent[module, i, m] * d
            out[3 * i + k] = s


cdef void _add_point_row(double* row, const double* p, const double* grad, int64_t idx,
                         const double[:, ::1] nodes, const double[:, :, ::1] parent,
                         const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                         const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                         const int64_t[::1] level, const int64_t[::1] local) noexcept nogil:
    """``row += grad . d p / d x`` for joint ``idx`` at ``p`` (row (3n,))."""
    cdef Py_ssize_t n = nodes.shape[0], j, k
    cdef double g0 = grad[0], g1 = grad[1], g2 = grad[2]
    cdef double l0, l1, l2, x0, x1, x2
    cdef double wl[9]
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
    cdef int64_t m = local[idx]
    if m >= 0:
        _local_rate(idx, m, n, parent, dg, dh, wl)
        for k in range(3):
            row[3 * m + k] += g0 * wl[k] + g1 * wl[3 + k] + g2 * wl[6 + k]


cdef void _pair_rows(const double[:, ::1] points, const int64_t[::1] ia, const double[:, ::1] ga,
                     const int64_t[::1] ib, const double[:, ::1] gb, const double[:, ::1] nodes,
                     const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                     const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                     const double[:, :, :, ::1] dh, const int64_t[::1] level,
                     const int64_t[::1] local, double[:, ::1] rows) noexcept nogil:
    cdef Py_ssize_t r = ia.shape[0], e, c
    cdef int64_t a, b
    for e in range(r):
        for c in range(rows.shape[1]):
            rows[e, c] = 0.0
    for e in range(r):
        a = ia[e]
        b = ib[e]
        _add_point_row(&rows[e, 0], &points[a, 0], &ga[e, 0], a, nodes, parent, w_pos, w_rot,
                       dg, dh, level, local)
        _add_point_row(&rows[e, 0], &points[b, 0], &gb[e, 0], b, nodes, parent, w_pos, w_rot,
                       dg, dh, level, local)


cdef void _point_jacobians(const double[:, ::1] points, const int64_t[::1] idx,
                           const double[:, ::1] nodes, const double[:, :, ::1] parent,
                           const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                           const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                           const int64_t[::1] level, const int64_t[::1] local,
                           double[:, :, ::1] jac) noexcept nogil:
    cdef Py_ssize_t n = nodes.shape[0], r = idx.shape[0], q, j, k, i, c
    cdef int64_t p, m
    cdef double l0, l1, l2, w0, w1, w2
    cdef double wl[9]
    for q in range(r):
        for i in range(3):
            for c in range(3 * n):
                jac[q, i, c] = 0.0
    for q in range(r):
        p = idx[q]
        for j in range(level[p]):
            l0 = points[p, 0] - nodes[j, 0]
            l1 = points[p, 1] - nodes[j, 1]
            l2 = points[p, 2] - nodes[j, 2]
            for k in range(3):
                w0 = w_rot[j, 0, k]
                w1 = w_rot[j, 1, k]
                w2 = w_rot[j, 2, k]
                c = 3 * j + k
                jac[q, 0, c] = w_pos[j, 0, k] + w1 * l2 - w2 * l1
                jac[q, 1, c] = w_pos[j, 1, k] + w2 * l0 - w0 * l2
                jac[q, 2, c] = w_pos[j, 2, k] + w0 * l1 - w1 * l0
        m = local[p]
        if m >= 0:
            _local_rate(p, m, n, parent, dg, dh, wl)
            for i in range(3):
                for k in range(3):
                    jac[q, i, 3 * m + k] += wl[3 * i + k]


cdef void _term_sums(const double[:, ::1] omega, const double[:, ::1] nodes,
                     const double[:, :, ::1] jacs, const double[:, ::1] pts,
                     const unsigned char[::1] is_dir, const int64_t[::1] levels,
                     const double[:, ::1] mus, double[:, ::1] c, double[:, ::1] m_d2,
                     double[:, ::1] q, double[:, :, ::1] mm) noexcept nogil:
    cdef Py_ssize_t n = nodes.shape[0], t, col, j, i, k, top
    cdef double u0, u1, u2, a0, a1, a2, l0, l1, l2
    cdef double lv[3]
    cdef double uv[3]
    for i in range(3):
        for col in range(3 * n):
            c[i, col] = 0.0
    for j in range(n):
        for i in range(3):
            m_d2[j, i] = 0.0
            q[j, i] = 0.0
            for k in range(3):
                mm[j, i, k] = 0.0
    for t in range(jacs.shape[0]):
        u0 = mus[t, 0]
        u1 = mus[t, 1]
        u2 = mus[t, 2]
        for col in range(3 * n):
            a0 = jacs[t, 0, col]
            a1 = jacs[t, 1, col]
            a2 = jacs[t, 2, col]
            c[0, col] += a1 * u2 - a2 * u1
            c[1, col] += a2 * u0 - a0 * u2
            c[2, col] += a0 * u1 - a1 * u0
        top = levels[t] if levels[t] < n else n
        for j in range(top):
            if is_dir[t]:
                l0 = pts[t, 0]
                l1 = pts[t, 1]
                l2 = pts[t, 2]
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
            lv[0] = l0
            lv[1] = l1
            lv[2] = l2
            uv[0] = u0
            uv[1] = u1
            uv[2] = u2
            for i in range(3):
                for k in range(3):
                    mm[j, i, k] += uv[i] * lv[k]


cdef Py_ssize_t _tip_normal_terms(Py_ssize_t n, const double[::1] tip,
                                  const double[:, ::1] tip_jac, const double[::1] mu_t,
                                  const double[::1] normal, const double[:, ::1] normal_jac,
                                  const double[::1] mu_n, double[:, :, ::1] jacs,
                                  double[:, ::1] pts, unsigned char[::1] is_dir,
                                  int64_t[::1] levels, double[:, ::1] mus) noexcept nogil:
    cdef Py_ssize_t count = jacs.shape[0], t = 0, i, c
    for i in range(count):
        is_dir[i] = 0
        levels[i] = n
    if mu_t[0] != 0.0 or mu_t[1] != 0.0 or mu_t[2] != 0.0:
        for i in range(3):
            for c in range(3 * n):
                jacs[t, i, c] = tip_jac[i, c]
            pts[t, i] = tip[i]
            mus[t, i] = mu_t[i]
        t += 1
    if mu_n[0] != 0.0 or mu_n[1] != 0.0 or mu_n[2] != 0.0:
        for i in range(3):
            for c in range(3 * n):
                jacs[t, i, c] = normal_jac[i, c]
            pts[t, i] = normal[i]
            mus[t, i] = mu_n[i]
        is_dir[t] = 1
        t += 1
    return t


cdef void _diagonal_block(Py_ssize_t j, const double[:, ::1] omega,
                          const double[:, :, ::1] parent, const double[:, :, :, ::1] d2top,
                          const double[:, :, :, ::1] domega, const double[:, ::1] m_d2,
                          const double[:, ::1] q, const double[:, :, ::1] mm,
                          double* out) noexcept nogil:
    cdef double tr = mm[j, 0, 0] + mm[j, 1, 1] + mm[j, 2, 2]
    cdef Py_ssize_t a, b, i, m, k
    cdef double v, wd2, wdo, oa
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
            out[3 * a + b] = v


cdef int _weighted_hessian(const double[:, ::1] omega, const double[:, ::1] nodes,
                           const double[:, :, ::1] parent, const double[:, :, :, ::1] d2top,
                           const double[:, :, :, ::1] domega, const double[:, :, ::1] jacs,
                           const double[:, ::1] pts, const unsigned char[::1] is_dir,
                           const int64_t[::1] levels, const double[:, ::1] mus,
                           double[:, ::1] hess) except -1:
    cdef Py_ssize_t n = nodes.shape[0], n3 = 3 * n, r, s, j, a, b
    cdef double[:, ::1] c = np.empty((3, n3))
    cdef double[:, ::1] m_d2 = np.empty((n, 3))
    cdef double[:, ::1] q = np.empty((n, 3))
    cdef double[:, :, ::1] mm = np.empty((n, 3, 3))
    cdef double v
    cdef double blk[9]
    with nogil:
        _term_sums(omega, nodes, jacs, pts, is_dir, levels, mus, c, m_d2, q, mm)
        for r in range(n3):
            for s in range(n3):
                hess[r, s] = 0.0
        for r in range(n3):
            for s in range((r // 3 + 1) * 3, n3):
                v = omega[0, r] * c[0, s] + omega[1, r] * c[1, s] + omega[2, r] * c[2, s]
                hess[r, s] = v
                hess[s, r] = v
        for j in range(n):
            _diagonal_block(j, omega, parent, d2top, domega, m_d2, q, mm, blk)
            for a in range(3):
                for b in range(3):
                    hess[3 * j + a, 3 * j + b] += blk[3 * a + b]
        for r in range(n3):
            for s in range(r + 1, n3):
                v = 0.5 * (hess[r, s] + hess[s, r])
                hess[r, s] = v
                hess[s, r] = v
    return 0


# ------------------------------------------------------------- checks of the defs' arguments
cdef int _check_indices(str name, const int64_t[::1] idx, Py_ssize_t count) except -1:
    cdef Py_ssize_t i
    for i in range(idx.shape[0]):
        if not 0 <= idx[i] < count:
            raise ValueError(f"{name}: entry {i} = {idx[i]} is outside [0, {count})")
    return 0


cdef Py_ssize_t _check_rates(const double[:, ::1] points, const double[:, ::1] nodes,
                             const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                             const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                             const double[:, :, :, ::1] dh, const int64_t[::1] level,
                             const int64_t[::1] local) except -1:
    cdef Py_ssize_t n = nodes.shape[0]
    for name, got in (("parent", parent.shape[0]), ("w_pos", w_pos.shape[0]),
                      ("w_rot", w_rot.shape[0]), ("dg", dg.shape[0]), ("dh", dh.shape[0])):
        _check_rows(name + " (modules)", got, n)
    for name, got in (("points", points.shape[0]), ("level", level.shape[0]),
                      ("local", local.shape[0])):
        _check_rows(name + " (joints)", got, 9 * n + 3)
    return n


cdef int _check_terms(const double[:, ::1] omega, const double[:, ::1] nodes,
                      const double[:, :, ::1] jacs, const double[:, ::1] pts,
                      const unsigned char[::1] is_dir, const int64_t[::1] levels,
                      const double[:, ::1] mus) except -1:
    cdef Py_ssize_t n3 = 3 * nodes.shape[0], count = jacs.shape[0]
    _check_rows("omega (columns)", omega.shape[1], n3)
    _check_rows("jacs (columns)", jacs.shape[2], n3)
    for name, got in (("pts", pts.shape[0]), ("is_dir", is_dir.shape[0]),
                      ("levels", levels.shape[0]), ("mus", mus.shape[0])):
        _check_rows(name, got, count)
    return 0


# --------------------------------------------------------------------- def entry points
def frame_rates(const double[:, :, ::1] parent, const double[:, :, ::1] dtop,
                const double[:, :, ::1] om_loc):
    """World rates ``w_pos = R_j dOt_j``, ``w_rot = R_j omega_j`` (what ``vgt.jacobians`` reads).

    Parameters
    ----------
    parent : array, shape (n, 3, 3)
        Each module's base frame rotation ``R_j`` (world).
    dtop, om_loc : arrays, shape (n, 3, 3)
        Each module's top-centre rate and angular velocity per unit actuator
        rate (column ``k``: actuator ``k``), in its base frame.

    Returns
    -------
    w_pos, w_rot : arrays, shape (n, 3, 3)
    """
    cdef Py_ssize_t n = parent.shape[0]
    _check_rows("dtop", dtop.shape[0], n)
    _check_rows("om_loc", om_loc.shape[0], n)
    w_pos = np.empty((n, 3, 3))
    w_rot = np.empty((n, 3, 3))
    _frame_rates(parent, dtop, om_loc, w_pos, w_rot)
    return w_pos, w_rot


def point_jacobians(const double[:, ::1] points, const int64_t[::1] idx,
                    const double[:, ::1] nodes, const double[:, :, ::1] parent,
                    const double[:, :, ::1] w_pos, const double[:, :, ::1] w_rot,
                    const double[:, :, :, ::1] dg, const double[:, :, :, ::1] dh,
                    const int64_t[::1] level, const int64_t[::1] local):
    """Full Jacobians (r, 3, 3n) of the joints ``idx`` (r,).

    ``points`` (J, 3) the joints, ``nodes`` (n, 3) the modules' base centres,
    ``parent``, ``w_pos``, ``w_rot`` (n, 3, 3) the modules' base rotations and
    world rates, ``dg``, ``dh`` (n, 3, 3, 3) the middle joints' rates in their
    module's frame; ``level``, ``local`` (J,) the joints' levels and own
    modules (module docstring).
    """
    cdef Py_ssize_t n = _check_rates(points, nodes, parent, w_pos, w_rot, dg, dh, level, local)
    _check_indices("idx", idx, points.shape[0])
    jac = np.empty((idx.shape[0], 3, 3 * n))
    _point_jacobians(points, idx, nodes, parent, w_pos, w_rot, dg, dh, level, local, jac)
    return jac


def tip_normal_terms(Py_ssize_t count, Py_ssize_t n, const double[::1] tip,
                     const double[:, ::1] tip_jac, const double[::1] mu_t,
                     const double[::1] normal, const double[:, ::1] normal_jac,
                     const double[::1] mu_n):
    """Term arrays of :func:`weighted_hessian` for ``count`` terms, the first rows filled.

    The tip (if ``mu_t`` is not zero), then the normal (if ``mu_n`` is not
    zero) are written; the caller fills the rest from the returned index ``t``.

    Returns
    -------
    jacs (count, 3, 3n), pts (count, 3), is_dir bool (count,), levels int64 (count,),
    mus (count, 3), t
        Rows from ``t`` on of ``jacs``, ``pts``, ``mus`` are uninitialised.
    """
    cdef Py_ssize_t need = ((mu_t[0] != 0.0 or mu_t[1] != 0.0 or mu_t[2] != 0.0)
                            + (mu_n[0] != 0.0 or mu_n[1] != 0.0 or mu_n[2] != 0.0))
    if count < need:
        raise ValueError(f"count: expected >= {need} (the nonzero weights' terms), got {count}")
    _check_rows("tip_jac (columns)", tip_jac.shape[1], 3 * n)
    _check_rows("normal_jac (columns)", normal_jac.shape[1], 3 * n)
    jacs = np.empty((count, 3, 3 * n))
    pts = np.empty((count, 3))
    is_dir = np.empty(count, dtype=np.bool_)
    levels = np.empty(count, dtype=np.int64)
    mus = np.empty((count, 3))
    t = _tip_normal_terms(n, tip, tip_jac, mu_t, normal, normal_jac, mu_n, jacs, pts,
                          is_dir.view(np.uint8), levels, mus)
    return jacs, pts, is_dir, levels, mus, t


def weighted_hessian(const double[:, ::1] omega, const double[:, ::1] nodes,
                     const double[:, :, ::1] parent, const double[:, :, :, ::1] d2top,
                     const double[:, :, :, ::1] domega, const double[:, :, ::1] jacs,
                     const double[:, ::1] pts, is_dir, const int64_t[::1] levels,
                     const double[:, ::1] mus):
    """Hessian (3n, 3n) of ``sum_t mu_t . F_t`` over weighted terms ``F_t``.

    Each term ``t`` is a point carried by the modules ``j < levels[t]``
    (``is_dir`` False: lever ``pts[t] - O_{j+1}``, e.g. the tip) or a
    direction turned by them (``is_dir`` True: lever ``pts[t]`` itself, e.g.
    the end-plate normal), with Jacobian ``jacs[t]`` (3, 3n) and weight
    ``mus[t]`` (3,). ``omega`` (3, 3n) the modules' world angular rates,
    ``d2top``, ``domega`` (n, 3, 3, 3) the modules' second derivatives.
    Same formula as ``ChainModel.weighted_hessian``; a point's own-module
    second derivatives (middle joints) are not included.
    """
    cdef Py_ssize_t n = nodes.shape[0], n3 = 3 * n
    cdef const unsigned char[::1] flags = _flags(is_dir)
    _check_terms(omega, nodes, jacs, pts, flags, levels, mus)
    for name, got in (("parent", parent.shape[0]), ("d2top", d2top.shape[0]),
                      ("domega", domega.shape[0])):
        _check_rows(name + " (modules)", got, n)
    hess = np.empty((n3, n3))
    _weighted_hessian(omega, nodes, parent, d2top, domega, jacs, pts, flags, levels, mus, hess)
    return hess


cdef const unsigned char[::1] _flags(is_dir) except *:
    """A bool (or uint8) array as the bytes the cores read."""
    arr = np.ascontiguousarray(is_dir)
    if arr.dtype == np.bool_:
        arr = arr.view(np.uint8)
    return arr
