r"""Numpy oracles of the paper method's kernels (``vgt.kernels.paper``), for the tests.

Vectorised numpy versions of the same formulas, written independently of the
kernels' loops: the KKT certificate (:func:`certificate`; the dense
definition is ``PaperProblem.kkt_components``), the equal-weight closed forms
(:func:`equal_weight_chains`, straight and folded), their vectorised batch
certificate (:func:`batch_closed_form`) and the single-contact closed forms
(:func:`single_contact_points`, Newton with ``numpy.linalg.solve`` and the
tangent-plane test with ``numpy.linalg.eigvalsh`` for pooled rods). The
tests compare each kernel with them, with tolerances.
"""

from __future__ import annotations

import math

import numpy as np

from vgt.module import cross3
from vgt.planning import PaperProblem
from vgt.planning.paper.fast import rod_multipliers
from vgt.planning.result import FEASIBILITY_TOL


def certificate(problem, x, lam):
    """KKT parts and objective at nodes ``x`` (n, 3) with multipliers ``lam`` (m,), vectorised."""
    n = problem.n
    D = x.copy()
    D[1:] -= x[:-1]
    ls2 = np.einsum("ij,ij->i", D, D)
    g = np.empty(problem.m)
    g[0] = problem.rod_max**2 - ls2[-1]
    g[1] = ls2[0] - problem.rod_min**2
    g[2 : n + 1] = ls2[1:] - ls2[:-1]
    # c = C^T lam_rod = -diff of (lam_g2, nu_1..nu_{n-1}, lam_g1)
    dnu = np.empty(n)
    dnu[:-1] = lam[2 : n + 1] - lam[1:n]
    dnu[-1] = lam[0] - lam[n]
    G = (2.0 * (problem.weights + dnu))[:, None] * D
    st = G
    st[:-1] -= G[1:]
    r = problem.target - x[-1]
    st[-1] -= 2.0 * r
    if problem.n_spheres:
        E = x[None, :, :] - problem.sphere_centers[:, None, :]
        lb = lam[n + 1 :].reshape(-1, n)
        g[n + 1 :] = (np.einsum("bij,bij->bi", E, E) - (problem.sphere_radii**2)[:, None]).ravel()
        st -= 2.0 * np.einsum("bi,bij->ij", lb, E)
    gmin, lmin = g.min(), lam.min()
    parts = {
        "stationarity": float(np.abs(st).max()),
        "complementarity": float(np.abs(lam * g).max()),
        "dual_infeasibility": float(-lmin) if lmin < 0 else 0.0,
        "primal_infeasibility": float(-gmin) if gmin < 0 else 0.0,
    }
    f = float(r @ r + problem.weights @ ls2)
    return parts, f


