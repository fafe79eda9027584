r"""Kernels of ``vgt.plan(method="paper", solver="fast")``: closed form, certificate, ik verdict.

One call of the paper path on a 3-module chain is a few hundred floating-point
operations; as numpy or plain Python it costs tens of microseconds of
interpreter overhead. These kernels do the arithmetic of one plan in one
compiled call each:

- :func:`closed_form_certificate` -- the equal-weight optimum of problem
  (17) without obstacles (straight or folded) with its explicit multipliers
  (``vgt.planning.paper.closed_form.equal_weight_chains``) and its KKT
  certificate, in one call;
- :func:`batch_closed_form_certificate` -- the same for many targets, for
  :func:`~vgt.planning.paper.batch.solve_paper_batch`;
- :func:`kkt_certificate` -- the KKT parts and objective of any point
  (``vgt.planning.paper.fast.kkt_parts``,
  :meth:`~vgt.planning.PaperProblem.kkt_components`);
- :func:`best_single_contact` -- the single-contact closed forms (one node on
  one sphere, free rods or Newton for pooled rods) and the certified best of
  them (``vgt.planning.paper.fast.single_contact_points``);
  :func:`single_contact_candidates` lists every candidate;
- :func:`chain_ik_stroke` -- the chain's inverse kinematics from node
  positions and the smallest stroke margin (:func:`vgt.chain.chain_ik`,
  :func:`vgt.module.stroke_margin`).

They live together because they serve one path (the structured paper solver
and the verdict ``vgt.planning.api.attach_actuators`` puts on its plan).
The numpy functions named above stay the reference; the tests compare every
kernel with them on many seeded random inputs.

Shapes: ``n`` nodes, ``nb`` spheres, ``m = n + 1 + n nb`` constraint rows in
:class:`~vgt.planning.PaperProblem`'s order. Lengths in the problem's unit.
No kernel raises: where numpy would divide by zero a kernel reports "no
candidate" or "unreachable" through its return value.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba import jit

__all__ = [
    "batch_closed_form_certificate",
    "best_single_contact",
    "chain_ik_stroke",
    "closed_form_certificate",
    "equal_weight_closed_form",
    "kkt_certificate",
    "single_contact_candidates",
]

_SQRT3_2 = math.sqrt(3.0) / 2


# ------------------------------------------------------------------ certificate
@jit
def kkt_certificate(x, lam, target, weights, rod_min, rod_max, centers, radii):
    """KKT parts and objective of problem (17) at nodes ``x`` with multipliers ``lam``.

    Parameters
    ----------
    x : float64 (n, 3)
        Node positions ``O_1..O_n``.
    lam : float64 (m,)
        Multipliers of ``g >= 0``.
    target : float64 (3,)
    weights : float64 (n,)
    rod_min, rod_max : float
    centers : float64 (nb, 3)
    radii : float64 (nb,)

    Returns
    -------
    (stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        As :meth:`~vgt.planning.PaperProblem.kkt_components` defines them, and ``f(x)``.
    """
    n = x.shape[0]
    rx, ry, rz = target[0] - x[n - 1, 0], target[1] - x[n - 1, 1], target[2] - x[n - 1, 2]
    gmin = rod_max**2 - _rod_sq(x, n - 1)
    comp = abs(lam[0] * gmin)
    stat = 0.0
    wls2 = 0.0
    ls2_prev = 0.0
    # node i: the gradient of rod i, G_i = 2 (k_i + dnu_i) D_i, minus that of rod i + 1
    gx, gy, gz, ls2 = _rod_force(x, lam, weights, 0)
    for i in range(n):
        g = ls2 - rod_min**2 if i == 0 else ls2 - ls2_prev
        gmin = min(gmin, g)
        comp = max(comp, abs(lam[1 + i] * g))
        wls2 += weights[i] * ls2
        ls2_prev = ls2
        sx, sy, sz = gx, gy, gz
        if i < n - 1:
            gx, gy, gz, ls2 = _rod_force(x, lam, weights, i + 1)
            sx, sy, sz = sx - gx, sy - gy, sz - gz
        else:
            sx, sy, sz = sx - 2.0 * rx, sy - 2.0 * ry, sz - 2.0 * rz
        for b in range(radii.shape[0]):
            row = n + 1 + b * n + i
            ex, ey, ez = x[i, 0] - centers[b, 0], x[i, 1] - centers[b, 1], x[i, 2] - centers[b, 2]
            g = ex * ex + ey * ey + ez * ez - radii[b] * radii[b]
            gmin = min(gmin, g)
            comp = max(comp, abs(lam[row] * g))
            mult = 2.0 * lam[row]
            sx, sy, sz = sx - mult * ex, sy - mult * ey, sz - mult * ez
        stat = max(max(max(stat, abs(sx)), abs(sy)), abs(sz))
    lmin = _smallest(lam)
    dual = -lmin if lmin < 0 else 0.0
    primal = -gmin if gmin < 0 else 0.0
    f = rx * rx + ry * ry + rz * rz + wls2
    return stat, comp, dual, primal, f


@jit
def _rod_sq(x, i):
    """``ls_i^2 = |O_i - O_{i-1}|^2`` (0-based ``i``, ``O_{-1}`` the base)."""
    dx, dy, dz = x[i, 0], x[i, 1], x[i, 2]
    if i > 0:
        dx, dy, dz = dx - x[i - 1, 0], dy - x[i - 1, 1], dz - x[i - 1, 2]
    return dx * dx + dy * dy + dz * dz


@jit
def _rod_force(x, lam, weights, i):
    """``G_i = 2 (k_i + dnu_i) D_i`` of rod ``i`` (0-based) and ``ls_i^2``.

    ``dnu_i = lam[2 + i] - lam[1 + i]`` (ordering rows), ``lam[0] - lam[n]`` for the last rod.
    """
    n = x.shape[0]
    dx, dy, dz = x[i, 0], x[i, 1], x[i, 2]
    if i > 0:
        dx, dy, dz = dx - x[i - 1, 0], dy - x[i - 1, 1], dz - x[i - 1, 2]
    dnu = lam[2 + i] - lam[1 + i] if i < n - 1 else lam[0] - lam[n]
    s = 2.0 * (weights[i] + dnu)
    return s * dx, s * dy, s * dz, dx * dx + dy * dy + dz * dz


@jit
def _smallest(v):
    """``v.min()`` of a non-empty float64 (k,) (a loop: the array method triples compile time)."""
    out = v[0]
    for i in range(1, v.shape[0]):
        out = min(out, v[i])
    return out


@jit
def _fill(v, start, value):
    """``v[start:] = value`` for a float64 (k,) (a loop, as :func:`_smallest`)."""
    for i in range(start, v.shape[0]):
        v[i] = value


@jit
def _copy(src, dst):
    """``dst[:] = src`` for float64 (k,) arrays of one size (a loop, as :func:`_smallest`)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


# ------------------------------------------------------------------ closed form
@jit
def equal_weight_closed_form(target, weights, rod_min, rod_max, x, lam):
    """The equal-weight optimum of problem (17) without obstacles, written in place.

    ``vgt.planning.paper.closed_form.equal_weight_chains`` for one target:
    applies when every weight equals ``k > 0`` and ``S_t != 0``. Then ``x``
    (float64 (n, 3)) gets the straight chain ``O_i = i L u``, ``L =
    clip(|S_t| / (n + k), rod_min, rod_max)``, or where ``|S_t| < n rod_min``
    (n >= 2) the folded chain of :func:`_folded_chain`; ``lam`` (float64
    (m,)) gets the explicit rod-row multipliers, zero on the obstacle rows.
    Returns whether it applies (``x``, ``lam`` untouched if not).
    """
    n = x.shape[0]
    k0 = weights[0]
    if not k0 > 0:
        return False
    for i in range(1, n):
        if weights[i] != k0:
            return False
    sx, sy, sz = target[0], target[1], target[2]
    dist = math.sqrt(sx * sx + sy * sy + sz * sz)
    if not dist > 0:
        return False
    _fill(lam, n + 1, 0.0)
    if n > 1 and dist < n * rod_min:
        _folded_chain(target, dist, rod_min, k0, x, lam)
        return True
    L = min(max(dist / (n + k0), rod_min), rod_max)
    c = k0 - (dist - n * L) / L
    ux, uy, uz = sx / dist, sy / dist, sz / dist
    for i in range(n):
        s = L * (i + 1.0)
        x[i, 0], x[i, 1], x[i, 2] = s * ux, s * uy, s * uz
    mu = n * c if c > 0 else 0.0  # straight_multipliers
    lam[0] = mu - n * c
    lam[1] = mu
    for i in range(1, n):
        lam[1 + i] = mu - c * i
    return True


@jit
def _folded_chain(target, dist, rod_min, k0, x, lam):
    """:func:`~vgt.planning.paper.closed_form.folded_chains` for one target at ``dist > 0``.

    Rods ``D_i = a u + h (cos(2 pi i/n) v_1 + sin(2 pi i/n) v_2)``, ``a = |S_t|/n``,
    ``h = sqrt(rod_min^2 - a^2)``, with ``v_1, v_2`` of
    :func:`~vgt.planning.paper.closed_form.fold_basis`; the last node is put
    on ``S_t`` exactly. Writes ``x`` (n, 3) and ``lam[:n + 1]``.
    """
    n = x.shape[0]
    ux, uy, uz = target[0] / dist, target[1] / dist, target[2] / dist
    a = dist / n
    h = math.sqrt(max(rod_min**2 - a * a, 0.0))
    # v1 = u x helper / |u x helper|, v2 = u x v1
    if abs(uz) < 0.9:  # helper (0, 0, 1)
        w0, w1, w2 = uy, -ux, 0.0
    else:  # helper (1, 0, 0)
        w0, w1, w2 = 0.0, uz, -uy
    norm = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    v10, v11, v12 = w0 / norm, w1 / norm, w2 / norm
    v20, v21, v22 = uy * v12 - uz * v11, uz * v10 - ux * v12, ux * v11 - uy * v10
    px = py = pz = 0.0
    for i in range(n):
        ang = 2.0 * np.pi * (i + 1) / n
        ca, sa = math.cos(ang), math.sin(ang)
        px += a * ux + h * (ca * v10 + sa * v20)
        py += a * uy + h * (ca * v11 + sa * v21)
        pz += a * uz + h * (ca * v12 + sa * v22)
        x[i, 0], x[i, 1], x[i, 2] = px, py, pz
    x[n - 1, 0], x[n - 1, 1], x[n - 1, 2] = target[0], target[1], target[2]
    lam[0] = 0.0
    lam[1] = n * k0
    for i in range(1, n):
        lam[1 + i] = k0 * (n - i)


@jit
def closed_form_certificate(target, weights, rod_min, rod_max, centers, radii, x, lam):
    """:func:`equal_weight_closed_form` and, where it applies, its :func:`kkt_certificate`.

    Returns
    -------
    (applies, stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        The five numbers are NaN when the closed form does not apply.
    """
    if not equal_weight_closed_form(target, weights, rod_min, rod_max, x, lam):
        return False, np.nan, np.nan, np.nan, np.nan, np.nan
    st, comp, dual, primal, f = kkt_certificate(
        x, lam, target, weights, rod_min, rod_max, centers, radii
    )
    return True, st, comp, dual, primal, f


@jit
def batch_closed_form_certificate(
    targets, weights, rod_min, rod_max, centers, radii, kkt_tol, feas_tol, x, lam, f, kkt, viol
):
    """:func:`closed_form_certificate` for ``K`` targets, and the certificate's verdict.

    Parameters
    ----------
    targets : float64 (K, 3)
    weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate`.
    kkt_tol, feas_tol : float
        The solver's ``kkt_tol`` and ``FEASIBILITY_TOL``.
    x : float64 (K, n, 3)
        Output: the closed-form nodes of each target.
    lam : float64 (K, m)
        Output: their multipliers.
    f, kkt, viol : float64 (K,)
        Output: objective, KKT residual (the largest part) and largest violation.

    Returns
    -------
    ok : bool (K,)
        Where the closed form applies and its certificate holds, as
        :func:`~vgt.planning.paper.fast.solve_paper_fast` tests it. Rows of
        the outputs where it does not apply are left as they were; rows where
        it applies but is not certified are written.
    """
    K = targets.shape[0]
    ok = np.zeros(K, dtype=np.bool_)
    for q in range(K):
        applies, st, comp, dual, primal, fq = closed_form_certificate(
            targets[q], weights, rod_min, rod_max, centers, radii, x[q], lam[q]
        )
        if not applies:
            continue
        ok[q] = _is_certified(st, comp, dual, primal, kkt_tol, rod_max, feas_tol)
        f[q] = fq
        kkt[q] = max(max(max(st, comp), dual), primal)
        viol[q] = primal
    return ok


@jit
def _is_certified(st, comp, dual, primal, kkt_tol, rod_max, feas_tol):
    """The certificate test of :func:`~vgt.planning.paper.fast.solve_paper_fast`."""
    return (
        st <= kkt_tol * rod_max
        and comp <= kkt_tol * rod_max * rod_max
        and dual <= kkt_tol
        and primal <= feas_tol
    )


# ------------------------------------------------------------- single contact
@jit
def single_contact_candidates(target, weights, rod_min, rod_max, centers, radii, xs, lams):
    """Every candidate of ``vgt.planning.paper.fast.single_contact_points``, in its order.

    Parameters
    ----------
    target, weights, rod_min, rod_max, centers, radii
        As for :func:`kkt_certificate` (equal weights, else there is no candidate).
    xs : float64 (nb n, n, 3)
        Output: the candidates' nodes, ``xs[:count]``.
    lams : float64 (nb n, m)
        Output: their multipliers.

    Returns
    -------
    count : int
        One candidate at most per (sphere, straight-optimum node inside it).
    """
    n = xs.shape[1]
    L = _straight_length(target, weights, rod_min, rod_max)
    count = 0
    for b in range(radii.shape[0] if L > 0 else 0):
        for j0 in range(n):
            if _candidate(
                target,
                weights[0],
                L,
                rod_min,
                rod_max,
                centers,
                radii,
                b,
                j0,
                xs[count],
                lams[count],
            ):
                count += 1
    return count


@jit
def _straight_length(target, weights, rod_min, rod_max):
    """Rod length ``|S_t| / (n + k)`` of the straight optimum, or 0 if there is no candidate.

    There is none for unequal weights, ``S_t = 0``, or a rod bound active in
    the straight optimum.
    """
    n = weights.shape[0]
    k = weights[0]
    if not k > 0:
        return 0.0
    for i in range(1, n):
        if weights[i] != k:
            return 0.0
    dist = math.sqrt(target[0] * target[0] + target[1] * target[1] + target[2] * target[2])
    if dist == 0.0:
        return 0.0
    L = dist / (n + k)
    return L if rod_min < L < rod_max else 0.0


@jit
def _candidate(target, k, L, rod_min, rod_max, centers, radii, b, j0, x, lam):
    """The candidate with node ``j0`` (0-based) on sphere ``b``; writes ``x``, ``lam``.

    Returns whether it exists: that node of the straight optimum (rods of
    length ``L``) inside the sphere, and :func:`_contact_candidate` accepting it.
    """
    dist = math.sqrt(target[0] * target[0] + target[1] * target[1] + target[2] * target[2])
    s = (j0 + 1.0) * L
    qx = s * (target[0] / dist) - centers[b, 0]
    qy = s * (target[1] / dist) - centers[b, 1]
    qz = s * (target[2] / dist) - centers[b, 2]
    if not qx * qx + qy * qy + qz * qz < radii[b] * radii[b]:
        return False
    return _contact_candidate(
        target, k, rod_min, rod_max, centers, radii, b, j0 + 1, qx, qy, qz, x, lam
    )


@jit
def _contact_candidate(target, k, rod_min, rod_max, centers, radii, b, j, qx, qy, qz, x, lam):
    """Node ``j`` (1-based) on sphere ``b`` nearest to ``Q = c + q``; writes ``x``, ``lam``.

    Free rods in closed form, pooled rods by :func:`_pooled_contact`. Returns
    whether the candidate exists (its rods within the bounds, Newton converged).
    """
    n = x.shape[0]
    cx, cy, cz, R = centers[b, 0], centers[b, 1], centers[b, 2], radii[b]
    qn = math.sqrt(qx * qx + qy * qy + qz * qz)
    if qn < 1e-12 * R:
        return False  # Q at the centre: every side is equal; left to the local solver
    scale = R / qn
    px, py, pz = cx + scale * qx, cy + scale * qy, cz + scale * qz
    a = math.sqrt(px * px + py * py + pz * pz) / j
    m = n - j
    ex, ey, ez = target[0] - px, target[1] - py, target[2] - pz
    d = math.sqrt(ex * ex + ey * ey + ez * ez)
    bl = d / (m + k)
    if m and bl < a:  # the ordering row between the groups binds: pooled rods
        return _pooled_contact(
            target, k, rod_min, rod_max, centers, radii, b, j, px, py, pz, x, lam
        )
    if not (rod_min <= a <= rod_max and (m == 0 or a <= bl <= rod_max)):
        return False  # (a >= rod_min > 0 from here on)
    for i in range(j):
        t = (i + 1.0) / j
        x[i, 0], x[i, 1], x[i, 2] = t * px, t * py, t * pz
    s = 2.0 * k * a  # d/dO_j of k ls_j^2
    gx, gy, gz = s * (px / (a * j)), s * (py / (a * j)), s * (pz / (a * j))
    if m:
        ex, ey, ez = ex / d, ey / d, ez / d
        for i in range(m):
            t = (i + 1.0) * bl
            x[j + i, 0], x[j + i, 1], x[j + i, 2] = px + t * ex, py + t * ey, pz + t * ez
        s = 2.0 * k * bl  # d/dO_j of k ls_{j+1}^2
        gx, gy, gz = gx - s * ex, gy - s * ey, gz - s * ez
    else:
        x[n - 1, 0], x[n - 1, 1], x[n - 1, 2] = px, py, pz
        gx, gy, gz = gx - 2.0 * ex, gy - 2.0 * ey, gz - 2.0 * ez
    _fill(lam, 0, 0.0)
    # stationarity at O_j: grad f = mu * 2 (P - c)
    mu = gx * (px - cx) + gy * (py - cy) + gz * (pz - cz)
    lam[n + 1 + b * n + j - 1] = mu / (2.0 * R * R)
    return True


@jit
def _pooled_contact(target, k, rod_min, rod_max, centers, radii, b, j, px, py, pz, x, lam):
    """:func:`~vgt.planning.paper.fast._pooled_contact`: every rod of length ``a = |P| / j``.

    Newton on the Lagrange system of ``F(P) = k n a^2 + (|S_t - P| - m a)^2``
    on sphere ``b`` from ``P``; writes ``x``, ``lam`` and returns True for a
    converged minimum (tangent-plane Hessian > 0) whose rods are within the
    bounds. Where numpy would divide by zero (``P`` at the base or at the
    target, rods parallel to the contact normal) there is no candidate.
    """
    n = x.shape[0]
    cx, cy, cz, R = centers[b, 0], centers[b, 1], centers[b, 2], radii[b]
    grad, hess = np.empty(3), np.empty((3, 3))
    jac, step = np.empty((4, 4)), np.empty(4)
    nu = 0.0
    for it in range(31):
        if it == 30:
            return False  # no convergence
        if not _pooled_derivatives(target, px, py, pz, k, n, j, grad, hess):
            return False
        wx, wy, wz = px - cx, py - cy, pz - cz
        if it == 0:
            nu = (grad[0] * wx + grad[1] * wy + grad[2] * wz) / (2.0 * R * R)
        _lagrange_system(grad, hess, nu, wx, wy, wz, R, jac, step)
        if not _solve4(jac, step):
            return False
        pn = math.sqrt(px * px + py * py + pz * pz)
        px, py, pz, nu = px + step[0], py + step[1], pz + step[2], nu + step[3]
        if max(max(abs(step[0]), abs(step[1])), abs(step[2])) <= 1e-13 * pn:
            break  # quadratic convergence: one step past this
    wx, wy, wz = px - cx, py - cy, pz - cz
    ex, ey, ez = target[0] - px, target[1] - py, target[2] - pz
    d = math.sqrt(ex * ex + ey * ey + ez * ez)
    a = math.sqrt(px * px + py * py + pz * pz) / j
    if not (rod_min <= a <= rod_max) or d < (n - j) * a:
        return False
    for r in range(3):  # the Lagrangian's Hessian, at the last Newton point
        hess[r, r] -= 2.0 * nu
    if not _tangent_min_eig(hess, wx, wy, wz) > 0:
        return False  # a saddle of F on the sphere, not a minimum
    _pooled_chain(px, py, pz, a, j, ex / d, ey / d, ez / d, x)
    _fill(lam, 0, 0.0)
    return _pooled_multipliers(target, x, px, py, pz, wx, wy, wz, a, j, k, b, lam)


@jit
def _pooled_derivatives(target, px, py, pz, k, n, j, grad, hess):
    """Gradient and Hessian of the pooled ``F(P)`` into ``grad`` (3,), ``hess`` (3, 3).

    Returns False (nothing written) for ``P`` at the base or at the target.
    """
    m = n - j
    pn = math.sqrt(px * px + py * py + pz * pz)
    ex, ey, ez = target[0] - px, target[1] - py, target[2] - pz
    d = math.sqrt(ex * ex + ey * ey + ez * ez)
    if pn == 0.0 or d == 0.0:
        return False
    ph = (px / pn, py / pn, pz / pn)
    eh = (ex / d, ey / d, ez / d)
    a = pn / j
    t = d - m * a
    ga = (ph[0] / j, ph[1] / j, ph[2] / j)
    v = (-eh[0] - m * ga[0], -eh[1] - m * ga[1], -eh[2] - m * ga[2])
    for r in range(3):
        grad[r] = 2.0 * k * n * a * ga[r] + 2.0 * t * v[r]
        for q in range(3):
            eye = 1.0 if r == q else 0.0
            haa = (eye - ph[r] * ph[q]) / (j * pn)
            hdd = (eye - eh[r] * eh[q]) / d
            hess[r, q] = (
                2.0 * k * n * (ga[r] * ga[q] + a * haa)
                + 2.0 * v[r] * v[q]
                + 2.0 * t * (hdd - m * haa)
            )
    return True


@jit
def _lagrange_system(grad, hess, nu, wx, wy, wz, R, jac, rhs):
    """Newton system of ``grad F = 2 nu w``, ``|w|^2 = R^2`` (``w = P - c``): ``jac``, ``rhs``."""
    w = (wx, wy, wz)
    for r in range(3):
        for q in range(3):
            jac[r, q] = hess[r, q] - (2.0 * nu if r == q else 0.0)
        jac[r, 3] = -2.0 * w[r]
        jac[3, r] = 2.0 * w[r]
        rhs[r] = -(grad[r] - 2.0 * nu * w[r])
    jac[3, 3] = 0.0
    rhs[3] = -(wx * wx + wy * wy + wz * wz - R * R)


@jit
def _solve4(A, rhs):
    """Solve ``A y = rhs`` in place (``rhs`` becomes ``y``): Gaussian elimination, partial pivoting.

    ``A`` (4, 4) is overwritten. Returns False for an exactly singular ``A``
    (a zero pivot, as LAPACK's ``gesv`` reports it).
    """
    N = A.shape[0]
    for col in range(N):
        piv = col
        for r in range(col + 1, N):
            if abs(A[r, col]) > abs(A[piv, col]):
                piv = r
        if A[piv, col] == 0.0:
            return False
        if piv != col:
            for q in range(N):
                A[col, q], A[piv, q] = A[piv, q], A[col, q]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for r in range(col + 1, N):
            f = A[r, col] / A[col, col]
            for q in range(col, N):
                A[r, q] -= f * A[col, q]
            rhs[r] -= f * rhs[col]
    for r in range(N - 1, -1, -1):
        acc = rhs[r]
        for q in range(r + 1, N):
            acc -= A[r, q] * rhs[q]
        rhs[r] = acc / A[r, r]
    return True


@jit
def _tangent_min_eig(H, wx, wy, wz):
    """Smallest eigenvalue of symmetric ``H`` (3, 3) on the plane normal to ``w`` (NaN if w = 0)."""
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn == 0.0:
        return np.nan
    ux, uy, uz = wx / wn, wy / wn, wz / wn
    if abs(uz) < 0.9:  # t1 = u x e_z
        ax, ay, az = uy, -ux, 0.0
    else:  # t1 = u x e_x
        ax, ay, az = 0.0, uz, -uy
    an = math.sqrt(ax * ax + ay * ay + az * az)
    t1 = (ax / an, ay / an, az / an)
    t2 = (uy * t1[2] - uz * t1[1], uz * t1[0] - ux * t1[2], ux * t1[1] - uy * t1[0])
    m00 = m11 = m01 = 0.0
    for r in range(3):
        for q in range(3):
            m00 += t1[r] * H[r, q] * t1[q]
            m11 += t2[r] * H[r, q] * t2[q]
            m01 += t1[r] * H[r, q] * t2[q]
    half = 0.5 * (m00 - m11)
    return 0.5 * (m00 + m11) - math.sqrt(half * half + m01 * m01)


@jit
def _pooled_chain(px, py, pz, a, j, ux, uy, uz, x):
    """Nodes of the pooled contact: ``j`` rods to ``P``, then rods of length ``a`` along ``u``."""
    n = x.shape[0]
    for i in range(j):
        t = (i + 1.0) / j
        x[i, 0], x[i, 1], x[i, 2] = t * px, t * py, t * pz
    for i in range(n - j):
        t = (i + 1.0) * a
        x[j + i, 0], x[j + i, 1], x[j + i, 2] = px + t * ux, py + t * uy, pz + t * uz


@jit
def _pooled_multipliers(target, x, px, py, pz, wx, wy, wz, a, j, k, b, lam):
    """Multipliers of the pooled contact into ``lam`` (rod rows and sphere ``b``'s row).

    The sphere's ``mu`` makes the rods before the contact parallel to their
    force; the rod rows follow as in :func:`~vgt.planning.paper.fast.rod_multipliers`.
    Returns False (no candidate) when ``w = P - c`` is parallel to ``P``.
    """
    n = x.shape[0]
    rx, ry, rz = target[0] - x[n - 1, 0], target[1] - x[n - 1, 1], target[2] - x[n - 1, 2]
    hx, hy, hz = px / (a * j), py / (a * j), pz / (a * j)
    cwx, cwy, cwz = wy * hz - wz * hy, wz * hx - wx * hz, wx * hy - wy * hx  # w x ph
    crx, cry, crz = ry * hz - rz * hy, rz * hx - rx * hz, rx * hy - ry * hx  # r x ph
    ww = cwx * cwx + cwy * cwy + cwz * cwz
    if ww == 0.0:
        return False
    mu = -(crx * cwx + cry * cwy + crz * cwz) / ww
    cums = np.empty(n)
    cum = 0.0
    top = 0.0
    for i in range(n):
        dx, dy, dz = x[i, 0], x[i, 1], x[i, 2]
        if i > 0:
            dx, dy, dz = dx - x[i - 1, 0], dy - x[i - 1, 1], dz - x[i - 1, 2]
        fx, fy, fz = (rx + mu * wx, ry + mu * wy, rz + mu * wz) if i < j else (rx, ry, rz)
        cum += k - (fx * dx + fy * dy + fz * dz) / (dx * dx + dy * dy + dz * dz)
        cums[i] = cum
        top = max(top, cum)
    lam[0] = top - cums[n - 1]
    lam[1] = top
    for i in range(n - 1):
        lam[2 + i] = top - cums[i]
    lam[n + 1 + b * n + j - 1] = mu
    return True


@jit
def best_single_contact(
    target, weights, rod_min, rod_max, centers, radii, kkt_tol, feas_tol, x_best, lam_best
):
    """The certified :func:`single_contact_candidates` candidate of least objective.

    Writes it to ``x_best`` (float64 (n, 3)) and ``lam_best`` (float64 (m,));
    ties keep the first candidate.

    Returns
    -------
    (found, stationarity, complementarity, dual_infeasibility, primal_infeasibility, objective)
        The certificate of the best candidate (NaN when none is certified).
    """
    n = x_best.shape[0]
    x, lam = np.empty((n, 3)), np.empty(lam_best.shape[0])
    L = _straight_length(target, weights, rod_min, rod_max)
    found = False
    best = (np.nan, np.nan, np.nan, np.nan, np.nan)
    for b in range(radii.shape[0] if L > 0 else 0):
        for j0 in range(n):
            if not _candidate(
                target, weights[0], L, rod_min, rod_max, centers, radii, b, j0, x, lam
            ):
                continue
            st, comp, dual, primal, f = kkt_certificate(
                x, lam, target, weights, rod_min, rod_max, centers, radii
            )
            if _is_certified(st, comp, dual, primal, kkt_tol, rod_max, feas_tol) and (
                not found or f < best[4]
            ):
                found = True
                best = (st, comp, dual, primal, f)
                for i in range(n):
                    x_best[i, 0], x_best[i, 1], x_best[i, 2] = x[i, 0], x[i, 1], x[i, 2]
                _copy(lam, lam_best)
    return found, best[0], best[1], best[2], best[3], best[4]


# ------------------------------------------------------------- ik and stroke
@jit
def _module_lengths(N, r, joint_offset, batten, tx, ty, tz, act, i):
    """One module's inverse kinematics (the numba copy of ``vgt.kernels.kinematics.inverse``).

    Writes ``act[i]`` and returns the reachability code (0 reachable, 1 behind
    the base, ``2 + side`` for a side with no root), as :func:`vgt.module.inverse_angles`.
    """
    rho = math.sqrt(tx * tx + ty * ty + tz * tz)
    if not rho > 0 or not tx > 0:
        return 1
    ux, uy, uz = tx / rho, ty / rho, tz / rho
    half_d = 0.5 * (rho - joint_offset)
    b = N * ux
    cos = np.empty(3)
    sin = np.empty(3)
    for side in range(3):
        if side == 0:
            a = N * (uy * 1.0 + uz * 0.0)
        elif side == 1:
            a = N * (uy * -0.5 + uz * _SQRT3_2)
        else:
            a = N * (uy * -0.5 + uz * -_SQRT3_2)
        c = half_d + (r / N) * a
        r2 = a * a + b * b
        disc = r2 - c * c
        if disc < 0:
            return 2 + side
        w = math.sqrt(disc)
        cp, sp = (a * c - b * w) / r2, (b * c + a * w) / r2
        cm, sm = (a * c + b * w) / r2, (b * c - a * w) / r2
        if sp > 0 and not (sm > 0 and cm < cp):
            cos[side], sin[side] = cp, sp
        elif sm > 0:
            cos[side], sin[side] = cm, sm
        else:
            return 2 + side
    n2 = N * N
    base = batten**2 / 4 + 2 * n2
    for side in range(3):
        j = (side + 1) % 3
        sq = (
            base
            + n2 * (cos[side] * cos[j] - 2 * sin[side] * sin[j])
            - 3 * N * r * (cos[side] + cos[j])
        )
        act[i, side] = math.sqrt(sq)
    return 0


@jit
def chain_ik_stroke(nodes, N, r, joint_offset, batten, act_min, act_max, act):
    """Actuator lengths of a chain from its nodes, and its smallest stroke margin.

    The Householder recursion of :func:`vgt.chain.chain_ik` for the
    frames, :func:`_module_lengths` per module.

    Parameters
    ----------
    nodes : float64 (n, 3)
        World positions of ``O_1..O_n``.
    N, r, joint_offset, batten : float
        :class:`~vgt.geometry.ModuleGeometry`'s ``N``, ``r``, ``joint_offset``, ``batten``.
    act_min, act_max : float
        The stroke.
    act : float64 (n, 3)
        Output: the actuator lengths (rows past an unreachable module are undefined).

    Returns
    -------
    (code, module, tx, ty, tz, margin, mi, mk)
        ``code`` 0 when every module is reachable, else the reachability code of
        module ``module`` (0-based) whose local top centre is ``(tx, ty, tz)``;
        ``margin = min(l - act_min, act_max - l)`` over all actuators, first
        attained at module ``mi``, actuator ``mk`` (NaN, -1, -1 when unreachable).
    """
    n = nodes.shape[0]
    # rows of R (top frame -> world), R_0 = I
    r00, r01, r02 = 1.0, 0.0, 0.0
    r10, r11, r12 = 0.0, 1.0, 0.0
    r20, r21, r22 = 0.0, 0.0, 1.0
    px = py = pz = 0.0
    for i in range(n):
        dx, dy, dz = nodes[i, 0] - px, nodes[i, 1] - py, nodes[i, 2] - pz
        tx = r00 * dx + r10 * dy + r20 * dz
        ty = r01 * dx + r11 * dy + r21 * dz
        tz = r02 * dx + r12 * dy + r22 * dz
        code = _module_lengths(N, r, joint_offset, batten, tx, ty, tz, act, i)
        if code:
            return code, i, tx, ty, tz, np.nan, -1, -1
        if i == n - 1:
            break
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / norm, dy / norm, dz / norm
        # R_i = (I - 2 u u^T) R_{i-1} diag(-1, 1, 1), row by row
        c0 = 2.0 * (ux * r00 + uy * r10 + uz * r20)
        c1 = 2.0 * (ux * r01 + uy * r11 + uz * r21)
        c2 = 2.0 * (ux * r02 + uy * r12 + uz * r22)
        r00, r01, r02 = ux * c0 - r00, r01 - ux * c1, r02 - ux * c2
        r10, r11, r12 = uy * c0 - r10, r11 - uy * c1, r12 - uy * c2
        r20, r21, r22 = uz * c0 - r20, r21 - uz * c1, r22 - uz * c2
        px, py, pz = nodes[i, 0], nodes[i, 1], nodes[i, 2]
    worst, wi, wk = np.inf, 0, 0
    for i in range(n):
        for k in range(3):
            v = act[i, k]
            m = min(v - act_min, act_max - v)
            if m < worst:
                worst, wi, wk = m, i, k
    return 0, -1, 0.0, 0.0, 0.0, worst, wi, wk
