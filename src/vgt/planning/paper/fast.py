r"""A structured solver for the paper's problem (17): closed form first, then a banded IPM.

:func:`solve_paper_fast` returns the same local optimum as Algorithm 1
(:func:`~vgt.planning.solve_paper_sqp`) much faster, and only with a verified
KKT certificate.

1. **Closed form.** Without an active obstacle the global optimum is explicit
   (:meth:`PaperProblem.closed_form_optimum`: all rods along ``u = S_t/|S_t|``,
   lengths ``ls_i``). Its multipliers are explicit too. With rod forces
   ``r = S_t - O_n`` stationarity reads, rod by rod,
   ``(k_i - c_i) D_i = r`` where ``c = C^T lambda_rod`` is the multipliers'
   weight on ``ls_i^2``, so ``c_i = k_i - r.D_i / |D_i|^2``; ``C^T`` is a
   difference operator whose null space is the all-ones vector, so
   ``nu_i = mu - (c_1 + ... + c_i)`` for the ordering rows, ``mu`` for
   ``g_2`` and ``mu - sum c`` for ``g_1``, with the smallest ``mu >= 0``
   that makes them all non-negative. This handles the degenerate ordering
   block analytically (with equal rods every ordering row is active, with a
   multiplier that is zero unless a bound is active). The point is returned
   only if the full certificate (below) holds, obstacles included.
2. **One node on one sphere** (equal weights): with the contact node fixed,
   the rods before it are equal and collinear and those after it point at
   the target, so the rest is a problem in the contact point alone, solved
   in closed form on the sphere (free rods) or by Newton on a 4-unknown
   Lagrange system (pooled rods); see ``vgt.kernels.paper.single_contact_candidates``. Each
   candidate is certified by the full test below; the best certified one wins.
3. **Local solve** otherwise: a primal-dual interior-point method whose
   Newton matrix is banded with half-bandwidth 8 (module
   :mod:`vgt.planning.paper.ipm`), so an iteration costs O(n), from several
   starts: the closed-form chain bent around every violated sphere on four
   sides, plus the caller's warm start. The best certified KKT point wins.

**Certificate.** With ``L0 = rod_max`` (the problem's scale), a point is
certified when ``stationarity <= kkt_tol L0``, ``complementarity <=
kkt_tol L0^2``, ``dual_infeasibility <= kkt_tol`` (the parts of
:meth:`PaperProblem.kkt_components`) and ``max_violation <=
FEASIBILITY_TOL``. ``kkt_residual`` in the result is exactly
:meth:`PaperProblem.kkt_residual` (unscaled), in O(n)
(:meth:`PaperProblem.kkt_certificate`, the compiled certificate). Status
``"converged"`` only when the certificate holds; otherwise the best point
found is returned with ``"infeasible"`` (a violated constraint: termination
``solver_failure``, verdict ``infeasible``) or ``"iteration_limit"``.

**Compiled.** Steps 1 (equal weights) and 2 and every certificate run as
compiled kernels (``vgt.kernels.paper``, Cython: one call each, as numpy's
per-call overhead was their whole cost at n = 3); their independent numpy
oracles are in the tests. :func:`closed_form_point` serves unequal weights
too (``PaperProblem.closed_form_optimum`` and :func:`rod_multipliers`).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..._checks import check_integer, check_real
from ...errors import InputError, PlanningError
from ...kernels.paper import (
    best_single_contact,
    closed_form_certificate,
    equal_weight_closed_form,
)
from ..result import FEASIBILITY_TOL, PlanResult, Termination, Verdict
from .ipm import BandedPaperModel, interior_point
from .problem import PaperProblem, kkt_parts

__all__ = ["solve_paper_fast"]


# ------------------------------------------------------------------ certificate
def _certified(problem: PaperProblem, parts: dict[str, float], kkt_tol: float) -> bool:
    L0 = problem.rod_max
    return (
        parts["stationarity"] <= kkt_tol * L0
        and parts["complementarity"] <= kkt_tol * L0 * L0
        and parts["dual_infeasibility"] <= kkt_tol
        and parts["primal_infeasibility"] <= FEASIBILITY_TOL
    )


def rod_multipliers(
    weights: np.ndarray, D: np.ndarray, force: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Explicit multipliers of the ``n + 1`` rod rows when every rod is parallel to its force.

    Parameters
    ----------
    weights : ndarray, shape (n,)
    D : ndarray, shape (..., n, 3)
        Rod vectors (length unit).
    force : ndarray, shape (..., n, 3) or (..., 1, 3)
        The force on each rod, ``S_t - O_n`` plus the obstacle terms (length unit).

    Returns
    -------
    lam_rod : ndarray, shape (..., n + 1)
        ``(g_1, g_2, ordering 1..n-1)`` multipliers, all >= 0 (dimensionless).
    c : ndarray, shape (..., n)
        ``C^T lam_rod``, the weight on each ``ls_i^2``.
    """
    c = weights - np.sum(force * D, axis=-1) / np.sum(D * D, axis=-1)
    cum = np.cumsum(c, axis=-1)
    mu = np.maximum(0.0, np.max(cum, axis=-1))
    lam = np.empty((*c.shape[:-1], c.shape[-1] + 1))
    lam[..., 0] = mu - cum[..., -1]
    lam[..., 1] = mu
    lam[..., 2:] = mu[..., None] - cum[..., :-1]
    return lam, c


