"""The servo's per-tick QP: box bounds and one-sided rows, on a dense active-set solver.

The problem: minimise ``1/2 x^T H x - g^T x`` subject to ``lower <= x <= upper``
(the first ``m`` entries of ``lower``, ``upper``) and ``lower_r <= rows x``
(the rest; their upper bounds are ``1e30``, none). :func:`solve_step_qp` is
the solver the servo uses: DAQP (Arnström, Bemporad, Axehill, a dual
active-set method; its public Python API, ``daqp.solve``), the bounds as its
simple bounds and warm started from the last tick's multipliers.

When the arm is driven hard most actuators sit on a bound (about 87 of 90 at
30 modules), and a dual active-set method adds them one by one (0.4 ms at 90
variables even from the exact active set). So :func:`solve_step_qp` first
takes the warm start's bounds as fixed and lets DAQP solve the small problem
in the free variables alone (with the rows); the answer is the whole
problem's minimiser if the fixed bounds' multipliers, ``-(H x - g + R^T
lambda_R)``, have their signs (the KKT conditions of a convex QP; ``H`` is
positive definite, so that minimiser is unique). Where one has not, it is
freed (and a free variable on its bound fixed; where the rows cannot be met
with the bounds fixed, the ``2 r`` fixed variables the rows weigh most are
freed), up to ``GUESSES`` times;
otherwise the whole problem is solved, warm started as before. A warm start
with fewer than ``GUESS_FROM`` active bounds is replaced by the bounds that
the unconstrained minimiser crosses; with fewer of those too, with no warm
start at all (zero multipliers), and for fewer than ``GUESS_FROM``
variables, the whole problem is solved at once.
:func:`solve_step_qp_dual` is the same problem on the Goldfarb-Idnani kernel
the structured planner uses (the bounds as rows, no warm start): the peer
``benchmarks/bench_servo.py`` times against it (DAQP is the faster, see
there). Both are imported here only; :data:`SOLVERS` names them
(``ServoOptions.solver``).
"""

from __future__ import annotations

import daqp
import numpy as np

from ..kernels.dual_qp import SOLVED, solve_qp

__all__ = ["SOLVERS", "solve_step_qp", "solve_step_qp_dual"]


def solve_step_qp(
    hess: np.ndarray, grad: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    rows: np.ndarray, duals: np.ndarray,
) -> tuple[bool, np.ndarray, np.ndarray]:  # fmt: skip
    """Minimise ``1/2 x^T hess x - grad^T x`` within the bounds and the rows (module docstring).

    Parameters
    ----------
    hess : array, shape (m, m)
        Symmetric positive definite.
    grad : array, shape (m,)
    lower, upper : array, shape (m + r,)
        Bounds of ``x``, then of ``rows x``.
    rows : array, shape (r, m)
    duals : array, shape (m + r,)
        A guess of the multipliers (the active set to start from): zeros for none.

    Returns
    -------
    solved : bool
        False: no minimiser (inconsistent constraints, or the solver gave up).
    x : array, shape (m,)
    multipliers : array, shape (m + r,)
    """
    guess = _on_guessed_bounds(hess, grad, lower, upper, rows, duals)
    if guess is not None:
        x, lam = guess
        return True, x, lam
    x, _, flag, info = daqp.solve(hess, -grad, rows, upper, lower, dual_start=duals)
    return flag >= 1, np.asarray(x), np.asarray(info["lam"])


#: Active sets :func:`solve_step_qp` tries from its warm start before the whole problem ...
GUESSES = 8
#: ... when the warm start has at least this many bounds active (fewer: DAQP is as fast).
GUESS_FROM = 24
#: A fixed bound's multiplier of the wrong sign beyond this (relative to ``|g|_inf``) frees it.
SIGN_TOL = 1e-12


