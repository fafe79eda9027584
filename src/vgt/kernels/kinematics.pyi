"""Type stub of the compiled ``vgt.kernels.kinematics`` (kinematics.pyx documents each)."""

import numpy as np

P_N: int
P_R: int
P_BATTEN: int
P_LONGERON: int
P_OFFSET: int
P_MID: int
P_INWARD: int
P_VERT: int
PARAM_SIZE: int
REL_TOL: float
FORWARD_OK: int
FORWARD_NOT_POSITIVE: int
FORWARD_TRIANGLE: int
FORWARD_NO_BRANCH: int

def newton(
    p: np.ndarray, lengths: np.ndarray, theta: np.ndarray, iters: int, ok: np.ndarray
) -> int: ...
def forward(
    p: np.ndarray,
    lengths: np.ndarray,
    initial: np.ndarray,
    symmetric: bool,
    theta: np.ndarray,
    top: np.ndarray,
    rot: np.ndarray,
    middle: np.ndarray,
    normal: np.ndarray,
    residual: np.ndarray,
    status: np.ndarray,
) -> int: ...
def pose(
    p: np.ndarray,
    theta: np.ndarray,
    top: np.ndarray,
    rot: np.ndarray,
    middle: np.ndarray,
    normal: np.ndarray,
) -> int: ...
def length_residual(
    p: np.ndarray, theta: np.ndarray, lengths: np.ndarray, out: np.ndarray
) -> None: ...
def inverse(
    p: np.ndarray, top: np.ndarray, lengths: np.ndarray, theta: np.ndarray, code: np.ndarray
) -> int: ...
def derivatives(
    p: np.ndarray,
    lengths: np.ndarray,
    theta: np.ndarray,
    angles: np.ndarray,
    middle: np.ndarray,
    offset: np.ndarray,
    normal: np.ndarray,
    top: np.ndarray,
    omega: np.ndarray,
) -> int: ...
def chain_fk(
    p: np.ndarray,
    act: np.ndarray,
    initial: np.ndarray,
    symmetric: bool,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    residual: np.ndarray,
    status: np.ndarray,
) -> int: ...
def chain_frames(nodes: np.ndarray, tops: np.ndarray, rots: np.ndarray) -> None: ...
def chain_joints(
    p: np.ndarray,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    points: np.ndarray,
    parent: np.ndarray,
) -> None: ...
def chain_jacobian(
    p: np.ndarray,
    act: np.ndarray,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    jac: np.ndarray,
) -> int: ...
def closure(p: np.ndarray, theta: np.ndarray, lengths: np.ndarray, out: np.ndarray) -> None: ...
def closure_jacobian(p: np.ndarray, theta: np.ndarray, out: np.ndarray) -> None: ...
def symmetric_angle(p: np.ndarray, length: np.ndarray, out: np.ndarray) -> None: ...
def chain_state(
    p: np.ndarray,
    act: np.ndarray,
    initial: np.ndarray,
    symmetric: bool,
    theta: np.ndarray,
    nodes: np.ndarray,
    rots: np.ndarray,
    parent: np.ndarray,
    points: np.ndarray,
    residual: np.ndarray,
    ok: np.ndarray,
) -> int: ...
def second(
    p: np.ndarray,
    lengths: np.ndarray,
    theta: np.ndarray,
    top: np.ndarray,
    omega: np.ndarray,
    middle: np.ndarray,
    offset: np.ndarray,
) -> int: ...
