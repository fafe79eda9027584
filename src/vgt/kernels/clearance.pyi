"""Type stub of the compiled ``vgt.kernels.clearance`` (clearance.pyx documents each)."""

import numpy as np

def screen_pairs(
    points: np.ndarray,
    member_index: np.ndarray,
    member_module: np.ndarray,
    nodes: np.ndarray,
    kinds: np.ndarray,
    params: np.ndarray,
    ob_centre: np.ndarray,
    ob_radius: np.ndarray,
    within: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def clearance_world(
    points: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    obs: np.ndarray,
    ga: np.ndarray,
    gb: np.ndarray,
    w: np.ndarray,
    kinds: np.ndarray,
    params: np.ndarray,
    h: float,
    nodes: np.ndarray,
    parent: np.ndarray,
    w_pos: np.ndarray,
    w_rot: np.ndarray,
    dg: np.ndarray,
    dh: np.ndarray,
    d2g: np.ndarray,
    d2h: np.ndarray,
    level: np.ndarray,
    local: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]: ...