def single_contact_points(problem: PaperProblem) -> list[tuple[np.ndarray, np.ndarray]]:
    r"""Closed-form optima with one node resting on one sphere (equal weights ``k``).

    Fix the contact node ``O_j = P``. The ``j`` rods before it are then
    optimally equal and collinear (``k sum ls^2 >= k |P|^2 / j``), and the
    ``m = n - j`` rods after it point at ``S_t`` with equal length
    ``b = |S_t - P| / (m + k)``, leaving ``k |S_t - P|^2 / (m + k)``. So,
    while no rod bound or ordering row binds, the reduced objective is the
    isotropic quadratic ``k |P|^2 / j + k |S_t - P|^2 / (m + k)``, whose
    minimiser over the sphere's surface is the point nearest to its free
    minimiser ``Q = j S_t / (n + k)``, the straight optimum's node ``j``:
    ``P = c + R (Q - c) / |Q - c|``. The sphere's multiplier follows from
    stationarity at ``O_j``; every other multiplier is zero.

    One candidate per (sphere, node inside it) pair of the straight optimum;
    a candidate is kept when its rods satisfy ``rod_min <= a <= b <= rod_max``
    (``a = |P| / j``). The caller certifies each with the full KKT test,
    which also rejects candidates where another node enters a sphere.

    Returns
    -------
    list of (X (3n,), lam (m,))
    """
    n, S = problem.n, problem.target
    k = float(problem.weights[0])
    dist = math.sqrt(float(S @ S))
    k_all = problem.weights
    if not (k_all[0] > 0 and np.all(k_all == k_all[0])) or dist == 0.0:
        return []
    L = dist / (n + k)
    if not problem.rod_min < L < problem.rod_max:
        return []  # a rod bound binds already in the straight optimum
    straight = np.multiply.outer(np.arange(1.0, n + 1.0) * L, S / dist)
    out = []
    for s_idx, (c, R) in enumerate(zip(problem.sphere_centers, problem.sphere_radii, strict=True)):
        inside = np.flatnonzero(((straight - c) ** 2).sum(axis=1) < R * R)
        for j0 in inside:
            j = int(j0) + 1
            q = straight[j0] - c
            qn = math.sqrt(float(q @ q))
            if qn < 1e-12 * R:
                continue  # Q at the centre: every side is equal; leave it to the local solver
            P = c + (R / qn) * q
            a = math.sqrt(float(P @ P)) / j
            m = n - j
            x = np.empty((n, 3))
            x[:j] = np.multiply.outer(np.arange(1.0, j + 1.0) / j, P)
            grad = 2.0 * k * a * (P / (a * j))  # d/dO_j of k ls_j^2
            if m:
                e = S - P
                d = math.sqrt(float(e @ e))
                b = d / (m + k)
                if b < a:  # the ordering row between the groups binds: pooled rods
                    pooled = pooled_contact(problem, P, s_idx, j, k)
                    if pooled is not None:
                        out.append(pooled)
                    continue
                if not (problem.rod_min <= a <= b <= problem.rod_max):
                    continue
                ub = e / d
                x[j:] = P + np.multiply.outer(np.arange(1.0, m + 1.0) * b, ub)
                grad = grad - 2.0 * k * b * ub  # d/dO_j of k ls_{j+1}^2
            else:
                if not (problem.rod_min <= a <= problem.rod_max):
                    continue
                x[-1] = P
                grad = grad - 2.0 * (S - P)
            lam = np.zeros(problem.m)
            # stationarity at O_j: grad f = mu * 2 (P - c)
            lam[n + 1 + s_idx * n + j - 1] = float(grad @ (P - c)) / (2.0 * R * R)
            out.append((x.ravel(), lam))
    return out


def pooled_contact(problem, P0, s_idx, j, k, iters=30):
    r"""Single contact at node ``j`` when every rod has the same length ``a = |P| / j``.

    The reduced objective is ``F(P) = k n a^2 + (|S_t - P| - m a)^2`` on the
    sphere number ``s_idx``, ``|P - c| = R``; Newton on its Lagrange system (4 unknowns, solved
    with ``numpy.linalg.solve``) from the nearest point ``P0``. Multipliers:
    the sphere's from the rods before the contact being parallel to their
    force, the rod rows' from :func:`rod_multipliers`.
    """
    n, S = problem.n, problem.target
    c, R = problem.sphere_centers[s_idx], float(problem.sphere_radii[s_idx])
    m = n - j
    eye = np.eye(3)
    P = P0.copy()
    w = P - c
    nu = 0.0
    for it in range(iters):
        pn = math.sqrt(float(P @ P))
        e = S - P
        d = math.sqrt(float(e @ e))
        ph, eh = P / pn, e / d
        a = pn / j
        t = d - m * a
        ga = ph / j
        gd = -eh
        grad = 2.0 * k * n * a * ga + 2.0 * t * (gd - m * ga)
        if it == 0:
            nu = float(grad @ w) / (2.0 * R * R)
        haa = (eye - ph[:, None] * ph) / (j * pn)
        hdd = (eye - eh[:, None] * eh) / d
        v = gd - m * ga
        hess = (
            2.0 * k * n * (ga[:, None] * ga + a * haa)
            + 2.0 * v[:, None] * v
            + 2.0 * t * (hdd - m * haa)
        )
        res = np.concatenate([grad - 2.0 * nu * w, [w @ w - R * R]])
        jac = np.zeros((4, 4))
        jac[:3, :3] = hess - 2.0 * nu * eye
        jac[:3, 3] = -2.0 * w
        jac[3, :3] = 2.0 * w
        try:
            step = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            return None
        P = P + step[:3]
        nu += float(step[3])
        w = P - c
        if np.abs(step[:3]).max() <= 1e-13 * pn:  # quadratic convergence: one step past this
            break
    else:
        return None
    e = S - P
    d = math.sqrt(float(e @ e))
    eh = e / d
    a = math.sqrt(float(P @ P)) / j
    if not (problem.rod_min <= a <= problem.rod_max) or d < m * a:
        return None
    # second order: a minimum, not a saddle, of F on the sphere (tangent-plane Hessian > 0)
    tangent = np.linalg.svd(w[None, :])[2][1:]  # (2, 3), orthonormal to w
    if np.linalg.eigvalsh(tangent @ (hess - 2.0 * nu * eye) @ tangent.T)[0] <= 0:
        return None
    x = np.empty((n, 3))
    x[:j] = np.multiply.outer(np.arange(1.0, j + 1.0) / j, P)
    x[j:] = P + np.multiply.outer(np.arange(1.0, m + 1.0) * a, eh)
    r = S - x[-1]
    ph = P / (a * j)
    wx, rx = cross3(w, ph), cross3(r, ph)
    mu = -float(rx @ wx) / float(wx @ wx)  # rods before the contact parallel to their force
    force = np.repeat(r[None, :], n, axis=0)
    force[:j] += mu * w
    D = x.copy()
    D[1:] -= x[:-1]
    lam = np.zeros(problem.m)
    lam[: n + 1], _ = rod_multipliers(problem.weights, D, force)
    lam[n + 1 + s_idx * n + j - 1] = mu
    return x.ravel(), lam


