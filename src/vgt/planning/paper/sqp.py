r"""The paper's SQP method (its Algorithm 1) for :class:`~vgt.planning.PaperProblem`.

An SQP method in the style of Han (1977) with an l1 exact penalty. At
iterate ``X_k`` with multiplier estimates ``lambda_k``:

1. ``W_k = Hess f - sum_j lambda_kj Hess g_j`` (the Lagrangian Hessian).
   The QP solver needs it positive definite, and the paper's Theorem 2 does not
   ensure that once obstacle or ``ls_min`` multipliers are positive. The
   safeguard (counted in ``diagnostics``): if ``lambda_min(W_k) <
   hessian_floor``, with ``W_k = V diag(ev) V^T``, use

   - ``"abs_eig"`` (default): ``V diag(max(|ev|, hessian_floor)) V^T``, the
     absolute-value eigenvalue modification (Greenstadt; Gill, Murray and
     Wright, *Practical Optimization*, sec. 4.4.2); or
   - ``"shift"``: ``W_k + (hessian_floor - lambda_min) I``.

   The uniform shift keeps the curvature of the other directions but, with
   a large negative eigenvalue, flattens them all towards ``hessian_floor``;
   from starts far from the target (e.g. a target behind the straight start)
   it then takes huge QP steps cut to tiny ``alpha`` and stalls, which is why
   ``"abs_eig"`` is the default. The largest change of an eigenvalue is kept as
   ``max_hessian_shift``.
2. QP subproblem ``min 1/2 d^T W_k d + grad f^T d`` s.t. ``g + H d >= 0``,
   solved through :mod:`qpsolvers` (DAQP's dual active-set method by
   default, ``DEFAULT_QP_SOLVER``): step ``d_k``, multipliers ``lambda*_k``.
3. Stop when ``||d_k||_1 <= eps1`` and ``sum_j max(0, -g_j) <= eps2``.
4. Penalty: ``tau = ||lambda_k||_inf``; keep ``sigma_k = sigma_{k-1}`` if
   ``1/sigma_{k-1} >= tau + delta``, else ``sigma_k = 1/(tau + 2 delta)``.
5. Armijo line search on the merit ``P(X) = f + (1/sigma) sum_j max(0, -g_j)``:
   the first ``alpha = rho^m`` with
   ``P(X_k + alpha d_k) - P(X_k) <= eta alpha P'(X_k; d_k)``, where
   ``P'(X; d) = grad f.d + (1/sigma) sum_j c_j`` and
   ``c_j = -grad g_j.d`` if ``g_j < 0``, ``max(0, -grad g_j.d)`` if ``g_j = 0``,
   ``0`` if ``g_j > 0`` (the exact directional derivative of the l1 term).
   Then ``X_{k+1} = X_k + alpha d_k`` and
   ``lambda_{k+1} = lambda_k + alpha (lambda*_k - lambda_k)``.

Near a solution with active curved constraints (the ordering rows with zero
multipliers, in the paper's own example) the full step can raise the l1
penalty by ``O(|d|^2)`` more than it lowers ``f`` -- the Maratos effect -- so
Armijo keeps cutting ``alpha`` to 1/2 and convergence is only linear. The
option ``second_order_correction=True`` (not in the paper; off by default)
applies the standard remedy (Fletcher; Nocedal & Wright, sec. 18.3): when the
full step fails, solve the QP again with ``g(X_k)`` replaced by
``g(X_k + d_k) - H d_k`` and accept ``X_k + p`` if
``P(X_k + p) - P(X_k) <= eta P'(X_k; d_k)``; else backtrack along ``d_k``.

When the QP of step 2 is infeasible (e.g. a node at a sphere's centre, where
the linearised row reads ``0 >= r^2``), Han's elastic subproblem is solved
instead: slack ``t_j >= 0`` on every violated linearisation, weighted by the
merit's ``1/sigma``, so it always has a solution and its step descends the l1
merit. It is used only then (counted as ``elastic_steps``), so every
iteration with a feasible QP is the paper's; if the elastic solution still
needs slack on a row whose gradient does not vanish, the linearisations
contradict each other and the run stops with ``"qp_failure"`` as before.

Another departure, needed only if it happens: the rule of step 4 uses the current
estimates ``lambda_k``, while descent of ``P`` along ``d_k`` is guaranteed by
``1/sigma >= ||lambda*_k||_inf``. If ``P'(X_k; d_k) >= 0`` the rule is applied
again with ``tau = max(||lambda_k||, ||lambda*_k||)`` (counted as
``penalty_fallbacks``).

Units: for the paper's problem in mm, ``||d||_1`` is in mm (``eps1 = 1e-4``
mm) and the constraint violation in mm^2 (``eps2 = 1e-5`` mm^2, i.e. a rod
length off by about ``1e-8`` mm); both are reachable in double precision
because the iteration converges fast near a solution, so the paper's
defaults are kept. ``W`` and the multipliers are dimensionless.
"""

