"""The result of a smooth move or a tracked tip path: a sampled, timed trajectory."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..scene import MotionLimits
from .force_check import ForceCheck, force_fields
from .sample_files import SampleFiles, csv_columns

__all__ = ["Trajectory"]

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _clean(a) -> list:
    return [None if not math.isfinite(x) else float(x) for x in np.ravel(a)]


@dataclass(frozen=True)
class Trajectory(SampleFiles):
    """A timed, sampled trajectory of the arm (a smooth move or a tracked tip path).

    Attributes
    ----------
    success : bool
        Every requirement held (limits, stroke, clearance, and for a track the
        tolerance along the whole path).
    status : str
        ``"success"`` or a short reason (``"unreachable"``, ``"collision"``, ...).
    message : str
        A sentence: what was done or where and why it failed.
    t : array, shape (m,)
        Sample times (s), from 0.
    actuators, velocities, accelerations, jerks : array, shape (m, n, 3)
        Actuator lengths and their time derivatives at the samples.
    nodes : array, shape (m, n, 3)
        World positions of the top centres ``O_1 .. O_n``.
    clearance : array, shape (m,)
        Smallest member-surface-to-obstacle distance (``inf`` without obstacles).
    limits : MotionLimits
    rate_hz : float
    method : str
        How it was made (``"smooth"``, ``"track"``, ...).
    path : array, shape (k, 3) or None
        The tip polyline followed (tracks), for viewers.
    tip_error : array, shape (m,) or None
        Distance of the tip to ``path`` at the samples.
    time_optimal_bound : float
        Lower bound on the duration (s) the result is compared with (moves);
        ``nan`` when there is none.
    required_clearance : float
        ``planner.clearance`` of the scene (length unit).
    marks : array, shape (p,)
        Times (s) worth marking on plots: the start and, for a smooth move,
        the times the curve passes the detour's waypoints.
    info : dict
        Extra JSON-ready facts (certificates, failure arc length, timings).
    self_clearance : array, shape (m,) or None
        Smallest surface distance between members of modules two or more apart
        at the samples (:func:`vgt.truss.self_clearance`).
    force_margin : array, shape (m,) or None
        ``actuator_force_max - max |f|`` at the samples (force unit), with
        ``[loads] actuator_force_max``; None without a force limit.
    force_check : ForceCheck or None
        The force limit judged at and between the samples
        (:func:`vgt.motion.force_check.certify_forces`), with a force limit.
    """

    success: bool
    status: str
    message: str
    t: np.ndarray
    actuators: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    jerks: np.ndarray
    nodes: np.ndarray
    clearance: np.ndarray
    limits: MotionLimits = field(default_factory=MotionLimits)
    rate_hz: float = 50.0
    method: str = "smooth"
    path: np.ndarray | None = None
    tip_error: np.ndarray | None = None
    time_optimal_bound: float = math.nan
    required_clearance: float = 0.0
    marks: np.ndarray = field(default_factory=lambda: np.zeros(1))
    info: dict = field(default_factory=dict)
    evaluator: Evaluator | None = field(default=None, repr=False)
    self_clearance: np.ndarray | None = None
    force_margin: np.ndarray | None = None
    force_check: ForceCheck | None = None

    @property
    def duration(self) -> float:
        """Duration (s); 0 for an empty trajectory."""
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def tip(self) -> np.ndarray:
        """Tip positions at the samples, shape (m, 3)."""
        return self.nodes[:, -1, :]

    @property
    def start(self) -> np.ndarray:
        """First actuator lengths, shape (n, 3)."""
        return self.actuators[0]

    @property
    def goal(self) -> np.ndarray:
        """Last actuator lengths, shape (n, 3)."""
        return self.actuators[-1]

    @property
    def certified(self) -> bool:
        """A success whose curve passed the continuous clearance check."""
        return bool(self.success and self.info.get("continuous_check", {}).get("certified", True))

    def segment_start_times(self) -> np.ndarray:
        """:attr:`marks` (the plotting helpers draw them as the moves' edges)."""
        return np.asarray(self.marks, dtype=float)

    @property
    def optimality_ratio(self) -> float:
        """``duration / time_optimal_bound`` (``nan`` without a bound)."""
        b = self.time_optimal_bound
        return self.duration / b if b > 0 else math.nan

    def at(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Actuator positions, velocities, accelerations, jerks at arbitrary times, each (k, n, 3).

        Times are clipped to ``[0, duration]``. Only for trajectories that
        carry their continuous form (``evaluator``).
        """
        if self.evaluator is None:
            raise InputError("times", "a trajectory", "this trajectory has no continuous form")
        return self.evaluator(np.atleast_1d(np.asarray(times, dtype=float)))

    def columns(self) -> list[str]:
        """Move's columns (:func:`~vgt.motion.core.csv_columns`), then ``tip_error`` for tracks."""
        forces = self.force_margin is not None
        cols = csv_columns(self.actuators.shape[1], forces) if self.actuators.ndim == 3 else ["t"]
        return [*cols, "tip_error"] if self.tip_error is not None else cols

    def table(self) -> np.ndarray:
        """One row per sample, shape (m, len(columns()))."""
        m = self.t.size
        parts = [self.t, self.actuators.reshape(m, -1), self.nodes.reshape(m, -1), self.clearance]
        if self.actuators.ndim == 3:
            parts.append(self.self_clearance_column(m))
            parts += self.force_margin_parts(m)
        if self.tip_error is not None:
            parts.append(self.tip_error)
        return np.column_stack(parts)

    def to_dict(self) -> dict:
        """JSON-ready summary and samples (non-finite numbers as ``null``)."""
        lim = self.limits
        out = {
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "columns": self.columns(),
            "rows": [_clean(r) for r in self.table()],
            "duration_s": self.duration,
            "rate_hz": self.rate_hz,
            "time_optimal_bound_s": _clean([self.time_optimal_bound])[0],
            "limits": {
                "max_velocity": lim.max_velocity,
                "max_acceleration": lim.max_acceleration,
                "max_jerk": lim.max_jerk,
            },
            "min_clearance": _clean([self.clearance.min()])[0] if self.t.size else None,
            "min_self_clearance": (
                _clean([np.min(self.self_clearance)])[0]
                if self.self_clearance is not None and np.size(self.self_clearance)
                else None
            ),
            "required_clearance": self.required_clearance,
        }
        out.update(force_fields(self.force_margin, self.force_check))
        if self.path is not None:
            out["path"] = np.asarray(self.path).tolist()
        if self.tip_error is not None and self.t.size:
            out["max_tip_error"] = float(self.tip_error.max())
        out.update(self.info)
        return out
