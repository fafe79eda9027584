"""Point-to-point motion: a certified path, timed by Ruckig, sampled into a table."""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from .._progress import progress_bar
from ..chain import chain_fk
from ..errors import InputError, PlanningError
from ..planning.physical.solve import single_blas_thread
from ..scene import MotionLimits, Scene
from .clearance import SegmentCertificate, check_actuators, sample_clearances, unclear
from .force_check import (
    ForceCheck,
    certify_forces,
    force_fields,
    overloaded,
    sample_force_margins,
)
from .path import PathResult, find_path
from .sample_files import SampleFiles, csv_columns
from .timing import StraightMove, time_optimal_duration

if TYPE_CHECKING:
    from ..planning.result import PlanResult
    from .trajectory import Trajectory

__all__ = ["MOTION_STATUS_MESSAGES", "Motion", "MoveResult", "csv_columns", "move", "plan_motion"]

#: Every status a :class:`Motion` can have, with its default message.
MOTION_STATUS_MESSAGES: dict[str, str] = {
    "ok": "Every edge of the path passed the continuous clearance check.",
    "goal_not_planned": "The planner found no goal configuration for the target.",
    "start_not_clear": "The start configuration is not clear of the obstacles.",
    "goal_not_clear": "The goal configuration is not clear of the obstacles.",
    "no_clear_path": "No path passing the continuous clearance check was found.",
    "no_timing": "No timing of the smooth path within the limits was found.",
    "start_overloaded": "The start configuration overloads an actuator under the load.",
    "goal_overloaded": "The goal configuration overloads an actuator under the load.",
    "force_violation": "The motion overloads an actuator under the load ([loads]).",
}


