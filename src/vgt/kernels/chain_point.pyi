"""Type stub of the compiled ``vgt.kernels.chain_point`` (chain_point.pyx documents each)."""

import numpy as np

VALUES: tuple[str, ...]
RATES: tuple[str, ...]
MODEL: tuple[str, ...]
SECOND_SIZE: int
SELF_CLAMPED: float

def pose_values(
    x: np.ndarray,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    parent: np.ndarray,
    points: np.ndarray,
    model: tuple,
    within: float,
    rho: float,
) -> tuple: ...
def point_values(
    x: np.ndarray, theta0: np.ndarray, symmetric: bool, model: tuple, within: float, rho: float
) -> tuple[bool, float, tuple]: ...
def point_rates(values: tuple, model: tuple) -> tuple: ...
def tip_jacobian(values: tuple, model: tuple) -> np.ndarray: ...
def second_views(
    cache: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def point_second(
    p: np.ndarray, x: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
