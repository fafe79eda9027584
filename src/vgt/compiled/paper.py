r"""Kernels of ``vgt.plan(method="paper", solver="fast")``: closed form, certificate, ik verdict.

One call of the paper path on a 3-module chain is a few hundred floating-point
operations; as numpy or plain Python it costs tens of microseconds of
interpreter overhead. These kernels do the arithmetic of one plan in one
compiled call each:

- :func:`closed_form_certificate` -- the equal-weight straight optimum of
  problem (17) with its explicit multipliers
  (:func:`~vgt.planning.paper.closed_form.equal_weight_chains`) and its KKT
  certificate, in one call;
- :func:`batch_closed_form_certificate` -- the same for many targets, for
  :func:`~vgt.planning.paper.batch.solve_paper_batch`;
- :func:`kkt_certificate` -- the KKT parts and objective of any point
  (:func:`~vgt.planning.paper.fast.kkt_parts`,
  :meth:`~vgt.planning.PaperProblem.kkt_components`);
- :func:`chain_ik_stroke` -- the chain's inverse kinematics from node
  positions and the smallest stroke margin (:func:`vgt.chain.chain_ik`,
  :func:`vgt.module.stroke_margin`).

They live together because they serve one path (the structured paper solver
and the verdict :func:`~vgt.planning.api.attach_actuators` puts on its plan).
The numpy functions named above stay the reference; the tests compare every
kernel with them on many seeded random inputs.

Shapes: ``n`` nodes, ``nb`` spheres, ``m = n + 1 + n nb`` constraint rows in
:class:`~vgt.planning.PaperProblem`'s order. Lengths in the problem's unit.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba import jit

__all__ = [
    "batch_closed_form_certificate",
    "chain_ik_stroke",
    "closed_form_certificate",
    "equal_weight_closed_form",
    "kkt_certificate",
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
        stat = max(stat, abs(sx), abs(sy), abs(sz))
    lmin = lam.min()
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


# ------------------------------------------------------------------ closed form
@jit
def equal_weight_closed_form(target, weights, rod_min, rod_max, x, lam):
    """The equal-weight optimum of problem (17) without obstacles, written in place.

    :func:`~vgt.planning.paper.closed_form.equal_weight_chains` for one target:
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
    lam[n + 1 :] = 0.0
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
        ok[q] = (
            st <= kkt_tol * rod_max
            and comp <= kkt_tol * rod_max * rod_max
            and dual <= kkt_tol
            and primal <= feas_tol
        )
        f[q] = fq
        kkt[q] = max(max(max(st, comp), dual), primal)
        viol[q] = primal
    return ok


# ------------------------------------------------------------- ik and stroke
@jit
def _module_lengths(N, r, joint_offset, batten, tx, ty, tz, act, i):
    """One module's inverse kinematics (:func:`vgt.module.scalar.inverse_one`, lengths_one).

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

    The Householder recursion of :func:`vgt.chain.chain_ik_lists` for the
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