def closed_form_point(problem: PaperProblem) -> tuple[np.ndarray, np.ndarray] | None:
    """The closed-form optimum without obstacles and its multipliers, or None.

    Returns
    -------
    X : ndarray, shape (3n,)
    lam : ndarray, shape (m,)
        Obstacle multipliers are 0. With equal weights and ``|S_t| < n
        rod_min`` a folded chain that reaches ``S_t`` (see
        ``vgt.kernels.paper.equal_weight_closed_form``). None when no
        closed form applies (a zero weight, ``S_t = 0``, or unequal weights
        with ``|S_t| < n rod_min``).
    """
    n, S, k = problem.n, problem.target, problem.weights
    if k[0] > 0 and (n == 1 or not np.any(k != k[0])):
        x = np.empty((n, 3))
        lam = np.empty(problem.m)
        if not equal_weight_closed_form(S, k, problem.rod_min, problem.rod_max, x, lam):
            return None
        return x.reshape(-1), lam
    lam = np.zeros(problem.m)
    try:
        X = problem.closed_form_optimum()
    except PlanningError:
        return None
    x = X.reshape(n, 3)
    rods = np.diff(x, axis=0, prepend=np.zeros((1, 3)))
    lam[: n + 1], _ = rod_multipliers(k, rods, (S - x[-1])[None, :])
    return X, lam


# -------------------------------------------------------------------- starts
def bent_starts(problem: PaperProblem, x: np.ndarray, sides: int = 4) -> list[np.ndarray]:
    """Chains ``x``, shape (n, 3), bent around each sphere a node violates.

    For a violated sphere the node ``j`` deepest inside it is moved to 5% past
    the sphere's surface along ``sides`` directions perpendicular to the chain
    (the first straight away from the centre, the others turned about the
    chain axis by multiples of ``2 pi / sides``); the other nodes follow a
    tent profile (0 at the base and at the tip, 1 at node ``j``).

    Returns
    -------
    list of ndarray, shape (n, 3)
    """
    n = problem.n
    starts = []
    tip = x[-1]
    axis = tip / max(np.linalg.norm(tip), 1e-300)
    idx = np.arange(1, n + 1, dtype=float)
    for c, r in zip(problem.sphere_centers, problem.sphere_radii, strict=True):
        d = np.linalg.norm(x - c, axis=1)
        if np.all(d >= r):
            continue
        j = int(np.argmin(d - r))
        e = c - x[j]
        e = e - (e @ axis) * axis
        if np.linalg.norm(e) < 1e-9 * r:
            e = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 = -e / np.linalg.norm(e)
        e2 = np.cross(axis, e1)
        if j + 1 < n:
            tent = np.where(idx <= j + 1, idx / (j + 1), (n - idx) / (n - j - 1))
        else:
            tent = idx / n
        for q in range(sides):
            ang = 2.0 * math.pi * q / sides
            v = math.cos(ang) * e1 + math.sin(ang) * e2
            # smallest h >= 0 with |x_j + h v - c| = 1.05 r
            w = x[j] - c
            bq = w @ v
            h = -bq + math.sqrt(max(bq * bq - (w @ w - (1.05 * r) ** 2), 0.0))
            starts.append(x + h * tent[:, None] * v)
    return starts