from __future__ import annotations

import numbers
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers

from ...errors import InputError
from ..result import FEASIBILITY_TOL, PlanResult, Termination
from .problem import PaperProblem

__all__ = ["solve_paper_sqp"]

#: The QP solver of Algorithm 1 (a name in ``qpsolvers.available_solvers``).
DEFAULT_QP_SOLVER = "daqp"


def _option(value: Any, name: str, low: float, high: float = np.inf, *, closed_low=False) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not np.isfinite(float(value))
    ):
        raise InputError(name, value, "expected a finite real number")
    v = float(value)
    ok_low = v >= low if closed_low else v > low
    if not (ok_low and v < high):
        lo = "[" if closed_low else "("
        raise InputError(name, value, f"must lie in {lo}{low}, {high})")
    return v


def _merit(problem: PaperProblem, X: np.ndarray, inv_sigma: float) -> float:
    g = problem.constraints(X)
    return problem.objective(X) + inv_sigma * float(np.sum(np.maximum(0.0, -g)))


def _merit_derivative(gf: np.ndarray, g: np.ndarray, J: np.ndarray, d: np.ndarray, inv_sigma):
    """Directional derivative ``P'(X; d)`` of the l1 merit function."""
    slope = J @ d
    c = np.where(g < 0, -slope, np.where(g == 0, np.maximum(0.0, -slope), 0.0))
    return float(gf @ d + inv_sigma * np.sum(c))


def _solve_qp(W, q, G, h, solver, qp_options):
    """Return ``(d, lam, error_message)`` of the QP; ``d`` is None on failure."""
    qp = qpsolvers.Problem(P=W, q=q, G=G, h=h)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(qp, solver=solver, **qp_options)
    except (qpsolvers.QPError, ValueError) as err:
        return None, None, f"{type(err).__name__}: {err}"
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return (
            None,
            None,
            f"{solver} found no solution (the linearised constraints may be infeasible)",
        )
    return np.asarray(sol.x, float), np.asarray(sol.z, float), ""


def _safeguard(W: np.ndarray, floor: float, how: str) -> tuple[np.ndarray, float]:
    """Return ``W`` made positive definite (eigenvalues >= ``floor``) and ``||change||_2``."""
    ev, V = np.linalg.eigh(W)
    if ev[0] >= floor:
        return W, 0.0
    if how == "shift":
        new = ev + (floor - ev[0])
    else:  # "abs_eig"
        new = np.maximum(np.abs(ev), floor)
    W_pd = (V * new) @ V.T
    return 0.5 * (W_pd + W_pd.T), float(np.max(new - ev))


def _second_order_correction(problem, X, d, W, gf, J, solver, qp_options):
    """Corrected step ``p`` of the QP with constraints ``g(X + d) + H (p - d) >= 0``."""
    h = problem.constraints(X + d) - J @ d
    p, _, _ = _solve_qp(W, gf, -J, h, solver, qp_options)
    return p


