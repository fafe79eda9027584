"""Smooth point-to-point motion: a C2 path through the detour, timed time-optimally along it.

1. **Path.** The straight move if it passes the continuous check, else the
   detour polyline of the compiled search (:func:`~vgt.motion.detour.find_detour`:
   RRT-Connect, shortcuts, pulls, over a few seeds; a waypoint optimisation
   from the shortest in the max-norm; the shortest certified polyline that
   steps 2 and 3 fit and time, usually the first); if it finds none, OMPL's
   RRT-Connect (:func:`~vgt.motion.sampling.sample_path`).
2. **C2 curve.** A cubic spline through the polyline's vertices
   (``vgt.motion.spline.ActuatorSpline``). It is accepted when its exact
   stroke extremes are inside the stroke and it passes the continuous
   clearance check (``vgt.motion.curve_check.certify_curve``); otherwise
   every edge of the polyline is split at its midpoint, which pulls the spline
   towards the certified polyline, and the test is repeated.
3. **Timing.** TOPP-RA along the curve, smoothed to bounded jerk and checked on
   a dense grid (``vgt.motion.path_timing.time_path``). The arm never
   stops between start and goal.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import replace

import numpy as np

from ..chain import chain_fk
from ..errors import InputError, PlanningError
from ..planning.physical.solve import single_blas_thread
from ..scene import MotionLimits, Scene
from .clearance import check_actuators, sample_clearances, unclear
from .detour import KERNEL_STAGES, compiled_checker, find_detour
from .force_check import certify_forces, overloaded, sample_force_margins
from .path import PathResult
from .path_timing import PathTiming, time_path
from .spline import ActuatorSpline
from .timing import time_optimal_duration
from .trajectory import Trajectory

__all__ = ["fit_clear_spline", "sample_timed_spline", "smooth_motion", "timed_spline_evaluator"]


def _densify(waypoints: np.ndarray) -> np.ndarray:
    """Insert the midpoint of every edge of a polyline."""
    mids = 0.5 * (waypoints[:-1] + waypoints[1:])
    out = np.empty((2 * len(waypoints) - 1, *waypoints.shape[1:]))
    out[0::2], out[1::2] = waypoints, mids
    return out


def fit_clear_spline(scene: Scene, waypoints, *, refinements: int = 5, **certify_options):
    """A C2 spline through a certified polyline that is itself within stroke and clear.

    Parameters
    ----------
    scene : Scene
    waypoints : array, shape (K + 2, n, 3)
        A polyline in actuator space whose edges are certified clear.
    refinements : int
        Times the polyline may be densified (edge midpoints) before giving up.
    **certify_options
        Passed to ``vgt.motion.curve_check.certify_curve`` (its ``checker``
        by default the scene's :func:`~vgt.motion.detour.compiled_checker`
        where every obstacle has a compiled distance).

    Returns
    -------
    (ActuatorSpline or None, SegmentCertificate or None, list of str)
        The spline and its certificate, or None and the reasons of each try.
    """
    wp = np.asarray(waypoints, dtype=float)
    history = []
    if "checker" not in certify_options:
        try:  # the compiled margins and speeds, where every obstacle has a compiled distance
            certify_options["checker"] = compiled_checker(scene)
        except InputError:
            pass
    for _ in range(refinements + 1):
        spline = ActuatorSpline(wp)
        sm = spline.stroke_margin(scene)
        if sm < 0:
            history.append(f"{len(wp)} vertices: spline leaves the stroke by {-sm:.3g}")
        else:
            cert = spline.certify(scene, **certify_options)
            if cert.certified:
                return spline, cert, history
            history.append(f"{len(wp)} vertices: spline {cert.reason}")
        wp = _densify(wp)
    return None, None, history


def timed_spline_evaluator(spline: ActuatorSpline, timing: PathTiming):
    """The continuous form of a timed spline: ``times -> (pos, vel, acc, jerk)``, each (k, n, 3)."""

    def evaluator(times):
        s, sd, sdd, sddd = timing.at(times)
        q1, q2, q3 = spline(s, 1), spline(s, 2), spline(s, 3)
        sd, sdd, sddd = (x[:, None, None] for x in (sd, sdd, sddd))
        vel = q1 * sd
        acc = q2 * sd**2 + q1 * sdd
        jerk = q3 * sd**3 + 3.0 * q2 * sd * sdd + q1 * sddd
        return spline(s), vel, acc, jerk

    return evaluator


def sample_timed_spline(scene: Scene, spline: ActuatorSpline, timing: PathTiming, rate_hz: float):
    """Samples every ``1 / rate_hz`` s and at the end, and the continuous evaluator.

    Returns
    -------
    t : array, shape (m,)
    rates : tuple of four arrays, shape (m, n, 3)
        Positions, velocities, accelerations, jerks.
    nodes : array, shape (m, n, 3)
    clear : (array, array), shapes (m,)
        Obstacle clearance and self-clearance
        (``vgt.motion.clearance.sample_clearances``'s numbers, by the compiled
        ``vgt.kernels.detour`` where every obstacle has a compiled distance).
    evaluator : callable
        :func:`timed_spline_evaluator`.
    """
    evaluator = timed_spline_evaluator(spline, timing)
    t = np.arange(0.0, timing.duration, 1.0 / rate_hz)
    if t.size == 0 or t[-1] < timing.duration:
        t = np.append(t, timing.duration)
    rates = evaluator(t)
    rates[0][0], rates[0][-1] = spline.configs[0], spline.configs[-1]  # exact ends
    nodes = chain_fk(scene.module, rates[0]).nodes
    try:  # the compiled clearances (the same numbers), where every obstacle has one
        clear = compiled_checker(scene).clearances(np.ascontiguousarray(rates[0]))
    except InputError:
        clear = sample_clearances(scene, rates[0])
    return t, rates, nodes, clear, evaluator


def _time_spline(spline: ActuatorSpline, lim: MotionLimits) -> PathTiming:
    d = spline.dof
    return time_path(
        spline.flat, spline.length, np.full(d, lim.max_velocity),
        np.full(d, lim.max_acceleration), np.full(d, lim.max_jerk), knots=spline.knots,
        pieces=spline.pieces,
    )  # fmt: skip


#: The stages of a smooth motion whose wall times ``info["stage_times_s"]`` reports: the rest
#: of the path search, the compiled search's (:data:`~vgt.motion.detour.KERNEL_STAGES`), the
#: waypoint optimisation (``polish``, with its own edge certificates), the edge certificates,
#: the C2 fits with their curve certificates, the timings, the samples.
STAGES = ("search", *KERNEL_STAGES, "polish", "certify", "fit", "timing", "samples")


class _Clock:
    """Wall time spent in each of :data:`STAGES` (s); ``search`` is the rest of the path search."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)

    @contextlib.contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0