def equal_weight_length(dist, n: int, rod_min: float, rod_max: float, k0: float):
    """Common rod length ``L`` and the rod force factor ``c`` for equal weights ``k0``.

    ``L = clip(dist / (n + k0), ls_min, ls_max)`` and ``c = k0 - (dist - n L) / L``
    (every rod's stationarity multiplier; the ordering multipliers are linear
    in the rod number). ``dist`` is a float or an array, shape (K,); so are
    ``L`` and ``c``.
    """
    L = np.minimum(np.maximum(dist / (n + k0), rod_min), rod_max)
    return L, k0 - (dist - n * L) / L


def straight_multipliers(c, n: int) -> np.ndarray:
    """Rod-row multipliers, shape (..., n + 1), of the straight equal-weight chain.

    Rows ``rod_max[n]``, ``rod_min[1]``, then ``order[i, i+1]``: with the rod
    force factor ``c`` of :func:`equal_weight_length` (float or shape (K,)),
    ``mu = n c`` if ``c > 0`` else 0 and the rows are ``mu - n c``, ``mu`` and
    ``mu - c i``.
    """
    c = np.asarray(c, dtype=float)[..., None]
    mu = np.where(c > 0, n * c, 0.0)
    return np.concatenate([mu - n * c, mu, mu - c * np.arange(1.0, n)], axis=-1)


