"""The result of a planner: one final configuration and how it was found.

A :class:`PlanResult` is what :func:`vgt.plan` and the paper's solvers return,
whatever succeeded or failed (in the spirit of scipy's ``OptimizeResult``):
the solution ``X`` with its nodes, the multipliers, and the evidence a caller
needs to trust it, its KKT residual and largest constraint violation.

Two fields say what happened, and ``status`` is derived from them (a
property, never stored):

- ``termination`` (:class:`Termination`) -- how the solver stopped, before
  any check of its answer;
- ``verdict`` (:class:`Verdict`) -- what the check of the answer says, or
  None when no check ran: a bare solve (:func:`~vgt.planning.solve_paper_sqp`),
  or a ``method="paper"`` run that did not converge (its last iterate is not
  an answer to check). ``method="default"`` checks every configuration it
  reports, from scratch.

Both are :class:`enum.StrEnum`, so ``res.termination == "converged"`` holds
and JSON has plain strings. ``status`` is the verdict when the check failed,
else the termination; the one table of the statuses and what each means is
``docs/conventions.md`` (*Results, statuses and errors*), and
:data:`STATUS_MESSAGES` holds the same sentences. ``success`` is true only when
``status == "converged"`` and ``max_violation <= FEASIBILITY_TOL``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = [
    "FEASIBILITY_TOL",
    "STATUS_MESSAGES",
    "TERMINATIONS",
    "VERDICTS",
    "PlanResult",
    "Termination",
    "Verdict",
    "plan_status",
]

#: Largest constraint violation (in the problem's constraint units) of a successful plan.
FEASIBILITY_TOL = 1e-6


class Termination(enum.StrEnum):
    """How a solver stopped (``PlanResult.termination``)."""

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    QP_FAILURE = "qp_failure"
    LINE_SEARCH_FAILURE = "line_search_failure"
    SOLVER_FAILURE = "solver_failure"
    NOT_SOLVED = "not_solved"


class Verdict(enum.StrEnum):
    """What the check of a plan's answer says (``PlanResult.verdict``)."""

    OK = "ok"
    INFEASIBLE = "infeasible"
    STROKE_VIOLATION = "stroke_violation"
    FORCE_VIOLATION = "force_violation"
    UNREACHABLE = "unreachable"


#: Every status a plan can have (the table of docs/conventions.md), with its default message.
STATUS_MESSAGES: dict[str, str] = {
    "converged": "The solver's stopping test was met and the answer passed the checks.",
    "iteration_limit": "The iteration limit was reached before the stopping test was met.",
    "qp_failure": "A QP subproblem had no solution (its linearised constraints may be infeasible).",
    "line_search_failure": "The line search found no step that decreases the merit function.",
    "solver_failure": "The solver stopped short of its stopping test.",
    "not_solved": "No solve ran.",
    "infeasible": "The answer violates a constraint of the method.",
    "stroke_violation": "The plan needs actuator lengths outside their stroke.",
    "force_violation": "Under the scene's load an actuator carries more than its force limit.",
    "unreachable": "The target (or a planned node) cannot be reached.",
}

#: The values of :class:`Termination`, with their meaning.
TERMINATIONS: dict[str, str] = {
    "converged": "The solver's stopping test was met.",
    "iteration_limit": "The iteration limit was reached.",
    "qp_failure": "A QP subproblem had no solution.",
    "line_search_failure": "The line search found no step that decreases the merit function.",
    "solver_failure": "The solver stopped short of its stopping test (its message says why).",
    "not_solved": "No solve ran: the answer was proved (e.g. a target beyond the maximum reach).",
}

#: The values of :class:`Verdict`, with their meaning.
VERDICTS: dict[str, str] = {
    "ok": "Every checked constraint holds.",
    "infeasible": "A clearance, stroke, normal or problem constraint is violated.",
    "stroke_violation": "An actuator length is outside its stroke.",
    "force_violation": "An actuator's axial force exceeds [loads] actuator_force_max.",
    "unreachable": "The tip cannot be put on the target (or a module cannot reach its node).",
}


