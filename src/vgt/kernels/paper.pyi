"""Type stub of the compiled ``vgt.kernels.paper`` (paper.pyx documents each)."""

import numpy as np

def kkt_certificate(
    x: np.ndarray,
    lam: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    centers: np.ndarray,
    radii: np.ndarray,
) -> tuple[float, float, float, float, float]: ...
def equal_weight_closed_form(
    target: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    x: np.ndarray,
    lam: np.ndarray,
) -> bool: ...
def closed_form_certificate(
    target: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    centers: np.ndarray,
    radii: np.ndarray,
    x: np.ndarray,
    lam: np.ndarray,
) -> tuple[bool, float, float, float, float, float]: ...
def batch_closed_form_certificate(
    targets: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    centers: np.ndarray,
    radii: np.ndarray,
    kkt_tol: float,
    feas_tol: float,
    x: np.ndarray,
    lam: np.ndarray,
    f: np.ndarray,
    kkt: np.ndarray,
    viol: np.ndarray,
    ok: np.ndarray,
) -> int: ...
def single_contact_candidates(
    target: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    centers: np.ndarray,
    radii: np.ndarray,
    xs: np.ndarray,
    lams: np.ndarray,
) -> int: ...
def best_single_contact(
    target: np.ndarray,
    weights: np.ndarray,
    rod_min: float,
    rod_max: float,
    centers: np.ndarray,
    radii: np.ndarray,
    kkt_tol: float,
    feas_tol: float,
    x_best: np.ndarray,
    lam_best: np.ndarray,
) -> tuple[bool, float, float, float, float, float]: ...
def chain_ik_stroke(
    p: np.ndarray, nodes: np.ndarray, act_min: float, act_max: float, act: np.ndarray
) -> tuple[int, int, float, float, float, float, int, int]: ...
