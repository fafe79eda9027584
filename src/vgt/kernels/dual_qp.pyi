"""Type stub of the compiled ``vgt.kernels.dual_qp`` (dual_qp.pyx documents each)."""

import numpy as np
from numpy.typing import ArrayLike

SOLVED: int
INFEASIBLE: int
NOT_CONVEX: int
ITERATION_LIMIT: int

def solve_qp(
    G: ArrayLike, a: ArrayLike, ct: ArrayLike, b: ArrayLike, meq: int
) -> tuple[int, np.ndarray, np.ndarray]: ...
