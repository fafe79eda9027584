"""The structured SQP's QP step for long chains, lifted to the module frames, by Riccati (O(n)).

:mod:`vgt.compiled.lifted` derives the lifted QP: the actuator step ``d``
plus each module boundary's first-order frame motion ``s_k`` as variables,
linked stage by stage, every row and curvature term local to one stage. On
the linking rows' null space it is the condensed QP of
:mod:`.structured_sqp` exactly, so it has the same solution and
multipliers. :mod:`vgt.compiled.lifted_ocp` writes it as an optimal-control
QP and HPIPM (:mod:`vgt.compiled.hpipm_call`) solves that by a Riccati
recursion, in time linear in the number of modules, where the condensed QP's
dense Hessian costs cubic time.

This module convexifies the lifted Hessian as
``structured_sqp._reference_convexify`` does the condensed one (the same
sequence of ``f R^T R`` and ``tau I`` candidates; each tested by LAPACK's
banded Cholesky factorisation of the Hessian plus a penalty on the linking
rows, positive definite for some penalty exactly when the reduced Hessian
is: Finsler's lemma) and solves the elastic QP, raising the slacks' cost
per unit from a small one until the multipliers are clearly below it (then
the elastic QP's solution is that of the highest cost, the exact-penalty
property): HPIPM's interior point needs many more iterations, or fails, with
the planner's 1e6 per unit from the start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

from ...compiled import hpipm_call, lifted, lifted_ocp

__all__ = [
    "AVAILABLE",
    "LINKING_WEIGHTS",
    "LiftedHessian",
    "convexified",
    "next_start",
    "solve_elastic",
]

#: Whether the lifted QP can be solved here (:data:`vgt.compiled.hpipm_call.AVAILABLE`).
AVAILABLE = hpipm_call.AVAILABLE

#: Weights of the linking rows' ``A^T A`` in units of the Hessian's scale, tried in order
#: for each convexification candidate in the positive-definiteness test (the QP itself
#: does not carry them: on its feasible set they vanish). Small weights catch a clearly
#: definite reduced Hessian, large ones one that is barely definite.
LINKING_WEIGHTS = (0.1, 10.0, 1000.0)


@dataclass
class LiftedHessian:
    """A convexified lifted QP Hessian and its rows (one SQP iteration's).

    ``ab`` the Hessian in LAPACK's upper banded storage (without the linking
    rows' penalty of the definiteness test), ``eq``, ``ineq`` the CSR row
    sets of :func:`vgt.compiled.lifted.lifted_qp_terms`, ``n`` modules.
    ``dense`` computes the condensed QP's convexified Hessian (3n, 3n) at the
    same point, for a QP that HPIPM does not solve; it runs once.
    """

    ab: np.ndarray
    eq: tuple
    ineq: tuple
    n: int
    dense: Callable[[], np.ndarray] = field(repr=False)
    _dense: np.ndarray | None = field(default=None, repr=False)

    def condensed(self) -> np.ndarray:
        """The condensed QP's convexified Hessian (3n, 3n) at this iteration's point."""
        if self._dense is None:
            self._dense = self.dense()
        return self._dense


def _factorises(ab: np.ndarray) -> bool:
    """Whether LAPACK's banded Cholesky factorisation (``pbtrf``, upper) of ``ab`` succeeds."""
    return int(lapack.dpbtrf(ab, lower=0)[1]) == 0


def _candidates(scale: float, with_rows: bool):
    """``(f, tau)`` of ``structured_sqp._reference_convexify``'s candidates, in its order."""
    yield 0.0, 0.0
    f = 0.0
    if with_rows:
        for k in range(1, 7):
            f = (10.0 ** (k - 1)) * scale
            yield f, 0.0
    tau = 1e-8 * scale
    for _ in range(21):
        yield f, tau
        tau *= 10.0


def convexified(
    coo, diag: np.ndarray, rows, n: int, dense: Callable[[], np.ndarray]
) -> LiftedHessian:
    """The lifted Hessian made positive definite, as the condensed one would be.

    The candidates of ``structured_sqp._reference_convexify``: ``P``, ``P +
    10^(k-1) s R^T R`` (k = 1..6, ``R`` the convexification rows, ``s = max(1,
    max |diag|)`` from the condensed diagonal ``diag``), then the last of those
    ``+ tau I_d``; the first for which ``+ rho A^T A`` (``A`` the linking rows,
    ``rho`` in :data:`LINKING_WEIGHTS` times ``s``) factorises, else the last.
    ``dense`` as :attr:`LiftedHessian.dense`.
    """
    eq, ineq, convex = rows
    nz = 9 * n
    scale = max(1.0, float(np.abs(diag).max()))
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    plain = lifted.banded_matrix(nz, coo, convex, 0.0, 0.0, eq, 0, 0.0)
    links = lifted.banded_matrix(nz, none, convex, 0.0, 0.0, eq, 6 * n, 1.0)
    with_rows = len(convex[0]) > 1
    gram = lifted.banded_matrix(nz, none, convex, 1.0, 0.0, eq, 0, 0.0) if with_rows else None
    d_idx = lifted.reduce_index(n)
    chosen = plain
    for f, tau in _candidates(scale, with_rows):
        chosen = plain + f * gram if f else plain.copy()
        chosen[-1, d_idx] += tau
        if any(_factorises(chosen + (w * scale) * links) for w in LINKING_WEIGHTS):
            break
    return LiftedHessian(chosen, eq, ineq, n, dense)


#: The slacks' smallest cost per unit tried first, and the factor between tries.
FIRST_PENALTY, PENALTY_STEP = 1e2, 1e2

#: HPIPM's iteration cap per solve.
ITER_MAX = 100

#: HPIPM's exit tolerances on the stationarity and complementarity residuals, per unit of
#: the slacks' cost (absolute ones cannot be met with multipliers of the elastic penalty's
#: size, 1e6), and on the rows' residuals; and the residuals up to which a solve that
#: stopped at HPIPM's minimum step is still accepted. Measured on 24 QPs of 6-module plans
#: against PIQP on the condensed QP: the objective at most 9.5e-7 (relative) worse, 6 of them
#: above 1e-9, none declined; with 1e-12 and 1e-9, at most 4e-7, one above 1e-9, 2 declined,
#: but on 80-module plans 1.3-2x slower (more HPIPM iterations, and one plan took 92 SQP
#: iterations instead of 20).
TOL, ACCEPT = 1e-10, 1e-8


def _accepted(status: int, res: np.ndarray, cost: float) -> bool:
    """Whether an HPIPM solve counts: status 0, or its minimum step within :data:`ACCEPT`."""
    if status == 0:
        return True
    limit = np.array((ACCEPT * cost, ACCEPT, ACCEPT, ACCEPT * cost))
    return status == 2 and bool(np.all(res <= limit))


def solve_elastic(hess: LiftedHessian, g: np.ndarray, c_eq: np.ndarray, c_in: np.ndarray,
                  lo: np.ndarray, hi: np.ndarray, penalty: float, start: float):  # fmt: skip
    """``(d (3n,), lam_eq, lam_in, cost)`` of the elastic QP of ``structured_sqp._qp``, or None.

    The same QP (``lo <= d <= hi``, the tip rows with slacks, the clearance
    rows with one shared slack, each slack at ``penalty`` per unit), lifted
    and solved by HPIPM with the slacks' cost raised from ``start`` by
    :data:`PENALTY_STEP`, or straight to ``penalty`` once the slacks are
    active: a solve at a lower cost is accepted when its multipliers (the
    largest tip multiplier, the sum of the clearance multipliers) are at most
    half of it, so that its slacks are zero and it solves the QP at
    ``penalty`` too. ``cost`` is the accepted solve's. None when HPIPM fails
    at ``penalty`` (a solve is accepted as :func:`_accepted` says).
    """
    n, m_eq, m_in = hess.n, len(c_eq), len(c_in)
    cost = min(max(start, FIRST_PENALTY), penalty)
    args, row_of = lifted_ocp.ocp_qp(hess.ab, hess.eq, hess.ineq, n, g, c_eq, c_in, lo, hi, cost,
                                     cost)  # fmt: skip
    while True:
        lifted_ocp.set_slack_costs(args, cost, cost)  # the QP assembled once, only its costs change
        tol = np.array((TOL * cost, TOL, TOL, TOL * cost))
        status, _, res, x, u, lam_lg, lam_ug = hpipm_call.solve_ocp(*args, ITER_MAX, tol)
        size = np.inf
        if _accepted(status, res, cost):
            d, lam_eq, lam_in, _ = lifted_ocp.ocp_solution(n, 1 if m_in else 0, row_of, m_eq,
                                                           m_in, x, u, lam_lg, lam_ug)  # fmt: skip
            if np.isfinite(d).all():
                size = max(float(np.abs(lam_eq).max()) if m_eq else 0.0, float(lam_in.sum()))
                if cost >= penalty or size <= 0.5 * cost:
                    return d, lam_eq, lam_in, cost
        if cost >= penalty:
            return None
        cost = penalty if size >= 0.9 * cost else min(cost * PENALTY_STEP, penalty)


def next_start(lam_eq: np.ndarray, lam_in: np.ndarray) -> float:
    """The slacks' first cost for the next QP: a power of ten above four times its multipliers."""
    size = max(float(np.abs(lam_eq).max()) if len(lam_eq) else 0.0, float(lam_in.sum()))
    return 10.0 ** math.ceil(math.log10(max(4.0 * size, FIRST_PENALTY)))
