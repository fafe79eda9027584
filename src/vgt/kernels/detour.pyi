"""Type stub of the compiled ``vgt.kernels.detour`` (detour.pyx documents it)."""

from collections.abc import Sequence

import numpy as np

CERTIFIED: int
COLLISION: int
UNDECIDED: int
STROKE: int
ASSEMBLY: int
REASONS: tuple[str, ...]
PLAN_FOUND: int
PLAN_NOT_FOUND: int
PLAN_BAD_END: int

class Checker:
    evaluations: int
    speed_evaluations: int
    def __init__(
        self,
        p: np.ndarray,
        n: int,
        ends: np.ndarray,
        member_module: np.ndarray,
        kinds: np.ndarray,
        params: np.ndarray,
        ob_centre: np.ndarray,
        ob_radius: np.ndarray,
        radius: float,
        need: float,
        need_self: float,
        lo: float,
        hi: float,
    ) -> None: ...
    def margins(self, act: np.ndarray) -> np.ndarray: ...
    def margin_speeds(
        self, act: np.ndarray, hi: np.ndarray, lo: np.ndarray, width: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def clearances(self, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def certify(
        self,
        qa: np.ndarray,
        qb: np.ndarray,
        buffer: float = 0.0,
        safety: float = 1.5,
        speed_ratio: float = 1.25,
        initial: int = 8,
        min_step: float = 1e-6,
        max_evaluations: int = 200_000,
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]: ...
    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        seed: int = 0,
        *,
        step: float = 50.0,
        factors: Sequence[float] = ...,
        max_nodes: int = 400,
        buffer: float = 0.0,
        shortcuts: int = 30,
        partials: int = 60,
        sweeps: int = 4,
        safety: float = 1.5,
        speed_ratio: float = 1.25,
        initial: int = 2,
        min_step: float = 1e-6,
        max_evaluations: int = 20_000,
        cap: float = ...,
    ) -> tuple[int, np.ndarray, dict]: ...

def capped_margin_jacobians(
    model: tuple,
    act: np.ndarray,
    need: float,
    rho: float,
    cap: float,
    out: np.ndarray,
    grad: np.ndarray | None,
) -> np.ndarray: ...