def _check_options(kkt_tol, max_iter, sides):
    if type(kkt_tol) is float and type(max_iter) is int and type(sides) is int:  # fast path
        if kkt_tol > 0 and max_iter >= 1 and sides >= 1:
            return
    check_real(kkt_tol, "kkt_tol", 0.0, strict=True)
    check_integer(max_iter, "max_iter", 1)
    check_integer(sides, "sides", 1)


def solve_paper_fast(
    problem: PaperProblem,
    *,
    kkt_tol: float = 1e-9,
    max_iter: int = 80,
    sides: int = 4,
    x0: Any = None,
    use_closed_form: bool = True,
    use_single_contact: bool = True,
) -> PlanResult:
    """Solve problem (17) exploiting its structure (see the module docstring).

    Parameters
    ----------
    problem : PaperProblem
        The problem. Its own ``x0`` is used as one more start only if the
        structured starts fail.
    kkt_tol : float
        Relative tolerance of the certificate (see the module docstring).
    max_iter : int
        Iteration limit of each interior-point run.
    sides : int
        Number of bending directions per violated sphere.
    x0 : array_like, shape (3n,) or (n, 3), optional
        A warm start (e.g. the plan of a nearby target), tried first.
    use_closed_form : bool
        Try the closed form first, and start the local solver from it (default True).
    use_single_contact : bool
        With ``use_closed_form``, also try the single-contact closed forms
        (``vgt.kernels.paper.best_single_contact``) before the local solver (default True).

    Returns
    -------
    PlanResult
        ``method="paper_fast"``; ``status`` ``"converged"`` only with a
        certificate; ``multipliers`` shape (m,); ``kkt_residual`` and
        ``max_violation`` as :meth:`PaperProblem.kkt_residual` and
        :meth:`PaperProblem.max_violation` define them; ``iterations`` the
        interior-point iterations of all starts; ``diagnostics`` has
        ``path`` (``"closed_form"`` or ``"interior_point"``), ``starts``,
        ``certified_starts``, ``regularised`` (iterations with an inertia
        correction) and ``kkt_components``.

    Raises
    ------
    InputError
        If ``problem`` is not a :class:`PaperProblem` or an option is out of range.
    """
    t0 = time.perf_counter()
    if not isinstance(problem, PaperProblem):
        raise InputError("problem", type(problem).__name__, "expected a PaperProblem")
    _check_options(kkt_tol, max_iter, sides)
    cf = None
    if use_closed_form:
        closed = _certified_closed_form(problem)
        if closed is not None:
            X, lam, parts, f = closed
            if _certified(problem, parts, kkt_tol):
                return _result(
                    problem, "converged", X, lam, parts, f, 0, t0, "closed_form", 1, 1, 0
                )
            cf = (X, lam)  # not certified (an obstacle in the way): the base for what follows
        best = _best_single_contact(problem, kkt_tol) if use_single_contact else None
        if best is not None:
            X, lam, parts, f = best
            return _result(problem, "converged", X, lam, parts, f, 0, t0, "single_contact", 1, 1, 0)
    return _local_solve(problem, cf, kkt_tol, max_iter, sides, x0, t0)


def _certified_closed_form(problem: PaperProblem):
    """:func:`closed_form_point` with its KKT parts and objective: ``(X, lam, parts, f)`` or None.

    Equal weights (straight or folded) are one kernel call
    (``vgt.kernels.paper.closed_form_certificate``); unequal weights take
    :func:`closed_form_point` and the certificate kernel.
    """
    x = np.empty((problem.n, 3))
    lam = np.empty(problem.m)
    applies, st, comp, dual, primal, f = closed_form_certificate(
        problem.target,
        *problem.kernel_arrays,
        x,
        lam,
    )
    if applies:
        return x.reshape(-1), lam, kkt_parts(st, comp, dual, primal), f
    cf = closed_form_point(problem)
    if cf is None:
        return None
    X, lam = cf
    parts, f = problem.kkt_certificate(X.reshape(problem.n, 3), lam)
    return X, lam, parts, f


