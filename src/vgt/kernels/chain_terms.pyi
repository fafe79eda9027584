"""Type stub of the compiled ``vgt.kernels.chain_terms`` (chain_terms.pyx documents each)."""

import numpy as np

def frame_rates(
    parent: np.ndarray, dtop: np.ndarray, om_loc: np.ndarray
) -> tuple[np.ndarray, np.ndarray]: ...
def point_jacobians(
    points: np.ndarray,
    idx: np.ndarray,
    nodes: np.ndarray,
    parent: np.ndarray,
    w_pos: np.ndarray,
    w_rot: np.ndarray,
    dg: np.ndarray,
    dh: np.ndarray,
    level: np.ndarray,
    local: np.ndarray,
) -> np.ndarray: ...
def tip_normal_terms(
    count: int,
    n: int,
    tip: np.ndarray,
    tip_jac: np.ndarray,
    mu_t: np.ndarray,
    normal: np.ndarray,
    normal_jac: np.ndarray,
    mu_n: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]: ...
def weighted_hessian(
    omega: np.ndarray,
    nodes: np.ndarray,
    parent: np.ndarray,
    d2top: np.ndarray,
    domega: np.ndarray,
    jacs: np.ndarray,
    pts: np.ndarray,
    is_dir: np.ndarray,
    levels: np.ndarray,
    mus: np.ndarray,
) -> np.ndarray: ...
