"""One SLSQP solve of a :class:`~vgt.planning.physical.problem.PhysicalProblem`.

:func:`slsqp_solve` runs scipy's SLSQP (analytic Jacobians) with an
active-set screen of the clearance rows, and :func:`polish_tip` pushes the
tip error of an ``exact`` solve to rounding level by Gauss-Newton steps in
the stroke. :func:`single_blas_thread` keeps BLAS to one thread around them.
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from .problem import PhysicalProblem

__all__ = ["SCREEN_ROUNDS", "polish_tip", "single_blas_thread", "slsqp_solve"]

#: Re-solves allowed when a screened-out member x obstacle pair ends violated,
#: before the solve is repeated with every pair.
SCREEN_ROUNDS = 3

#: Re-solves allowed in all for pairs (obstacle or self) that end violated unseen;
#: the self rows only grow, so a solve that still ends through itself stops here
#: and the from-scratch check refuses it.
MAX_ROUNDS = 2 * SCREEN_ROUNDS


def _slsqp_once(problem: PhysicalProblem, x0, phase: str, opts):
    """One scipy SLSQP run on the rows the problem currently sees."""
    from scipy.optimize import minimize

    cons = []
    if problem.n_inequalities:
        cons.append({"type": "ineq", "fun": problem.inequality, "jac": problem.inequality_jac})
    if phase == "exact":
        cons.append(
            {"type": "eq", "fun": problem.tip_constraint, "jac": problem.tip_constraint_jac}
        )
    return minimize(
        problem.solver_objective(phase),
        np.clip(problem.to_y(x0), 0.0, 1.0),
        jac=True,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * (3 * problem.n),
        constraints=cons,
        options={"maxiter": opts["max_iter"], "ftol": opts["ftol"]},
    )


def slsqp_solve(problem: PhysicalProblem, x0, phase: str, opts, target=None):
    """SLSQP from ``x0`` with an active-set screen of the clearance rows.

    ``phase`` is ``"exact"`` or ``"reach"``. Only the member x obstacle pairs
    closer to contact at ``x0`` than ``screen * L + |tip(x0) - S_t|`` (a bound
    on how far the solve moves the truss, plus a margin) are given to SLSQP;
    at the end every pair is re-evaluated and, if a screened-out pair is
    violated, it joins the set (with every pair now within the screen
    distance) and the solve resumes from there, at most
    :data:`SCREEN_ROUNDS` times before the screen is dropped. The self rows
    likewise (:meth:`PhysicalProblem.screen_self`): the pairs near contact at
    ``x0``, then those a solve ended below ``self_clearance`` with, with the
    pairs near contact there (at most :data:`MAX_ROUNDS` re-solves in all).

    Returns
    -------
    x : array, shape (3n,)
        End point (tip-polished for ``"exact"``).
    res : OptimizeResult
        scipy's result of the last run (``nit`` summed over the runs);
        ``multipliers`` scattered to one per pair (:meth:`PhysicalProblem.full_multipliers`);
        ``self_rows`` the number of self rows of the last run.
    kkt : KKTResidual or None
        Of the end point for the whole problem (every pair).
    """
    saved = problem.target
    if target is not None:
        problem.target = np.asarray(target, dtype=float)
    try:
        x = np.asarray(x0, dtype=float).ravel()
        distance = np.inf
        if np.isfinite(opts["screen"]) and problem.obstacles:
            move = float(np.linalg.norm(problem.evaluate(x).tip - problem.target))
            distance = opts["screen"] * problem.length + move
            problem.screen(x, distance)
        problem.screen_self(x)
        nit, rounds = 0, 0
        while True:
            res = _slsqp_once(problem, x, phase, opts)
            nit += int(res.nit)
            x = problem.to_x(res.x)
            viol, short = 0.0, None
            if problem.pairs is not None:
                viol, short = problem.screened_out_violation(x)
            self_viol, self_short = problem.self_short(x)
            if (viol == 0.0 and self_viol == 0.0) or rounds >= MAX_ROUNDS:
                break
            rounds += 1
            if self_viol > 0.0:
                problem.screen_self(x, np.concatenate([problem.self_rows, self_short]))
            if viol == 0.0 or short is None or problem.pairs is None:
                continue
            if rounds >= SCREEN_ROUNDS:
                problem.screen(x, np.inf)
            else:
                keep = problem.pairs | short
                problem.screen(x, distance)
                problem.pairs |= keep
        if phase == "exact":
            x = polish_tip(problem, x)
        res.nit = nit
        res.screen_rounds = rounds
        res.self_rows = len(problem.self_rows)
        mult = np.asarray(getattr(res, "multipliers", np.zeros(0)), dtype=float)
        n_eq = 3 if phase == "exact" else 0
        kkt = None
        if mult.size == n_eq + problem.n_inequalities:
            kkt = problem.kkt(x, mult[:n_eq], mult[n_eq:], phase)
            res.multipliers = np.concatenate([mult[:n_eq], problem.full_multipliers(mult[n_eq:])])
        return x, res, kkt
    finally:
        problem.target = saved
        if problem.pairs is not None:
            problem.screen(x0, np.inf)
        problem.screen_self(None)


def polish_tip(problem: PhysicalProblem, x: np.ndarray, iters: int = 6) -> np.ndarray:
    """Gauss-Newton on ``tip(x) = S_t``: minimum-norm steps in scaled actuators, in the stroke."""
    tol = 1e-11 * problem.length
    for _ in range(iters):
        ev = problem.evaluate(x)
        r = problem.target - ev.tip
        if float(np.linalg.norm(r)) <= tol:
            break
        free = ~(
            ((x <= problem.lower) & (ev.tip_jacobian.T @ r < 0))
            | ((x >= problem.upper) & (ev.tip_jacobian.T @ r > 0))
        )
        jac = ev.tip_jacobian[:, free] * problem.width
        dy = np.linalg.lstsq(jac, r, rcond=None)[0]
        step = np.zeros_like(x)
        step[free] = problem.width * dy
        if float(np.abs(step).max()) > 0.05 * problem.width:  # far from the target: not a polish
            break
        x = np.clip(x + step, problem.lower, problem.upper)
    return x


@functools.cache
def _blas_controller():
    """The loaded BLAS libraries as threadpoolctl sees them (None without threadpoolctl).

    Built once: scanning the process's libraries costs about a millisecond,
    as much as a small plan. numpy's and scipy's BLAS are loaded by the time
    of the first call (this module imports scipy.optimize); a BLAS loaded
    later would not be limited.
    """
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # optional
        return None
    return ThreadpoolController()


@functools.cache
def _blas_libraries() -> tuple:
    """The controllers (threadpoolctl's) of the loaded BLAS libraries; empty without it."""
    controller = _blas_controller()
    if controller is None:
        return ()
    return tuple(controller.select(user_api="blas").lib_controllers)


@contextlib.contextmanager
def single_blas_thread():
    """Limit BLAS to one thread (if threadpoolctl is installed).

    The solve is a long chain of tiny dense operations; a multithreaded BLAS
    only adds synchronisation to each (10x slower on a busy 2-core machine).
    What ``threadpoolctl``'s ``limit(limits=1, user_api="blas")`` does, on the
    libraries found once (:func:`_blas_libraries`): a third of its cost per
    call, which a small plan's few milliseconds notice.
    """
    libs = _blas_libraries()
    before = [lib.num_threads for lib in libs]
    try:
        for lib, count in zip(libs, before, strict=True):
            if count != 1:
                lib.set_num_threads(1)
        yield
    finally:
        for lib, count in zip(libs, before, strict=True):
            if count != 1:
                lib.set_num_threads(count)