def _best_single_contact(problem: PaperProblem, kkt_tol: float):
    """The certified single-contact candidate of least objective, or None.

    Returns ``(X, lam, parts, f)``; ties keep the first candidate. One call of
    the kernel ``vgt.kernels.paper.best_single_contact`` (candidates and
    their certificates).
    """
    x = np.empty((problem.n, 3))
    lam = np.empty(problem.m)
    found, st, comp, dual, primal, f = best_single_contact(
        problem.target,
        *problem.kernel_arrays,
        kkt_tol,
        FEASIBILITY_TOL,
        x,
        lam,
    )
    return (x.reshape(-1), lam, kkt_parts(st, comp, dual, primal), f) if found else None


def _local_solve(problem, cf, kkt_tol, max_iter, sides, x0, t0):
    n = problem.n
    model = BandedPaperModel(
        n,
        problem.weights,
        problem.rod_min,
        problem.rod_max,
        problem.target,
        problem.sphere_centers,
        problem.sphere_radii,
    )
    L0 = model.L0
    starts: list[np.ndarray] = []
    if x0 is not None:
        starts.append(problem.start(x0)[0].reshape(n, 3))
    base = cf[0].reshape(n, 3) if cf is not None else problem.x0.reshape(n, 3)
    bends = bent_starts(problem, base, sides)
    starts += bends if bends else [base]
    if cf is None or not bends:
        starts.append(problem.x0.reshape(n, 3))
    best = None
    total_it = n_cert = n_reg = 0
    for st in starts:
        out = interior_point(model, st / L0, max_iter=max_iter)
        total_it += out.iterations
        n_reg += out.regularised
        x = np.ascontiguousarray(out.x * L0)
        X = x.ravel()
        lam = np.ascontiguousarray(out.z, dtype=float)
        parts, f = problem.kkt_certificate(x, lam)
        ok = _certified(problem, parts, kkt_tol)
        n_cert += ok
        key = (not ok, parts["primal_infeasibility"] > FEASIBILITY_TOL, f)
        if best is None or key < best[0]:
            best = (key, X, lam, parts, f)
    assert best is not None  # starts always holds the base chain or its bends
    _, X, lam, parts, f = best
    if _certified(problem, parts, kkt_tol):
        status = "converged"
    elif parts["primal_infeasibility"] > FEASIBILITY_TOL:
        status = "infeasible"
    else:
        status = "iteration_limit"
    tried = len(starts)
    return _result(
        problem, status, X, lam, parts, f, total_it, t0, "interior_point", tried, n_cert, n_reg
    )


def _result(problem, status, X, lam, parts, f, iters, t0, path, starts, n_cert, n_reg):
    nodes = X.reshape(problem.n, 3)
    if status == "converged":
        message = f"KKT certificate verified ({path}, {starts} start(s))."
    else:
        message = (
            f"No start gave a verified KKT point ({path}, {starts} start(s)); "
            "the best point found is returned."
        )
    infeasible = status == "infeasible"  # the best point found violates a constraint
    return PlanResult(
        termination=Termination.SOLVER_FAILURE if infeasible else Termination(status),
        verdict=Verdict.INFEASIBLE if infeasible else None,
        message=message,
        X=X,
        target=problem.target.copy(),
        method="paper_fast",
        nodes=nodes,
        tip=nodes[-1],
        multipliers=lam,
        objective=f,
        kkt_residual=max(parts.values()),
        max_violation=parts["primal_infeasibility"],
        iterations=iters,
        solve_time=time.perf_counter() - t0,
        diagnostics={
            "path": path,
            "starts": starts,
            "certified_starts": int(n_cert),
            "regularised": int(n_reg),
            "kkt_components": parts,
        },
    )