def _on_guessed_bounds(
    hess, grad, lower, upper, rows, duals
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x, multipliers)`` of the QP with the warm start's active bounds, or None (see above).

    Multipliers in DAQP's convention: ``H x - g + lambda + R^T lambda_R = 0``, positive on
    an upper bound, negative on a lower one.
    """
    m, r = hess.shape[0], len(rows)
    if m < GUESS_FROM or not duals[:m].any():
        # no warm start (tracking's step, or a tick after a failed solve): the unconstrained
        # minimiser's crossings seldom are the active set there, and 8 failed guesses cost
        # more than DAQP from scratch (95 us at 30 modules)
        return None
    at_upper, at_lower = duals[:m] > 0, duals[:m] < 0
    if np.count_nonzero(at_upper) + np.count_nonzero(at_lower) < GUESS_FROM:
        # few active in the warm start (the arm speeding up): the bounds the unconstrained
        # minimiser crosses instead
        free_x = np.linalg.solve(hess, grad)
        at_upper, at_lower = free_x > upper[:m], free_x < lower[:m]
        if np.count_nonzero(at_upper) + np.count_nonzero(at_lower) < GUESS_FROM:
            return None
    tol = SIGN_TOL * (1.0 + float(np.abs(grad).max()))
    for _ in range(GUESSES):
        fixed = at_upper | at_lower
        free = np.flatnonzero(~fixed)
        x = np.where(at_upper, upper[:m], np.where(at_lower, lower[:m], 0.0))
        if not len(free):
            return None  # nothing to solve for: DAQP judges the rows
        shift = hess[:, fixed] @ x[fixed]
        sub_rows = np.ascontiguousarray(rows[:, free])
        sub_lower = np.concatenate([lower[free], lower[m:] - rows[:, fixed] @ x[fixed]])
        sub_upper = np.concatenate([upper[free], upper[m:]])
        xs, _, flag, info = daqp.solve(
            np.ascontiguousarray(hess[np.ix_(free, free)]), shift[free] - grad[free], sub_rows,
            sub_upper, sub_lower,
        )  # fmt: skip
        if flag < 1:  # the rows need some fixed variables: free those they weigh most
            if not r:
                return None
            weigh = np.where(fixed, np.abs(rows).max(axis=0), -1.0)
            count = min(2 * r, int(np.count_nonzero(fixed)))
            loose = np.argsort(weigh)[len(weigh) - count :]
            at_upper[loose] = at_lower[loose] = False
            continue
        x[free] = xs
        lam_sub = np.asarray(info["lam"])
        lam = np.zeros(m + r)
        lam[free], lam[m:] = lam_sub[: len(free)], lam_sub[len(free) :]
        lam[:m][fixed] = -(hess[fixed] @ x - grad[fixed] + rows[:, fixed].T @ lam[m:])
        wrong_up, wrong_lo = at_upper & (lam[:m] < -tol), at_lower & (lam[:m] > tol)
        if not (wrong_up.any() or wrong_lo.any()):
            return x, lam
        at_upper &= ~wrong_up
        at_lower &= ~wrong_lo
        at_upper[free[lam[free] > 0]] = True
        at_lower[free[lam[free] < 0]] = True
    return None


def solve_step_qp_dual(
    hess: np.ndarray, grad: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    rows: np.ndarray, duals: np.ndarray,
) -> tuple[bool, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`solve_step_qp` on ``vgt.kernels.dual_qp.solve_qp`` (``duals`` unused)."""
    m = hess.shape[0]
    ct = np.zeros((2 * m + len(rows), m))
    idx = np.arange(m)
    ct[idx, idx] = 1.0
    ct[m + idx, idx] = -1.0
    ct[2 * m :] = rows
    b = np.concatenate([lower[:m], -upper[:m], lower[m:]])
    status, x, lagr = solve_qp(hess, grad, ct, b, 0)
    multipliers = np.concatenate([lagr[:m] - lagr[m : 2 * m], lagr[2 * m :]])
    return status == SOLVED, x, multipliers


#: The solvers by the names of ``ServoOptions.solver``.
SOLVERS = {"daqp": solve_step_qp, "dual": solve_step_qp_dual}