@dataclass(frozen=True)
class Motion(SampleFiles):
    """A timed, sampled motion of the arm.

    Attributes
    ----------
    t : array, shape (k,)
        Sample times (s), from 0 to ``duration`` inclusive.
    actuators : array, shape (k, n, 3)
        Actuator lengths at the samples (length unit).
    velocities, accelerations : array, shape (k, n, 3)
        Actuator rates from Ruckig (length unit per s, per s^2).
    nodes : array, shape (k, n, 3)
        World positions of the top centres ``O_1 .. O_n``.
    clearance : array, shape (k,)
        Smallest member-surface-to-obstacle distance (``inf`` without obstacles).
    self_clearance : array, shape (k,)
        Smallest surface distance between members of modules two or more apart
        (:func:`vgt.truss.self_clearance`; ``inf`` for a single module).
    waypoints : array, shape (K + 2, n, 3)
        Start, intermediate waypoints, goal; the arm stops at every waypoint.
    moves : list of StraightMove
        The Ruckig trajectory of each edge.
    certificates : list of SegmentCertificate
        The continuous clearance check of each edge.
    limits : MotionLimits
    rate_hz : float
        Sampling rate.
    method : str
        ``"straight"`` or ``"waypoints"``.
    message : str
        How the path was found, or why no motion was made.
    required_clearance : float
        ``planner.clearance`` of the scene (length unit).
    success : bool
        A motion was made, every edge passed the continuous check and, with a
        force limit, every time of it keeps the limit.
    status : str
        One of :data:`MOTION_STATUS_MESSAGES`' keys (``"ok"`` for a success).
    force_margin : array, shape (k,) or None
        ``actuator_force_max - max |f|`` at the samples (force unit), with
        ``[loads] actuator_force_max``; None without a force limit.
    force_check : ForceCheck or None
        The force limit judged at and between the samples
        (:func:`vgt.motion.force_check.certify_forces`), with a force limit.

    A failed motion (``success`` False) has no samples (``t`` of length 0)
    and its ``waypoints`` are only the start and the goal asked for, except
    one that overloads an actuator (``"force_violation"``): it keeps its
    samples, and its message says which actuator, when and by how much.
    """

    t: np.ndarray
    actuators: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    nodes: np.ndarray
    clearance: np.ndarray
    waypoints: np.ndarray
    moves: list[StraightMove] = field(repr=False)
    certificates: list[SegmentCertificate] = field(repr=False)
    limits: MotionLimits = field(default_factory=MotionLimits)
    rate_hz: float = 50.0
    method: str = "straight"
    message: str = ""
    required_clearance: float = 0.0
    success: bool = True
    status: str = "ok"
    self_clearance: np.ndarray = field(default_factory=lambda: np.empty(0))
    force_margin: np.ndarray | None = None
    force_check: ForceCheck | None = None

    @classmethod
    def failure(
        cls, scene: Scene, start, goal, status: str, message: str, certificates=()
    ) -> Motion:
        """A motion that was not made: ``success`` False, ``status`` and ``message`` say why.

        Parameters
        ----------
        scene : Scene
        start, goal : array, shape (n, 3)
            The start and goal actuator lengths that were asked for.
        status : str
            A key of :data:`MOTION_STATUS_MESSAGES` other than ``"ok"``.
        message : str
            What failed, with the numbers.
        certificates : sequence of SegmentCertificate
            The continuous checks made before giving up (may be empty).
        """
        if status not in MOTION_STATUS_MESSAGES or status == "ok":
            raise InputError("status", status, "expected a failure status of a motion")
        n = scene.n_modules
        empty = np.empty((0, n, 3))
        return cls(
            t=np.empty(0),
            actuators=empty,
            velocities=empty,
            accelerations=empty,
            nodes=empty,
            clearance=np.empty(0),
            waypoints=np.stack([np.asarray(start, float), np.asarray(goal, float)]),
            moves=[],
            certificates=list(certificates),
            limits=scene.motion,
            method="none",
            message=message,
            required_clearance=scene.planner.clearance,
            success=False,
            status=status,
        )

    # -------------------------------------------------------------- derived numbers

    @property
    def duration(self) -> float:
        """Total duration (s)."""
        return float(sum(m.duration for m in self.moves))

    @property
    def start(self) -> np.ndarray:
        """Start actuator lengths, shape (n, 3)."""
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        """Goal actuator lengths, shape (n, 3)."""
        return self.waypoints[-1]

    @property
    def tip(self) -> np.ndarray:
        """Tip positions at the samples, shape (k, 3)."""
        return self.nodes[:, -1, :]

    @property
    def time_optimal_bound(self) -> float:
        """Lower bound on the duration of any motion from start to goal (s).

        The 1-DOF time-optimal rest-to-rest duration of the actuator with the
        longest move ``max |goal - start|`` under the same limits.
        """
        lim = self.limits
        dist = float(np.abs(self.goal - self.start).max())
        return time_optimal_duration(dist, lim.max_velocity, lim.max_acceleration, lim.max_jerk)

    @property
    def optimality_ratio(self) -> float:
        """``duration / time_optimal_bound`` (1 is time-optimal; 1.0 for a zero move)."""
        bound = self.time_optimal_bound
        return self.duration / bound if bound > 0 else 1.0

    @property
    def certified(self) -> bool:
        """Every edge passed the continuous clearance check."""
        return self.success and all(c.certified for c in self.certificates)

    @property
    def min_certified_margin(self) -> float:
        """Smallest certified lower bound of the margin over the whole path (length unit)."""
        return min((c.min_lower_bound for c in self.certificates), default=math.nan)

    def segment_start_times(self) -> np.ndarray:
        """Start time of each edge (s), shape (K + 1,)."""
        return np.concatenate([[0.0], np.cumsum([m.duration for m in self.moves])[:-1]])

    # -------------------------------------------------------------- evaluation

    def at(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actuator positions, velocities and accelerations at arbitrary times.

        Parameters
        ----------
        times : array, shape (k,)
            Seconds; clipped to ``[0, duration]``.

        Returns
        -------
        pos, vel, acc : arrays, shape (k, n, 3)
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        starts = self.segment_start_times()
        idx = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(self.moves) - 1)
        shape = (times.size, *self.start.shape)
        pos, vel, acc = np.empty(shape), np.empty(shape), np.empty(shape)
        for i, mv in enumerate(self.moves):
            sel = idx == i
            if sel.any():
                pos[sel], vel[sel], acc[sel] = mv.at(times[sel] - starts[i])
        return pos, vel, acc

    # -------------------------------------------------------------- output

    def columns(self) -> list[str]:
        """Column names of :meth:`table` (see :func:`csv_columns`)."""
        return csv_columns(self.waypoints.shape[1], self.force_margin is not None)

    def table(self) -> np.ndarray:
        """The sampled motion as one row per sample, shape (k, 1 + 6n + 2), + 1 with forces."""
        k, n = self.t.size, self.waypoints.shape[1]
        return np.column_stack(
            [self.t, self.actuators.reshape(k, 3 * n), self.nodes.reshape(k, 3 * n), self.clearance,
             self.self_clearance_column(k), *self.force_margin_parts(k)]
        )  # fmt: skip

    def to_dict(self) -> dict:
        """JSON-ready summary and samples (non-finite clearance as ``null``)."""

        def clean(a):
            return [None if not math.isfinite(x) else float(x) for x in np.ravel(a)]

        return {
            "columns": self.columns(),
            "rows": [clean(r) for r in self.table()],
            "duration_s": self.duration,
            "rate_hz": self.rate_hz,
            "time_optimal_bound_s": self.time_optimal_bound,
            "method": self.method,
            "message": self.message,
            "limits": {
                "max_velocity": self.limits.max_velocity,
                "max_acceleration": self.limits.max_acceleration,
                "max_jerk": self.limits.max_jerk,
            },
            "waypoints": self.waypoints.tolist(),
            "segment_durations_s": [m.duration for m in self.moves],
            "required_clearance": self.required_clearance,
            "success": self.success,
            "status": self.status,
            "min_clearance": clean([self.clearance.min()])[0] if self.clearance.size else None,
            "min_self_clearance": (
                clean([self.self_clearance.min()])[0] if self.self_clearance.size else None
            ),
            "continuous_check": {
                "certified": self.certified,
                "min_certified_margin": clean([self.min_certified_margin])[0],
                "intervals": [c.intervals for c in self.certificates],
                "safety_factor": self.certificates[0].safety if self.certificates else None,
            },
            **force_fields(self.force_margin, self.force_check),
        }


