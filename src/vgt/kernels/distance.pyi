"""Type stub of the compiled ``vgt.kernels.distance`` (distance.pyx documents each)."""

import numpy as np

SPHERE: int
CAPSULE: int
BOX: int
PARAM_SIZE: int
KIND_SIZES: tuple[int, int, int]
STATUS_OK: int
STATUS_UNKNOWN_KIND: int

def point_distances(
    kind: int, params: np.ndarray, p: np.ndarray, dist: np.ndarray, grad: np.ndarray
) -> int: ...
def segment_distances(
    kind: int,
    params: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    dist: np.ndarray,
    grad_a: np.ndarray,
    grad_b: np.ndarray,
) -> int: ...
def segment_minimisers(
    kind: int,
    params: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    dist: np.ndarray,
    grad: np.ndarray,
    t: np.ndarray,
) -> int: ...
def packed_segment_distances(
    kinds: np.ndarray,
    params: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    dist: np.ndarray,
    grad_a: np.ndarray,
    grad_b: np.ndarray,
) -> int: ...
def clearance_minima(
    clear: np.ndarray, per_member: np.ndarray, per_obstacle: np.ndarray
) -> tuple[float, int]: ...
def member_clearances(
    points: np.ndarray,
    ends: np.ndarray,
    kinds: np.ndarray,
    params: np.ndarray,
    radius: float,
    clear: np.ndarray,
    per_member: np.ndarray,
    per_obstacle: np.ndarray,
) -> tuple[float, int]: ...
