r"""A real-time servo: one small QP per tick from a streamed tip target to the next command.

``Servo(scene, start, rate_hz)`` keeps the actuator lengths ``l`` (3n) and the
last step ``dl_prev``. Each :meth:`Servo.step` takes a tip target (and
optionally an end-plate normal) and solves one QP in the step ``dl``
(length unit per tick, ``h = 1 / rate_hz``):

.. math::
    \min_{dl}\; \|J_p dl - \Delta p^*\|^2 + w_n \|J_n dl - \Delta n^*\|^2 + \lambda \|dl\|^2

``J_p``, ``J_n`` the tip and normal Jacobians of the chain model the planner
uses (``vgt.planning.physical.compiled_model.chain_model``), ``lambda``
a damping (``damping`` times the mean squared column norm of ``J_p``).
The wanted tip step is the target's own step (feed-forward, the difference
of consecutive targets, dropped when it is faster than the arm can go) plus
a correction along the error ``e = p^* - p``: ``min(k |e|, sqrt(2 a |e|))``,
a proportional gain ``k = gain h`` that turns into the braking curve of the
tip's own acceleration ``a`` (half of ``amax h^2 |J_p^T \hat e|_1``) far
from the target, so that the arm settles without overshoot.

**Bounds** (per actuator, all simple bounds):

- velocity ``|dl| <= vmax h``, acceleration ``|dl - dl_prev| <= amax h^2``
  (``[motion]`` ``max_velocity``, ``max_acceleration``);
- the stroke with braking room: ``dl <= S(hi - l)`` and ``dl >= -S(l - lo)``,
  ``S(D)`` the largest step after which the actuator can still stop within
  ``D`` by decelerating ``amax h^2`` per tick. If the last step met this
  bound, ``dl_prev`` shrunk by one tick's deceleration meets it again, so the
  bounds are never empty and a command never leaves the stroke.

**Velocity dampers** (rows, in the style of Faverjon and Tournassoud, Kanoun,
MoveIt Servo): for each pair ``i`` the model measures (every member x
obstacle pair within the screening distance) with clearance ``d_i`` and its
Jacobian row ``g_i``,

.. math::
    g_i^T dl \ge -\rho(S)\,(d_i - d_s), \qquad
    \rho(S) = \min\Bigl(\xi,\ \Bigl(\frac{S + a}{2a} + \frac{s_*^2}{2 a S}\Bigr)^{-1}\Bigr),

``a = amax h^2``, ``S`` the QP's bound on ``|dl|_inf`` (``|dl_prev|_inf + a``
within the speed cap), ``s_* = a (1 / xi - 1/2)`` and ``d_s`` the required
clearance (``[planner] clearance``) plus a small ``buffer``
(``vgt.kernels.servo.braking_share``). Near ``d_s`` or at low speed the
approach slows exponentially (rate ``xi`` per tick); at speed ``rho`` is
nearly ``2 a / (S + a)``: the closing from which the whole arm, braking at its
acceleration limit (every actuator's step scaled by ``1 - a / s``), stops the
pair within its gap. ``rho`` is the largest rate with ``rho(s) (1 - a / s +
rho(s - a)) <= rho(s - a)``: a row met at a step of ``|dl|_inf = s`` is met
again on the next tick by that braking step, so one braking step keeps every
row of the tick before at once (to first order). A row that every step within
the acceleration bound meets (``-g_i^T dl_prev + a |g_i|_1`` within its rate)
is left out of the QP. The model measures only the pairs that can bind: the
screen reaches as far as a pair whose row could bind next tick, from the
fastest joint of the arm under the step just taken (every point of a member
moves at most as fast as its ends) and ``J_1``, a bound on ``|g_i|_1`` (the
tip Jacobian's column norms plus the batten times the frame rates'):
``vgt.kernels.servo.screen_distance``.

Each command is measured at once (the model's evaluation at it gives the
next tick's Jacobians and pairs). What a pair's clearance lost to the rows'
linearisation on a step (``d + g^T dl - d_new``, the second-order terms) is
asked of its row on the next tick, ``LOSS_TIMES`` times the ticks the arm
takes to brake (at least once: while it brakes, its rows go on turning), up
to ``LOSS_CAP`` of ``a |g|_1`` (a larger ask, as at a kink of the distance
where a new closest point takes over, would be a jump that no step within the
acceleration bound can follow: the buffer takes it), so a steady slide along
an obstacle does not sink below ``d_s``; a command that falls below the
required clearance
all the same is solved again with those losses asked at once (up to
``CORRECTIONS`` times).

The rows come from two clearance sources (``Servo._clearance_rows``): the
member x obstacle pairs, and the arm against itself, the member x member
pairs of modules two or more apart (the base battens counting as module 0),
with the same damper above ``[planner] self_clearance`` plus the buffer. A self
pair's row is its unit vector times the difference of the Jacobians of its
two closest points, each interpolated between its member's end joints. Its
screen is its own (``vgt.kernels.self_clearance.screened_rows``): a self
pair's distance does not change with the modules below both its members, so
the pair of modules ``i``, ``j`` is measured only within ``W(i, j) / rho`` of
the floor, ``W`` a bound on ``sum_c w_c |g_c|`` from the lever arms of the
modules ``i`` to ``j`` alone (``vgt.kernels.self_clearance.pair_reach``) with
``w_c = max(|dl_prev_c| + a, v)``. Farther, its row holds for every step
within the acceleration bound and for every step within the speed cap ``v``
(the emergency step's bound): the commands are those of a servo that
measured every self pair (``Servo._self_rows``).
With ``[loads] actuator_force_max`` the force-limit rows
``|f + (df/dl) dl| <= f_max`` follow them, with the same damper in force
units (``Servo._force_rows``, :mod:`vgt.motion.servo_forces`); a start that
overloads an actuator is refused, and each command carries its
``force_margin``.

A tick whose QP has no solution (the second-order terms of rows that turn
as the arm goes, beyond what the braking share leaves) is solved again
holding the speed (``pace`` 0: no actuator faster than the fastest last
step), then braking (``pace`` -1: every actuator one tick's deceleration
below that, where the step that keeps the rows of the tick before lies);
status ``"blocked"``. Only if that has no solution either comes an emergency
step: the clearance first. Every measured row is kept, none asking more than
that its clearance does not shrink, within the velocity bound and the stroke
with its braking room but without the acceleration bound, and the step is
the one nearest the last (the least ``|dl - dl_prev|``); ``dl = 0`` meets all
of these, so there always is one. Such a command may change a step by more
than ``amax h^2`` (``ServoCommand.acceleration_kept`` is False); status
``"blocked"``. After one the speed cap (the velocity bound) falls to
``CAUTION`` of ``vmax h``, as fast as the acceleration bound allows, and
recovers at that bound once the emergencies stop.

Measured (``tests/test_servo.py``: six seeded random scenes and a fast slide
into a corner at the paper's limits; ``benchmarks/README.md``): no emergency
step. With the per-row braking curves before (``sqrt(2 a |g|_1 gap / 4)``,
each row a quarter of the acceleration for itself) one random scene needed 92
in 1000 ticks (up to 6.25 ``amax h^2``) and the corner one (20 ``amax h^2``):
rows braking at once asked more than the acceleration box gives them
together.

The formulas of a tick (the QP's data, the braking room, the dampers'
right-hand sides, the clipped command and its status) are the Cython kernel
``vgt.kernels.servo``; the QP is solved by DAQP, warm started from the last
tick's multipliers (with many bounds active, on the free variables of that
active set first, kept where the KKT conditions hold: :mod:`vgt.motion.servo_qp`);
the model's evaluation at the new command (tip, Jacobians, the screened pairs) is the planner's
compiled chain model. One tick is these four compiled calls and their glue.

**Status** of a command: ``"settled"`` (the tip within ``settle_tolerance``
of a held target), ``"tracking"`` (the step makes its progress, or is only
held back by the acceleration bound), ``"blocked"`` (a damper row holds the
arm, or the target is out of reach where the arm is: the step makes no
progress and no bound is the reason) or ``"limit"`` (an actuator's stroke
holds it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import check_array, check_number
from ..errors import InputError
from ..kernels import self_clearance as kself
from ..kernels import servo as ks
from ..planning.physical.compiled_model import chain_model
from ..scene import Scene
from ..truss import member_table
from .servo_forces import ForceRows
from .servo_qp import SOLVERS

__all__ = ["SERVO_STATUSES", "Servo", "ServoCommand", "ServoOptions", "ServoStep", "servo"]

#: The statuses of a command and their meaning.
SERVO_STATUSES = {
    "tracking": "the command moves the tip towards the target",
    "settled": "the tip is within the settle tolerance of a held target",
    "blocked": "a clearance or force-limit damper, or a target out of reach, stops the progress",
    "limit": "an actuator's stroke stops the progress",
}


@dataclass(frozen=True)
class ServoOptions:
    """Gains and margins of the servo (module docstring).

    Attributes
    ----------
    gain : float
        Proportional gain of the tip error (1/s).
    normal_gain : float
        Proportional gain of the normal error (1/s).
    normal_weight : float
        Weight of the normal task, in lengths: ``w_n = (normal_weight * batten)^2``.
    damping : float
        ``lambda`` relative to the mean squared column norm of the tip Jacobian.
    xi : float
        Rate of the dampers near the required clearance (fraction of the gap per tick).
    buffer : float
        Kept beyond the required clearance, times the batten (the second-order
        terms the linear rows do not see).
    settle_tolerance : float
        A held target counts as reached within this distance (length unit).
    solver : str
        The QP solver: ``"daqp"`` (DAQP, warm started; the default, the
        faster) or ``"dual"`` (the planner's Goldfarb-Idnani kernel,
        ``vgt.kernels.dual_qp``) (:mod:`vgt.motion.servo_qp`).
    """

    gain: float = 100.0
    normal_gain: float = 50.0
    normal_weight: float = 1.0
    damping: float = 1e-4
    xi: float = 0.05
    buffer: float = 1e-3
    settle_tolerance: float = 0.1
    solver: str = "daqp"

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise InputError("solver", self.solver, f"expected one of {sorted(SOLVERS)}")
        for name in ("gain", "normal_gain", "normal_weight", "damping", "xi", "buffer",
                     "settle_tolerance"):  # fmt: skip
            value = check_number(getattr(self, name), name)
            if value < 0 or (name in ("gain", "damping", "xi", "settle_tolerance") and value == 0):
                raise InputError(name, value, "must be positive")
        if self.xi > 1:
            raise InputError("xi", self.xi, "must be at most 1 (a fraction of the gap per tick)")


@dataclass(frozen=True)
class ServoCommand:
    """One servo command.

    Attributes
    ----------
    actuators : array, shape (n, 3)
        Commanded actuator lengths (length unit).
    status : str
        ``"tracking"``, ``"settled"``, ``"blocked"`` or ``"limit"`` (:data:`SERVO_STATUSES`).
    t : float
        Time of the command (s): ticks since the start over the rate.
    tip : array, shape (3,)
        Tip of the commanded configuration.
    normal : array, shape (3,)
        End-plate normal of the commanded configuration.
    nodes : array, shape (n, 3)
        Node positions of the commanded configuration.
    tip_error : float
        Distance of that tip to the target (length unit).
    clearance : float
        Smallest clearance (member surface to obstacle) among the pairs the
        servo measured: the least over every member x obstacle pair whenever
        one is measured (the pairs left out are farther than the screening
        distance, the measured ones nearer); ``inf`` when none is.
    step : array, shape (n, 3)
        The actuator change of this tick.
    acceleration_kept : bool
        The step changed by at most ``max_acceleration / rate_hz^2`` from the
        last one (up to rounding, 1e-11 of the stroke): False only for an
        emergency step (module docstring).
    force_margin : float or None
        ``actuator_force_max - max |f|`` of the command under the scene's load
        (force unit), with ``[loads] actuator_force_max``
        (:mod:`vgt.motion.servo_forces`); None without a force limit.
    """

    actuators: np.ndarray
    status: str
    t: float
    tip: np.ndarray
    normal: np.ndarray
    nodes: np.ndarray
    tip_error: float
    clearance: float
    step: np.ndarray
    acceleration_kept: bool
    force_margin: float | None = None


@dataclass(frozen=True)
class ServoStep:
    """A differential-IK step of :meth:`Servo.step_from`.

    Attributes
    ----------
    dq : array, shape (n, 3)
        The step (length unit).
    tip, normal : arrays, shape (3,)
        Tip and end-plate normal of the configuration the step starts from.
    margin : float
        Its least member x obstacle clearance over the required clearance
        among the measured pairs (``inf`` when none is measured).
    self_margin : float
        Its least self-clearance over the required self-clearance among the
        measured self pairs (``inf`` when none is: every pair is farther than
        the screen).
    code : int
        ``vgt.kernels.servo.TICK_*``: what held the step back.
    settled : bool
        The tip (and normal) were within the asked tolerances: no QP was
        solved and ``dq`` is zero.
    """

    dq: np.ndarray
    tip: np.ndarray
    normal: np.ndarray
    margin: float
    self_margin: float
    code: int
    settled: bool = False


def _vector3(value: ArrayLike, name: str) -> np.ndarray:
    """A finite float (3,) vector, cheaply (this runs every tick)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(name, value, "expected 3 numbers") from err
    if arr.shape != (3,):
        raise InputError(name, f"array of shape {arr.shape}", "expected shape (3,)")
    if not math.isfinite(arr[0] + arr[1] + arr[2]):
        raise InputError(name, arr.tolist(), "every value must be finite")
    return arr


