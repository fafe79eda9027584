"""The servo's per-tick QP: box bounds and one-sided rows, on a dense active-set solver.

The problem: minimise ``1/2 x^T H x - g^T x`` subject to ``lower <= x <= upper``
(the first ``m`` entries of ``lower``, ``upper``) and ``lower_r <= rows x``
(the rest; their upper bounds are ``1e30``, none). :func:`solve_step_qp` is
the solver the servo uses: DAQP (Arnström, Bemporad, Axehill, a dual
active-set method; its public Python API, ``daqp.solve``), the bounds as its
simple bounds and warm started from the last tick's multipliers.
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
    x, _, flag, info = daqp.solve(hess, -grad, rows, upper, lower, dual_start=duals)
    return flag >= 1, np.asarray(x), np.asarray(info["lam"])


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
