"""Type stub of the compiled ``vgt.kernels.lifted`` (lifted.pyx documents each)."""

from typing import Any

import numpy as np

BANDWIDTH: int

def lifted_qp_terms(*args: Any) -> tuple[Any, np.ndarray, Any]: ...
def banded_matrix(
    nz: int,
    coo: tuple[np.ndarray, np.ndarray, np.ndarray],
    convex: tuple[np.ndarray, np.ndarray, np.ndarray],
    f: float,
    tau: float,
    linking: tuple[np.ndarray, np.ndarray, np.ndarray],
    n_link: int,
    rho: float,
) -> np.ndarray: ...
def reduce_index(n: int) -> np.ndarray: ...
def lifted_iteration_terms(*args: Any) -> tuple[Any, ...]: ...
