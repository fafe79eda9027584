"""Reference instances of the paper's problem (17) with known answers, in one place.

Used by the tests and the benchmarks: the paper's ten targets are in
:mod:`vgt.paper_data`; these are the obstacle-active and scaling cases of the
speed work, with the best objectives known for them (found by several
independent solvers: Algorithm 1, scipy SLSQP, CasADi IPOPT, our banded IPM).
"""

from __future__ import annotations

import math

import numpy as np

from .planning.paper_problem import PaperProblem

__all__ = ["BEST_N1000", "OBSTACLE_CASES", "paper_x0", "scaling_problem"]

#: (sphere centre, radius, target, best objective) with the paper's other data, n = 3.
OBSTACLE_CASES = [
    ((1600.0, 30.0, 0.0), 150.0, (2400.0, 0.0, 0.0), 19349.119),
    ((1600.0, 30.0, 0.0), 150.0, (2300.0, 100.0, -50.0), 17675.285),
    ((800.0, 50.0, 50.0), 300.0, (2400.0, 0.0, 0.0), 19923.390),
]

#: Best known objective of :func:`scaling_problem` at n = 1000.
BEST_N1000 = 6421696.57


def paper_x0(n: int) -> np.ndarray:
    """The paper's start generalised to n modules, ``O_i = (800 i, 0, 0)``, shape (3n,)."""
    return np.column_stack([800.0 * np.arange(1, n + 1), np.zeros(n), np.zeros(n)]).ravel()


def scaling_problem(n: int) -> PaperProblem:
    """Target ``(800n, 40n, -24n)``; a sphere of radius 200 centred 60 off node ``ceil(n/2)``.

    The centre is offset from that node of the straight optimum along the part
    of ``(0, 1, 0)`` perpendicular to the target; other data as in the paper.
    """
    S = np.array([800.0 * n, 40.0 * n, -24.0 * n])
    straight = PaperProblem(S, n, 740.0, 850.0, 0.01).closed_form_optimum().reshape(n, 3)
    e = np.array([0.0, 1.0, 0.0]) - S * S[1] / (S @ S)
    center = straight[math.ceil(n / 2) - 1] + 60.0 * e / np.linalg.norm(e)
    return PaperProblem(S, n, 740.0, 850.0, 0.01, spheres=[(center, 200.0)], x0=paper_x0(n))
