r"""Tip-path tracking: the tip along a polyline, the rest of the truss clear.

``track(scene, path)`` works in three stages.

1. **Geometry: differential IK along the arc length.** From a configuration
   whose tip is on the first vertex, the arc length ``sigma`` advances in
   steps of at most ``step`` (every vertex is a step end). At each step the
   target is the path point at the new ``sigma`` (and its normal), and
   differential-IK steps are repeated from there until the tip is within
   ``tolerance / 20`` of it. Each step is the real-time servo's tick
   (:meth:`vgt.motion.servo.Servo.step_from`: the compiled chain model's
   tip, Jacobians and near pairs, the kernel ``vgt.kernels.servo``'s QP data
   and command, the QP on DAQP) from the configuration at rest, with the
   step bound ``max_step`` as its velocity bound, an acceleration bound that
   never binds, the stroke, and its velocity dampers on the member x obstacle
   and self pairs within ``influence`` of their floors (``damper``: the
   fraction of a gap a step may close). Each step aims at the path itself,
   not at the previous tip plus a displacement, so errors are re-projected
   onto the path and never accumulate. On a straight stretch the steps start
   from half the last step repeated (a damped secant prediction), and keep
   what they reach only where no damper is within reach; otherwise, and
   wherever they do not land, the steps start from the last configuration.
2. **A C2 curve through the IK configurations**
   (``vgt.motion.spline.ActuatorSpline``); its tip is checked between
   the knots, and where it strays more than ``tolerance / 2`` from the path
   the interval gets another IK configuration, until every check passes. The
   curve's stroke is checked exactly and its clearance continuously
   (``vgt.motion.curve_check.certify_curve``).
3. **Timing** along the curve (``vgt.motion.path_timing.time_path``):
   time-optimal within the actuator velocity, acceleration and jerk limits,
   and, with ``speed``, a bound on the tip's speed along the path.

Failures are results: a step that does not converge (the target is out of
reach, an actuator is at its stroke end, or an obstacle's damper holds the
arm back), or a curve that cannot be certified, ends the trajectory at the
last good arc length; ``success`` is then False and ``info["failure"]`` says
where and why, and the trajectory holds the part that worked.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..chain import chain_fk
from ..errors import InputError, PlanningError
from ..kernels import servo as ks
from ..scene import MotionLimits, Scene
from ..truss import self_clearance, truss_members
from .clearance import combined_margin, segment_clearances
from .force_check import certify_forces, sample_force_margins
from .path_timing import PathTiming, time_path
from .servo import Servo, ServoOptions
from .smooth import smooth_motion, timed_spline_evaluator
from .spline import ActuatorSpline
from .tip_path import TipPath
from .trajectory import Evaluator, Trajectory

__all__ = ["TrackOptions", "track"]

REASONS = {
    "stroke": "an actuator is at the end of its stroke (the path leaves the reach)",
    "obstacle": "an obstacle or the arm itself blocks the arm (the clearance dampers hold it back)",
    "step": "the step does not converge (the path is too sharp for the arm here)",
    "": "the tip does not converge to the path",
    "collision": "the curve between IK configurations is not clear",
    "tolerance": "the curve between IK configurations strays beyond the tolerance",
    "timing": "no timing of the curve within the limits was found",
}


@dataclass(frozen=True)
class TrackOptions:
    """Options of :func:`track`.

    Attributes
    ----------
    tolerance : float
        Largest allowed distance of the tip from the path (length unit).
    speed : float or None
        Tip speed bound along the path (length unit per s); None: as fast as
        the actuator limits allow.
    step : float or None
        Largest arc-length step of the IK march; default ``0.05 * batten``.
    max_step : float or None
        Bound on every actuator change per QP step; default ``0.02 * stroke``.
    corrections : int
        QP steps allowed per arc-length step.
    refinements : int
        Rounds of adding IK configurations where the curve strays.
    corner_deg : float
        The arm stops at every vertex where the path turns by more than this
        (degrees): a C2 curve cannot turn a sharp corner within a small
        tolerance; between such corners it never stops.
    influence : float
        The steps' dampers act on the pairs within this fraction of the batten
        of their floors (the required clearance and self-clearance).
    damper : float
        The fraction of a pair's gap one step may close (the servo's ``xi``, in (0, 1]).
    """

    tolerance: float = 0.1
    speed: float | None = None
    step: float | None = None
    max_step: float | None = None
    corrections: int = 12
    refinements: int = 6
    corner_deg: float = 10.0
    influence: float = 0.15
    damper: float = 0.5


@dataclass
class _March:
    sigma: list
    configs: list
    failure: dict | None = None


#: The march's reason for each ``vgt.kernels.servo.TICK_*`` code of a step that does not land.
_HELD = {
    ks.TICK_TRACKING: "",
    ks.TICK_BLOCKED: "obstacle",
    ks.TICK_LIMIT: "stroke",
    ks.TICK_ACCELERATING: "step",
    ks.TICK_NO_PROGRESS: "step",
}


def _stepper(scene: Scene, q: np.ndarray, opts: TrackOptions, max_dq: float) -> Servo:
    """The servo whose ticks are the march's steps (module docstring), at ``q``.

    One tick per second: ``max_velocity`` is the step bound ``max_dq``, and
    ``max_acceleration`` twice it, so that no step from rest meets it. The
    force limit is not a row of the steps: the trajectory's force certificate
    judges it (``status`` ``"force_violation"``). Raises InputError where ``q``
    is not clear.
    """
    from dataclasses import replace

    lim = MotionLimits(max_dq, 2.0 * max_dq, scene.motion.max_jerk)
    sc = replace(scene, motion=lim, loads=None)
    return Servo(sc, q, rate_hz=1.0, options=ServoOptions(xi=opts.damper))


def _converge(
    servo: Servo, tp: TipPath, q, sigma, opts: TrackOptions, tries=None, free: float = 0.0
) -> tuple:
    """Steps towards the path point at ``sigma``; (q, None) or (q, reason).

    At most ``tries`` QP steps (default ``opts.corrections``); the configuration
    reached must be clear by ``free`` (reason ``"collision"`` otherwise).
    """
    target = tp.point(sigma)[0]
    normals = tp.normal(sigma)
    normal = None if normals is None else normals[0]
    within = opts.influence * servo.scene.module.batten
    active = ""
    settle = (opts.tolerance / 20, 1e-3)
    for _ in range(opts.corrections if tries is None else tries):
        st = servo.step_from(q, target, normal, within, settle)
        if st.settled:
            return (q, None) if min(st.margin, st.self_margin) >= free else (q, "collision")
        held = _HELD[st.code]
        active = "obstacle" if "obstacle" in (active, held) else held
        q = q + st.dq
    return q, active


#: QP steps from the secant prediction before the march falls back to the last configuration.
_PREDICTED_TRIES = 4
#: The fraction of the last step the prediction repeats. The whole step would carry its
#: motion in the arm's redundant directions on from step to step (the QP from the prediction
#: keeps what it does not need to change), a longer actuator path; half of it decays.
_CARRY = 0.5


def _predicted(servo: Servo, tp: TipPath, out: _March, sigma: float) -> np.ndarray | None:
    """A damped secant prediction of the configuration at ``sigma``, or None.

    The march's last step, scaled to ``sigma`` and by ``_CARRY``, from the
    last configuration. The steps then start nearer the path's configuration, and one QP step
    usually lands within the tolerance. None before two configurations,
    where a vertex of the path lies between the last two arc lengths and
    ``sigma`` (the prediction would carry the last segment's direction past
    it), or where the prediction leaves the stroke by less than a step's bound.
    """
    if len(out.sigma) < 2:
        return None
    q1, q0 = out.configs[-1], out.configs[-2]
    s1, s0 = out.sigma[-1], out.sigma[-2]
    if np.any((tp.arc > s0) & (tp.arc < sigma)):  # a vertex: the last step's direction ends
        return None
    guess = q1 + _CARRY * (q1 - q0) * ((sigma - s1) / (s1 - s0))
    lo, hi = servo.scene.module.stroke
    room = servo.scene.motion.max_velocity  # the step bound (one tick per second)
    return guess if guess.min() >= lo + room and guess.max() <= hi - room else None


def _march(servo: Servo, tp: TipPath, q0, opts: TrackOptions, step) -> _March:
    """Differential IK along the arc length, vertex ends included.

    Each arc length's steps start from the secant prediction (:func:`_predicted`);
    where they do not land from there, or land with an obstacle or the arm itself
    within the dampers' reach (``influence``), from the last configuration, as
    without it: near a pair the steps are those of the last configuration, and
    every failure is theirs.
    """
    pieces = np.maximum(1, np.ceil(np.diff(tp.arc) / step)).astype(int)
    ends = zip(tp.arc[:-1], tp.arc[1:], pieces, strict=True)
    grid = np.concatenate(
        [np.linspace(a, b, k, endpoint=False) for a, b, k in ends] + [tp.arc[-1:]]
    )
    out = _March([], [])
    q = q0
    free = opts.influence * servo.scene.module.batten  # no damper acts beyond it
    for sigma in grid:
        guess = _predicted(servo, tp, out, float(sigma))
        if guess is not None:
            try:
                q_new, why = _converge(servo, tp, guess, sigma, opts, _PREDICTED_TRIES, free)
                if why is None:
                    q = q_new
                    out.sigma.append(float(sigma))
                    out.configs.append(q.copy())
                    continue
            except (PlanningError, ValueError):
                pass  # the steps from the last configuration decide
        try:
            q_new, why = _converge(servo, tp, q, sigma, opts)
        except (PlanningError, ValueError) as err:  # QP infeasible, or not assembled
            q_new, why = q, f"step QP failed: {err}"
        if why is not None:
            out.failure = {"arc_length": float(sigma), "reason": why}
            return out
        q = q_new
        out.sigma.append(float(sigma))
        out.configs.append(q.copy())
    return out


def _bad_pieces(scene, tp: TipPath, spline: ActuatorSpline, tol: float) -> dict:
    """Pieces of the curve that fail a check: ``{piece index: reason}``."""
    bad = {}
    frac = np.array([0.25, 0.5, 0.75])
    s = (spline.knots[:-1, None] + frac * np.diff(spline.knots)[:, None]).ravel()
    dist, _ = tp.closest(chain_fk(scene.module, spline(s)).nodes[:, -1])
    for i in np.flatnonzero(dist.reshape(-1, frac.size).max(axis=1) > tol / 2):
        bad[int(i)] = "tolerance"
    for i in np.flatnonzero(spline.piece_stroke_margin(scene) < 0):
        bad.setdefault(int(i), "stroke")
    if bad:
        return bad
    cert = spline.certify(scene)
    if not cert.certified:
        where = cert.s[:-1][(cert.lower_bound < 0) | (cert.sample_margin[:-1] < 0)]
        where = where if where.size else cert.s[:1]
        pieces = np.searchsorted(spline.knots, where, side="right") - 1
        for i in np.unique(np.clip(pieces, 0, len(spline.knots) - 2)):
            bad[int(i)] = "collision"
    return bad


def _refine(
    scene: Scene, servo: Servo, tp: TipPath, sig: np.ndarray, qs: np.ndarray, opts: TrackOptions
):
    """A curve through IK configurations ``qs`` at arc lengths ``sig``, refined where it fails.

    Returns (spline or None, arc lengths of its knots, failure or None); on a
    failure the curve is the longest prefix that passes every check.
    """
    bad: dict = {}
    for _ in range(opts.refinements + 1):
        spline = ActuatorSpline(qs)
        bad = _bad_pieces(scene, tp, spline, opts.tolerance)
        if not bad:
            return spline, sig, None
        new_sig, new_q = [], []
        for i in sorted(bad):
            mid = 0.5 * (sig[i] + sig[i + 1])
            guess = spline(0.5 * (spline.knots[i] + spline.knots[i + 1]))[0]
            q_mid, why = _converge(servo, tp, guess, mid, opts)
            if why is not None:
                bad = {i: why}
                break
            new_sig.append(mid)
            new_q.append(q_mid)
        else:
            order = np.argsort(np.concatenate([sig, new_sig]), kind="stable")
            sig = np.concatenate([sig, new_sig])[order]
            qs = np.concatenate([qs, np.array(new_q)])[order]
            continue
        break
    first = min(bad)
    failure = {"arc_length": float(sig[first]), "reason": bad[first]}
    keep = first + 1
    while keep >= 2:  # the longest prefix whose curve passes every check
        spline = ActuatorSpline(qs[:keep])
        if not _bad_pieces(scene, tp, spline, opts.tolerance):
            return spline, sig[:keep], failure
        keep -= 1
    return None, sig[:1], failure


def _time(scene, spline: ActuatorSpline, lim: MotionLimits, speed) -> PathTiming:
    """Time-optimal bounded-jerk timing; with ``speed``, the tip's arc length is a coordinate.

    The tip's own arc length along the curve, ``a(s)``, is measured on 32
    samples per piece (chords, a lower bound that is exact to second order)
    and interpolated monotonically (PCHIP); its velocity limit is ``speed``.
    """
    d = spline.dof
    v, a, j = (np.full(d, x) for x in (lim.max_velocity, lim.max_acceleration, lim.max_jerk))
    if speed is None:
        return time_path(
            spline.flat, spline.length, v, a, j, knots=spline.knots, pieces=spline.pieces
        )
    ends = zip(spline.knots[:-1], spline.knots[1:], strict=True)
    s = np.unique(np.concatenate([np.linspace(k0, k1, 33) for k0, k1 in ends]))
    tips = chain_fk(scene.module, spline(s)).nodes[:, -1]
    arc = PchipInterpolator(
        s, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tips, axis=0), axis=1))])
    )
    derivs = [arc, *(arc.derivative(k) for k in (1, 2, 3))]

    def path(x, order):
        return np.column_stack([spline.flat(x, order), derivs[order](x)])

    v, a, j = np.append(v, speed), np.append(a, np.inf), np.append(j, np.inf)
    return time_path(path, spline.length, v, a, j, knots=spline.knots)


def _approach(scene: Scene, q0: np.ndarray, tp: TipPath, opts: TrackOptions, rate_hz: float):
    """A clear smooth move from ``q0`` to a configuration on the first vertex.

    Returns (Trajectory or None, start configuration of the march, failure or None).
    """
    from dataclasses import replace

    from ..planning.api import plan

    tip0 = chain_fk(scene.module, q0).nodes[-1]
    n0 = None if tp.normals is None else tp.normals[0]
    on_it = np.linalg.norm(tip0 - tp.vertices[0]) <= opts.tolerance / 20
    if on_it and (
        n0 is None or np.linalg.norm(chain_fk(scene.module, q0).rotations[-1][:, 0] - n0) <= 1e-3
    ):
        return None, q0, None
    sc = scene if n0 is None else replace(scene, planner=replace(scene.planner, normal=n0))
    res = plan(sc, tp.vertices[0], method="default")
    if not res.success:
        why = f"the first vertex is not reachable clear of the obstacles ({res.status})"
        return None, q0, {"arc_length": 0.0, "reason": why}
    try:
        move = smooth_motion(scene, q0, res.actuators, rate_hz=rate_hz)
    except PlanningError as err:
        return None, q0, {"arc_length": 0.0, "reason": f"no clear move to the first vertex: {err}"}
    return move, np.asarray(res.actuators, dtype=float), None


def _corners(tp: TipPath, sig: np.ndarray, corner_deg: float) -> list[int]:
    """Indices into ``sig`` of the interior vertices turning by more than ``corner_deg``."""
    u = np.diff(tp.vertices, axis=0) / np.diff(tp.arc)[:, None]
    turn = np.degrees(np.arccos(np.clip((u[:-1] * u[1:]).sum(axis=1), -1.0, 1.0)))
    out = []
    for v in np.flatnonzero(turn > corner_deg) + 1:
        hit = np.flatnonzero(np.isclose(sig, tp.arc[v], rtol=0.0, atol=1e-9 * tp.length))
        if hit.size and 0 < hit[0] < len(sig) - 1:
            out.append(int(hit[0]))
    return out


def _geometry(scene, tp: TipPath, q_start, opts: TrackOptions):
    """March, split at sharp corners, refine each piece: ([(spline, knot arcs)], failure)."""
    step = opts.step or 0.05 * scene.module.batten
    lo, hi = scene.module.stroke
    max_dq = opts.max_step or 0.02 * (hi - lo)
    try:
        servo = _stepper(scene, q_start, opts, max_dq)
    except InputError as err:  # the start is not clear (of an obstacle or of itself)
        return [], {"arc_length": 0.0, "reason": "collision", "detail": str(err)}
    march = _march(servo, tp, q_start, opts, step)
    sig, qs = np.array(march.sigma), np.array(march.configs)
    if len(qs) < 2:
        return [], march.failure
    ends = [0, *_corners(tp, sig, opts.corner_deg), len(sig) - 1]
    pieces = []
    for a, b in itertools.pairwise(ends):
        spline, knots, failure = _refine(scene, servo, tp, sig[a : b + 1], qs[a : b + 1], opts)
        if spline is not None:
            pieces.append((spline, knots))
        if failure is not None:
            return pieces, failure
    return pieces, march.failure


def _join(first: Trajectory | None, parts: list, rate_hz: float):
    """One evaluator over [0, T]: the approach move (if any), then each timed piece in turn.

    ``parts`` holds ``(spline, timing, evaluator)``; every piece starts and
    ends at rest, so the joined motion is as smooth as its pieces.
    """
    segments: list[tuple[float, float, Evaluator]] = []
    t = 0.0
    if first is not None and first.evaluator is not None:
        segments.append((0.0, first.duration, first.evaluator))
        t = first.duration
    t_a = t
    for _, timing, ev in parts:
        segments.append((t, timing.duration, ev))
        t += timing.duration
    shape = parts[0][0].shape

    def evaluator(times):
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = [np.empty((times.size, *shape)) for _ in range(4)]
        which = np.searchsorted([s[0] for s in segments], times, side="right") - 1
        which = np.clip(which, 0, len(segments) - 1)
        for k, (t0, _, ev) in enumerate(segments):
            sel = which == k
            if sel.any():
                for o, val in zip(out, ev(times[sel] - t0), strict=True):
                    o[sel] = val
        return tuple(out)

    return evaluator, t, t_a


def track(
    scene: Scene,
    path,
    *,
    tolerance: float = 0.1,
    speed: float | None = None,
    rate_hz: float = 50.0,
    limits: MotionLimits | None = None,
    options: TrackOptions | None = None,
) -> Trajectory:
    """Move the tip along a polyline, the arm clear of every obstacle, within the limits.

    Parameters
    ----------
    scene : Scene
        Arm, obstacles, ``planner.start`` (where the trajectory starts),
        ``planner.clearance`` and ``member_radius``, ``motion`` limits.
    path : array, shape (k, 3) or (k, 6)
        Polyline vertices (world frame, length unit), optionally with an
        end-plate normal per vertex.
    tolerance : float
        Largest distance of the tip from the path (length unit).
    speed : float, optional
        Tip speed along the path (length unit per s); default as fast as the limits allow.
    rate_hz : float
        Sampling rate of the table (Hz).
    limits : MotionLimits, optional
        Overrides ``scene.motion``.
    options : TrackOptions, optional
        Further options (its ``tolerance`` and ``speed`` are replaced by the arguments).

    Returns
    -------
    Trajectory
        ``method="track"``, ``path`` and ``tip_error`` set. When the tip
        was not on the first vertex, the samples start with a clear move to
        it (``info["track_start_s"]`` is when the tracking begins). On a
        failure ``success`` is False, ``status`` says why, and ``info["failure"]``
        holds ``arc_length`` and ``reason``; the samples are the part that worked.
        ``info["stage_times_s"]``: seconds of the approach move, the geometry
        (the march and the curve's refinement), the timing and the samples
        with their checks.

    Raises
    ------
    InputError
        A malformed path, a non-positive tolerance, speed or rate.
    """
    from dataclasses import replace

    t0 = time.perf_counter()
    tp = TipPath(path)
    for name, val in (("tolerance", tolerance), ("rate_hz", rate_hz), ("speed", speed)):
        if val is not None and not (math.isfinite(val) and val > 0):
            raise InputError(name, val, "must be a finite number > 0")
    opts = replace(options or TrackOptions(), tolerance=float(tolerance), speed=speed)
    lim = scene.motion if limits is None else limits
    q0 = scene.start_actuators
    approach, q_start, failure = _approach(scene, q0, tp, opts, rate_hz)
    stages = {"approach": time.perf_counter() - t0}
    pieces: list = []
    if failure is None:
        pieces, failure = _geometry(scene, tp, q_start, opts)
    stages["geometry"] = time.perf_counter() - t0 - stages["approach"]
    return _result(scene, tp, approach, pieces, failure, lim, opts, rate_hz, (t0, stages))


def _status(failure: dict | None) -> tuple[str, str]:
    """Short status and the reason sentence of a failure."""
    if failure is None:
        return "success", ""
    why = failure["reason"]
    status = {
        "obstacle": "blocked",
        "collision": "blocked",
        "tolerance": "tolerance",
        "timing": "limits",
    }.get(why, "unreachable")
    return status, REASONS.get(why, why)


def _timed_pieces(scene, pieces, lim, opts):
    """(spline, timing, evaluator) of each piece; stops at the first that cannot be timed."""
    parts: list[tuple[ActuatorSpline, PathTiming, Evaluator]] = []
    for spline, knots in pieces:
        try:
            timing = _time(scene, spline, lim, opts.speed)
        except PlanningError as err:
            fail = {"arc_length": float(knots[0]), "reason": "timing", "detail": str(err)}
            return parts, fail
        parts.append((spline, timing, timed_spline_evaluator(spline, timing)))
    return parts, None


def _result(scene, tp, approach, pieces, failure, lim, opts, rate_hz, clock) -> Trajectory:
    """Time, sample and judge the trajectory; the part that worked on a failure.

    ``clock``: the start time and the stage times so far (``info["stage_times_s"]``).
    """
    t0, stages = clock
    t1 = time.perf_counter()
    parts, fail_t = _timed_pieces(scene, pieces, lim, opts)
    stages["timing"] = time.perf_counter() - t1
    failure = failure or fail_t
    knots = [k for _, k in pieces[: len(parts)]]
    if not parts and approach is None:
        q = scene.start_actuators[None]
        z = np.zeros_like(q)
        t, rates, evaluator, t_a = np.zeros(1), (q, z, z, z), None, 0.0
    elif not parts:
        t, t_a, evaluator = approach.t, approach.duration, approach.evaluator
        rates = (approach.actuators, approach.velocities, approach.accelerations, approach.jerks)
    else:
        evaluator, total, t_a = _join(approach, parts, rate_hz)
        t = np.arange(0.0, total, 1.0 / rate_hz)
        t = np.append(t, total) if t.size == 0 or t[-1] < total else t
        rates = evaluator(t)
        rates[0][-1] = parts[-1][0].configs[-1]
        rates[0][0] = scene.start_actuators
    pose = chain_fk(scene.module, rates[0])  # one forward kinematics for the nodes and members
    nodes = pose.nodes
    if scene.obstacles:
        clear, own = segment_clearances(scene, truss_members(scene.module, pose=pose).segments)
    else:  # the self-clearance alone, from the joints (no member segments to build)
        clear = np.full(len(rates[0]), np.inf)
        own = self_clearance(scene.module, radius=scene.planner.member_radius, pose=pose)
    tip_err, _ = tp.closest(nodes[:, -1])
    n_knots = sum(len(k) for k in knots)
    if failure is None and evaluator is not None:  # judge the tracked part densely
        dense = np.linspace(t_a, t[-1], max(2000, 8 * n_knots))
        worst, _ = tp.closest(chain_fk(scene.module, evaluator(dense)[0]).nodes[:, -1])
        if worst.max() > opts.tolerance:
            failure = {"arc_length": float(knots[-1][-1]), "reason": "tolerance"}
    status, why = _status(failure)
    done = float(knots[-1][-1]) if knots else 0.0
    if failure is None:
        msg = f"the tip follows the path ({tp.length:.6g} long) within {opts.tolerance:g}"
    else:
        msg = (f"the path fails at arc length {failure['arc_length']:.6g} of {tp.length:.6g}: "
               f"{why}; the trajectory covers the first {done:.6g}")  # fmt: skip
    info = {
        "track_start_s": t_a,
        "arc_length_done": done,
        "path_length": tp.length,
        "tolerance": opts.tolerance,
        "corner_stops": max(len(parts) - 1, 0),
        "corner_stop_times_s": list(t_a + np.cumsum([p[1].duration for p in parts])[:-1]),
        "ik_configurations": n_knots,
        "planning_time_s": time.perf_counter() - t0,
        "stage_times_s": dict(stages, samples=time.perf_counter() - t1 - stages["timing"]),
    }
    if failure is not None:
        info["failure"] = dict(failure, why=why)
    least = combined_margin(scene, clear - scene.planner.clearance, own)
    if least.min() < 0 and failure is None:  # a last guard, never expected
        status, msg = "blocked", "a sample of the trajectory is not clear"
    forces = sample_force_margins(scene, rates[0])
    check = None
    if forces is not None:
        ev = None if evaluator is None else (lambda ts: evaluator(ts)[:2])
        check = certify_forces(scene, t, rates[0], rates[1], ev, forces, lim)
        if not check.certified and status == "success":
            status = "force_violation"
            msg = f"{msg}; but the trajectory overloads an actuator: {check.message}"
    return Trajectory(failure is None and status == "success", status, msg, t, *rates, nodes,
                      clear, lim, float(rate_hz), "track", tp.vertices.copy(), tip_err,
                      required_clearance=scene.planner.clearance, info=info,
                      evaluator=evaluator, self_clearance=own, force_margin=forces,
                      force_check=check)  # fmt: skip
