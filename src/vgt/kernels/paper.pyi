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

class Problem17:
    n: int
    nb: int
    m: int
    kd: int
    def __init__(
        self,
        target: np.ndarray,
        weights: np.ndarray,
        rod_min: float,
        rod_max: float,
        centers: np.ndarray,
        radii: np.ndarray,
    ) -> None: ...
    def objective(self, x: np.ndarray) -> float: ...
    def constraints(self, x: np.ndarray, g: np.ndarray) -> None: ...
    def lagrangian_gradient(
        self, x: np.ndarray, lam: np.ndarray | None, out: np.ndarray
    ) -> None: ...
    def jac_dot(self, x: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None: ...
    def jac_t_dot(self, x: np.ndarray, v: np.ndarray, out: np.ndarray) -> None: ...
    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None: ...
    def tridiagonal(
        self, lam: np.ndarray, objective: bool, w: np.ndarray, d: np.ndarray
    ) -> None: ...
    def newton_factor(
        self, x: np.ndarray, lam: np.ndarray, sig: np.ndarray, delta: float, F: np.ndarray
    ) -> bool: ...
    def newton_solve(self, F: np.ndarray, rhs: np.ndarray) -> None: ...
