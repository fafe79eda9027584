"""Type stub of the compiled ``vgt.kernels.polish`` (polish.pyx documents each)."""

import numpy as np

POLISH_DONE: int
POLISH_NEWTON_FAILED: int
POLISH_STEP_LIMIT: float

def tip_step(
    values: tuple,
    model: tuple,
    target: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    width: float,
    length: float,
) -> np.ndarray: ...
def polish_tip(
    values: tuple,
    model: tuple,
    target: np.ndarray,
    bounds: tuple,
    tol: float,
    iters: int,
    theta0: np.ndarray,
    symmetric: bool,
    rho: float,
) -> tuple[int, np.ndarray, int, int, np.ndarray]: ...