def _fit_and_time(scene: Scene, waypoints, lim: MotionLimits, clock: _Clock | None = None):
    """(spline, certificate, history, timing or None) of a certified polyline."""
    clock = clock or _Clock()
    with clock.stage("fit"):
        spline, cert, history = fit_clear_spline(scene, waypoints)
    if spline is None:
        return None, None, history, None
    try:
        with clock.stage("timing"):
            return spline, cert, history, _time_spline(spline, lim)
    except PlanningError as err:
        return spline, cert, [*history, str(err)], None


def _detour(
    scene: Scene, start, goal, lim: MotionLimits, sampling: bool, options: dict, bound,
    clock: _Clock,
):  # fmt: skip
    """The shortest certified polyline that can be fitted and timed, and its fitted curve.

    The compiled search (:func:`~vgt.motion.detour.find_detour`: its seeds'
    detours and the waypoint optimisation's, shortest in the max-norm first,
    fitted and timed until one times; the next one too when it takes over
    1.15 times ``bound`` (s), the faster kept); when it finds none and ``sampling`` is on, OMPL's
    RRT-Connect. Returns ``(PathResult, fitted or None)``.
    """
    fitted: dict = {}

    def score(wp) -> float:
        key = np.asarray(wp).tobytes()
        if key not in fitted:
            fitted[key] = _fit_and_time(scene, wp, lim, clock)
        timing = fitted[key][3]
        return math.inf if timing is None else timing.duration

    # a spline through a polyline's vertices is no shorter in the max-norm, and no motion
    # along it is faster than its length at the top speed: the bound of an unscored candidate
    found = find_detour(
        scene, start, goal, score=score, accept=1.15 * bound, per_length=1.0 / lim.max_velocity,
        stage=clock.stage, **options,
    )  # fmt: skip
    for name, value in found.stage_times_s.items():
        clock.seconds[name] += value
    if found.method == "straight" or found.success:
        return found, fitted.get(found.waypoints.tobytes())
    if sampling:
        from .sampling import sample_path

        rrt = sample_path(scene, start, goal)
        if rrt.success:
            score(rrt.waypoints)
            rrt = replace(rrt, history=[*found.history, *rrt.history])
            return rrt, fitted.get(rrt.waypoints.tobytes())
    return found, None


