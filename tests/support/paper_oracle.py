"""scipy SLSQP on the paper's problem (17): an independent reference for its solvers."""

from __future__ import annotations

import warnings

from scipy.optimize import minimize


def slsqp_objectives(p, starts) -> list[float]:
    """Objectives of the feasible ends (violation <= 1e-6) of SLSQP from each start."""
    out = []
    cons = {"type": "ineq", "fun": p.constraints, "jac": p.jacobian}
    for x0 in starts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = minimize(
                p.objective,
                x0,
                jac=p.gradient,
                constraints=[cons],
                method="SLSQP",
                options={"maxiter": 500, "ftol": 1e-14},
            )
        if p.max_violation(s.x) <= 1e-6:
            out.append(float(p.objective(s.x)))
    return out


def slsqp_best(p, starts) -> float:
    """The best feasible SLSQP objective; fails loudly if no start found a feasible point."""
    found = slsqp_objectives(p, starts)
    if not found:  # a reference that found nothing must not pass a comparison
        raise AssertionError(f"scipy SLSQP found no feasible point from {len(starts)} starts")
    return min(found)
