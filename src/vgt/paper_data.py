"""The paper's published numbers (Yang, Jiang & Hu 2015, Tables 1-2), for comparison only.

Nothing in the library computes with these; ``vgt reproduce`` and the tests
print and compare against them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PAPER_EA",
    "PAPER_ER",
    "PAPER_LAMBDA0",
    "PAPER_MEAN_TIME_S",
    "PAPER_OUTPUTS",
    "PAPER_TARGETS",
    "PAPER_X0",
    "relative_and_absolute_error",
]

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
PAPER_X0 = np.array([[800.0, 0, 0], [1600.0, 0, 0], [2400.0, 0, 0]])
PAPER_LAMBDA0 = 0.003


def relative_and_absolute_error(outputs, targets) -> tuple[float, float]:
    """``Er`` and ``Ea`` of MODEL.md section 4 over rows of ``outputs`` and ``targets`` (k, 3).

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