class Servo:
    """The real-time servo of a scene (module docstring); :meth:`step` once per tick.

    Parameters
    ----------
    scene : Scene
    start : array, shape (n, 3), optional
        Start actuator lengths; default ``scene.start_actuators`` (``[planner] start``).
        Must be within the stroke and clear.
    rate_hz : float
        Ticks per second (> 0).
    options : ServoOptions, optional

    Raises
    ------
    InputError
        A bad rate, a start of the wrong shape, non-finite, outside the stroke
        or not clear.
    """

    #: Measure only the self pairs whose rows can bind (:meth:`_self_rows`); False: every
    #: self pair, each tick (the tests compare the two).
    _screen_self_pairs: bool = True

    def __init__(
        self,
        scene: Scene,
        start: ArrayLike | None = None,
        rate_hz: float = 500.0,
        options: ServoOptions | None = None,
    ) -> None:
        rate = check_number(rate_hz, "rate_hz")
        if rate <= 0:
            raise InputError("rate_hz", rate, "must be positive")
        n = scene.n_modules
        q = scene.start_actuators if start is None else check_array(start, "start", (3,))
        if q.shape != (n, 3):
            raise InputError("start", f"array of shape {q.shape}", f"expected shape ({n}, 3)")
        lo, hi = scene.module.stroke
        if q.min() < lo or q.max() > hi:
            raise InputError("start", q.tolist(), f"every actuator must be within [{lo}, {hi}]")
        self.scene, self.n, self.rate_hz = scene, n, rate
        self.options = opts = options or ServoOptions()
        lim, g = scene.motion, scene.module
        self.max_step = lim.max_velocity / rate
        self.max_change = lim.max_acceleration / rate**2
        self.required = scene.planner.clearance
        #: The dampers' floor: the required clearance plus the buffer.
        self.stop_at = self.required + opts.buffer * g.batten
        self.required_self = scene.planner.required_self_clearance
        #: The self dampers' floor: the required self-clearance plus the buffer.
        self.self_stop_at = self.required_self + opts.buffer * g.batten
        table = member_table(n, g.joint_offset > 0)  # every member, base battens module -1
        self._self_ends = np.ascontiguousarray(table.ends, dtype=np.int64)
        self._self_module = np.ascontiguousarray(table.module, dtype=np.int64)
        self._radius = float(scene.planner.member_radius)
        self._has_self = n >= 2  # the base plate and module 2 are two apart
        self._no_weights = np.zeros(3 * n)
        self._self_weights = np.empty(3 * n)  # the screen's (vgt.kernels.servo.screen_weights)
        par = np.zeros(ks.PAR_SIZE)
        par[ks.PAR_GAIN] = min(1.0, opts.gain / rate)
        par[ks.PAR_NORMAL_GAIN] = min(1.0, opts.normal_gain / rate)
        par[ks.PAR_NORMAL_WEIGHT] = (opts.normal_weight * g.batten) ** 2
        par[ks.PAR_DAMPING] = opts.damping
        par[ks.PAR_XI] = opts.xi
        par[ks.PAR_MAX_STEP] = self.max_step
        par[ks.PAR_MAX_CHANGE] = self.max_change
        par[ks.PAR_ROOM_FULL] = ks.braking_distance(self.max_step, self.max_change)
        par[ks.PAR_LO], par[ks.PAR_HI] = lo, hi
        par[ks.PAR_BATTEN] = g.batten
        self._par = par
        self._cap_goal = self.max_step  # the speed cap's goal (CAUTION after an emergency)
        self._solve = SOLVERS[opts.solver]
        self.model = chain_model(scene)
        m = 3 * n
        self._l = np.array(q, dtype=float).ravel()
        self._dl = np.zeros(m)
        self._target: np.ndarray | None = None
        self._ticks = 0
        # work arrays of the kernels
        self._hess = np.empty((m, m))
        self._grad = np.empty(m)
        self._want = np.empty(3)
        self._room = np.empty(2 * m)
        self._zero3 = np.zeros(3)
        self._no_normal = np.zeros((3, m))
        self._duals = np.zeros(m)  # the last tick's bound multipliers: DAQP's warm start
        self._eye = np.eye(m)  # the emergency step's objective, |dl - dl_prev|^2
        # the first tick starts at rest: its screen from the start's Jacobians
        first = self.model.evaluate(self._l, self.stop_at, 0.0, derivatives=True)
        self._joints = np.arange(len(self.model.level), dtype=np.int64)  # every joint
        self._step_size = 0.0
        self._j1 = ks.rate_bound(first.tip_jacobian, first.omega, g.batten)
        self._screen = ks.screen_distance(0.0, 0.0, self.max_change, self._j1, opts.xi)
        self._pt = self._evaluate(self._l)
        self._last_from: tuple | None = None  # step_from's last (x, within, point)
        self._loss = np.zeros(len(self._pt.pairs))
        if len(self._pt.clearance) and self._pt.clearance.min() < self.required:
            raise InputError(
                "start",
                f"clearance {self._pt.clearance.min():.6g}",
                f"the start must be clear (clearance >= {self.required:.6g})",
            )
        own = self._self_minimum(self._pt)
        if own < self.required_self:
            raise InputError(
                "start",
                f"self-clearance {own:.6g}",
                f"the start must be clear of itself (self-clearance >= {self.required_self:.6g})",
            )
        self._limit: ForceRows | None = None
        self._force_loss = np.zeros(2 * m)
        if scene.loads is not None and scene.loads.actuator_force_max is not None:
            self._limit = ForceRows(scene, opts.buffer, self.max_change, opts.xi)
            if not self._limit.kept(self._limit.forces(self._pt)):
                raise InputError(
                    "start",
                    f"force margin {self._limit.margin(self._limit.forces(self._pt)):.6g}",
                    "the start must keep every actuator within actuator_force_max",
                )

    def _evaluate(self, x: np.ndarray, dl: np.ndarray | None = None):
        """The model's point at ``x`` (the last point plus ``dl``), pairs within the screen.

        The screen (``vgt.kernels.servo.screen_distance``) takes the fastest
        joint of the arm under ``dl`` (the joints' Jacobians at the last
        point: every member's points move at most as fast as its ends). It
        bounds the member x obstacle pairs only (0 without obstacles): the
        self pairs have their own screen (:meth:`_self_rows`).
        """
        screen = 0.0
        if self.model.obstacles and dl is not None:
            jac = self.model.point_jacobians(self._pt, self._joints)  # (J, 3, 3n)
            speed = float(np.sqrt(((jac @ dl) ** 2).sum(axis=1)).max())
            screen = ks.screen_distance(
                speed, self._step_size, self.max_change, self._j1, self.options.xi
            )
        elif self.model.obstacles:
            screen = self._screen
        return self.model.evaluate(x, self.stop_at, screen, derivatives=True)

    # ------------------------------------------------------------------ state

    @property
    def actuators(self) -> np.ndarray:
        """The last command (the start before the first tick), shape (n, 3)."""
        return self._l.reshape(self.n, 3).copy()

    def _clearance_rows(self, pt) -> tuple[np.ndarray, np.ndarray]:
        """Damper rows ``(g (r, 3n), gap (r,))``: ``g dl >= -rate(gap)``, ``gap = d - d_s``.

        Two sources: the member x obstacle pairs of the chain model, then the
        self pairs (:meth:`_self_rows`), whose ``d_s`` is the required
        self-clearance plus the buffer.
        """
        rows, gap = pt.clearance_jacobian, pt.clearance - self.stop_at
        own_rows, own_gap = self._self_rows(pt)
        if not len(own_gap):
            return rows, gap
        return np.vstack([rows, own_rows]), np.concatenate([gap, own_gap])

    def _self_minimum(self, pt) -> float:
        """The least self-clearance at ``pt`` (``inf`` for a single module)."""
        if not self._has_self:
            return math.inf
        return float(
            kself.self_minimum(pt.points, self._self_ends, self._self_module, self._radius)[0]
        )

    def _self_rows(self, pt, within: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Damper rows of the self pairs of ``pt`` (the last command's point) near the floor.

        A tick (``within`` None) measures the pairs whose rows can bind in its QP
        (``vgt.kernels.self_clearance.screened_rows``): the pair of modules ``i``, ``j``
        whose gap is at most ``W(i, j)``, the bound of
        ``vgt.kernels.self_clearance.pair_reach`` on ``sum_c w_c |g_c|`` with the
        weights ``w_c = max(|dl_prev_c| + a, v) / rho(S)`` of
        ``vgt.kernels.servo.screen_weights`` (``v`` the speed cap, ``rho(S)`` the tick's
        braking share). Farther, its row holds for every step within the acceleration
        bound (``tick_problem`` leaves it out, at every pace) and for every step within
        the speed cap (the emergency step's bound), so the commands are those of a servo
        that measured every pair. With ``within`` (:meth:`step_from`) the pairs within twice
        ``within`` of the self floor are measured instead.

        A pair's distance ``d`` between its closest points ``P_a(s)`` and
        ``P_b(t)`` (unit vector ``u`` from ``P_b`` to ``P_a``) changes at
        ``u^T (J_a(s) - J_b(t)) dl``, ``J_a(s) = (1 - s) J_a0 + s J_a1`` from
        the Jacobians of the member end joints (the envelope theorem: the
        closest points' own motion along the segments does not count).
        """
        m = 3 * self.n
        if not self._has_self:
            return np.empty((0, m)), np.empty(0)
        if within is not None:
            weights, floor = self._no_weights, self.self_stop_at + 2.0 * within
        elif not self._screen_self_pairs:  # every pair (the tests' reference)
            weights, floor = self._no_weights, math.inf
        else:
            weights, floor = self._self_weights, self.self_stop_at
            ks.screen_weights(self._dl, self._par, weights)
        _, dist, rows = kself.screened_rows(
            pt.points, self._self_ends, self._self_module, self._radius, floor, weights,
            pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh, self.model.level,
            self.model.local,
        )  # fmt: skip
        return rows, dist - self.self_stop_at

    # ------------------------------------------------------------------ one tick

    def step(self, tip: ArrayLike, normal: ArrayLike | None = None) -> ServoCommand:
        """The next command towards the tip target ``tip`` (and the normal ``normal``).

        Parameters
        ----------
        tip : array_like, shape (3,)
            Tip target, world frame (length unit).
        normal : array_like, shape (3,), optional
            End-plate normal target (any non-zero length; normalised).

        Returns
        -------
        ServoCommand

        Raises
        ------
        InputError
            A target of the wrong shape or not finite, a zero normal.
        """
        target = _vector3(tip, "tip")
        with_normal = normal is not None
        goal_normal = self._zero3
        if normal is not None:
            goal_normal = _vector3(normal, "normal")
            size = math.sqrt(float(goal_normal @ goal_normal))
            if size == 0.0:
                raise InputError("normal", goal_normal.tolist(), "must not be zero")
            goal_normal = goal_normal / size
        pt, prev = self._pt, self._target
        held = prev is not None and bool((prev == target).all())
        ff = self._zero3 if prev is None else target - prev
        jn = pt.normal_jacobian if with_normal else self._no_normal
        rows, gap = self._clearance_rows(pt)
        # each pair asks its last loss again (LOSS_TIMES, LOSS_CAP): a larger ask (a kink of
        # the distance, a new closest point) would be a jump no step within the acceleration
        # bound follows; the buffer takes the rest
        a = self.max_change
        times = max(1.0, LOSS_TIMES * (float(np.abs(self._dl).max()) + a) / a)
        cap = LOSS_CAP * a * np.abs(rows[: len(self._loss)]).sum(axis=1)
        loss = np.minimum(times * self._loss, cap)
        own = np.zeros(len(gap) - len(loss))  # the self rows ask no loss
        frows = self._force_rows(pt, screened=True)
        force_loss = self._force_loss
        for _ in range(1 + CORRECTIONS):
            all_rows, all_gap = rows, gap
            all_loss = np.concatenate([loss, own]) if len(own) else loss
            if frows is not None:
                all_rows, all_gap, all_loss = _stacked(rows, gap, all_loss, frows, force_loss)
            code, dl, l_new = self._solve_tick(
                pt, target, ff, jn, goal_normal, with_normal, all_rows, all_gap, all_loss, True
            )
            pt_new = self._evaluate(l_new, dl)
            seen = self._lost(pt, pt_new, dl)
            forces_kept, force_lost = self._force_kept(pt_new, frows, dl)
            if forces_kept and (
                not len(pt_new.clearance) or pt_new.clearance.min() >= self.required
            ):
                break
            if frows is None and not forces_kept:  # screened out, yet needed: form them now
                frows = self._force_rows(pt, screened=False)
                continue
            # the linearisation let a pair below the required clearance (or an actuator
            # beyond its force limit): ask what it lost
            loss = np.maximum(loss, seen[1])
            if frows is not None:
                force_loss = np.maximum(force_loss, force_lost)
        self._loss = seen[0]
        self._force_loss = force_lost
        rounding = 1e-11 * (self.scene.module.actuator_max - self.scene.module.actuator_min)
        kept_rate = bool(np.abs(dl - self._dl).max() <= self.max_change + rounding)
        # after an emergency the arm slows to CAUTION of its top speed, and speeds up again
        # at its acceleration limit: the cap never asks more than one tick's deceleration
        a = self.max_change
        goal = CAUTION * self.max_step if not kept_rate else self._cap_goal + a
        self._cap_goal = min(goal, self.max_step)
        self._par[ks.PAR_MAX_STEP] = max(self._cap_goal, float(np.abs(dl).max()) - a)
        e = target - pt_new.tip
        tip_error = math.sqrt(float(e @ e))
        if code == ks.TICK_BLOCKED:
            status = "blocked"
        elif tip_error <= self.options.settle_tolerance:
            status = "settled" if held else "tracking"
        else:
            status = _STATUS[code]
        self._l, self._dl, self._pt, self._target = l_new, dl, pt_new, target
        self._ticks += 1
        clear = float(pt_new.clearance.min()) if len(pt_new.clearance) else math.inf
        return ServoCommand(
            l_new.reshape(self.n, 3).copy(), status, self._ticks / self.rate_hz,
            pt_new.tip.copy(), pt_new.normal.copy(), pt_new.nodes.copy(), tip_error, clear,
            dl.reshape(self.n, 3).copy(), kept_rate,
            None if self._limit is None else self._limit.margin(self._limit.forces(pt_new)),
        )  # fmt: skip

    def step_from(
        self, actuators: np.ndarray, tip: np.ndarray, normal: np.ndarray | None, within: float,
        settle: tuple[float, float] = (0.0, 0.0),
    ) -> ServoStep:  # fmt: skip
        """One tick's QP from ``actuators`` at rest, the pairs within ``within`` as its rows.

        The differential-IK step of :func:`vgt.track` (its march along the path):
        the servo's model evaluates ``actuators``, the clearance rows are the
        member x obstacle pairs within ``within`` of the dampers' floor and the
        self pairs within twice that (as :meth:`_clearance_rows`), and the tick's QP
        (``vgt.kernels.servo.tick_problem``, the solve, ``tick_finish``) gives
        the step, with the last step zero and no loss asked. The servo's state
        becomes that of the configuration at rest; no correction is solved (the
        caller measures where the step lands, by the next call) and no force row
        is formed. ``tip`` and ``normal`` are taken as given (the caller checks
        them). Where the configuration's tip is within ``settle[0]`` of ``tip``
        (and its normal within ``settle[1]`` of ``normal``, if given) no QP is
        solved: the step is zero, ``settled`` True.

        Returns
        -------
        ServoStep
            The measured configuration and the step from it.
        """
        x = np.array(actuators, dtype=float).ravel()
        last = self._last_from
        if last is not None and last[1] == within and np.array_equal(last[0], x):
            pt = last[2]  # the march's next arc length starts where the last one settled
        else:
            pt = self.model.evaluate(x, self.stop_at, within, derivatives=True)
            self._last_from = (x, within, pt)
        self._l, self._dl, self._pt = x.copy(), np.zeros(x.size), pt
        self._duals = np.zeros(x.size)
        own_rows, own_gap = self._self_rows(pt, within)  # as _clearance_rows, gaps kept apart
        rows, gap = pt.clearance_jacobian, pt.clearance - self.stop_at
        if len(own_gap):
            rows, gap = np.vstack([rows, own_rows]), np.concatenate([gap, own_gap])
        with_normal = normal is not None
        settled = bool(np.linalg.norm(pt.tip - tip) <= settle[0]) and (
            normal is None or bool(np.linalg.norm(pt.normal - normal) <= settle[1])
        )
        if settled:
            code, dl = ks.TICK_TRACKING, np.zeros(x.size)
        else:
            jn = pt.normal_jacobian if with_normal else self._no_normal
            goal = self._zero3 if normal is None else normal
            code, dl, _ = self._solve_tick(
                pt, tip, self._zero3, jn, goal, with_normal, rows, gap, np.zeros(len(gap))
            )
        clear = float(pt.clearance.min()) if len(pt.clearance) else math.inf
        own = float(own_gap.min()) + self.self_stop_at if len(own_gap) else math.inf
        return ServoStep(
            dl.reshape(self.n, 3), pt.tip.copy(), pt.normal.copy(), clear - self.required,
            own - self.required_self, int(code), settled,
        )  # fmt: skip

    def _force_rows(self, pt, screened: bool):
        """The force-limit rows ``(g, gap)`` at ``pt`` (:mod:`vgt.motion.servo_forces`), or None.

        None without a force limit, or (``screened``) when no row can bind this tick.
        """
        limit = self._limit
        if limit is None:
            return None
        forces = limit.forces(pt)
        if screened and not limit.needed(forces, float(np.abs(self._dl).max())):
            return None
        return limit.rows(forces, limit.jacobian(self._l, pt))

    def _force_kept(self, pt_new, frows, dl: np.ndarray) -> tuple[bool, np.ndarray]:
        """Whether the command keeps the force limit, and what each force row lost on the step.

        The loss ``max(0, gap + g dl - gap_new)`` (zeros without rows, as
        :meth:`_lost` for the clearance rows).
        """
        limit = self._limit
        if limit is None:
            return True, self._force_loss
        forces = limit.forces(pt_new)
        if frows is None:
            return limit.kept(forces), np.zeros(2 * 3 * self.n)
        g, gap = frows
        return limit.kept(forces), np.maximum(gap + g @ dl - limit.gaps(forces), 0.0)

    def _solve_tick(self, pt, target, ff, jn, goal_normal, with_normal, rows, gap, loss,
                    pace: bool = False):  # fmt: skip
        """One tick's QP from ``pt`` and its step: ``tick_problem``, the solve, ``tick_finish``.

        With ``pace``, a QP without a solution is solved again holding the speed (the
        step bound the fastest actuator's last ``|dl|``), then slowing down (one tick's
        deceleration below it), before the emergency step (module docstring).
        """
        m, r = 3 * self.n, len(gap)
        lower, upper = np.empty(m + r), np.empty(m + r)
        kept_rows, kept = np.empty((r, m)), np.empty(r, dtype=np.int64)
        count = ks.tick_problem(
            pt.tip_jacobian, pt.tip, target, ff, jn, pt.normal, goal_normal, with_normal,
            self._l, self._dl, rows, gap, loss, self._par, self._hess, self._grad, lower, upper,
            self._want, self._room, kept_rows, kept,
        )  # fmt: skip
        lower, upper, kept_rows = lower[: m + count], upper[: m + count], kept_rows[:count]
        duals = np.concatenate([self._duals, np.zeros(count)]) if count else self._duals
        solved, x, lam = self._solve(self._hess, self._grad, lower, upper, kept_rows, duals)
        braked = not solved and r > 0 and pace
        for stage in (0, -1) if braked else ():  # hold the speed, then slow down
            lower, upper = np.empty(m + r), np.empty(m + r)
            kept_rows = np.empty((r, m))
            count = ks.tick_problem(
                pt.tip_jacobian, pt.tip, target, ff, jn, pt.normal, goal_normal, with_normal,
                self._l, self._dl, rows, gap, loss, self._par, self._hess, self._grad, lower,
                upper, self._want, self._room, kept_rows, kept, False, stage,
            )  # fmt: skip
            lower, upper, kept_rows = lower[: m + count], upper[: m + count], kept_rows[:count]
            solved, x, lam = self._solve(
                self._hess, self._grad, lower, upper, kept_rows, np.zeros(m + count)
            )
            if solved:
                break
        self._duals = lam[:m].copy() if solved else np.zeros(m)
        emergency = not solved and r > 0
        if emergency:  # the rows and the acceleration bound conflict: the rows win
            lower, upper = np.empty(m + r), np.empty(m + r)
            kept_rows = np.empty((r, m))
            count = ks.tick_problem(
                pt.tip_jacobian, pt.tip, target, ff, jn, pt.normal, goal_normal, with_normal,
                self._l, self._dl, rows, gap, loss, self._par, self._hess, self._grad, lower,
                upper, self._want, self._room, kept_rows, kept, True,
            )  # fmt: skip
            # the least change of the step (0 meets every row and bound)
            solved, x, _ = self._solve(
                self._eye, self._dl, lower, upper, kept_rows, np.zeros(m + count)
            )
        dl, l_new = np.empty(m), np.empty(m)
        code, self._step_size, self._j1 = ks.tick_finish(
            pt.tip_jacobian, pt.omega, self._want, x, solved, self._l, self._dl, kept_rows,
            lower, upper, self._room, self._par, dl, l_new,
        )  # fmt: skip
        return (ks.TICK_BLOCKED if emergency or braked else code), dl, l_new

    def _lost(self, pt, pt_new, dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the linear rows missed on this step, per pair: ``max(0, d + g dl - d_new)``.

        Returns the loss by ``pt_new``'s pairs (the next tick's rows) and by
        ``pt``'s (this tick's, for a correction); zero for a pair measured at
        one point only.
        """
        new, old = np.zeros(len(pt_new.pairs)), np.zeros(len(pt.pairs))
        if not len(new) or not len(old):
            return new, old
        width = self.model.n_members
        k_old = pt.pairs[:, 0] * width + pt.pairs[:, 1]
        k_new = pt_new.pairs[:, 0] * width + pt_new.pairs[:, 1]
        _, i_old, i_new = np.intersect1d(k_old, k_new, assume_unique=True, return_indices=True)
        predicted = pt.clearance[i_old] + pt.clearance_jacobian[i_old] @ dl
        lost = np.maximum(predicted - pt_new.clearance[i_new], 0.0)
        new[i_new] = lost
        old[i_old] = lost
        return new, old


def _stacked(rows, gap, loss, frows, force_loss):
    """The clearance rows, then the force rows: ``(rows, gap, loss)``."""
    g, fgap = frows
    return np.vstack([rows, g]), np.concatenate([gap, fgap]), np.concatenate([loss, force_loss])


#: A pair's last linearisation loss is asked again this many times the ticks the arm takes to
#: brake (``|dl|_inf / amax h^2``; at least once): while it brakes its rows keep turning
LOSS_TIMES = 0.2
#: ... and up to this fraction of ``amax h^2 |g|_1``, what its row can change in a tick
LOSS_CAP = 0.1
#: After an emergency step the speed cap falls to this fraction of ``max_velocity / rate_hz``.
CAUTION = 0.25

#: Re-solves of a tick whose command the linear rows let below the required clearance.
CORRECTIONS = 2

#: Status of each ``tick_finish`` code that is not settled.
_STATUS = {
    ks.TICK_TRACKING: "tracking",
    ks.TICK_BLOCKED: "blocked",
    ks.TICK_LIMIT: "limit",
    ks.TICK_ACCELERATING: "tracking",
    ks.TICK_NO_PROGRESS: "blocked",
}


def servo(
    scene: Scene,
    start: ArrayLike | None = None,
    rate_hz: float = 500.0,
    options: ServoOptions | None = None,
) -> Servo:
    """A real-time servo of ``scene``: :meth:`Servo.step` gives one command per tick.

    See :class:`Servo` (and the module docstring) for the QP, its bounds and
    the statuses.
    """
    return Servo(scene, start, rate_hz, options)