def smooth_motion(
    scene: Scene,
    start,
    goal,
    *,
    rate_hz: float = 50.0,
    limits: MotionLimits | None = None,
    sampling: bool = True,
    path: PathResult | None = None,
    raise_on_failure: bool = True,
    **path_options,
) -> Trajectory:
    """Plan a clear motion from ``start`` to ``goal`` that never stops on the way.

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Actuator lengths (length unit), within the stroke and clear.
    rate_hz : float
        Sampling rate (Hz).
    limits : MotionLimits, optional
        Overrides ``scene.motion``.
    sampling : bool
        Fall back to RRT-Connect (needs ``ompl``) when the waypoint optimisation fails.
    path : PathResult, optional
        A certified polyline to smooth instead of searching one.
    raise_on_failure : bool
        True: a motion that cannot be made raises :class:`PlanningError`
        (``err.result`` is the failed trajectory). False: it is returned,
        ``success`` False, ``status`` one of ``start_not_clear``,
        ``goal_not_clear``, ``no_clear_path``, ``no_timing``.
    **path_options
        Passed to :func:`~vgt.motion.detour.find_detour`.

    Returns
    -------
    Trajectory
        ``method="smooth"``, ``status`` ``"ok"`` on success (the statuses of
        :data:`~vgt.motion.core.MOTION_STATUS_MESSAGES`); ``info`` has the path
        method, the certificate, the TOPP-RA and smoothing numbers, the
        planning time and ``stage_times_s``: the wall time of each of
        :data:`STAGES` (the waypoint search, the edge certificates, the C2
        fits with their curve certificates, the timings, the samples).

    Raises
    ------
    InputError
        Start or goal of the wrong shape or outside the stroke, or a bad rate.
    PlanningError
        With ``raise_on_failure``: start or goal not clear, no certified path,
        or no timing within the limits.
    """
    t0 = time.perf_counter()
    start, goal = check_actuators(scene, start, "start"), check_actuators(scene, goal, "goal")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError("rate_hz", rate_hz, "must be a finite number > 0")
    lim = scene.motion if limits is None else limits
    try:
        with single_blas_thread():  # SLSQP's tiny dense algebra: threads only add waiting
            made = _smooth(
                scene, start, goal, float(rate_hz), lim, sampling, path, path_options, t0
            )
    except _Failed as err:
        failed = _failure(scene, start, goal, lim, float(rate_hz), err.status, str(err))
        if raise_on_failure:
            raise PlanningError(str(err), result=failed) from None
        return failed
    if raise_on_failure and not made.success:  # made, but it overloads an actuator
        raise PlanningError(made.message, result=made)
    return made