def plan_motion(
    scene: Scene,
    start,
    goal,
    *,
    rate_hz: float = 50.0,
    limits: MotionLimits | None = None,
    progress: bool = False,
    raise_on_failure: bool = True,
    **path_options,
) -> Motion:
    """Plan a clear, jerk-limited motion from ``start`` to ``goal`` and sample it.

    1. Path: the straight move in actuator space if it passes the continuous
       clearance check (:func:`~vgt.motion.clearance.certify_segment`), else a
       detour over a few waypoints (:func:`~vgt.motion.path.find_path`).
    2. Timing: each edge is one rest-to-rest, phase-synchronised Ruckig
       trajectory (straight in actuator space; stops at waypoints).
    3. Samples every ``1 / rate_hz`` s and at the end: actuators, node
       positions (forward kinematics) and the smallest clearance.

    Parameters
    ----------
    scene : Scene
        Arm, obstacles, ``planner.clearance``, ``planner.member_radius`` and
        ``motion`` limits.
    start, goal : array, shape (n, 3)
        Actuator lengths (length unit), within the stroke.
    rate_hz : float
        Sampling rate of the table (Hz).
    limits : MotionLimits, optional
        Overrides ``scene.motion``.
    progress : bool
        Show a tqdm progress bar (if tqdm is installed) when the work takes
        more than a second.
    raise_on_failure : bool
        True: a motion that cannot be made raises :class:`PlanningError`.
        False: it is returned as a :class:`Motion` with ``success`` False and a
        ``status`` from :data:`MOTION_STATUS_MESSAGES`.
    **path_options
        Passed to :func:`~vgt.motion.path.find_path`.

    Returns
    -------
    Motion

    Raises
    ------
    InputError
        For a start or goal of the wrong shape or outside the stroke, or a
        non-positive rate.
    PlanningError
        With ``raise_on_failure``, if start or goal is not clear, or no path
        passing the continuous check was found (``err.result`` is the failed
        :class:`Motion`).
    """
    start = check_actuators(scene, start, "start")
    goal = check_actuators(scene, goal, "goal")
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise InputError("rate_hz", rate_hz, "must be a finite number > 0")
    lim = scene.motion if limits is None else limits
    bar = progress_bar(3, progress)
    try:
        with single_blas_thread():  # SLSQP's tiny dense algebra: threads only add waiting
            motion = _plan_and_sample(scene, start, goal, rate, lim, bar, path_options)
    finally:
        bar.close()
    if raise_on_failure and not motion.success:
        raise PlanningError(motion.message, result=motion)
    return motion


