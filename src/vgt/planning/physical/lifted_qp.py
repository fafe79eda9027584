"""The structured SQP's QP step for long chains, lifted to the module frames, by Riccati (O(n)).

``vgt.kernels.lifted`` derives the lifted QP: the actuator step ``d``
plus each module boundary's first-order frame motion ``s_k`` as variables,
linked stage by stage, every row and curvature term local to one stage. On
the linking rows' null space it is the condensed QP of
:mod:`.structured_sqp` exactly, so it has the same solution and
multipliers. ``vgt.kernels.riccati`` writes it as an optimal-control
QP and its interior point solves that, each Newton
system by a Riccati recursion, in time linear in the number of modules, where
the condensed QP's dense Hessian costs cubic time.

This module convexifies the lifted Hessian as
``structured_sqp._reference_convexify`` does the condensed one (the same
sequence of ``f R^T R`` and ``tau I`` candidates; each tested by LAPACK's
banded Cholesky factorisation of the Hessian plus a penalty on the linking
rows, positive definite for some penalty exactly when the reduced Hessian
is: Finsler's lemma; the first definite one found by bisection) and solves
the elastic QP, raising the slacks' cost per unit from a small one until the
multipliers are clearly below it (then the elastic QP's solution is that of
the highest cost, the exact-penalty property): an interior point needs many
more iterations, or fails, with the planner's 1e6 per unit from the start.
Each cost is solved with the objective per unit of the slacks' cost, then,
where that fails, as it is (:data:`ATTEMPTS`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

from ...kernels import lifted, riccati

__all__ = [
    "ATTEMPTS",
    "LINKING_WEIGHT",
    "LiftedHessian",
    "candidates",
    "convexified",
    "first_true",
    "next_start",
    "solve_elastic",
]

#: Weight of the linking rows' ``A^T A`` in units of the Hessian's scale in the
#: positive-definiteness test (the QP itself does not carry it: on its feasible set it
#: vanishes). Definiteness for some weight is monotone in the weight (each larger one adds
#: ``A^T A``, positive semidefinite), so one large weight decides it; its roundoff, about
#: 1e-13 of the scale on the reduced Hessian's pivots, is far below the smallest shift
#: tried (1e-8 of the scale).
LINKING_WEIGHT = 1000.0


@dataclass
class LiftedHessian:
    """A convexified lifted QP Hessian and its rows (one SQP iteration's).

    ``ab`` the Hessian in LAPACK's upper banded storage (without the linking
    rows' penalty of the definiteness test), ``eq``, ``ineq`` the CSR row
    sets of ``vgt.kernels.lifted.lifted_qp_terms``, ``n`` modules,
    ``shift`` the chosen candidate ``(f, tau)`` of :func:`convexified`.
    ``dense`` computes the condensed QP's convexified Hessian (3n, 3n) at the
    same point, for a QP that the Riccati interior point does not solve; it runs once.
    """

    ab: np.ndarray
    eq: tuple
    ineq: tuple
    n: int
    shift: tuple[float, float]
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


def candidates(scale: float, with_rows: bool) -> list[tuple[float, float]]:
    """``(f, tau)`` of ``structured_sqp._reference_convexify``'s candidates, in its order.

    ``P``, then ``P + f R^T R`` for ``f = 10^(k-1) scale`` (k = 1..6, only
    ``with_rows``), then the last of those ``+ tau I_d`` for ``tau = 10^j
    1e-8 scale`` (j = 0..20). Each adds a positive semidefinite term to the
    one before, so once one is positive definite (on the linking rows' null
    space) every later one is.
    """
    out = [(0.0, 0.0)]
    f = 0.0
    if with_rows:
        for k in range(1, 7):
            f = (10.0 ** (k - 1)) * scale
            out.append((f, 0.0))
    out.extend((f, 1e-8 * scale * 10.0**j) for j in range(21))
    return out


def first_true(test: Callable[[int], bool], count: int) -> int:
    """The first ``i < count`` with ``test(i)``, ``test`` monotone in ``i``; else ``count - 1``.

    ``test(0)`` first (the common case), then ``test(count - 1)``, then
    bisection: about ``2 + log2(count)`` tests.
    """
    if test(0):
        return 0
    if not test(count - 1):
        return count - 1
    lo, hi = 0, count - 1  # test(lo) false, test(hi) true
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if test(mid):
            hi = mid
        else:
            lo = mid
    return hi


def convexified(
    coo, diag: np.ndarray, rows, n: int, dense: Callable[[], np.ndarray]
) -> LiftedHessian:
    """The lifted Hessian made positive definite, as the condensed one would be.

    The first of :func:`candidates` (``R`` the convexification rows, ``scale
    = max(1, max |diag|)`` from the condensed diagonal ``diag``) for which
    ``+ rho A^T A`` (``A`` the linking rows, ``rho`` :data:`LINKING_WEIGHT`
    times the scale) factorises, else the last; found by bisection, as the
    candidates' definiteness is monotone (:func:`first_true`). ``dense`` as
    :attr:`LiftedHessian.dense`.
    """
    eq, ineq, convex = rows
    nz = 9 * n
    scale = max(1.0, float(np.abs(diag).max()))
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    plain = lifted.banded_matrix(nz, coo, convex, 0.0, 0.0, eq, 0, 0.0)
    links = lifted.banded_matrix(nz, none, convex, 0.0, 0.0, eq, 6 * n, 1.0)
    links *= LINKING_WEIGHT * scale
    with_rows = len(convex[0]) > 1
    gram = lifted.banded_matrix(nz, none, convex, 1.0, 0.0, eq, 0, 0.0) if with_rows else None
    d_idx = lifted.reduce_index(n)
    shifts = candidates(scale, with_rows)

    def candidate(i: int) -> np.ndarray:
        f, tau = shifts[i]
        m = plain + f * gram if f and gram is not None else plain.copy()
        m[-1, d_idx] += tau
        return m

    chosen = first_true(lambda i: _factorises(candidate(i) + links), len(shifts))
    return LiftedHessian(candidate(chosen), eq, ineq, n, shifts[chosen], dense)


#: The slacks' smallest cost per unit tried first, and the factor between tries.
FIRST_PENALTY, PENALTY_STEP = 1e2, 1e2

#: The interior point's iteration cap per solve. Measured on the 108 QPs of the benchmark's
#: 40-, 80- and 160-module plans (4, 2, 2 scenes): with a cap of 100, the accepted solves took
#: 5-58 iterations (median 9), the 3 capped ones were not accepted; with 50, 130 of 134 solves
#: accepted (5-37 iterations), the same one QP declined.
ITER_MAX = 50

#: The interior point's exit tolerances on the stationarity and complementarity residuals,
#: per unit of the slacks' cost (absolute ones cannot be met with multipliers of the elastic
#: penalty's size, 1e6), and on the rows' residuals; and the residuals up to which a solve
#: that stopped without progress (``vgt.kernels.riccati.solve_ocp``'s status 2: near
#: the end the barrier's weights cost the factorisation its last digits) is still accepted.
#: ACCEPT 1e-8 declined 10 of 52 QPs of 80-module plans with the earlier solver (HPIPM), each
#: then solved condensed at 40 % of the plans' time; 1e-6 declined 1 of 56.
TOL, ACCEPT = 1e-10, 1e-6

#: :func:`solve_elastic`'s attempts in order: ``True`` the objective per unit of the slacks'
#: cost (the interior point's starting multipliers, 1, then fit multipliers of that cost),
#: ``False`` as it is. Measured on the 63 QPs of the benchmark's 40-module plans: scaled
#: first, 11 iterations per QP (median), 1 declined; unscaled first, 21 iterations and 2
#: solves per QP (unscaled solves at slack costs of 1e4-1e6 diverge from that start).
ATTEMPTS = (True, False)


def _accepted(status: int, res: np.ndarray, cost: float) -> bool:
    """Whether a solve counts: status 0, or no further progress within ``ACCEPT``."""
    if status == riccati.STATUS_SOLVED:
        return True
    limit = np.array((ACCEPT * cost, ACCEPT, ACCEPT, ACCEPT * cost))
    return status == riccati.STATUS_NO_PROGRESS and bool(np.all(res <= limit))


# solve_ocp's first 12 arguments, as riccati.ocp_qp returns them
_OcpArgs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                 np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                 np.ndarray]  # fmt: skip


def solve_elastic(hess: LiftedHessian, g: np.ndarray, c_eq: np.ndarray, c_in: np.ndarray,
                  lo: np.ndarray, hi: np.ndarray, penalty: float, start: float):  # fmt: skip
    """``(d (3n,), lam_eq, lam_in, cost)`` of the elastic QP of ``structured_sqp._qp``, or None.

    The same QP (``lo <= d <= hi``, the tip rows with slacks, the clearance
    rows with one shared slack, each slack at ``penalty`` per unit), lifted
    and solved by the Riccati interior point
    (``vgt.kernels.riccati.solve_ocp``) with the slacks' cost raised
    from ``start`` by ``PENALTY_STEP``, or straight to ``penalty`` once
    the slacks are active: a solve at a lower cost is accepted when its
    multipliers (the largest tip multiplier, the sum of the clearance
    multipliers) are at most half of it, so that its slacks are zero and it
    solves the QP at ``penalty`` too. ``cost`` is the accepted solve's. The
    attempts of :data:`ATTEMPTS` in order (the objective per unit of the
    slacks' cost, then as it is), each up that ladder, until one is accepted
    at ``penalty`` or below (as :func:`_accepted` says); None when every one
    fails.
    """
    n = hess.n
    args, row_of = riccati.ocp_qp(hess.ab, hess.eq, hess.ineq, n, g, c_eq, c_in, lo, hi, 1.0,
                                     1.0)  # fmt: skip
    for scaled in ATTEMPTS:
        got = _cost_ladder(args, row_of, n, len(c_eq), len(c_in), penalty, start, scaled)
        if got is not None:
            return got
    return None


def _cost_ladder(args: _OcpArgs, row_of: np.ndarray, n: int, m_eq: int, m_in: int,
                 penalty: float, start: float, scaled: bool):  # fmt: skip
    """:func:`solve_elastic`'s solves of the assembled QP ``args`` at rising slack costs."""
    cost = min(max(start, FIRST_PENALTY), penalty)
    base_cost, base_lin = args[3], args[4]
    while True:
        unit = 1.0 / cost if scaled else 1.0  # scaled: the objective per unit of the slack cost
        if scaled:
            args = (*args[:3], base_cost * unit, base_lin * unit, *args[5:])
        riccati.set_slack_costs(args, cost * unit, cost * unit)
        tol = np.array((TOL * cost * unit, TOL, TOL, TOL * cost * unit))
        status, _, res, x, u, lam_lg, lam_ug = riccati.solve_ocp(*args, ITER_MAX, tol)
        size = np.inf
        if _accepted(status, res, cost * unit):
            lam_lg, lam_ug = lam_lg / unit, lam_ug / unit  # back to the QP's own scale
            d, lam_eq, lam_in, _ = riccati.ocp_solution(n, 1 if m_in else 0, row_of, m_eq,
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