def equal_weight_chains(
    targets: np.ndarray, n: int, rod_min: float, rod_max: float, k0: float, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closed-form optima of problem (17) without obstacles, equal weights ``k0 > 0``.

    Parameters
    ----------
    targets : ndarray, shape (K, 3)
    n : int
    rod_min, rod_max : float
    k0 : float
    m : int
        Number of constraint rows (``n + 1 + n * n_spheres``); obstacle rows get 0.

    Returns
    -------
    applies : ndarray of bool, shape (K,)
        False for a target at the base (no direction), where ``x`` is meaningless.
    x : ndarray, shape (K, n, 3)
        Node positions: straight chains, or :func:`folded_chains` where
        ``|S_t| < n ls_min`` (n >= 2).
    lam : ndarray, shape (K, m)
        Multipliers of every row.
    """
    K = len(targets)
    dist = np.sqrt(np.einsum("ij,ij->i", targets, targets))
    applies = dist > 0
    u = targets / np.where(applies, dist, 1.0)[:, None]
    L, c = equal_weight_length(dist, n, rod_min, rod_max, k0)
    i = np.arange(1.0, n + 1.0)
    x = (L[:, None] * i)[:, :, None] * u[:, None, :]
    lam = np.zeros((K, m))
    lam[:, : n + 1] = straight_multipliers(c, n)
    fold = applies & (dist < n * rod_min) if n > 1 else np.zeros(K, dtype=bool)
    if fold.any():
        x[fold], lam[fold, : n + 1] = folded_chains(targets[fold], n, rod_min, k0)
    return applies, x, lam


def folded_chains(
    targets: np.ndarray, n: int, rod_min: float, k0: float
) -> tuple[np.ndarray, np.ndarray]:
    r"""Equal weights, ``0 < |S_t| < n ls_min``, ``n >= 2``: folded chains reaching ``S_t``.

    ``f >= k n ls_min^2`` for every feasible chain, with equality iff every rod
    has length ``ls_min`` and ``O_n = S_t``. One such chain (the optimum is
    not unique): rods ``D_i = a u + h (cos(2 pi i/n) v_1 + sin(2 pi i/n) v_2)``
    with ``a = |S_t|/n``, ``h = sqrt(ls_min^2 - a^2)`` (a helix whose
    perpendicular parts sum to zero). Multipliers: ``c_i = k``, so
    ``lambda_{g2} = n k``, ``nu_i = (n - i) k``, ``lambda_{g1} = 0``.

    Returns
    -------
    x : ndarray, shape (K, n, 3)
    lam_rod : ndarray, shape (K, n + 1)
        Multipliers of the rod rows.
    """
    dist = np.sqrt(np.einsum("ij,ij->i", targets, targets))
    u, a = targets / dist[:, None], dist / n
    h = np.sqrt(np.maximum(rod_min**2 - a * a, 0.0))
    v1, v2 = fold_basis(u)
    ang = 2.0 * np.pi * np.arange(1, n + 1) / n
    D = a[:, None, None] * u[:, None, :] + h[:, None, None] * (
        np.cos(ang)[None, :, None] * v1[:, None, :] + np.sin(ang)[None, :, None] * v2[:, None, :]
    )
    x = np.cumsum(D, axis=1)
    x[:, -1] = targets  # exact in exact arithmetic; remove the round-off
    lam = np.zeros((len(targets), n + 1))
    lam[:, 1] = n * k0
    lam[:, 2:] = k0 * (n - np.arange(1, n))
    return x, lam


def fold_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors, shape (..., 3) each, completing unit ``u``, shape (..., 3), to a frame."""
    helper = np.where(np.abs(u[..., 2:3]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    v1 = np.cross(u, helper)
    v1 /= np.linalg.norm(v1, axis=-1, keepdims=True)
    return v1, np.cross(u, v1)


def batch_closed_form(targets, n, rod_min, rod_max, k0, centers, radii, kkt_tol):
    """Vectorised closed form for equal weights ``k0``: nodes, multipliers, certificate.

    Returns ``(ok, x, lam, parts)`` with ``ok`` shape (k,), ``x`` (k, n, 3),
    ``lam`` (k, m) and ``parts`` a dict of (k,) arrays like
    :meth:`PaperProblem.kkt_components`.
    """
    K = len(targets)
    nb = len(radii)
    m = n + 1 + n * nb
    applies, x, lam = equal_weight_chains(targets, n, rod_min, rod_max, k0, m)
    # Certificate, exactly as PaperProblem.kkt_components defines it.
    D = x.copy()
    D[:, 1:] -= x[:, :-1]
    ls2 = np.einsum("kij,kij->ki", D, D)
    g = np.empty((K, m))
    g[:, 0] = rod_max**2 - ls2[:, -1]
    g[:, 1] = ls2[:, 0] - rod_min**2
    g[:, 2 : n + 1] = np.diff(ls2, axis=1)
    nu = np.concatenate((lam[:, 1:2], lam[:, 2 : n + 1], lam[:, 0:1]), axis=1)
    G = (2.0 * (k0 + np.diff(nu, axis=1)))[:, :, None] * D
    st = G
    st[:, :-1] -= G[:, 1:]
    r = targets - x[:, -1]
    st[:, -1] -= 2.0 * r
    if nb:
        E = x[:, None, :, :] - centers[None, :, None, :]
        g[:, n + 1 :] = (np.einsum("kbij,kbij->kbi", E, E) - radii[None, :, None] ** 2).reshape(
            K, -1
        )
    parts = {
        "stationarity": np.abs(st).max(axis=(1, 2)),
        "complementarity": np.abs(lam * g).max(axis=1),
        "dual_infeasibility": np.maximum(0.0, -lam.min(axis=1)),
        "primal_infeasibility": np.maximum(0.0, -g.min(axis=1)),
    }
    ok = (
        applies
        & (parts["stationarity"] <= kkt_tol * rod_max)
        & (parts["complementarity"] <= kkt_tol * rod_max**2)
        & (parts["dual_infeasibility"] <= kkt_tol)
        & (parts["primal_infeasibility"] <= FEASIBILITY_TOL)
    )
    objective = np.einsum("ij,ij->i", r, r) + k0 * ls2.sum(axis=1)
    return ok, x, lam, parts, objective