def solve_paper_sqp(
    problem: PaperProblem,
    *,
    eta: float = 0.1,
    rho: float = 0.5,
    sigma0: float = 0.8,
    eps1: float = 1e-4,
    eps2: float = 1e-5,
    delta: float = 0.05,
    max_iter: int = 100,
    max_backtracks: int = 60,
    hessian_floor: float = 1e-3,
    hessian_safeguard: str = "abs_eig",
    qp_solver: str = DEFAULT_QP_SOLVER,
    qp_options: dict[str, Any] | None = None,
    x0: Any = None,
    lambda0: Any = None,
    second_order_correction: bool = False,
    record_history: bool = True,
) -> PlanResult:
    """Solve ``problem`` with the paper's Algorithm 1 (see the module docstring).

    Parameters
    ----------
    problem : PaperProblem
        The problem; its ``x0`` and ``lambda0`` are the start unless given here.
    eta : float
        Armijo constant in (0, 1/2).
    rho : float
        Backtracking factor in (0, 1).
    sigma0 : float
        Initial penalty parameter (> 0); the penalty weight is ``1/sigma``.
    eps1 : float
        Stop when ``||d||_1 <= eps1`` (length unit) ...
    eps2 : float
        ... and ``sum_j max(0, -g_j) <= eps2`` (length unit squared).
    delta : float
        Margin (> 0) of the penalty update.
    max_iter : int
        Largest number of iterations (accepted steps), >= 1.
    max_backtracks : int
        Largest ``m`` in ``alpha = rho^m`` before the line search fails.
    hessian_floor : float
        Smallest eigenvalue (dimensionless, > 0) allowed in the QP's ``W``.
    hessian_safeguard : {"abs_eig", "shift"}
        How a ``W`` with an eigenvalue below ``hessian_floor`` is made positive
        definite (see the module docstring).
    qp_solver : str
        A name in ``qpsolvers.available_solvers`` (``DEFAULT_QP_SOLVER``,
        ``"daqp"``, by default).
    qp_options : dict, optional
        Keyword arguments passed to the QP solver.
    x0 : array_like, shape (3n,), optional
        Start, instead of ``problem.x0``.
    lambda0 : float or array_like, shape (m,), optional
        Initial multipliers (>= 0), instead of ``problem.lambda0``.
    second_order_correction : bool
        Not in the paper (default False): when the full step fails the Armijo
        test, first try a second-order correction (see the module docstring).
    record_history : bool
        Keep per-iteration records in ``result.history``.

    Returns
    -------
    PlanResult
        ``status`` is ``"converged"`` (stopping test met), ``"iteration_limit"``,
        ``"qp_failure"`` (a QP subproblem had no solution; ``X`` is the last
        iterate) or ``"line_search_failure"``. The paper's stopping test bounds
        the *sum* of violations by ``eps2``, while ``success`` needs the largest
        one <= ``FEASIBILITY_TOL`` (1e-6); with the paper's ``eps2 = 1e-5`` a
        converged result can still have ``success`` False (its message says so).
        ``multipliers`` are the last QP's ``lambda*``; ``kkt_residual`` is
        :meth:`PaperProblem.kkt_residual` there.
        ``diagnostics`` holds ``hessian_shifts`` (iterations that needed the
        safeguard), ``max_hessian_shift``, ``penalty_updates``,
        ``penalty_fallbacks``, ``backtracks``, ``corrections`` (accepted
        second-order corrections), ``elastic_steps`` (steps from the elastic
        subproblem), ``qp_solves`` and ``sigma``.

    Raises
    ------
    InputError
        If an option is out of range or the QP solver is not available.
    """
    opts = _Options.checked(
        eta=eta,
        rho=rho,
        sigma0=sigma0,
        eps1=eps1,
        eps2=eps2,
        delta=delta,
        max_iter=max_iter,
        max_backtracks=max_backtracks,
        hessian_floor=hessian_floor,
        hessian_safeguard=hessian_safeguard,
        qp_solver=qp_solver,
        qp_options=qp_options,
        second_order_correction=second_order_correction,
        record_history=record_history,
    )
    if not isinstance(problem, PaperProblem):
        raise InputError("problem", type(problem).__name__, "expected a PaperProblem")
    X, lam = problem.start(
        problem.x0 if x0 is None else x0, problem.lambda0 if lambda0 is None else lambda0
    )
    run = _Run(X=X, lam=lam, lam_qp=lam.copy(), sigma=opts.sigma0)
    t0 = time.perf_counter()
    while _iterate(problem, run, opts):
        pass
    return _result(problem, run, opts, time.perf_counter() - t0)


