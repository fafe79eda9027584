"""The paper's data and constants (Yang, Jiang & Hu 2015), in one place.

- Table 1, the problem data: :data:`PAPER_ROD_MIN`, :data:`PAPER_ROD_MAX`,
  :data:`PAPER_WEIGHT`, :data:`PAPER_SPHERE`, the start :data:`PAPER_X0` and
  :data:`PAPER_LAMBDA0`, gathered in :data:`PAPER_PARAMETERS` (the keyword
  arguments of :class:`~vgt.planning.PaperProblem`);
- Table 2, the published results (:data:`PAPER_TARGETS`, :data:`PAPER_OUTPUTS`,
  :data:`PAPER_ER`, :data:`PAPER_EA`), which nothing computes with: ``vgt
  reproduce`` and the tests compare against them;
- reference instances with known answers (:data:`OBSTACLE_CASES`,
  :data:`BEST_N1000`, and ``vgt.planning.paper.data.scaling_problem``,
  which builds a problem and so lives with the planner), used by the tests and
  benchmarks; their best objectives were found by several independent solvers
  (Algorithm 1, scipy SLSQP, CasADi IPOPT, the banded IPM).

Plain data, in the core layer: :mod:`vgt.scene` takes its defaults from here.
``vgt.planning.paper.data`` re-exports every name. Lengths in mm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "BEST_N1000",
    "OBSTACLE_CASES",
    "PAPER_EA",
    "PAPER_ER",
    "PAPER_LAMBDA0",
    "PAPER_MEAN_TIME_S",
    "PAPER_OUTPUTS",
    "PAPER_PARAMETERS",
    "PAPER_ROD_MAX",
    "PAPER_ROD_MIN",
    "PAPER_SPHERE",
    "PAPER_TARGETS",
    "PAPER_WEIGHT",
    "PAPER_X0",
    "paper_x0",
    "relative_and_absolute_error",
]

#: Rod-length bounds ``ls_min``, ``ls_max`` of Table 1 (mm).
PAPER_ROD_MIN = 740.0
PAPER_ROD_MAX = 850.0
#: Weight ``k_i`` of every rod-length term (dimensionless).
PAPER_WEIGHT = 0.01
#: The obstacle of Table 1: (centre (mm), radius (mm)).
PAPER_SPHERE = ((400.0, 400.0, 400.0), 300.0)
#: The start ``X_0``: ``O_i = (800 i, 0, 0)`` (mm), shape (3, 3).
PAPER_X0 = np.array([[800.0, 0, 0], [1600.0, 0, 0], [2400.0, 0, 0]])
#: The starting multiplier estimate of every constraint.
PAPER_LAMBDA0 = 0.003

#: Table 1 as the keyword arguments of :class:`~vgt.planning.PaperProblem` (n = 3).
PAPER_PARAMETERS: dict[str, Any] = {
    "n_modules": 3,
    "rod_min": PAPER_ROD_MIN,
    "rod_max": PAPER_ROD_MAX,
    "weights": PAPER_WEIGHT,
    "spheres": [PAPER_SPHERE],
    "x0": tuple(PAPER_X0.ravel().tolist()),
    "lambda0": PAPER_LAMBDA0,
}

#: The ten targets ``S_t`` of Table 2 (mm).
PAPER_TARGETS = np.array(
    [
        [2300, -150, -150],
        [2350, -126, -126],
        [2450, -115, -105],
        [2500, -85, -100],
        [2380, 50, -120],
        [2480, 150, 0],
        [2560, 0, 0],
        [2240, 20, -20],
        [2433, -128, 59],
        [2356, -23, 123],
    ],
    dtype=float,
)

#: The paper's printed outputs ``O_3`` (mm), two decimals.
PAPER_OUTPUTS = np.array(
    [
        [2292.36, -149.50, -149.50],
        [2342.19, -125.58, -125.58],
        [2441.86, -114.62, -104.65],
        [2491.69, -84.72, -99.67],
        [2372.09, 49.83, -119.60],
        [2471.76, 149.50, 0.0],
        [2550.0, 0.0, 0.0],
        [2232.56, 19.93, -19.93],
        [2424.92, -127.57, 58.80],
        [2348.17, -22.92, 122.59],
    ]
)

PAPER_ER = 0.0054  # relative error, printed as 0.54 %
PAPER_EA = 8.15218  # absolute error, mm
PAPER_MEAN_TIME_S = 0.233  # Matlab 2013b, Core2 Duo 2.93 GHz


def relative_and_absolute_error(outputs, targets) -> tuple[float, float]:
    """The paper's errors ``Er`` and ``Ea`` over rows of ``outputs`` and ``targets`` (k, 3).

    ``Er = mean_j sqrt(sum over axes with S != 0 of ((O - S) / S)^2)``,
    ``Ea = mean_j |O - S|``.
    """
    out = np.asarray(outputs, dtype=float)
    tgt = np.asarray(targets, dtype=float)
    nonzero = tgt != 0
    rel = np.where(nonzero, (out - tgt) / np.where(nonzero, tgt, 1.0), 0.0)
    er = float(np.mean(np.sqrt(np.sum(rel**2, axis=1))))
    ea = float(np.mean(np.linalg.norm(out - tgt, axis=1)))
    return er, ea


#: (sphere centre, radius, target, best objective) with the paper's other data, n = 3.
OBSTACLE_CASES = [
    ((1600.0, 30.0, 0.0), 150.0, (2400.0, 0.0, 0.0), 19349.119),
    ((1600.0, 30.0, 0.0), 150.0, (2300.0, 100.0, -50.0), 17675.285),
    ((800.0, 50.0, 50.0), 300.0, (2400.0, 0.0, 0.0), 19923.390),
]

#: Best known objective of ``vgt.planning.paper.data.scaling_problem`` at n = 1000.
BEST_N1000 = 6421696.57


def paper_x0(n: int) -> np.ndarray:
    """The paper's start generalised to n modules, ``O_i = (800 i, 0, 0)``, shape (3n,)."""
    step = float(PAPER_X0[0, 0])
    return np.column_stack([step * np.arange(1, n + 1), np.zeros(n), np.zeros(n)]).ravel()