def _unclear_end(scene: Scene, start: np.ndarray, goal: np.ndarray) -> Motion | None:
    """A failed motion if the start or the goal is not clear or overloads an actuator, else None."""
    for name, q in (("start", start), ("goal", goal)):
        why = unclear(scene, q)
        if why is not None:
            msg = f"the {name} configuration is not clear: {why}"
            return Motion.failure(scene, start, goal, f"{name}_not_clear", msg)
        why = overloaded(scene, q)
        if why is not None:
            msg = f"the {name} configuration overloads an actuator: {why}"
            return Motion.failure(scene, start, goal, f"{name}_overloaded", msg)
    return None


def _plan_and_sample(
    scene: Scene,
    start: np.ndarray,
    goal: np.ndarray,
    rate: float,
    lim: MotionLimits,
    bar,
    path_options: dict,
) -> Motion:
    """Path, timing and samples of :func:`plan_motion` (checked inputs; a failure is a result)."""
    failed = _unclear_end(scene, start, goal)
    if failed is not None:
        return failed
    bar.set_description("path")
    path: PathResult = find_path(scene, start, goal, **path_options)
    bar.update(1)
    if not path.success:
        return Motion.failure(
            scene, start, goal, "no_clear_path", path.message, certificates=path.certificates
        )
    bar.set_description("timing")
    moves = [StraightMove(a, b, lim) for a, b in itertools.pairwise(path.waypoints)]
    bar.update(1)
    total = sum(mv.duration for mv in moves)
    t = np.arange(0.0, total, 1.0 / rate)
    if t.size == 0 or t[-1] < total:
        t = np.append(t, total)
    bar.set_description("samples")
    motion = Motion(
        t=t,
        actuators=np.empty(0),
        velocities=np.empty(0),
        accelerations=np.empty(0),
        nodes=np.empty(0),
        clearance=np.empty(0),
        waypoints=path.waypoints,
        moves=moves,
        certificates=path.certificates,
        limits=lim,
        rate_hz=rate,
        method=path.method,
        message=path.message,
        required_clearance=scene.planner.clearance,
    )
    pos, vel, acc = motion.at(t)
    # exact ends, at rest (Ruckig's are equal to rounding: velocities of 1e-16 were seen)
    pos[0], pos[-1] = start, goal
    vel[[0, -1]] = 0.0
    acc[[0, -1]] = 0.0
    nodes = chain_fk(scene.module, pos).nodes
    clear, own = sample_clearances(scene, pos)
    forces = sample_force_margins(scene, pos)
    check, ok, status, msg = None, True, "ok", path.message
    if forces is not None:
        check = certify_forces(scene, t, pos, vel, lambda ts: motion.at(ts)[:2], forces, lim)
        if not check.certified:
            ok, status = False, "force_violation"
            msg = f"{msg}; but the motion overloads an actuator: {check.message}"
    bar.update(1)
    return replace(
        motion,
        actuators=pos,
        velocities=vel,
        accelerations=acc,
        nodes=nodes,
        clearance=clear,
        self_clearance=own,
        force_margin=forces,
        force_check=check,
        success=ok,
        status=status,
        message=msg,
    )