@dataclass(frozen=True)
class _Options:
    """The validated options of :func:`solve_paper_sqp`."""

    eta: float
    rho: float
    sigma0: float
    eps1: float
    eps2: float
    delta: float
    max_iter: int
    max_backtracks: int
    hessian_floor: float
    hessian_safeguard: str
    qp_solver: str
    qp_options: dict[str, Any]
    second_order_correction: bool
    record_history: bool

    @classmethod
    def checked(cls, **kw: Any) -> _Options:
        """Validate every option; raise InputError naming the first bad one."""
        for name, low, high, closed in (
            ("eta", 0.0, 0.5, False),
            ("rho", 0.0, 1.0, False),
            ("sigma0", 0.0, np.inf, False),
            ("eps1", 0.0, np.inf, True),
            ("eps2", 0.0, np.inf, True),
            ("delta", 0.0, np.inf, False),
            ("hessian_floor", 0.0, np.inf, False),
        ):
            kw[name] = _option(kw[name], name, low, high, closed_low=closed)
        if kw["hessian_safeguard"] not in ("abs_eig", "shift"):
            raise InputError(
                "hessian_safeguard", kw["hessian_safeguard"], 'expected "abs_eig" or "shift"'
            )
        for name in ("max_iter", "max_backtracks"):
            val = kw[name]
            if isinstance(val, bool) or not isinstance(val, numbers.Integral) or val < 1:
                raise InputError(name, val, "expected an integer >= 1")
        if kw["qp_solver"] not in qpsolvers.available_solvers:
            raise InputError(
                "qp_solver", kw["qp_solver"], f"expected one of {qpsolvers.available_solvers}"
            )
        kw["qp_options"] = dict(kw["qp_options"] or {})
        return cls(**kw)


@dataclass
class _Run:
    """The state of one run of Algorithm 1."""

    X: np.ndarray
    lam: np.ndarray
    lam_qp: np.ndarray
    sigma: float
    k: int = 0
    status: str = "iteration_limit"
    message: str = ""
    diag: dict[str, Any] = field(
        default_factory=lambda: {
            "hessian_shifts": 0,
            "max_hessian_shift": 0.0,
            "penalty_updates": 0,
            "penalty_fallbacks": 0,
            "backtracks": 0,
            "qp_solves": 0,
            "corrections": 0,
            "elastic_steps": 0,
        }
    )
    hist: dict[str, list[Any]] = field(
        default_factory=lambda: {
            k: []
            for k in ("objective", "merit", "violation", "step_norm", "alpha", "sigma", "shift")
        }
    )

    def stop(self, status: str, message: str = "") -> bool:
        """Record why the run ends; return False (for :func:`_iterate`)."""
        self.status, self.message = status, message
        return False