def plan_status(termination: Termination, verdict: Verdict | None) -> str:
    """The one-word status of a plan: a failed verdict, else the termination."""
    if verdict is not None and verdict is not Verdict.OK:
        return verdict.value
    return termination.value


_FLOAT64 = np.dtype(np.float64)


def _float_array(value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float)``, without a numpy call for a float64 ndarray."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64:
        return value
    return np.asarray(value, dtype=float)


def _member(enum_type, name: str, value: Any):
    """``value`` as a member of ``enum_type`` (a member or its value), or InputError naming it."""
    try:
        return enum_type(value)
    except ValueError:
        known = ", ".join(m.value for m in enum_type)
        raise InputError(name, value, f"expected one of {known}") from None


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
    X : ndarray, shape (3n,)
        The final point in node-position space, ``(O_1, ..., O_n)``.
    target : ndarray, shape (3,)
        The requested tip position ``S_t``.
    method : str
        Name of the planner, e.g. ``"paper_sqp"``.
    termination : Termination
        How the solver stopped (a :class:`Termination` or its value).
    verdict : Verdict or None
        What the check of the answer says, or None when no check ran.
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
    actuator_forces : ndarray, shape (n, 3) or None
        With ``[loads]`` in the scene: each actuator's axial force under the
        load at ``actuators``, tension positive (:func:`vgt.statics`).
    force_margin : float or None
        With ``[loads] actuator_force_max``: the least ``actuator_force_max -
        |force|`` (negative when an actuator is overloaded).

    Raises
    ------
    InputError
        A termination or verdict that is not one of the enums' values.
    """

    X: np.ndarray
    target: np.ndarray
    method: str
    termination: Termination
    verdict: Verdict | None = None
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
    actuator_forces: np.ndarray | None = None
    force_margin: float | None = None

    def __post_init__(self) -> None:
        self.termination = _member(Termination, "termination", self.termination)
        if self.verdict is not None:
            self.verdict = _member(Verdict, "verdict", self.verdict)
        if not self.message:
            self.message = STATUS_MESSAGES[self.status]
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

    @property
    def status(self) -> str:
        """The one-word summary, from ``termination`` and ``verdict`` (``plan_status``)."""
        return plan_status(self.termination, self.verdict)

    def judge(self, verdict: Verdict | str, message: str | None = None) -> None:
        """Record the check of the answer: ``verdict`` and, when given, the ``message``.

        Raises
        ------
        InputError
            If ``verdict`` is not a :class:`Verdict` value.
        """
        self.verdict = _member(Verdict, "verdict", verdict)
        if message is not None:
            self.message = message

    @property
    def success(self) -> bool:
        """True iff ``status == "converged"`` and ``max_violation <= FEASIBILITY_TOL``."""
        return bool(self.status == "converged" and self.max_violation <= FEASIBILITY_TOL)

    def to_json_dict(self) -> dict[str, Any]:
        """Return the result as a dict of JSON-ready values (lists, floats, str, None).

        Keys: ``status, success, message, target, tip, nodes, actuators,
        objective, iterations, max_violation, solve_time_s, kkt_residual,
        method, multipliers, diagnostics``, and ``termination`` and ``verdict``
        (None when no physical check ran); with ``[loads]`` in the scene also
        ``actuator_forces`` and ``force_margin`` (None without a force limit).
        Non-finite floats stay as floats (``json.dumps`` writes them as
        ``NaN``/``Infinity``).
        """
        loads = {}
        if self.actuator_forces is not None:
            loads = {"actuator_forces": self.actuator_forces, "force_margin": self.force_margin}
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
                "termination": self.termination.value,
                "verdict": None if self.verdict is None else self.verdict.value,
                **loads,
            }
        )

    def __repr__(self) -> str:
        tip = ", ".join(f"{v:.6g}" for v in self.tip)
        return (
            f"PlanResult(status={self.status!r}, success={self.success}, method={self.method!r}, "
            f"tip=({tip}), objective={self.objective:.10g}, iterations={self.iterations}, "
            f"max_violation={self.max_violation:.3g}, kkt_residual={self.kkt_residual:.3g})"
        )
