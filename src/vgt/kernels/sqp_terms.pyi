"""Type stub of the compiled ``vgt.kernels.sqp_terms`` (sqp_terms.pyx documents each)."""

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

ELASTIC_PENALTY: float
ELASTIC_ACTIVE: float
UNCHANGEABLE_ROW: float
BOUND_TOL: float

def linearisation(
    x: ArrayLike,
    lower: ArrayLike,
    start: ArrayLike,
    scales: ArrayLike,
    chords: ArrayLike,
    chord_jac: ArrayLike,
    d2top: ArrayLike,
    k: ArrayLike,
    opts: ArrayLike,
    tip: ArrayLike,
    tip_jac: ArrayLike,
    normal: ArrayLike,
    normal_jac: ArrayLike,
    ng: ArrayLike,
    goal: ArrayLike,
    clearance: ArrayLike,
    clear_jac: ArrayLike,
    hessian: bool,
    exact: bool,
    hard: bool,
) -> tuple[
    float,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    float,
]: ...
def merit_terms(
    x: ArrayLike,
    start: ArrayLike,
    scales: ArrayLike,
    chords: ArrayLike,
    k: ArrayLike,
    opts: ArrayLike,
    tip: ArrayLike,
    normal: ArrayLike,
    ng: ArrayLike,
    goal: ArrayLike,
    clearance: ArrayLike,
    exact: bool,
    hard: bool,
) -> tuple[float, float]: ...
def kkt_residual(
    g: ArrayLike,
    j_eq: ArrayLike,
    lam_eq: ArrayLike,
    j_in: ArrayLike,
    lam_in: ArrayLike,
    c_eq: ArrayLike,
    c_in: ArrayLike,
    y: ArrayLike,
    tol: float,
) -> tuple[float, float, float, float, np.ndarray]: ...
def step_summary(
    g: ArrayLike, d: ArrayLike, lam_eq: ArrayLike, lam_in: ArrayLike
) -> tuple[float, float, float]: ...
def step_terms(
    g: ArrayLike,
    d: ArrayLike,
    j_eq: ArrayLike,
    lam_eq: ArrayLike,
    j_in: ArrayLike,
    lam_in: ArrayLike,
    c_eq: ArrayLike,
    c_in: ArrayLike,
    y: ArrayLike,
    tol: float,
) -> tuple[float, float, float, float, np.ndarray, float, float, float]: ...
def trust_box(y: ArrayLike, radius: float) -> tuple[np.ndarray, np.ndarray]: ...
def active_rows(
    j_eq: ArrayLike, j_in: ArrayLike, weights: ArrayLike, with_normal: bool
) -> np.ndarray: ...
def at_bound(y: ArrayLike) -> np.ndarray: ...
def convexify(h: ArrayLike, rows: ArrayLike, bound: ArrayLike | None = None) -> np.ndarray: ...
def pair_weights(prev_pairs: ArrayLike, lam_in: ArrayLike, pairs: ArrayLike) -> np.ndarray: ...
def min_norm_lstsq(a: ArrayLike, b: ArrayLike) -> np.ndarray: ...
def hessian_weights(
    g: ArrayLike,
    j_eq: ArrayLike,
    j_in: ArrayLike,
    mu_t: ArrayLike,
    mu_n: ArrayLike,
    lam_eq: ArrayLike,
    prev_pairs: ArrayLike,
    lam_in: ArrayLike,
    pairs: ArrayLike,
    length: float,
    hard: bool,
    ng: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
def elastic_qp(
    h: ArrayLike,
    g: ArrayLike,
    j_eq: ArrayLike,
    c_eq: ArrayLike,
    j_in: ArrayLike,
    c_in: ArrayLike,
    lo: ArrayLike,
    hi: ArrayLike,
    penalty: float,
    with_rows: bool,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]: ...
def qp_row_values(j_in: ArrayLike, c_in: ArrayLike) -> np.ndarray: ...
def dense_qp(
    h: ArrayLike,
    g: ArrayLike,
    j_eq: ArrayLike,
    c_eq: ArrayLike,
    j_in: ArrayLike,
    c_in: ArrayLike,
    y: ArrayLike,
    radius: float,
    penalty: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def dense_step(
    h: ArrayLike,
    g: ArrayLike,
    j_eq: ArrayLike,
    c_eq: ArrayLike,
    j_in: ArrayLike,
    c_in: ArrayLike,
    y: ArrayLike,
    radius: float,
    penalty: float,
    tol: float,
) -> tuple[
    bool,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    float,
    float,
    float,
    float,
    np.ndarray,
    float,
    float,
    float,
]: ...

SEARCH_FAILED: int
SEARCH_ACCEPTED: int
SEARCH_FALLBACK: int

def lagrangian_curvature(
    mu_t: ArrayLike,
    mu_n: ArrayLike,
    weights: ArrayLike,
    pairs: ArrayLike,
    members: ArrayLike,
    points: ArrayLike,
    pair_ga: ArrayLike,
    pair_gb: ArrayLike,
    kinds: ArrayLike,
    params: ArrayLike,
    fd_step: float,
    tip: ArrayLike,
    tip_jac: ArrayLike,
    normal: ArrayLike,
    normal_jac: ArrayLike,
    omega: ArrayLike,
    nodes: ArrayLike,
    parent: ArrayLike,
    w_pos: ArrayLike,
    w_rot: ArrayLike,
    dg: ArrayLike,
    dh: ArrayLike,
    d2g: ArrayLike,
    d2h: ArrayLike,
    level: ArrayLike,
    local: ArrayLike,
    d2top: ArrayLike,
    domega: ArrayLike,
    ends: ArrayLike | None = None,
) -> np.ndarray: ...
def qp_hessian(
    h: ArrayLike,
    g: ArrayLike,
    j_eq: ArrayLike,
    j_in: ArrayLike,
    mu_t: ArrayLike,
    mu_n: ArrayLike,
    lam_eq: ArrayLike,
    prev_pairs: ArrayLike,
    lam_in: ArrayLike,
    length: float,
    width_sq: float,
    hard: bool,
    ng: ArrayLike,
    max_convexify: int,
    pairs: ArrayLike,
    members: ArrayLike,
    points: ArrayLike,
    pair_ga: ArrayLike,
    pair_gb: ArrayLike,
    kinds: ArrayLike,
    params: ArrayLike,
    fd_step: float,
    tip: ArrayLike,
    tip_jac: ArrayLike,
    normal: ArrayLike,
    normal_jac: ArrayLike,
    omega: ArrayLike,
    nodes: ArrayLike,
    parent: ArrayLike,
    w_pos: ArrayLike,
    w_rot: ArrayLike,
    dg: ArrayLike,
    dh: ArrayLike,
    d2g: ArrayLike,
    d2h: ArrayLike,
    level: ArrayLike,
    local: ArrayLike,
    d2top: ArrayLike,
    domega: ArrayLike,
    ends: ArrayLike | None = None,
    y: ArrayLike | None = None,
) -> tuple[np.ndarray, np.ndarray, bool]: ...
def iteration_point(
    values: Any,
    cache: np.ndarray,
    refresh_tol: float,
    model: Any,
    problem: Any,
    goal: ArrayLike,
    lam_eq: np.ndarray,
    first: bool,
    exact: bool,
    hard: bool,
) -> tuple[tuple, np.ndarray, np.ndarray, bool, tuple]: ...
def iteration_terms(
    values: Any,
    cache: np.ndarray,
    refresh_tol: float,
    model: Any,
    problem: Any,
    goal: ArrayLike,
    lam_eq: np.ndarray,
    prev_pairs: np.ndarray,
    lam_in: np.ndarray,
    first: bool,
    exact: bool,
    hard: bool,
) -> tuple[tuple, np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray, bool]: ...
def trial_point(
    y: ArrayLike,
    d: ArrayLike,
    alpha: float,
    corr: ArrayLike,
    bounds: Any,
    theta0: np.ndarray,
    symmetric: bool,
    model: Any,
    within: float,
    rho: float,
    merit: Any,
) -> tuple[bool, float, tuple, float, float]: ...
def tip_correction(
    values: Any, model: Any, goal: ArrayLike, width: float, length: float, bounds: Any = None
) -> np.ndarray: ...
def line_search(
    y: ArrayLike,
    d: ArrayLike,
    search: Any,
    bounds: Any,
    theta0: np.ndarray,
    symmetric: bool,
    model: Any,
    within: float,
    rho: float,
    merit: Any,
) -> tuple[int, float, float, tuple, np.ndarray, int]: ...
