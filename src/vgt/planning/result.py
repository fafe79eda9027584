"""The result of a planner: one final configuration and how it was found.

A :class:`PlanResult` is what every planner in :mod:`vgt.planning` returns,
whatever succeeded or failed (in the spirit of scipy's ``OptimizeResult``):
the solution ``X`` with its nodes, the multipliers, and the evidence a caller
needs to trust it, its KKT residual and largest constraint violation. Code
that post-processes a plan (e.g. inverse kinematics) may fill ``actuators``
and downgrade ``status`` (to ``"stroke_violation"`` or ``"unreachable"``).

``success`` is derived, never stored: it is true only when
``status == "converged"`` and ``max_violation <= FEASIBILITY_TOL``.

``status`` is the public one-word summary. Two fields keep its parts apart,
so that no caller has to take the status string apart:

- ``termination`` -- how the solver stopped, one of :data:`TERMINATIONS`
  (what the solver says, before any check of the answer);
- ``verdict`` -- what the physical check of the answer says, one of
  :data:`VERDICTS`, or None when no physical check ran (e.g. a bare
  :func:`~vgt.planning.solve_paper_sqp`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["FEASIBILITY_TOL", "STATUS_MESSAGES", "TERMINATIONS", "VERDICTS", "PlanResult"]

#: Largest constraint violation (in the problem's constraint units) of a successful plan.
FEASIBILITY_TOL = 1e-6

#: Every status a plan can have, with its default message.
STATUS_MESSAGES: dict[str, str] = {
    "converged": "The solver's stopping test was met.",
    "iteration_limit": "The iteration limit was reached before the stopping test was met.",
    "qp_failure": "A QP subproblem had no solution (its linearised constraints may be infeasible).",
    "line_search_failure": "The line search found no step that decreases the merit function.",
    "infeasible": "The solver ended at a point that violates the constraints.",
    "stroke_violation": "The plan needs actuator lengths outside their stroke.",
    "unreachable": "A module cannot reach the planned node position.",
}


#: How a solver can stop (``PlanResult.termination``), with its meaning.
TERMINATIONS: dict[str, str] = {
    "converged": "The solver's stopping test was met.",
    "iteration_limit": "The iteration limit was reached.",
    "qp_failure": "A QP subproblem had no solution.",
    "line_search_failure": "The line search found no step that decreases the merit function.",
    "solver_failure": "The solver stopped short of its stopping test (its message says why).",
    "not_solved": "No solve ran: the answer was proved (e.g. a target beyond the maximum reach).",
}

#: What the physical check of a plan can say (``PlanResult.verdict``), with its meaning.
VERDICTS: dict[str, str] = {
    "ok": "Every physical constraint holds.",
    "stroke_violation": "An actuator length is outside its stroke.",
    "unreachable": "The tip cannot be put on the target (or a module cannot reach its node).",
    "infeasible": "A clearance, stroke or normal constraint is violated.",
}


_FLOAT64 = np.dtype(np.float64)


def _float_array(value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``, without a numpy call for a float64 ndarray."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64:
        return value
    return np.asarray(value, dtype=float)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


@dataclass
class PlanResult:
    """A planned final configuration and how the planner got it.

    Attributes
    ----------
    status : str
        One of :data:`STATUS_MESSAGES`' keys.
    X : ndarray, shape (3n,)
        The final point in node-position space, ``(O_1, ..., O_n)``.
    target : ndarray, shape (3,)
        The requested tip position ``S_t``.
    method : str
        Name of the planner, e.g. ``"paper_sqp"``.
    message : str
        A sentence saying what happened (default: from :data:`STATUS_MESSAGES`).
    nodes : ndarray, shape (n, 3)
        Node positions ``O_1..O_n`` (default: ``X`` reshaped).
    tip : ndarray, shape (3,)
        The last node ``O_n`` (default: ``nodes[-1]``).
    multipliers : ndarray, shape (m,) or None
        Lagrange multipliers of the constraints ``g >= 0`` at ``X``.
    objective : float
        Objective value at ``X``.
    kkt_residual : float
        KKT residual at ``(X, multipliers)`` as the problem defines it.
    max_violation : float
        Largest constraint violation ``max_j max(0, -g_j(X))``.
    iterations : int
        Iterations (accepted steps) taken.
    solve_time : float
        Wall-clock time of the solve, in seconds.
    diagnostics : dict
        Scalar facts about the run (safeguards used, penalty updates, ...).
    history : dict
        Per-iteration records (lists), possibly empty.
    actuators : ndarray, shape (n, 3) or None
        Actuator lengths of each module, filled by code that runs inverse
        kinematics on the plan.
    termination : str or None
        How the solver stopped, a key of :data:`TERMINATIONS`. Default: the
        initial ``status`` when it is one of them, else ``"solver_failure"``.
        Later status changes (:meth:`set_status`) do not touch it.
    verdict : str or None
        The physical check's verdict, a key of :data:`VERDICTS`, or None when
        no physical check ran.
    """

    status: str
    X: np.ndarray
    target: np.ndarray
    method: str
    message: str = ""
    # None (the default) is filled by __post_init__: never None after construction
    nodes: np.ndarray = None  # type: ignore[assignment]
    tip: np.ndarray = None  # type: ignore[assignment]
    multipliers: np.ndarray | None = None
    objective: float = float("nan")
    kkt_residual: float = float("nan")
    max_violation: float = float("nan")
    iterations: int = 0
    solve_time: float = 0.0
    diagnostics: dict[str, Any] = field(default_factory=dict)
    history: dict[str, list[Any]] = field(default_factory=dict)
    actuators: np.ndarray | None = None
    termination: str | None = None
    verdict: str | None = None

    def __post_init__(self) -> None:
        self.set_status(self.status, self.message or None)
        if self.termination is None:
            self.termination = self.status if self.status in TERMINATIONS else "solver_failure"
        if self.termination not in TERMINATIONS:
            raise InputError(
                "termination", self.termination, f"expected one of {sorted(TERMINATIONS)}"
            )
        if self.verdict is not None and self.verdict not in VERDICTS:
            raise InputError("verdict", self.verdict, f"expected one of {sorted(VERDICTS)}")
        self.X = _float_array(self.X)
        self.target = _float_array(self.target)
        if self.nodes is None:
            if self.X.ndim != 1 or self.X.size % 3:
                raise InputError("X", f"array of shape {self.X.shape}", "expected shape (3n,)")
            self.nodes = self.X.reshape(-1, 3)
        self.nodes = _float_array(self.nodes)
        if self.tip is None:
            self.tip = self.nodes[-1]
        self.tip = _float_array(self.tip)
        if self.multipliers is not None:
            self.multipliers = _float_array(self.multipliers)

    def set_status(self, status: str, message: str | None = None) -> None:
        """Set ``status`` (a key of :data:`STATUS_MESSAGES`) and its message.

        Raises
        ------
        InputError
            If ``status`` is not a known status.
        """
        if status not in STATUS_MESSAGES:
            raise InputError("status", status, f"expected one of {sorted(STATUS_MESSAGES)}")
        self.status = status
        self.message = STATUS_MESSAGES[status] if message is None else message

    @property
    def success(self) -> bool:
        """True iff ``status == "converged"`` and ``max_violation <= FEASIBILITY_TOL``."""
        return bool(self.status == "converged" and self.max_violation <= FEASIBILITY_TOL)

    def to_json_dict(self) -> dict[str, Any]:
        """Return the result as a dict of JSON-ready values (lists, floats, str, None).

        Keys: ``status, success, message, target, tip, nodes, actuators,
        objective, iterations, max_violation, solve_time_s, kkt_residual,
        method, multipliers, diagnostics``, and ``termination`` and ``verdict``
        (None when no physical check ran). Non-finite floats stay as floats
        (``json.dumps`` writes them as ``NaN``/``Infinity``).
        """
        return _jsonable(
            {
                "status": self.status,
                "success": self.success,
                "message": self.message,
                "target": self.target,
                "tip": self.tip,
                "nodes": self.nodes,
                "actuators": self.actuators,
                "objective": float(self.objective),
                "iterations": int(self.iterations),
                "max_violation": float(self.max_violation),
                "solve_time_s": float(self.solve_time),
                "kkt_residual": float(self.kkt_residual),
                "method": self.method,
                "multipliers": self.multipliers,
                "diagnostics": self.diagnostics,
                "termination": self.termination,
                "verdict": self.verdict,
            }
        )

    def __repr__(self) -> str:
        tip = ", ".join(f"{v:.6g}" for v in self.tip)
        return (
            f"PlanResult(status={self.status!r}, success={self.success}, method={self.method!r}, "
            f"tip=({tip}), objective={self.objective:.10g}, iterations={self.iterations}, "
            f"max_violation={self.max_violation:.3g}, kkt_residual={self.kkt_residual:.3g})"
        )
