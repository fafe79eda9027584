"""Type stub of the compiled ``vgt.kernels.riccati`` (riccati.pyx documents each)."""

import numpy as np

# solve_ocp's first twelve arguments, as ocp_qp returns them
_OCPArgs = tuple[
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
]

STEP_TO_BOUNDARY: float
MU_FLOOR: float
T_MAX: float
TINY_PIVOT: float
ROUNDOFF_NEGATIVE: float
HUGE_PIVOT: float
STATUS_SOLVED: int
STATUS_ITERATION_CAP: int
STATUS_NO_PROGRESS: int
STATUS_FAILED: int

def block_offsets(
    nx: np.ndarray, nu: np.ndarray, nbx: np.ndarray, ng: np.ndarray, ns: np.ndarray
) -> np.ndarray: ...
def solve_ocp(
    dims: np.ndarray,
    dyn: np.ndarray,
    vec_b: np.ndarray,
    cost: np.ndarray,
    lin: np.ndarray,
    rows: np.ndarray,
    row_lo: np.ndarray,
    row_hi: np.ndarray,
    row_hi_mask: np.ndarray,
    box_u: np.ndarray,
    xbox: np.ndarray,
    soft: np.ndarray,
    iter_max: int,
    tol: np.ndarray,
) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def ocp_qp(
    ab: np.ndarray,
    eq: tuple[np.ndarray, np.ndarray, np.ndarray],
    ineq: tuple[np.ndarray, np.ndarray, np.ndarray],
    n: int,
    g: np.ndarray,
    c_eq: np.ndarray,
    c_in: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pen_eq: float,
    pen_in: float,
) -> tuple[_OCPArgs, np.ndarray]: ...
def set_slack_costs(
    args: _OCPArgs,
    pen_eq: float,
    pen_in: float,
) -> None: ...
def ocp_solution(
    n: int,
    ts: int,
    row_of: np.ndarray,
    m_eq: int,
    m_in: int,
    x: np.ndarray,
    u: np.ndarray,
    lam_lg: np.ndarray,
    lam_ug: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]: ...