def _iterate(problem: PaperProblem, run: _Run, opts: _Options) -> bool:
    """One iteration of Algorithm 1 (steps 1-5); False once the run has ended."""
    X = run.X
    f, gf = problem.objective(X), problem.gradient(X)
    g, J = problem.constraints(X), problem.jacobian(X)
    W, shift = _safeguard(
        problem.lagrangian_hessian(X, run.lam), opts.hessian_floor, opts.hessian_safeguard
    )
    if shift > 0:
        run.diag["hessian_shifts"] += 1
        run.diag["max_hessian_shift"] = max(run.diag["max_hessian_shift"], shift)
    d, lam_star, err = _qp_step(run, opts, W, gf, g, J)
    if d is None:
        return run.stop("qp_failure", f"QP subproblem at iteration {run.k} failed: {err}")
    run.lam_qp = lam_star
    viol = float(np.sum(np.maximum(0.0, -g)))
    step_norm = float(np.sum(np.abs(d)))
    if opts.record_history:
        for key, v in (("objective", f), ("violation", viol), ("step_norm", step_norm)):
            run.hist[key].append(v)
        run.hist["shift"].append(shift)
    if step_norm <= opts.eps1 and viol <= opts.eps2:
        return run.stop("converged")
    if run.k >= opts.max_iter:
        return run.stop("iteration_limit")
    slope = _penalty_and_slope(run, opts, lam_star, gf, g, J, d)
    P0 = f + viol / run.sigma
    alpha, step = _line_search(problem, run, opts, d, W, gf, J, P0, slope)
    if opts.record_history:
        run.hist["merit"].append(P0)
        run.hist["sigma"].append(run.sigma)
        run.hist["alpha"].append(alpha if step is not None else 0.0)
    if step is None:
        return run.stop(
            "line_search_failure",
            f"At iteration {run.k} no step along d (||d||_1 = {step_norm:.3g}, "
            f"P'(X; d) = {slope:.3g}) decreased the merit function.",
        )
    run.X = X + step
    run.lam = run.lam + alpha * (lam_star - run.lam)
    run.k += 1
    return True


def _update_penalty(run: _Run, opts: _Options, tau: float, counter: str) -> None:
    """Step 4: keep ``sigma`` if ``1/sigma >= tau + delta``, else ``1/(tau + 2 delta)``."""
    if 1.0 / run.sigma < tau + opts.delta:
        run.sigma = 1.0 / (tau + 2.0 * opts.delta)
        run.diag[counter] += 1


def _penalty_and_slope(run, opts, lam_star, gf, g, J, d) -> float:
    """Step 4 and the merit's slope ``P'(X; d)``, with the fallback rule if it is >= 0."""
    tau = float(np.max(np.abs(run.lam), initial=0.0))
    _update_penalty(run, opts, tau, "penalty_updates")
    slope = _merit_derivative(gf, g, J, d, 1.0 / run.sigma)
    if slope >= 0:
        tau = max(tau, float(np.max(np.abs(lam_star), initial=0.0)))
        _update_penalty(run, opts, tau, "penalty_fallbacks")
        slope = _merit_derivative(gf, g, J, d, 1.0 / run.sigma)
    return slope


def _line_search(problem, run, opts, d, W, gf, J, P0, slope):
    """Step 5: Armijo backtracking on the l1 merit; ``(alpha, step)``, ``step`` None on failure."""
    alpha = 1.0
    if not slope < 0:
        return alpha, None
    inv_sigma = 1.0 / run.sigma
    for m in range(opts.max_backtracks + 1):
        if _merit(problem, run.X + alpha * d, inv_sigma) - P0 <= opts.eta * alpha * slope:
            return alpha, alpha * d
        if m == 0 and opts.second_order_correction:
            p = _second_order_correction(
                problem, run.X, d, W, gf, J, opts.qp_solver, opts.qp_options
            )
            run.diag["qp_solves"] += 1
            if p is not None and _merit(problem, run.X + p, inv_sigma) - P0 <= opts.eta * slope:
                run.diag["corrections"] += 1
                return alpha, p
        alpha *= opts.rho
        run.diag["backtracks"] += 1
    return alpha, None


def _qp_step(run: _Run, opts: _Options, W, gf, g, J):
    """Step 2: the QP subproblem; if it is infeasible, Han's elastic subproblem instead.

    Returns ``(d, lam_star, error_message)``; ``d`` is None only if both fail.
    """
    d, lam_star, err = _solve_qp(W, gf, -J, g, opts.qp_solver, opts.qp_options)
    run.diag["qp_solves"] += 1
    if d is not None:
        return d, lam_star, ""
    # The elastic weight is the penalty weight of the merit: step 4's rule, applied now.
    _update_penalty(run, opts, float(np.max(np.abs(run.lam), initial=0.0)), "penalty_updates")
    d, lam_star, err_e = _solve_elastic_qp(W, gf, g, J, 1.0 / run.sigma, opts)
    run.diag["qp_solves"] += 1
    if d is None:
        return None, None, f"{err}; the elastic subproblem: {err_e}"
    run.diag["elastic_steps"] += 1
    return d, lam_star, ""


