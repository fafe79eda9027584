"""Type stub of the compiled ``vgt.kernels.self_clearance`` (self_clearance.pyx documents it)."""

import numpy as np

def self_pairs(
    points: np.ndarray,
    ends: np.ndarray,
    member_module: np.ndarray,
    radius: float,
    within: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def self_minimum(
    points: np.ndarray, ends: np.ndarray, member_module: np.ndarray, radius: float, gap: int = 2
) -> tuple[float, int, int]: ...
def self_minima(
    points: np.ndarray, ends: np.ndarray, member_module: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]: ...
def pair_reach(
    points: np.ndarray,
    ends: np.ndarray,
    member_module: np.ndarray,
    weights: np.ndarray,
    nodes: np.ndarray,
    parent: np.ndarray,
    w_pos: np.ndarray,
    w_rot: np.ndarray,
    dg: np.ndarray,
    dh: np.ndarray,
    level: np.ndarray,
    local: np.ndarray,
) -> np.ndarray: ...
def screened_rows(
    points: np.ndarray,
    ends: np.ndarray,
    member_module: np.ndarray,
    radius: float,
    floor: float,
    weights: np.ndarray,
    nodes: np.ndarray,
    parent: np.ndarray,
    w_pos: np.ndarray,
    w_rot: np.ndarray,
    dg: np.ndarray,
    dh: np.ndarray,
    level: np.ndarray,
    local: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
