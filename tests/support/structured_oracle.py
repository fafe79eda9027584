"""A numpy oracle of the structured SQP's terms (``vgt.kernels.sqp_terms``), for the tests.

The linearisation, the l1 merit, the KKT residual and the pair weights of
:mod:`vgt.planning.physical.structured_sqp`, written with numpy from a
:class:`~vgt.planning.physical.structured_sqp.StructuredProblem`'s constants
and a chain point (its tip, normal, clearances and their Jacobians). Not a run-time
path: the planner calls the compiled kernels only; the tests compare them with
these (tests/test_sqp_terms.py, tests/test_kernels_sqp_fused.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vgt.planning.physical.problem import (
    BOUND_ACTIVE_TOL,
    PAPER_TIE_BREAK,
    REACH_REGULARISATION,
    KKTResidual,
)
from vgt.planning.physical.structured_sqp import GN_ONLY_BEYOND, Linearisation

from tests.support.chain_model_oracle import chord_terms


def violation(c_eq: np.ndarray, c_in: np.ndarray) -> float:
    """Summed violation ``sum |c_eq| + sum max(-c_in, 0)`` of the rows (the l1 merit's penalty)."""
    return float(np.abs(c_eq).sum()) + float(np.maximum(-c_in, 0.0).sum())


def secondary(prob, pt, hessian: bool, second=None):
    """Secondary objective, gradient and Hessian w.r.t. ``y`` (Hessian None if not asked)."""
    w = prob.width
    dx = (pt.x - prob.start) / w
    f = 0.5 * float(dx @ dx)
    g: Any = dx.copy()  # d/dy of 1/2 |dy|^2
    h: Any = np.eye(3 * prob.n) if hessian else None
    mu_n: Any = np.zeros(3)
    if prob.objective_kind == "paper":
        if hessian and second is None:
            second = prob.model.local_second(pt)
        val, gx, hx = chord_terms(pt, prob.weights, second)
        lsq = prob.length**2
        f = val / lsq + PAPER_TIE_BREAK * f
        g = gx * w / lsq + PAPER_TIE_BREAK * g
        if hessian:
            h = hx * w * w / lsq + PAPER_TIE_BREAK * h
    if prob.normal_goal is not None and prob.normal_weight > 0:
        f += prob.normal_weight * (1.0 - float(pt.normal @ prob.normal_goal))
        g = g - prob.normal_weight * (prob.normal_goal @ pt.normal_jacobian) * w
        mu_n = -prob.normal_weight * prob.normal_goal
    return f, g, h, mu_n


def objective(prob, pt, phase: str, goal, hessian: bool, second=None):
    """``f(y)``, gradient, Hessian (no constraint terms), tip weight, normal weight."""
    f, g, h, mu_n = secondary(prob, pt, hessian, second)
    mu_t = np.zeros(3)
    if phase == "reach":
        w, L = prob.width, prob.length
        r = (pt.tip - goal) / L
        jt = pt.tip_jacobian * (w / L)
        f = 0.5 * float(r @ r) + REACH_REGULARISATION * f
        g = jt.T @ r + REACH_REGULARISATION * g
        if hessian:
            h = jt.T @ jt + REACH_REGULARISATION * h
        mu_t = r / L if float(r @ r) <= GN_ONLY_BEYOND**2 else np.zeros(3)
        mu_n = REACH_REGULARISATION * mu_n
    return f, g, h, mu_t, mu_n


def objective_value(prob, pt, phase: str, goal) -> float:
    """``f(y)`` alone, as :func:`objective` computes it (no Jacobian needed)."""
    dx = (pt.x - prob.start) / prob.width
    f = 0.5 * float(dx @ dx)
    if prob.objective_kind == "paper":
        val = chord_terms(pt, prob.weights)[0]
        f = val / prob.length**2 + PAPER_TIE_BREAK * f
    if prob.normal_goal is not None and prob.normal_weight > 0:
        f += prob.normal_weight * (1.0 - float(pt.normal @ prob.normal_goal))
    if phase == "reach":
        r = (pt.tip - goal) / prob.length
        f = 0.5 * float(r @ r) + REACH_REGULARISATION * f
    return f


def constraint_values(prob, pt, phase: str, goal):
    """``c_eq`` (3 or 0,) and ``c_in`` (>= 0), scaled."""
    L = prob.length
    c_eq = (pt.tip - goal) / L if phase == "exact" else np.zeros(0)
    c_in = (pt.clearance - prob.required) / L
    if prob.normal_hard:
        c_in = np.append(c_in, pt.normal @ prob.normal_goal - prob.normal_cos)
    return c_eq, c_in


def constraints(prob, pt, phase: str, goal):
    """``c_eq`` (3 or 0,), ``J_eq``, ``c_in`` (>= 0), ``J_in`` (scaled)."""
    w, L = prob.width, prob.length
    c_eq, c_in = constraint_values(prob, pt, phase, goal)
    if phase == "exact":
        j_eq = pt.tip_jacobian * (w / L)
    else:
        j_eq = np.zeros((0, 3 * prob.n))
    j_in = pt.clearance_jacobian * (w / L)
    if prob.normal_hard:
        j_in = np.vstack([j_in, (prob.normal_goal @ pt.normal_jacobian) * w])
    return c_eq, j_eq, c_in, j_in


def linearise(prob, pt, phase: str, goal, second=None) -> Linearisation:
    """``StepwiseProblem.linearise`` (tests/support/stepwise_sqp.py) by the functions above."""
    hessian = second is not None
    f, g, h, mu_t, mu_n = objective(prob, pt, phase, goal, hessian, second)
    c_eq, j_eq, c_in, j_in = constraints(prob, pt, phase, goal)
    viol = violation(c_eq, c_in)
    return Linearisation(f, g, c_eq, j_eq, c_in, j_in, prob.to_y(pt.x), viol, h, mu_t, mu_n)


def merit(prob, pt, phase: str, goal, nu: float) -> tuple[float, float]:
    """``StepwiseProblem.merit`` by :func:`objective_value` and :func:`constraint_values`."""
    f = objective_value(prob, pt, phase, goal)
    viol = violation(*constraint_values(prob, pt, phase, goal))
    return f + nu * viol, viol


def kkt(lin: Linearisation, lam_eq, lam_in) -> KKTResidual:
    """``Linearisation.kkt`` in numpy.

    The bound terms are evaluated at the active bounds only: elsewhere they
    are exact zeros, so the result is the same to the last bit.
    """
    r = lin.g - lin.j_eq.T @ lam_eq - lin.j_in.T @ lam_in
    primal, dual, comp = _primal(lin), 0.0, 0.0
    if lin.c_in.size:  # max(0, -min) is max(max(-c, 0)), exactly
        dual = _max0(-float(lam_in.min()))
        comp = float(np.abs(lam_in * lin.c_in).max())
    y, lo, hi = _bounds(lin)
    mu = np.zeros_like(r)
    if lo is None:  # no active bound: no bound multiplier
        return KKTResidual(float(np.abs(r).max()), primal, dual, comp, mu)
    terms = []  # mu_lo y at the lower bounds, -mu_up (1 - y) at the upper ones
    if lo.size:
        at = np.maximum(r[lo], 0.0)
        mu[lo] = at
        terms.append(at * y[lo])
    if hi.size:
        at = np.maximum(-r[hi], 0.0)
        mu[hi] = 0.0 - at
        terms.append(at * (1 - y[hi]))
    stat = float(np.abs(r - mu).max())
    comp = max(comp, float(np.max(np.concatenate(terms))))
    return KKTResidual(stat, primal, dual, comp, mu)


def _primal(lin: Linearisation) -> float:
    """Largest violation of the rows (the KKT residual's primal part)."""
    primal = float(np.abs(lin.c_eq).max()) if lin.c_eq.size else 0.0
    if lin.c_in.size:
        primal = max(primal, _max0(-float(lin.c_in.min())))
    return primal


def _bounds(lin: Linearisation):
    """``y`` clipped into ``[0, 1]``, the indices of its active lower and upper bounds.

    Both index arrays None when no bound is active.
    """
    y = np.clip(lin.y, 0.0, 1.0)
    lo = np.flatnonzero(y <= BOUND_ACTIVE_TOL)
    hi = np.flatnonzero(y >= 1.0 - BOUND_ACTIVE_TOL)
    if not (lo.size or hi.size):
        return y, None, None
    return y, lo, hi


def _max0(v: float) -> float:
    """``np.maximum(v, 0.0)`` for a float (NaN kept, ``-0.0`` to ``0.0``)."""
    return v if (v > 0.0 or v != v) else 0.0


def pair_keys(prob, pt) -> np.ndarray:
    """One integer per measured pair of ``pt``: ``pairs[:, 0] * n_members + pairs[:, 1]``."""
    return pt.pairs[:, 0] * prob.model.n_members + pt.pairs[:, 1]


def pair_weights(prob, pt, keys: np.ndarray, lam_in: np.ndarray) -> np.ndarray:
    """``-lambda_e`` of the last QP for the pairs measured at ``pt`` (zero for new pairs).

    ``keys`` (unique, any order; :func:`pair_keys`) name the pairs of
    ``lam_in``'s first rows (``vgt.kernels.sqp_terms.pair_weights``'s oracle).
    """
    out = np.zeros(len(pt.pairs))
    lam = lam_in[: len(keys)]
    if not keys.size or not np.any(lam):
        return out
    now = pair_keys(prob, pt)
    order = np.argsort(keys)
    at = order[np.minimum(np.searchsorted(keys, now, sorter=order), len(keys) - 1)]
    same = keys[at] == now
    out[same] = -lam[at[same]]
    return out
