r"""The lifted QP of :mod:`.lifted` as an optimal-control QP, for :mod:`.riccati`.

The lifted QP's variables are ``z = (d_0, s_1, d_1, ..., d_{n-1}, s_n)``:
each module's actuator step ``d_k`` (3) and each boundary's frame motion
``s_k`` (6), linked by ``s_{k+1} = A_k s_k + B_k d_k`` (its first ``6 n``
equality rows). Here stage ``k = 0..n`` has the state ``x_k = (s_k, t)``
(``s_0`` absent; ``t`` the inequality rows' shared elastic slack, present
only with inequality rows, carried unchanged from stage to stage) and the
control ``u_k = d_k`` (none at stage ``n``).

Every Hessian entry and row of the lifted QP touches one stage's ``s_k,
d_k`` and possibly ``s_{k+1}``. Entries and rows are given to the lowest
stage they touch, and ``s_{k+1}`` there is replaced by ``A_k s_k + B_k d_k``:
the quadratic form and the rows are unchanged on the linking rows' null
space, so the optimal-control QP is the lifted QP, and so the condensed QP of
the structured SQP, exactly. An ``s_{k+1}``-only entry is stage ``k + 1``'s.

Rows: the inequality rows ``c_in + J z + t >= 0`` as general rows with a lower
bound; the tip rows (the last ``m_eq`` equality rows, on ``s_n`` only) as
soft general rows of the last stage, ``J z + p - q = -c_eq`` with the slacks'
cost ``pen_eq`` per unit; the trust box ``lo <= d <= hi`` as control boxes;
``0 <= t <= T_MAX`` with cost ``pen_in`` per unit as stage 0's state box.
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .riccati import block_offsets

__all__ = ["T_MAX", "ocp_qp", "ocp_solution", "set_slack_costs"]

#: Upper bound of the inequality rows' shared slack (as the condensed elastic QP's).
T_MAX = 1e6


@jit
def _var(z):
    """``(stage, is_s, local index)`` of lifted variable ``z``."""
    q, r = z // 9, z % 9
    if r < 3:
        return q, False, r
    return q + 1, True, r - 3


@jit
def _ext(k, z):
    """Index of lifted variable ``z`` in stage ``k``'s ``(s_k, d_k, s_{k+1})``, or -1."""
    st, is_s, loc = _var(z)
    ns_k = 6 if k >= 1 else 0
    if st == k:
        return loc if is_s else ns_k + loc
    if st == k + 1 and is_s:
        return ns_k + 3 + loc
    return -1


@jit
def _dynamics(n, eq):
    """``A`` (n, 6, 6), ``B`` (n, 6, 3) of the linking rows ``s_{k+1} = A_k s_k + B_k d_k``."""
    ptr, cols, vals = eq
    a = np.zeros((n, 6, 6))
    b = np.zeros((n, 6, 3))
    for k in range(n):
        for i in range(6):
            row = 6 * k + i
            for t in range(ptr[row], ptr[row + 1]):
                st, is_s, loc = _var(cols[t])
                if st == k and is_s:
                    a[k, i, loc] -= vals[t]
                elif st == k and not is_s:
                    b[k, i, loc] -= vals[t]
    return a, b


@jit
def _reduction(k, n, a, b):
    """``T`` (m, p): stage ``k``'s extended coordinates from its ``(s_k, d_k)``."""
    ns_k = 6 if k >= 1 else 0
    nu = 3 if k < n else 0
    p = ns_k + nu
    m = p + (6 if k < n else 0)
    t = np.zeros((m, p))
    for i in range(p):
        t[i, i] = 1.0
    if k < n:
        for i in range(6):
            for j in range(ns_k):
                t[p + i, j] = a[k, i, j]
            for j in range(3):
                t[p + i, ns_k + j] = b[k, i, j]
    return t


@jit
def _row_stage(ptr, cols, row):
    """The lowest stage a CSR row touches."""
    lo = 1 << 40
    for t in range(ptr[row], ptr[row + 1]):
        lo = min(lo, _var(cols[t])[0])
    return lo


