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

When the QP of step 2 is infeasible (a start node inside a sphere, whose
linearised row cannot be met within the linearised rod rows; a node at a
sphere's centre, where it reads ``0 >= r^2``), or, at an iterate whose
violation exceeds ``eps2``, its multipliers exceed both the merit's penalty
weight ``1/sigma`` and ``ELASTIC_MULTIPLIER_BOUND`` (a node near a sphere's
centre: the tiny gradient asks for a huge step, and such multipliers, kept
in ``lambda_k`` while the line search cuts ``alpha``, spoil ``W_k`` for many
iterations), Han's elastic step is taken
instead (Han 1977; Fletcher, *Practical Methods of Optimization*, sec. 12.4,
the Sl1QP; SNOPT's elastic mode, Gill, Murray and Saunders 2005, enters on
the same two conditions): slack ``t_j >= 0`` on every linearised row, each
costing the merit's penalty weight ``1/sigma`` per unit, so the QP always has
a solution and its step descends the l1 merit ``P``, which then drives the
violation down. The weight is raised as needed by step 4's own rule: the
elastic multipliers of the rows left with slack equal the weight, so
``||lambda_k||`` reaches it and the rule raises ``1/sigma`` while slack
remains. (Raising it faster, tenfold until the step achieves a tenth of the
feasibility step's decrease as in Byrd, Nocedal and Waltz's steering, was
tried: from starts near a sphere's centre the large weights then stall the
line search, Maratos-like, in more scenes.) Counted as ``elastic_steps``;
every iteration at a feasible iterate (violation ``<= eps2``), or with a
feasible QP whose multipliers are within ``max(1/sigma,
ELASTIC_MULTIPLIER_BOUND)``, is the paper's. (With multipliers within the
weight the elastic QP has the plain QP's solution, the l1 penalty being
exact; the bound leaves moderate multipliers to step 4's rule.)

The run ends ``"infeasible"`` (termination ``solver_failure``, verdict
``infeasible``, as the structured solver's) only at a point of local
infeasibility: the violation positive (``> eps2``) and stationary, i.e. the
*feasibility step* (the elastic QP with weight ``ELASTIC_MAX_WEIGHT``,
nearly a pure minimisation of the linearised violation) decreases the
linearised violation by at most ``eps2`` or at a slope of at most
``ELASTIC_STATIONARY`` times the largest constraint derivative, or does not
move ``X`` (``||d||_1 <= eps1``); and no step along negative curvature of
the violation lowers it. A saddle of the violation (e.g. a chain held on a
sphere's axis by symmetry) is left along that curvature (counted as
``elastic_escapes``). The message says so.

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

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
import scipy.linalg

from ..._checks import check_integer, check_real
from ...errors import InputError
from ..result import FEASIBILITY_TOL, PlanResult, Termination, Verdict
from .problem import PaperProblem

__all__ = ["solve_paper_sqp"]

#: The QP solver of Algorithm 1 (a name in ``qpsolvers.available_solvers``).
DEFAULT_QP_SOLVER = "daqp"

#: QP multipliers (dimensionless) up to this bound at an infeasible iterate are left to
#: step 4's penalty rule; larger ones (beyond ``1/sigma`` too) send it to the elastic step.
ELASTIC_MULTIPLIER_BOUND = 10.0
#: Slack weight (dimensionless, per unit of violation in length unit squared) of the
#: elastic mode's feasibility step, nearly a pure minimisation of the linearised violation.
ELASTIC_MAX_WEIGHT = 1e8
#: The violation is stationary where the feasibility step decreases the linearised
#: violation by less than this fraction of ``max_j |dg_j/dX|`` per unit of its length
#: ``||d||_1`` (a relative slope; ``eps2`` is an absolute floor of the decrease).
ELASTIC_STATIONARY = 1e-6


def _violation(g: np.ndarray) -> float:
    """The l1 violation ``sum_j max(0, -g_j)`` of constraint values ``g`` (length unit squared)."""
    return float(np.sum(np.maximum(0.0, -g)))


def _merit(problem: PaperProblem, X: np.ndarray, inv_sigma: float) -> float:
    return problem.objective(X) + inv_sigma * _violation(problem.constraints(X))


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
        ``"qp_failure"`` (the QP solver failed on a QP subproblem; ``X`` is
        the last iterate), ``"line_search_failure"`` or ``"infeasible"``
        (termination ``solver_failure``, verdict ``infeasible``: ``X`` is a
        point of local infeasibility, see the module docstring). The paper's stopping test bounds
        the *sum* of violations by ``eps2``, while ``success`` needs the largest
        one <= ``FEASIBILITY_TOL`` (1e-6); with the paper's ``eps2 = 1e-5`` a
        converged result can still have ``success`` False (its message says so).
        ``multipliers`` are the last QP's ``lambda*``; ``kkt_residual`` is
        :meth:`PaperProblem.kkt_residual` there.
        ``diagnostics`` holds ``hessian_shifts`` (iterations that needed the
        safeguard), ``max_hessian_shift``, ``penalty_updates``,
        ``penalty_fallbacks``, ``backtracks``, ``corrections`` (accepted
        second-order corrections), ``elastic_steps`` (steps from the elastic
        subproblem), ``elastic_escapes`` (steps along negative curvature of the
        violation), ``qp_solves`` and ``sigma``.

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
            kw[name] = check_real(kw[name], name, low, high, strict=not closed, finite=True)
        if kw["hessian_safeguard"] not in ("abs_eig", "shift"):
            raise InputError(
                "hessian_safeguard", kw["hessian_safeguard"], 'expected "abs_eig" or "shift"'
            )
        for name in ("max_iter", "max_backtracks"):
            check_integer(kw[name], name, 1)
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
            "elastic_escapes": 0,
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
    d, lam_star, err, escape = _qp_step(problem, run, opts, W, gf, g, J)
    if d is None and run.status == "infeasible":
        return False
    if d is None:
        return run.stop("qp_failure", f"QP subproblem at iteration {run.k} failed: {err}")
    if escape:  # already a decrease of the violation: taken whole, multipliers kept
        if run.k >= opts.max_iter:
            return run.stop("iteration_limit")
        run.X = X + d
        run.k += 1
        return True
    run.lam_qp = lam_star
    viol = _violation(g)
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


def _qp_step(problem: PaperProblem, run: _Run, opts: _Options, W, gf, g, J):
    """Step 2: the QP subproblem; if it is infeasible, Han's elastic step instead.

    Returns ``(d, lam_star, error_message, escape)``. ``d`` is None if the QP
    solver failed, or at a point of local infeasibility (then ``run.status``
    is already ``"infeasible"``). ``escape`` True: ``d`` is a step along
    negative curvature of the violation (:func:`_escape_step`), to be taken
    whole, and ``lam_star`` is None.
    """
    d, lam_star, err = _solve_qp(W, gf, -J, g, opts.qp_solver, opts.qp_options)
    run.diag["qp_solves"] += 1
    if d is not None and (
        float(np.max(lam_star, initial=0.0)) <= max(1.0 / run.sigma, ELASTIC_MULTIPLIER_BOUND)
        or _violation(g) <= opts.eps2
    ):
        return d, lam_star, "", False
    if d is not None:
        err = f"its multipliers exceed the penalty weight {1.0 / run.sigma:.3g}"
    # The elastic weight is the penalty weight of the merit: step 4's rule, applied now.
    _update_penalty(run, opts, float(np.max(np.abs(run.lam), initial=0.0)), "penalty_updates")
    d, lam_star, err_e = _elastic_step(run, opts, W, gf, g, J)
    if d is None and run.status == "stationary":
        p = _escape_step(problem, run.X, g, J, opts)
        if p is None:
            run.stop("infeasible", run.message)
            return None, None, "", False
        run.status, run.message = "iteration_limit", ""
        run.diag["elastic_escapes"] += 1
        return p, None, "", True
    if d is None:
        return None, None, f"{err}; the elastic subproblem: {err_e}", False
    run.diag["elastic_steps"] += 1
    return d, lam_star, "", False


def _escape_step(problem: PaperProblem, X, g, J, opts: _Options):
    """A step from a stationary point of the violation ``v`` that lowers it, or None.

    At a first-order stationary point of ``v = sum_j max(0, -g_j)`` that is
    not a local minimiser (e.g. a chain on the axis through a sphere's
    centre, kept there by symmetry), ``v`` decreases along negative curvature
    of its smooth piece ``-sum_{g_j < 0} g_j - sum_{active} y_j g_j`` (``y``
    the active rows' multipliers of the stationarity condition) in the null
    space of the active rows' gradients. The step along the most negative
    curvature ``ev``, followed by the least-norm correction that gives the
    active rows back their values to second order (the second-order
    correction, as in the line search), starts at the length where the
    quadratic model reaches 0 (at most ``rod_max``) and is cut by ``rho``,
    both signs tried, until ``v`` decreases by ``eta`` times the model's
    decrease. None: no such curvature, or no decrease (a point of local
    infeasibility).
    """
    viol = _violation(g)
    tol = 1e-6 * problem.rod_max**2  # rows this close to 0, of either sign, are active
    violated = g < -tol
    active = np.abs(g) <= tol
    Q = problem.constraint_hessians()
    Hv = -np.sum(Q[violated], axis=0)
    null = np.eye(len(X))
    if np.any(active):
        J_a = J[active]
        y = np.linalg.lstsq(J_a.T, -np.sum(J[violated], axis=0), rcond=None)[0]
        Hv -= np.tensordot(np.clip(y, 0.0, 1.0), Q[active], axes=1)
        null = scipy.linalg.null_space(J_a)
    if null.shape[1] == 0:
        return None
    ev, V = np.linalg.eigh(null.T @ Hv @ null)
    if not ev[0] < -opts.hessian_floor:
        return None
    u = null @ V[:, 0]
    restore = np.linalg.pinv(J[active]) if np.any(active) else None
    step = min(float(np.sqrt(2.0 * viol / -ev[0])), problem.rod_max)
    for _ in range(opts.max_backtracks + 1):
        for p in (step * u, -step * u):
            if restore is not None:  # back onto the active rows, to second order
                p = p - restore @ (problem.constraints(X + p)[active] - g[active])
            if _violation(problem.constraints(X + p)) <= viol + opts.eta * 0.5 * ev[0] * step**2:
                return p
        step *= opts.rho
    return None


def _linearised_violation(g: np.ndarray, J: np.ndarray, d: np.ndarray) -> float:
    """``sum_j max(0, -(g_j + H_j d))``: the l1 violation of the linearised rows at ``d``."""
    return _violation(g + J @ d)


def _elastic_step(run: _Run, opts: _Options, W, gf, g, J):
    """Han's elastic step at the merit's weight ``1/sigma``, or the stationarity verdict.

    Returns ``(d, lam_star, error_message)``; ``d`` None with an empty message
    when the violation is stationary (``run.status`` is then ``"stationary"``
    with the message of a point of local infeasibility, for
    :func:`_escape_step` to confirm).
    """
    viol = _violation(g)
    weight = 1.0 / run.sigma
    d, lam, err = _solve_elastic_qp(W, gf, g, J, weight, viol, opts)
    run.diag["qp_solves"] += 1
    if d is None or _linearised_violation(g, J, d) <= opts.eps2:
        return d, lam, err
    # Slack is left: compare with the feasibility step, the most the linearisation allows.
    d_feas, _, err = _solve_elastic_qp(W, gf, g, J, ELASTIC_MAX_WEIGHT, viol, opts)
    run.diag["qp_solves"] += 1
    if d_feas is None:
        return None, None, err
    best = viol - _linearised_violation(g, J, d_feas)
    length = float(np.sum(np.abs(d_feas)))
    slope_scale = ELASTIC_STATIONARY * float(np.max(np.abs(J)))
    if viol > opts.eps2 and (best <= max(opts.eps2, slope_scale * length) or length <= opts.eps1):
        run.stop(
            "stationary",
            f"Point of local infeasibility at iteration {run.k}: the constraint violation "
            f"(sum {viol:.6g}, largest {float(np.max(-g)):.6g} on row {int(np.argmin(g))}) is "
            f"positive and stationary: no step of the linearised constraints decreases it "
            f"(the feasibility step's decrease is {max(best, 0.0):.3g}), nor does a step "
            "along its curvature. Problem (17) may have no feasible point; if it has one, "
            "start elsewhere (x0).",
        )
        return None, None, ""
    return d, lam, ""


def _solve_elastic_qp(W, gf, g, J, weight: float, viol: float, opts: _Options):
    r"""Han's elastic subproblem: a slack ``t_j >= 0`` on every linearised row.

    ``min 1/2 d^T W d + grad f^T d + weight * sum_j t_j`` s.t.
    ``g + H d + t >= 0``, ``t >= 0``. ``d = 0``, ``t = max(0, -g)`` is
    feasible, so it always has a solution, and with ``weight`` the merit's
    penalty weight ``1/sigma`` its step is a descent direction of the l1 merit
    (Fletcher, *Practical Methods of Optimization*, sec. 12.4). The QP solver
    needs a positive definite matrix, so the slacks get the curvature
    ``1e-9 weight / max(viol, 1)``: it changes a slack's cost per unit by at
    most ``1e-9`` of ``weight`` while the slack is below the current
    violation ``viol`` (length unit squared).

    Returns ``(d, lam, error_message)``, ``lam`` the multipliers of the rows
    ``g + H d + t >= 0`` (each in ``[0, weight]``); ``d`` None on failure.
    """
    nx, m = len(gf), len(g)
    P = np.zeros((nx + m, nx + m))
    P[:nx, :nx] = W
    P[nx:, nx:] = (1e-9 * weight / max(viol, 1.0)) * np.eye(m)
    q = np.concatenate([gf, np.full(m, weight)])
    G = np.zeros((2 * m, nx + m))
    G[:m, :nx] = -J
    G[:m, nx:] = -np.eye(m)
    G[m:, nx:] = -np.eye(m)
    h = np.concatenate([g, np.zeros(m)])
    z, mult, err = _solve_qp(P, q, G, h, opts.qp_solver, opts.qp_options)
    if z is None:
        return None, None, err
    return z[:nx], mult[:m], ""


def _result(problem: PaperProblem, run: _Run, opts: _Options, solve_time: float) -> PlanResult:
    """The :class:`PlanResult` of a finished run."""
    run.diag["sigma"] = run.sigma
    X, k = run.X, run.k
    infeasible = run.status == "infeasible"  # a point of local infeasibility
    result = PlanResult(
        termination=Termination.SOLVER_FAILURE if infeasible else Termination(run.status),
        verdict=Verdict.INFEASIBLE if infeasible else None,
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
