"""The result of the physically valid planner: a :class:`PlanResult` with the physical facts."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..result import PlanResult

__all__ = ["PhysicalPlanResult", "result_from_check"]


@dataclass(repr=False)
class PhysicalPlanResult(PlanResult):
    """A :class:`PlanResult` with the physical facts of the default planner.

    Attributes
    ----------
    tip_error : float
        ``|tip - target|`` (length unit), from forward kinematics of ``actuators``.
    min_clearance : float
        Smallest ``distance - member_radius`` over every member and obstacle
        (``inf`` without obstacles).
    min_self_clearance : float
        Smallest surface distance between members of modules two or more apart
        (``inf`` without such pairs).
    stroke_margin : float
        Smallest ``min(l - actuator_min, actuator_max - l)`` over the actuators.
    obstacle_clearance : ndarray, shape (k,)
        Per obstacle, its smallest clearance to any member.
    member_clearance : ndarray, shape (m,)
        Per member (order of :func:`vgt.truss.truss_members`), its smallest
        clearance to any obstacle.
    member_labels : list of str, length m
    actuator_margin : ndarray, shape (n, 3)
        Per actuator, its margin to the stroke (negative outside).
    normal_error_deg : float
        Angle between the end-plate normal and its goal, degrees (NaN without one).

    Notes
    -----
    ``kkt_residual`` is ``vgt.planning.physical.problem.PhysicalProblem.kkt`` of the reported
    configuration for the solve that produced it (``diagnostics["phase"]``:
    ``"exact"`` for a plan on the target, ``"reach"`` for the closest
    reachable point), in the problem's scaled units, with SLSQP's multipliers
    (``multipliers``: the three tip rows, then one per member x obstacle pair,
    then the hard normal row) and the bound multipliers recovered from the
    sign of the reduced gradient; ``diagnostics["kkt"]`` has its parts. It
    certifies a local optimum of the secondary objective to that residual,
    not a global one.
    """

    tip_error: float = float("nan")
    min_clearance: float = float("inf")
    min_self_clearance: float = float("inf")
    stroke_margin: float = float("nan")
    obstacle_clearance: np.ndarray | None = None
    member_clearance: np.ndarray | None = None
    member_labels: list[str] = field(default_factory=list)
    actuator_margin: np.ndarray | None = None
    normal_error_deg: float = float("nan")

    def to_json_dict(self) -> dict[str, Any]:
        """JSON-ready dict: :meth:`PlanResult.to_json_dict` plus the physical facts.

        Adds ``min_clearance`` (None without obstacles), ``min_self_clearance``
        (None without members of modules two or more apart), ``stroke_margin``,
        ``tip_error``, ``obstacle_clearance``, ``actuator_margin`` and
        ``normal_error_deg`` (None without a goal).
        """
        out = super().to_json_dict()
        out["min_clearance"] = (
            float(self.min_clearance) if np.isfinite(self.min_clearance) else None
        )
        out["min_self_clearance"] = (
            float(self.min_self_clearance) if np.isfinite(self.min_self_clearance) else None
        )
        out["stroke_margin"] = float(self.stroke_margin)
        out["tip_error"] = float(self.tip_error)
        out["obstacle_clearance"] = (
            None if self.obstacle_clearance is None else self.obstacle_clearance.tolist()
        )
        out["actuator_margin"] = (
            None if self.actuator_margin is None else self.actuator_margin.tolist()
        )
        out["normal_error_deg"] = (
            float(self.normal_error_deg) if np.isfinite(self.normal_error_deg) else None
        )
        return out


def result_from_check(
    target: np.ndarray,
    message: str,
    chk: Any,
    n_modules: int,
    *,
    max_violation: float | None = None,
    **fields: Any,
) -> PhysicalPlanResult:
    """The result of a physical planner's answer, as the from-scratch check ``chk`` judged it.

    Parameters
    ----------
    target : array, shape (3,)
    message : str
    chk : PhysicalCheck or None
        The check of the reported configuration; None when there is none to
        report (the nodes are then NaN and ``max_violation`` infinite).
    n_modules : int
    max_violation : float, optional
        Overrides the check's own largest violation (e.g. the larger of it and
        the solver's).
    **fields
        Further :class:`PhysicalPlanResult` fields: ``termination`` and
        ``verdict`` (required), actuators, iterations, diagnostics, ...
    """
    if chk is None:
        nan = np.full(3 * n_modules, np.nan)
        return PhysicalPlanResult(
            nan, target, "default", message=message, max_violation=np.inf, **fields
        )
    return PhysicalPlanResult(
        chk.nodes.ravel(),
        target,
        "default",
        message=message,
        nodes=chk.nodes,
        tip=chk.tip,
        max_violation=chk.max_violation if max_violation is None else max_violation,
        tip_error=chk.tip_error,
        min_clearance=chk.min_clearance,
        min_self_clearance=chk.min_self_clearance,
        stroke_margin=chk.stroke_margin,
        obstacle_clearance=chk.obstacle_clearance,
        member_clearance=chk.member_clearance,
        member_labels=chk.member_labels,
        actuator_margin=chk.actuator_margin,
        normal_error_deg=chk.normal_error_deg,
        actuator_forces=chk.actuator_forces,
        force_margin=chk.force_margin,
        **fields,
    )