@jit
def ocp_qp(ab, eq, ineq, n, g, c_eq, c_in, lo, hi, pen_eq, pen_in):
    """The lifted elastic QP as :func:`~.riccati.solve_ocp`'s arguments, and the row order.

    ``ab`` the convexified lifted Hessian in LAPACK's upper banded storage
    (:func:`.lifted.banded_matrix`, no linking-row penalty), ``eq``,
    ``ineq`` the CSR row sets of :func:`.lifted.lifted_qp_terms`, ``n``
    modules; ``g`` (3n,), ``c_eq`` (m_eq,), ``c_in`` (m_in,), the trust box
    ``lo, hi`` (3n,) and the slacks' costs per unit. Returns ``(args,
    row_of)``: ``args`` the tuple ``(dims, dyn, vec_b, cost, lin, rows,
    row_lo, row_hi, row_hi_mask, box_u, xbox, soft)``; ``row_of`` (total ng,)
    the QP row of each general row in the solver's order (``i >= 0``: inequality
    row ``i``; ``-1 - j``: tip row ``j``).
    """
    m_eq, m_in = c_eq.shape[0], c_in.shape[0]
    ts = 1 if m_in else 0
    a, b = _dynamics(n, eq)
    dims = np.zeros((6, n + 1), dtype=np.int64)
    in_ptr = ineq[0]
    stage_of = np.empty(m_in, dtype=np.int64)
    for e in range(m_in):
        stage_of[e] = _row_stage(in_ptr, ineq[1], e)
    for k in range(n + 1):
        dims[0, k] = (6 if k >= 1 else 0) + ts
        dims[1, k] = 3 if k < n else 0
        dims[3, k] = dims[1, k]
    dims[2, 0] = ts
    for e in range(m_in):
        dims[4, stage_of[e]] += 1
    dims[4, n] += m_eq
    dims[5, n] = m_eq
    nx, nu, nbx, ng, ns = dims[0], dims[1], dims[2], dims[4], dims[5]
    off = block_offsets(nx, nu, nbx, ng, ns)
    tot = off[n + 1]
    dyn, vec_b, cost, lin = np.zeros(tot[0]), np.zeros(tot[1]), np.zeros(tot[2]), np.zeros(tot[3])
    _fill_dynamics(n, ts, a, b, nx, nu, off, dyn)
    _fill_cost(ab, n, ts, a, b, nx, nu, off, cost)
    for k in range(n):
        for c in range(3):
            lin[off[k, 3] + nx[k] + c] = g[3 * k + c]
    if ts:
        lin[off[0, 3] + nx[0] - 1] = pen_in
    rows = np.zeros(tot[4])
    row_lo, row_hi, row_hi_mask = np.zeros(tot[5]), np.zeros(tot[5]), np.zeros(tot[5])
    row_of = np.empty(tot[5], dtype=np.int64)
    fill = np.zeros(n + 1, dtype=np.int64)
    for e in range(m_in):
        k = stage_of[e]
        _put_row(ineq, e, k, n, a, b, nx, nu, ng, off, fill[k], ts, rows)
        gi = off[k, 5] + fill[k]
        row_lo[gi], row_of[gi] = -c_in[e], e
        fill[k] += 1
    soft = np.zeros((3, tot[7]))
    for j in range(m_eq):
        _put_row(eq, 6 * n + j, n, n, a, b, nx, nu, ng, off, fill[n], 0, rows)
        gi = off[n, 5] + fill[n]
        row_lo[gi], row_hi[gi], row_hi_mask[gi], row_of[gi] = -c_eq[j], -c_eq[j], 1.0, -1 - j
        soft[0, off[n, 7] + j], soft[1, off[n, 7] + j] = fill[n], pen_eq
        soft[2, off[n, 7] + j] = pen_eq
        fill[n] += 1
    box_u = np.empty((2, 3 * n))
    box_u[0], box_u[1] = lo, hi
    xbox = np.zeros((3, tot[6]))
    if ts:
        xbox[0, 0], xbox[1, 0], xbox[2, 0] = nx[0] - 1, 0.0, T_MAX
    return (
        dims,
        dyn,
        vec_b,
        cost,
        lin,
        rows,
        row_lo,
        row_hi,
        row_hi_mask,
        box_u,
        xbox,
        soft,
    ), row_of


