"""Type stub of the compiled ``vgt.kernels.check`` (check.pyx documents it)."""

import numpy as np

def check_state(
    p: np.ndarray,
    act: np.ndarray,
    ends: np.ndarray,
    kinds: np.ndarray,
    params: np.ndarray,
    radius: float,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    points: np.ndarray,
    parent: np.ndarray,
    status: np.ndarray,
    clear: np.ndarray,
    per_member: np.ndarray,
    per_obstacle: np.ndarray,
) -> tuple[int, float, float, int]: ...