def _solve_elastic_qp(W, gf, g, J, weight: float, opts: _Options):
    r"""Han's elastic subproblem: slack ``t >= 0`` on every violated linearisation.

    ``min 1/2 d^T W d + grad f^T d + weight * sum_{j in V} t_j`` s.t.
    ``g_j + H_j d + t_j >= 0`` (``j in V = {j : g_j < 0}``), ``g_j + H_j d >= 0``
    (the others), ``t >= 0``. ``d = 0``, ``t = -g_V`` is feasible, so it
    always has a solution; with ``weight`` the merit's penalty weight ``1/sigma``
    its step is a descent direction of the l1 merit (Han 1977; Fletcher,
    *Practical Methods of Optimization*, sec. 12.4). The slacks get the
    curvature ``hessian_floor`` (the QP solver needs a positive definite
    matrix), which the slack's linear weight dominates for any real violation.

    Used to step out of a degenerate linearisation: a violated row whose
    gradient vanishes (a node at a sphere's centre: ``0 >= r^2``). If the
    elastic solution still needs slack on a row whose gradient does not
    vanish, the linearised constraints contradict each other wherever the
    step goes, and the step is refused (``d`` None), as the plain QP's.
    """
    viol = np.flatnonzero(g < 0)
    nx, nv = len(gf), len(viol)
    P = np.zeros((nx + nv, nx + nv))
    P[:nx, :nx] = W
    P[nx:, nx:] = opts.hessian_floor * np.eye(nv)
    q = np.concatenate([gf, np.full(nv, weight)])
    G = np.zeros((len(g) + nv, nx + nv))
    G[: len(g), :nx] = -J
    G[viol, nx + np.arange(nv)] = -1.0
    G[len(g) :, nx:] = -np.eye(nv)
    h = np.concatenate([g, np.zeros(nv)])
    z, mult, err = _solve_qp(P, q, G, h, opts.qp_solver, opts.qp_options)
    if z is None:
        return None, None, err
    slack = z[nx:]
    live = np.abs(J[viol]).max(axis=1, initial=0.0) > 0  # rows whose linearisation can move
    tol = 1e-9 * max(1.0, float(np.max(np.abs(g))))
    if np.any(live & (slack > tol)):
        j = int(viol[np.flatnonzero(live & (slack > tol))[0]])
        return None, None, f"row {j} needs slack {slack[viol == j][0]:.3g} even there"
    return z[:nx], mult[: len(g)], ""


def _result(problem: PaperProblem, run: _Run, opts: _Options, solve_time: float) -> PlanResult:
    """The :class:`PlanResult` of a finished run."""
    run.diag["sigma"] = run.sigma
    X, k = run.X, run.k
    result = PlanResult(
        termination=Termination(run.status),
        message=run.message,
        X=X,
        target=problem.target.copy(),
        method="paper_sqp",
        multipliers=run.lam_qp,
        objective=problem.objective(X),
        kkt_residual=problem.kkt_residual(X, run.lam_qp),
        max_violation=problem.max_violation(X),
        iterations=k,
        solve_time=solve_time,
        diagnostics=run.diag,
        history=run.hist if opts.record_history else {},
    )
    if run.status == "converged":
        result.message = (
            f"Converged in {k} iterations: ||d||_1 <= {opts.eps1:g} and total violation "
            f"<= {opts.eps2:g}."
        )
        if not result.success:
            result.message += (
                f" But the largest violation {result.max_violation:.3g} exceeds "
                f"FEASIBILITY_TOL = {FEASIBILITY_TOL:g}, so success is False; use a smaller eps2."
            )
    return result