@jit
def set_slack_costs(args, pen_eq, pen_in):
    """Set the slacks' costs per unit of :func:`ocp_qp`'s ``args`` in place (tip, clearance)."""
    dims, lin, soft = args[0], args[4], args[11]
    if dims[0, 0]:  # stage 0's state is the clearance rows' shared slack alone
        lin[0] = pen_in
    soft[1, :] = pen_eq
    soft[2, :] = pen_eq


@jit
def _fill_dynamics(n, ts, a, b, nx, nu, off, dyn):
    """``[A_k, B_k]`` column-major per stage: the linking rows, and ``t`` carried."""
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


@jit
def _fill_cost(ab, n, ts, a, b, nx, nu, off, cost):
    """Each stage's ``Q, S, R``: its share of the banded Hessian, reduced (``T^T E T``)."""
    u = ab.shape[0] - 1
    nz = ab.shape[1]
    ext = np.zeros((n + 1, 15, 15))  # stage k's extended coordinates (s_k, d_k, s_{k+1})
    for j in range(nz):
        for r in range(u + 1):
            i = j + r - u
            if i < 0 or ab[r, j] == 0.0:
                continue
            k = min(_var(i)[0], _var(j)[0])
            p, q = _ext(k, i), _ext(k, j)
            ext[k, p, q] += ab[r, j]
            if p != q:
                ext[k, q, p] += ab[r, j]
    for k in range(n + 1):
        t = _reduction(k, n, a, b)
        m = t.shape[0]
        h = t.T @ np.ascontiguousarray(ext[k, :m, :m]) @ t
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


@jit
def _put_row(csr, row, k, n, a, b, nx, nu, ng, off, pos, slack, rows):
    """CSR row ``row`` reduced onto stage ``k`` as its general row ``pos`` (``C``, ``D``).

    ``slack``: the coefficient of the shared slack ``t`` (the state's last entry).
    """
    ptr, cols, vals = csr
    t = _reduction(k, n, a, b)
    e = np.zeros(t.shape[0])
    for q in range(ptr[row], ptr[row + 1]):
        e[_ext(k, cols[q])] += vals[q]
    loc = e @ t
    ns_k = t.shape[1] - nu[k]
    r0, g = off[k, 4], ng[k]
    for j in range(ns_k):
        rows[r0 + j * g + pos] = loc[j]
    if slack:
        rows[r0 + (nx[k] - 1) * g + pos] = slack
    d0 = r0 + g * nx[k]
    for j in range(nu[k]):
        rows[d0 + j * g + pos] = loc[ns_k + j]


@jit
def ocp_solution(n, ts, row_of, m_eq, m_in, x, u, lam_lg, lam_ug):
    """``(d (3n,), lam_eq (m_eq,), lam_in (m_in,), t)`` of a :func:`~.riccati.solve_ocp` result.

    The multipliers in the condensed QP's signs: ``lam_in`` of ``c_in + J d
    >= 0`` (non-negative), ``lam_eq`` of the tip rows (lower minus upper).
    ``t`` the inequality rows' shared slack (0 without them).
    """
    d = u[: 3 * n].copy()
    lam_eq = np.zeros(m_eq)
    lam_in = np.zeros(m_in)
    for gi in range(row_of.shape[0]):
        r = row_of[gi]
        if r >= 0:
            lam_in[r] = lam_lg[gi]
        else:
            lam_eq[-1 - r] = lam_lg[gi] - lam_ug[gi]
    t = x[0] if ts else 0.0
    return d, lam_eq, lam_in, t