@dataclass(frozen=True)
class MoveResult:
    """What :func:`move` returns: the goal's plan and the motion to it, one result.

    Attributes
    ----------
    plan : PlanResult
        The goal configuration planned by :func:`vgt.plan` (default method).
    motion : Motion or Trajectory
        A :class:`Motion` for ``timing="stops"`` and for a goal that was not
        planned; a ``Trajectory`` for a smooth motion. ``success`` False
        with a ``status`` saying why when no motion was made.
    """

    plan: PlanResult
    motion: Motion | Trajectory

    @property
    def success(self) -> bool:
        """The goal was planned and the motion made, and passed its continuous check."""
        return bool(self.plan.success and self.motion.success and self.motion.certified)

    @property
    def status(self) -> str:
        """The plan's status once the motion is made, else the motion's failure status.

        A key of ``vgt.planning.STATUS_MESSAGES`` or of ``MOTION_STATUS_MESSAGES``.
        """
        return self.plan.status if self.motion.success else self.motion.status

    @property
    def message(self) -> str:
        """The plan's message once the motion is made, else why no motion was made."""
        return self.plan.message if self.motion.success else self.motion.message

    def to_json_dict(self) -> dict:
        """The plan's JSON fields (:meth:`PlanResult.to_json_dict`), then the motion's.

        ``status``, ``success`` and ``message`` are this result's;
        ``motion_status`` is the motion's; a made motion adds ``duration_s``,
        ``time_optimal_bound_s``, ``samples``, ``min_clearance_along_motion``,
        ``min_self_clearance_along_motion`` and ``certified``.
        """
        motion = self.motion
        out = {**self.plan.to_json_dict(), "motion_status": motion.status}
        out.update(status=self.status, success=self.success, message=self.message)
        if motion.success:
            own = motion.self_clearance
            out.update(
                duration_s=motion.duration,
                time_optimal_bound_s=motion.time_optimal_bound,
                samples=len(motion.t),
                min_clearance_along_motion=float(motion.clearance.min()),
                min_self_clearance_along_motion=(
                    float(np.min(own)) if own is not None and np.size(own) else None
                ),
                certified=motion.certified,
            )
        margins = getattr(motion, "force_margin", None)
        if margins is not None and np.size(margins):
            out["min_force_margin_along_motion"] = float(np.min(margins))
        return out

    def __iter__(self):
        """Deprecated: ``plan, motion = move(...)``; use ``.plan`` and ``.motion``."""
        warnings.warn(
            "unpacking move()'s result is deprecated; use result.plan and result.motion",
            DeprecationWarning,
            stacklevel=2,
        )
        return iter((self.plan, self.motion))


def move(
    scene: Scene,
    target,
    *,
    rate_hz: float = 50.0,
    plan_options: dict | None = None,
    timing: str = "stops",
    **options,
) -> MoveResult:
    """Plan a goal configuration for ``target`` with the default planner, then the motion.

    The motion starts where the plan started: ``plan_options["start"]`` if
    given, else the scene's start (``scene.start_actuators``).

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
        Tip target (world frame, length unit).
    rate_hz : float
        Sampling rate (Hz).
    plan_options : dict, optional
        Passed to :func:`vgt.plan`.
    timing : {"stops", "smooth"}
        ``"stops"``: :func:`plan_motion` (Ruckig per edge, rest at every
        waypoint). ``"smooth"``: :func:`~vgt.motion.smooth.smooth_motion` (a
        C2 curve timed along it with TOPP-RA and bounded jerk, no stop).
    **options
        Passed to :func:`plan_motion` or :func:`~vgt.motion.smooth.smooth_motion`.

    Returns
    -------
    MoveResult
        ``.plan`` (the goal's :class:`~vgt.planning.PlanResult`) and
        ``.motion`` (a :class:`Motion` for ``"stops"`` and for a goal that was
        not planned, a :class:`~vgt.motion.trajectory.Trajectory` for a
        smooth motion), with ``success``, ``status`` and ``message``. A
        failure is a result: if the planner did not succeed, the motion has
        status ``"goal_not_planned"``; if no clear motion to the planned goal
        exists, its ``status`` says why (``success`` False in both).
    """
    from ..planning.api import plan

    if timing not in ("stops", "smooth"):
        raise InputError("timing", timing, 'expected "stops" or "smooth"')
    plan_options = dict(plan_options or {})
    start = scene.start_actuators if plan_options.get("start") is None else plan_options["start"]
    start = check_actuators(scene, start, "plan_options.start")
    res = plan(scene, target, method="default", **plan_options)
    if not res.success:
        msg = f"no goal configuration: {res.status}: {res.message}"
        return MoveResult(res, Motion.failure(scene, start, start, "goal_not_planned", msg))
    options.setdefault("raise_on_failure", False)
    if timing == "smooth":
        from .smooth import smooth_motion

        options.pop("progress", None)
        return MoveResult(
            res, smooth_motion(scene, start, res.actuators, rate_hz=rate_hz, **options)
        )
    return MoveResult(res, plan_motion(scene, start, res.actuators, rate_hz=rate_hz, **options))
