"""Type stub of the compiled ``vgt.kernels.servo`` (servo.pyx documents it)."""

import numpy as np

PAR_GAIN: int
PAR_NORMAL_GAIN: int
PAR_NORMAL_WEIGHT: int
PAR_DAMPING: int
PAR_XI: int
PAR_MAX_STEP: int
PAR_MAX_CHANGE: int
PAR_ROOM_FULL: int
PAR_LO: int
PAR_HI: int
PAR_BATTEN: int
PAR_SIZE: int
TICK_TRACKING: int
TICK_BLOCKED: int
TICK_LIMIT: int
TICK_ACCELERATING: int
TICK_NO_PROGRESS: int

def braking_step(room: float, decel: float) -> float: ...
def braking_distance(step: float, decel: float) -> float: ...
def braking_share(speed: float, a: float, xi: float) -> float: ...
def rate_bound(jp: np.ndarray, omega: np.ndarray, batten: float) -> float: ...
def screen_distance(speed: float, s: float, a: float, j1: float, xi: float) -> float: ...
def screen_weights(dl_prev: np.ndarray, par: np.ndarray, weights: np.ndarray) -> None: ...
def tick_problem(
    jp: np.ndarray,
    tip: np.ndarray,
    target: np.ndarray,
    ff: np.ndarray,
    jn: np.ndarray,
    normal: np.ndarray,
    goal_normal: np.ndarray,
    with_normal: bool,
    l: np.ndarray,
    dl_prev: np.ndarray,
    rows: np.ndarray,
    gap: np.ndarray,
    loss: np.ndarray,
    par: np.ndarray,
    hess: np.ndarray,
    grad: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    want: np.ndarray,
    room: np.ndarray,
    kept_rows: np.ndarray,
    kept: np.ndarray,
    emergency: bool = False,
    pace: int = 1,
) -> int: ...
def tick_finish(
    jp: np.ndarray,
    omega: np.ndarray,
    want: np.ndarray,
    x: np.ndarray,
    solved: bool,
    l: np.ndarray,
    dl_prev: np.ndarray,
    rows: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    room: np.ndarray,
    par: np.ndarray,
    dl: np.ndarray,
    l_new: np.ndarray,
) -> tuple[int, float, float]: ...