class _Failed(Exception):
    """A smooth motion that cannot be made, with its status."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status


def _failure(scene, start, goal, lim, rate_hz, status, message) -> Trajectory:
    """A trajectory with no samples, ``success`` False."""
    empty = np.empty((0, *start.shape))
    return Trajectory(False, status, message, np.empty(0), empty, empty, empty, empty, empty,
                      np.empty(0), lim, rate_hz, "smooth",
                      required_clearance=scene.planner.clearance,
                      info={"waypoints": [start.tolist(), goal.tolist()]})  # fmt: skip


def _smooth(scene, start, goal, rate_hz, lim, sampling, path, path_options, t0) -> Trajectory:
    """Path, curve, timing and samples of :func:`smooth_motion` (raises :class:`_Failed`)."""
    for name, q in (("start", start), ("goal", goal)):
        why = unclear(scene, q)
        if why is not None:
            raise _Failed(f"{name}_not_clear", f"the {name} configuration is not clear: {why}")
        why = overloaded(scene, q)
        if why is not None:
            msg = f"the {name} configuration overloads an actuator: {why}"
            raise _Failed(f"{name}_overloaded", msg)
    bound = time_optimal_duration(
        float(np.abs(goal - start).max()), lim.max_velocity, lim.max_acceleration, lim.max_jerk
    )
    if np.array_equal(start, goal):
        z = np.zeros((1, *start.shape))
        nodes = chain_fk(scene.module, start[None]).nodes
        c, own = sample_clearances(scene, start[None])
        return Trajectory(True, "ok", "start equals goal", np.zeros(1), start[None], z, z, z,
                          nodes, c, lim, rate_hz, "smooth", time_optimal_bound=0.0,
                          required_clearance=scene.planner.clearance,
                          self_clearance=own,
                          force_margin=sample_force_margins(scene, start[None]))  # fmt: skip
    fitted, clock = None, _Clock()
    if path is None:
        t_path = time.perf_counter()
        path, fitted = _detour(scene, start, goal, lim, sampling, path_options, bound, clock)
        t_path = time.perf_counter() - t_path
        clock.seconds["search"] += t_path - sum(clock.seconds.values())
    if not path.success:
        raise _Failed("no_clear_path", path.message)
    spline, cert, history, timing = fitted or _fit_and_time(scene, path.waypoints, lim, clock)
    if spline is None:
        why = "no C2 curve near the detour passes the checks: " + "; ".join(history)
        raise _Failed("no_clear_path", why)
    if timing is None:
        raise _Failed("no_timing", history[-1])
    with clock.stage("samples"):
        t, rates, nodes, (clear, own), evaluator = sample_timed_spline(
            scene, spline, timing, rate_hz
        )
    info = {
        "path_method": path.method,
        "waypoints": path.waypoints.tolist(),
        "spline_vertices": len(spline.configs),
        "continuous_check": {
            "certified": cert.certified,
            "min_certified_margin": cert.min_lower_bound,
            "intervals": cert.intervals,
            "safety_factor": cert.safety,
        },
        "stroke_margin": spline.stroke_margin(scene),
        "toppra_duration_s": timing.toppra_duration,
        "jerk_window_s": timing.tau,
        "peak_ratio": list(timing.peak_ratio),
        "planning_time_s": time.perf_counter() - t0,
        "stage_times_s": dict(clock.seconds),
        "history": [*path.history, *history],
    }
    msg = f"{path.message}; a C2 curve through it, TOPP-RA timed with bounded jerk, no stop"
    dense = np.linspace(0.0, timing.duration, 4001)
    s_dense = timing.position(dense)
    k_way = np.searchsorted(spline.knots, _waypoint_knots(spline, path.waypoints))
    marks = np.interp(spline.knots[k_way], s_dense, dense)
    pos, vel, acc, jerk = rates
    forces = sample_force_margins(scene, pos)
    check, ok, status = None, True, "ok"
    if forces is not None:
        check = certify_forces(scene, t, pos, vel, lambda ts: evaluator(ts)[:2], forces, lim)
        if not check.certified:
            ok, status = False, "force_violation"
            msg = f"{msg}; but the motion overloads an actuator: {check.message}"
    return Trajectory(ok, status, msg, t, pos, vel, acc, jerk, nodes, clear, lim, float(rate_hz),
                      "smooth", time_optimal_bound=bound,
                      required_clearance=scene.planner.clearance, marks=marks[:-1], info=info,
                      evaluator=evaluator, self_clearance=own, force_margin=forces,
                      force_check=check)  # fmt: skip


def _waypoint_knots(spline: ActuatorSpline, waypoints: np.ndarray) -> np.ndarray:
    """Knot parameters of the spline's configurations that are the polyline's vertices."""
    flat = spline.configs.reshape(len(spline.configs), -1)
    idx = [int(np.argmin(np.abs(flat - w.ravel()).max(axis=1))) for w in waypoints]
    return spline.knots[idx]
