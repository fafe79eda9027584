r"""Compiled pieces of one iteration of the structured SQP (scaled units).

The numpy reference is ``vgt.planning.physical.structured_sqp.StructuredProblem``
(``objective``, ``constraints``, ``objective_value``, ``constraint_values``)
and ``vgt.planning.physical.structured_sqp.Linearisation.reference_kkt``;
the formulas and their units are documented there. Here each is one kernel
call on the arrays of a ``vgt.planning.physical.chain_model.ChainPoint``:

- :func:`linearisation`: objective value, gradient and (optionally) Hessian,
  the tip rows, the inequality rows and their scaled Jacobians;
- :func:`merit_terms`: the objective value and the summed row violation of a
  trial point (values only);
- :func:`kkt_residual`: the KKT residual with given multipliers;
- :func:`convexify`: the QP Hessian made positive definite (candidates
  ``h``, ``h + 10^k s A^T A``, then ``+ tau I``) with a Cholesky test;
- :func:`pair_weights`: the previous QP's multipliers matched to the pairs
  measured now; :func:`elastic_active`: whether those multipliers are the
  elastic slack's cost rather than the rows' own (:data:`ELASTIC_ACTIVE`);
  :func:`min_norm_lstsq`: numpy's ``lstsq`` in a kernel;
- :func:`elastic_qp`: the matrices of the elastic QP step, for PIQP and for the
  dual active-set method (:mod:`vgt.compiled.dual_qp`);
  :func:`qp_row_values`: the inequality rows' values as the QP takes them;
- :func:`lagrangian_curvature`: the chain's part of the Lagrangian's Hessian
  (tip, normal and weighted clearance pairs) in one call;
- :func:`trust_box`, :func:`step_summary`, :func:`active_rows`: the small
  vector bookkeeping around one QP step;
- fused, one call per step of an iteration on the compiled chain model
  (its tuples of arrays: :mod:`vgt.compiled.chain_point`):
  :func:`iteration_terms` (rates, second derivatives, :func:`linearisation` and
  :func:`qp_hessian`: the multipliers' weights, the curvature, the active
  rows and the convexification), :func:`dense_qp` (the elastic QP in the
  trust box in the dual active-set method's form), :func:`step_terms` (KKT
  residual and step summary), :func:`dense_step` (those two around the
  dual active-set solve, :func:`vgt.compiled.dual_qp.solve`),
  :func:`line_search` (its trials: :func:`trial_point`, a trial's actuators,
  chain values and merit terms, and :func:`tip_correction`, the second-order
  correction's step). Their reference is the structured
  SQP's step-by-step path (``structured_sqp._iteration``,
  ``_stepwise_line_search``), which calls the kernels above one at a time.

Sums that the numpy reference takes with :func:`numpy.sum` are taken here in
numpy's pairwise order (:func:`_numpy_sum`), so that both round alike.

Shapes: ``n`` modules, ``nv = 3 n`` scaled actuators ``y``, ``r`` measured
member x obstacle pairs, ``m_in = r`` (+1 with a hard normal row).
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_point import packed_second, point_rates, point_values, second_views, tip_jacobian
from .chain_terms import tip_normal_terms, weighted_hessian
from .clearance import clearance_world
from .dual_qp import solve as dual_solve

__all__ = [
    "ELASTIC_ACTIVE",
    "ELASTIC_PENALTY",
    "active_rows",
    "convexify",
    "dense_qp",
    "dense_step",
    "elastic_active",
    "elastic_qp",
    "iteration_point",
    "iteration_terms",
    "kkt_residual",
    "lagrangian_curvature",
    "line_search",
    "linearisation",
    "merit_terms",
    "min_norm_lstsq",
    "pair_weights",
    "qp_hessian",
    "qp_row_values",
    "step_summary",
    "step_terms",
    "tip_correction",
    "trial_point",
    "trust_box",
]

#: Cost per unit of each elastic slack of the SQP's QP (the tip rows' and the inequality
#: rows' shared one): the QP's multipliers are at most about this.
ELASTIC_PENALTY = 1e6

#: Sum of a QP's inequality multipliers from which its shared slack counts as active. The
#: slack's optimality makes the sum ``ELASTIC_PENALTY + s`` when the slack ``s`` is
#: positive, and at most ``ELASTIC_PENALTY`` when it is zero; the rows' own multipliers
#: are far smaller (scaled units: summed, at most 12 and in the median 3e-3 at the 199
#: converged solves of 198 benchmark scenes, 3-10 module mixed and sphere ones and narrow
#: passages).
#: An active slack's multipliers measure its cost, not the rows: weighting the rows'
#: curvature by them made the QP Hessian's eigenvalues 1e4 to 1e14 and its steps
#: vanish (1e-8), so that 29 % of the exact solves from the start on 3-6 module mixed
#: scenes failed; their curvature is then left out (:func:`hessian_weights`).
ELASTIC_ACTIVE = 0.1 * ELASTIC_PENALTY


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
    c_in (m_in,), j_in (m_in, nv), y (nv,), mu_t (3,), mu_n (3,), violation``
    (``sum |c_eq| + sum max(-c_in, 0)``).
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
    return f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, _violation(c_eq, c_in)


@jit
def _block_sum(a, lo, count):
    """The sum of ``a[lo : lo + count]`` (``count <= 128``) as numpy adds: 8 partial sums."""
    if count < 8:
        res = 0.0
        for i in range(count):
            res += a[lo + i]
        return res
    r = a[lo : lo + 8].copy()
    i = 8
    while i < count - count % 8:
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for q in range(i, count):
        res += a[lo + q]
    return res


@jit
def _numpy_sum(a):
    """``a.sum()`` of a 1-D float64 array in numpy's order, so with numpy's rounding.

    numpy sums pairwise: blocks of up to 128 by :func:`_block_sum`, longer
    runs split in two (the first part a multiple of 8) and the halves'
    sums added. The recursion is an explicit stack here (numba's disk cache
    cannot hold a recursive function).
    """
    if a.shape[0] <= 128:
        return _block_sum(a, 0, a.shape[0])
    f_lo = np.zeros(64, dtype=np.int64)  # frames: start, count, stage, the left half's sum
    f_count = np.zeros(64, dtype=np.int64)
    f_stage = np.zeros(64, dtype=np.int64)
    f_left = np.zeros(64)
    sp, ret = 0, 0.0
    f_count[0] = a.shape[0]
    while sp >= 0:
        lo, count = f_lo[sp], f_count[sp]
        if count <= 128:
            ret = _block_sum(a, lo, count)
            sp -= 1
            continue
        half = count // 2
        half -= half % 8
        stage = f_stage[sp]
        f_stage[sp] += 1
        if stage == 2:  # both halves summed
            ret = f_left[sp] + ret
            sp -= 1
            continue
        if stage == 1:  # the left half's sum is in ret
            f_left[sp] = ret
        sp += 1
        f_lo[sp] = lo + (half if stage == 1 else 0)
        f_count[sp] = count - half if stage == 1 else half
        f_stage[sp] = 0
    return ret


@jit
def _violation(c_eq, c_in):
    """``sum |c_eq| + sum max(-c_in, 0)``, summed as numpy sums (the l1 merit's penalty term)."""
    a = np.abs(c_eq)
    b = np.empty(c_in.shape[0])
    for e in range(c_in.shape[0]):
        v = -c_in[e]
        b[e] = v if (v > 0.0 or v != v) else 0.0
    return _numpy_sum(a) + _numpy_sum(b)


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
def trial_point(y, d, alpha, corr, bounds, theta0, symmetric, model, within, rho, merit):
    """A line-search trial in one call: its actuators, its values, its merit terms.

    ``x = clip(lower + width (y + alpha d [+ corr]), lower, upper)`` (``corr``
    (nv,) or empty; ``bounds = (lower, upper, width)``), then
    :func:`~vgt.compiled.chain_point.point_values` at ``x`` (arguments
    ``theta0`` .. ``rho``), then :func:`merit_terms` of that point, whose
    other arguments are ``merit = (start, scales, k, opts, ng, goal, exact, hard)``.

    Returns ``ok, residual, values`` as :func:`~vgt.compiled.chain_point.point_values`,
    then ``f`` and the violation (NaN when not ``ok``).
    """
    lower, upper, width = bounds
    nv = y.shape[0]
    x = np.empty(nv)
    for c in range(nv):
        yc = y[c] + alpha * d[c]
        if corr.shape[0]:
            yc = yc + corr[c]
        x[c] = min(max(lower[c] + width * yc, lower[c]), upper[c])
    ok, residual, values = point_values(x, theta0, symmetric, model, within, rho)
    f, viol = np.nan, np.nan
    if ok:
        f, viol = _values_merit(values, merit)
    return ok, residual, values, f, viol


@jit
def _values_merit(values, merit):
    """:func:`merit_terms` of a values tuple, ``merit`` the rest of its arguments."""
    x, _, _, _, _, chords, tip, normal, _, clearance, _, _ = values
    start, scales, k, opts, ng, goal, exact, hard = merit
    return merit_terms(x, start, scales, chords, k, opts, tip, normal, ng, goal, clearance, exact,
                       hard)  # fmt: skip


@jit
def tip_correction(values, model, goal, width, length):
    """The minimum-norm step (nv,) that zeroes the linearised tip error at a point.

    ``-lstsq(J_tip w / L, (tip - goal) / L)`` (:func:`min_norm_lstsq`), with
    the tip Jacobian of :func:`~vgt.compiled.chain_point.tip_jacobian`: the
    line search's second-order correction.
    """
    tip = values[6]
    jac = tip_jacobian(values, model)
    sc = width / length
    for i in range(3):
        for c in range(jac.shape[1]):
            jac[i, c] = jac[i, c] * sc
    res = np.empty(3)
    for i in range(3):
        res[i] = (tip[i] - goal[i]) / length
    return -min_norm_lstsq(jac, res)


#: :func:`line_search` outcomes.
SEARCH_FAILED = 0  # no trial accepted
SEARCH_ACCEPTED = 1
SEARCH_FALLBACK = 2  # a trial's Newton failed: the numpy forward kinematics must decide


@jit
def _py_max(a, b):
    """Python's ``max(a, b)`` for floats (``a`` unless ``b > a``; NaN as Python treats it)."""
    return b if b > a else a


@jit
def _py_min(a, b):
    """Python's ``min(a, b)`` for floats (``a`` unless ``b < a``)."""
    return b if b < a else a


@jit
def line_search(y, d, search, bounds, theta0, symmetric, model, within, rho, merit):
    """The structured SQP's line search on the compiled chain model, in one call.

    ``structured_sqp._stepwise_line_search`` (the reference, documented
    there) step for step: Armijo on the l1 merit ``f + nu * violation`` over
    trials ``alpha = 1, 1/2, ...``; after the first, in an exact phase, the
    second-order correction of the tip (:func:`tip_correction`). The accepted
    point is not completed (:func:`iteration_terms` takes its rates).

    ``search = (nu, phi0, slope, viol0, trials, floor)``: the penalty, the
    current merit, its predicted slope, the current violation, the number of
    trials and the violation every step may reach. ``bounds``, ``theta0``,
    ``symmetric``, ``model``, ``within``, ``rho``, ``merit`` as :func:`trial_point`
    (each trial's Newton starts from the previous trial's angles, as the
    model's evaluations do).

    Returns ``(outcome, alpha, phi, values, theta, evaluations)``:
    :data:`SEARCH_ACCEPTED` with the step length, the merit and the accepted
    point's values tuple; :data:`SEARCH_FAILED`; or
    :data:`SEARCH_FALLBACK` when a trial's Newton failed (the caller
    repeats the search through the numpy fallback). ``theta`` are the angles of
    the last trial evaluated (the model's next Newton start), ``evaluations``
    the number of trials evaluated.
    """
    nu, phi0, slope, viol0, trials, floor = search
    exact = merit[6]
    cap = _py_max(2.0 * viol0, floor)
    no_corr = np.zeros(0)
    alpha = 1.0
    count = 0
    for k in range(trials):
        ok, _, values, f, viol = trial_point(y, d, alpha, no_corr, bounds, theta0, symmetric,
                                             model, within, rho, merit)  # fmt: skip
        if not ok:
            return SEARCH_FALLBACK, alpha, np.nan, values, theta0, count
        count += 1
        theta0, symmetric = values[1], False
        phi = f + nu * viol
        if not viol > cap and (
            phi <= phi0 + 1e-4 * alpha * _py_min(slope, 0.0)
            or (slope >= 0 and phi < phi0 - 1e-14 * abs(phi0))
        ):
            return SEARCH_ACCEPTED, alpha, phi, values, theta0, count
        if k == 0 and exact:
            corr = tip_correction(values, model, merit[5], bounds[2], merit[1][1])
            ok, _, soc, f_s, viol_s = trial_point(y, d, 1.0, corr, bounds, theta0, symmetric,
                                                  model, within, rho, merit)  # fmt: skip
            if not ok:
                return SEARCH_FALLBACK, alpha, np.nan, soc, theta0, count
            count += 1
            theta0 = soc[1]
            phi_s = f_s + nu * viol_s
            if viol_s <= cap and phi_s <= phi0 + 1e-4 * _py_min(slope, 0.0):
                return SEARCH_ACCEPTED, 1.0, phi_s, soc, theta0, count
        alpha *= 0.5
    return SEARCH_FAILED, alpha, np.nan, values, theta0, count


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
def elastic_active(lam_in):
    """Whether the inequality multipliers ``lam_in`` (m,) sum to :data:`ELASTIC_ACTIVE` or more."""
    total = 0.0
    for v in lam_in:
        total += v
    return total >= ELASTIC_ACTIVE


@jit
def min_norm_lstsq(a, b):
    """Minimum-norm least-squares solution of ``a z = b`` (LAPACK ``gelsd``, numpy's cutoff).

    Singular values below ``eps * max(a.shape)`` times the largest are dropped,
    as :func:`numpy.linalg.lstsq` with ``rcond=None``.
    """
    rcond = np.finfo(np.float64).eps * max(a.shape[0], a.shape[1])
    return np.linalg.lstsq(a, b, rcond=rcond)[0]


@jit
def elastic_qp(h, g, j_eq, c_eq, j_in, c_in, lo, hi, penalty, with_rows):
    """The elastic QP of the structured SQP's step in the solvers' forms.

    Variables ``(d (nv,), s (1 if m_in else 0), p (m_eq,), q (m_eq,))``:
    minimise ``1/2 d^T h d + g^T d + 1/2 |(s, p, q)|^2 + penalty * sum (s, p, q)``
    with ``J_eq d + p - q = -c_eq``, ``J_in d + s >= -c_in``, ``lo <= d <= hi``,
    ``0 <= s, p, q <= 1e6``.

    Returns ``P (nt, nt), q, lb, ub (nt,), A (m_eq, nt), G (m_in, nt)`` (PIQP's
    ``A x = -c_eq``, ``G x <= c_in``) and, with ``with_rows``, every
    constraint as a row of ``C^T`` (m_eq + m_in + 2 nt, nt) and ``b`` (the form
    of :func:`vgt.compiled.dual_qp.solve_qp`, ``C^T x >= b``, the equalities
    first): the negated ``A`` and ``G`` rows, then the lower and upper
    variable bounds; else those two are empty.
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
    rows = m_eq + m_in + 2 * nt if with_rows else 0
    ct = np.zeros((rows, nt))
    cb = np.zeros(rows)
    if with_rows:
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
def weighted_pairs(sel, weights, pairs, members, pair_ga, pair_gb):
    """The pairs ``sel`` (r,) of :func:`_selected_pairs`: ``ia, ib, obs, ga, gb, w``.

    The members' end joints ``ia, ib`` and the obstacles ``obs`` (r,) int64,
    the end gradients ``ga, gb`` (r, 3) and the weights ``w`` (r,).
    """
    r = sel.shape[0]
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
    return ia, ib, obs, ga, gb, w


@jit
def fill_pair_terms(jacs, pts, levels, mus, t, jab, points, ia, ib, ga, gb, w, level):
    """Rows ``t ..`` of the term arrays of :func:`~vgt.compiled.chain_terms.weighted_hessian`.

    One row per end of each pair.

    ``jab`` (2r, 3, 3n) are the end points' Jacobians, ``a`` ends first; an
    end's weight is ``w_e`` times its distance gradient.
    """
    r = ia.shape[0]
    for q in range(2 * r):
        e = q % r
        idx = ia[e] if q < r else ib[e]
        jacs[t + q] = jab[q]
        pts[t + q] = points[idx]
        levels[t + q] = level[idx]
        for i in range(3):
            mus[t + q, i] = w[e] * (ga[e, i] if q < r else gb[e, i])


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
    ia, ib, obs, ga, gb, w = weighted_pairs(sel, weights, pairs, members, pair_ga, pair_gb)
    jacs, pts, is_dir, levels, mus, t = tip_normal_terms(
        count, n, tip, tip_jac, mu_t, normal, normal_jac, mu_n
    )
    if r:
        world, jab = clearance_world(points, ia, ib, obs, ga, gb, w, kinds, params, fd_step, nodes,
                                     parent, w_pos, w_rot, dg, dh, d2g, d2h, level,
                                     local)  # fmt: skip
    else:
        world, jab = np.zeros((n3, n3)), np.zeros((0, 3, n3))
    fill_pair_terms(jacs, pts, levels, mus, t, jab, points, ia, ib, ga, gb, w, level)
    hess = weighted_hessian(omega, nodes, parent, d2top, domega, jacs, pts, is_dir, levels, mus)
    return hess + world


@jit
def _tip_weights(mu_t, lam_eq, j_eq, g, length):
    """``mu_t - lambda_h / L``: the tip rows' weight in the Lagrangian's Hessian.

    ``lambda_h`` is the QP's ``lam_eq``, or the least-squares estimate when
    ``lam_eq`` exceeds 10 and ten times that estimate (a long step through a
    near-singular tip Jacobian: see ``structured_sqp._lagrangian_hessian``).
    """
    out = mu_t.copy()
    if lam_eq.shape[0] == 0:
        return out
    lam_h = lam_eq
    top = _amax_abs(lam_eq)
    if top > 10.0:
        lam_ls = min_norm_lstsq(j_eq.T, g)
        est = _amax_abs(lam_ls)
        if top > 10.0 * (est if est > 1.0 else 1.0):  # Python's max(1.0, est)
            lam_h = lam_ls
    for i in range(3):
        out[i] = mu_t[i] - lam_h[i] / length
    return out


@jit
def hessian_weights(g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, length, hard,
                    ng):  # fmt: skip
    """The Lagrangian's weights in :func:`qp_hessian`: ``tip_w, normal_w`` (3,), pairs' (r,).

    The tip rows ``mu_t - lambda_h / L`` (:func:`_tip_weights`), the hard
    normal row ``mu_n - lambda_normal n_goal`` (when ``lam_in`` has the
    current row count), the pairs ``-lambda / L`` of the previous QP
    (:func:`pair_weights`); neither the normal row's nor the pairs' multipliers
    where the previous QP's inequality slack was active (:func:`elastic_active`).
    """
    m_in = j_in.shape[0]
    tip_w = _tip_weights(mu_t, lam_eq, j_eq, g, length)
    normal_w = mu_n.copy()
    if elastic_active(lam_in):
        return tip_w, normal_w, np.zeros(pairs.shape[0])
    if hard and lam_in.shape[0] == m_in and m_in:
        for i in range(3):
            normal_w[i] = mu_n[i] - lam_in[m_in - 1] * ng[i]
    weights = pair_weights(prev_pairs, lam_in, pairs)
    for e in range(weights.shape[0]):
        weights[e] = weights[e] / length
    return tip_w, normal_w, weights


@jit
def qp_hessian(h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, length, width_sq, hard,
               ng, max_convexify, pairs, members, points, pair_ga, pair_gb, kinds, params, fd_step,
               tip, tip_jac, normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g,
               d2h, level, local, d2top, domega):  # fmt: skip
    """The QP's Hessian (nv, nv) of the structured SQP in one call.

    ``h + width^2 * lagrangian_curvature(...)`` made positive definite
    (:func:`convexify`), with the weights of ``_lagrangian_hessian``
    (``vgt.planning.physical.structured_sqp``, the reference): the tip rows
    ``mu_t - lambda_h / L`` (:func:`_tip_weights`), the hard normal row
    ``mu_n - lambda_normal n_goal`` (when ``lam_in`` has the current row
    count), the pairs ``-lambda / L`` of the previous QP (:func:`pair_weights`).

    ``h, g, j_eq, j_in, mu_t, mu_n`` are the point's :func:`linearisation`;
    ``lam_eq``, ``prev_pairs`` (p, 2) and ``lam_in`` the previous QP's
    multipliers and the pairs of its first rows; ``pairs`` .. ``domega`` the
    point's arrays, as :func:`lagrangian_curvature` takes them.

    Returns ``(hessian, rows, convexified)``: above ``max_convexify``
    variables the Hessian is not convexified here (``convexified`` False)
    and ``rows`` are those the caller's convexification needs (:func:`active_rows`).
    """
    tip_w, normal_w, weights = hessian_weights(
        g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, pairs, length, hard, ng
    )
    hc = lagrangian_curvature(tip_w, normal_w, weights, pairs, members, points, pair_ga, pair_gb,
                              kinds, params, fd_step, tip, tip_jac, normal, normal_jac, omega,
                              nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local, d2top,
                              domega)  # fmt: skip
    nv = h.shape[0]
    hess = np.empty((nv, nv))
    for a in range(nv):
        for b in range(nv):
            hess[a, b] = h[a, b] + hc[a, b] * width_sq
    with_normal = hard and lam_in.shape[0] > 0 and lam_in[lam_in.shape[0] - 1] > 0.0
    rows = active_rows(j_eq, j_in, weights, with_normal)
    if nv > max_convexify:
        return hess, rows, False
    return convexify(hess, rows), rows, True


#: The value a violated inequality row that the step cannot change (its Jacobian row all
#: zero) takes in the QP: met, so inactive (:func:`qp_row_values`).
UNCHANGEABLE_ROW = 1.0


@jit
def qp_row_values(j_in, c_in):
    """``c_in`` (m,) as the QP takes it: a violated row whose ``j_in`` row is zero is met.

    Such a row (a member through a thin slab's mid-plane, where the signed
    distance is flat) does not depend on the step, and, sharing the one
    elastic slack with every other row, it would set that slack's floor:
    the rows violated by less would then cost the QP nothing, and the SQP
    could not move them. It takes the value :data:`UNCHANGEABLE_ROW` instead
    (the KKT residual and the merit keep its own value). A copy; ``c_in``
    itself is not changed.
    """
    out = c_in.copy()
    for e in range(c_in.shape[0]):
        if c_in[e] < 0.0:
            flat = True
            for c in range(j_in.shape[1]):
                if j_in[e, c] != 0.0:
                    flat = False
                    break
            if flat:
                out[e] = UNCHANGEABLE_ROW
    return out


@jit
def dense_qp(h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty):
    """The elastic QP of :func:`elastic_qp` in the trust box as ``G, a, C^T, b``.

    The box is :func:`trust_box` ``(y, radius)``. The form is that of
    :func:`vgt.compiled.dual_qp.solve_qp`: minimise ``1/2 x^T G x - a^T x``
    with ``C^T x >= b`` (the ``m_eq`` tip rows first, as equalities):
    ``G = P`` (nt, nt), ``a = -q`` (nt,), ``C^T`` (m_eq + m_in + 2 nt, nt)
    and ``b`` as :func:`elastic_qp` returns them.
    """
    lo, hi = trust_box(y, radius)
    P, q, _, _, _, _, ct, cb = elastic_qp(h, g, j_eq, c_eq, j_in, c_in, lo, hi, penalty, True)
    return P, -q, ct, cb


@jit
def dense_step(h, g, j_eq, c_eq, j_in, c_in, y, radius, penalty, tol):
    """The QP step in one call: :func:`dense_qp`, its solve, :func:`step_terms`.

    The QP takes the rows' values :func:`qp_row_values`, the KKT residual their own.

    The solve is :func:`vgt.compiled.dual_qp.solve` (Goldfarb-Idnani; the
    kernels' entry of :func:`~vgt.compiled.dual_qp.solve_qp`), ``tol`` the
    bound tolerance of :func:`kkt_residual`. The step is the solution's
    first ``nv`` entries, the multipliers ``-lagrangian`` of the
    tip rows and ``lagrangian`` of the inequality rows (as
    ``structured_sqp._dense_step``).

    Returns ``(solved, d (nv,), lam_eq, lam_in)`` and :func:`step_terms`'s
    eight results for them; not ``solved`` (the rest then empty or zero)
    where the solve failed or its solution is not finite.
    """
    nv, m_eq, m_in = g.shape[0], c_eq.shape[0], c_in.shape[0]
    G, a, ct, b = dense_qp(h, g, j_eq, c_eq, j_in, qp_row_values(j_in, c_in), y, radius, penalty)
    status, x, lagr = dual_solve(G, a, ct, b, m_eq)
    if status != 0 or not np.isfinite(x).all():
        empty = np.zeros(0)
        return False, empty, empty, empty, 0.0, 0.0, 0.0, 0.0, empty, 0.0, 0.0, 0.0
    d = x[:nv]
    lam_eq = -lagr[:m_eq]
    lam_in = lagr[m_eq : m_eq + m_in]
    stat, primal, dual, comp, mu, size, lam_max, gd = step_terms(
        g, d, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol
    )
    return True, d, lam_eq, lam_in, stat, primal, dual, comp, mu, size, lam_max, gd


@jit
def _moved(x, x_ref):
    """``max |x - x_ref|``, NaN propagated (as numpy's ``np.abs(x - x_ref).max()``)."""
    out = 0.0
    for c in range(x.shape[0]):
        v = abs(x[c] - x_ref[c])
        if v != v:
            return v
        out = max(out, v)
    return out


@jit
def iteration_point(values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard):
    """Steps 1-4 of :func:`iteration_terms`: the linearisation and what its Hessian needs.

    Returns ``lin`` (as :func:`iteration_terms`), ``lam_eq``, the cache and
    whether it is new, and ``(h, mu_t, mu_n, d2top, domega, d2g, d2h, rates)``.
    """
    x, theta, nodes, _, _, chords, tip, normal, _, clearance, _, _ = values
    rates = point_rates(values, model)
    dtop, _, _, _, _, _, tip_jac, _, normal_jac, clear_jac = rates
    p = model[0]
    lower, start, scales, k, opts, ng, _, _ = problem
    n = nodes.shape[0]
    refreshed = exact and (
        cache.shape[0] == 0 or _moved(x, second_views(cache, n)[0]) > refresh_tol
    )
    if refreshed:
        cache = packed_second(p, x, theta)
    _, d2top, domega, d2g, d2h = second_views(cache, n)
    f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, viol = linearisation(
        x, lower, start, scales, chords, dtop, d2top, k, opts, tip, tip_jac, normal, normal_jac,
        ng, goal, clearance, clear_jac, True, exact, hard,
    )  # fmt: skip
    if first and exact:
        lam_eq = min_norm_lstsq(j_eq.T, g)
    lin = (f, g, c_eq, j_eq, c_in, j_in, y, viol)
    return lin, lam_eq, cache, refreshed, (h, mu_t, mu_n, d2top, domega, d2g, d2h, rates)


@jit
def iteration_terms(values, cache, refresh_tol, model, problem, goal, lam_eq, prev_pairs, lam_in,
                    first, exact, hard):  # fmt: skip
    """One SQP iteration's terms before its QP, on the compiled chain model, in one call.

    In order, as ``structured_sqp._iteration`` takes them step by step (the reference):

    1. the point's rates (:func:`~vgt.compiled.chain_point.point_rates`);
    2. the modules' exact second derivatives, unless the ``cache``
       (:func:`~vgt.compiled.chain_point.second_views`) holds them for
       actuators no farther than ``refresh_tol`` (max norm) from this
       point's, or the phase is not ``exact`` (the cache then holds zeros);
       an empty cache is none;
    3. :func:`linearisation` with the objective's Hessian;
    4. in the first iteration of an exact phase, the tip multipliers' least-squares
       estimate ``lstsq(J_eq^T, g)`` replaces ``lam_eq``;
    5. :func:`qp_hessian`.

    ``values`` and ``model`` are the point's and its model's tuples
    (:mod:`vgt.compiled.chain_point`); ``problem = (lower, start, scales, k,
    opts, ng, width_sq, max_convexify)`` the constants of :func:`linearisation`
    and :func:`qp_hessian`; ``lam_eq``, ``prev_pairs``, ``lam_in`` the previous
    QP's multipliers.

    Returns ``lin = (f, g, c_eq, j_eq, c_in, j_in, y, violation)``, then
    ``hessian, rows, convexified`` (:func:`qp_hessian`), ``lam_eq``, the
    cache of the second derivatives used and whether it is new.
    """
    lin, lam_eq, cache, refreshed, point = iteration_point(
        values, cache, refresh_tol, model, problem, goal, lam_eq, first, exact, hard
    )
    h, mu_t, mu_n, d2top, domega, d2g, d2h, rates = point
    g, j_eq, j_in = lin[1], lin[3], lin[5]
    _, _, nodes, parent, points, _, tip, normal, pairs, _, ga, gb = values
    _, _, dg, dh, w_pos, w_rot, tip_jac, omega, normal_jac, _ = rates
    _, members, _, kinds, params, _, _, level, local, fd_step = model
    scales, ng, width_sq, max_convexify = problem[2], problem[5], problem[6], problem[7]
    hess, rows, convexified = qp_hessian(
        h, g, j_eq, j_in, mu_t, mu_n, lam_eq, prev_pairs, lam_in, scales[1], width_sq, hard, ng,
        max_convexify, pairs, members, points, ga, gb, kinds, params, fd_step, tip, tip_jac,
        normal, normal_jac, omega, nodes, parent, w_pos, w_rot, dg, dh, d2g, d2h, level, local,
        d2top, domega,
    )  # fmt: skip
    return lin, hess, rows, convexified, lam_eq, cache, refreshed


@jit
def step_terms(g, d, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol):
    """:func:`kkt_residual` with the QP's multipliers, then :func:`step_summary` of its step ``d``.

    Returns ``stationarity, primal, dual, complementarity, bound multipliers
    (nv,), max |d|, max |lambda|, g . d``.
    """
    stat, primal, dual, comp, mu = kkt_residual(g, j_eq, lam_eq, j_in, lam_in, c_eq, c_in, y, tol)
    size, lam_max, gd = step_summary(g, d, lam_eq, lam_in)
    return stat, primal, dual, comp, mu, size, lam_max, gd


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
