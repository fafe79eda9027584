"""Type stub of the compiled ``vgt.kernels.motion`` (motion.pyx documents it)."""

import numpy as np

PROFILE_OK: int
PROFILE_EMPTY_SET: int
PROFILE_START: int
PROFILE_FORWARD: int

def reachability_profile(
    grid: np.ndarray,
    q1: np.ndarray,
    q2: np.ndarray,
    vlim: np.ndarray,
    amax: np.ndarray,
    sd: np.ndarray,
    sets: np.ndarray,
) -> int: ...
def rate_ratios(
    q1: np.ndarray,
    q2: np.ndarray,
    q3: np.ndarray,
    sd: np.ndarray,
    sdd: np.ndarray,
    sddd: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    out: np.ndarray,
) -> None: ...
def cubic_rate_ratios(
    breaks: np.ndarray,
    coeffs: np.ndarray,
    s: np.ndarray,
    sd: np.ndarray,
    sdd: np.ndarray,
    sddd: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    out: np.ndarray,
) -> None: ...
def capped_sample_margins(
    p: np.ndarray,
    act: np.ndarray,
    ends: np.ndarray,
    kinds: np.ndarray,
    params: np.ndarray,
    radius: float,
    need: float,
    cap: float,
    out: np.ndarray,
) -> tuple[int, int]: ...
