"""From-scratch verification of a configuration against every physical constraint.

The planner's answer is re-checked here with nothing carried over from the
solve, in one call of the compiled core's kernel ``vgt.kernels.check``:
forward kinematics of the actuators from the cold start of
:func:`vgt.chain.chain_fk` (the same cdef code), every member of
:func:`vgt.truss.member_table` as a world segment, and the exact segment
distance of every member to every obstacle, with no screening. A plan is
reported ``"converged"`` only if this check passes to :data:`CHECK_TOL`. With
``[loads]`` in the scene the actuator forces under the load are computed too
(:func:`vgt.loads.actuator_forces`, from a cold start), and an actuator over
``actuator_force_max`` is a violation.

One path serves the planner's check and the proofs' (the core is built at
install); obstacles without a compiled
distance are measured by their own kernels
(:func:`vgt.distance.member_clearances`) on the kernel's joints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ... import kernels
from ... import module as mod
from ..._check_state import CheckState
from ...chain import chain_fk
from ...distance import member_clearances, pack_obstacles
from ...errors import AssemblyError, InputError
from ...loads import FORCE_TOL, actuator_forces, force_margin
from ...module import stroke_margin
from ...scene import Scene
from ...truss import member_table

__all__ = [
    "CHECK_TOL",
    "KERNELS",
    "RESIDUAL_TOL",
    "PhysicalCheck",
    "check_configuration",
    "check_state",
]

#: The compiled kernels (``vgt.kernels``) a check calls: a caller that times its work loads
#: them first (a process's one-time cost, about a millisecond).
KERNELS = ("distance", "check", "self_clearance")

#: Tolerance (length unit; dimensionless for the normal's cosine) of the final check.
CHECK_TOL = 1e-6
#: Largest relative actuator-length residual of the kinematics the check accepts.
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class PhysicalCheck:
    """Every constraint of the default planner evaluated at one configuration.

    Attributes
    ----------
    actuators : array, shape (n, 3)
    nodes : array, shape (n, 3)
    tip : array, shape (3,)
    tip_error : float
        ``|tip - target|`` (length unit).
    actuator_margin : array, shape (n, 3)
        ``min(l - actuator_min, actuator_max - l)``; negative outside the stroke.
    stroke_margin : float
        Smallest entry of ``actuator_margin``.
    member_clearance : array, shape (m,)
        Per member, ``min_b d_b - member_radius`` (``+inf`` without obstacles).
    member_labels : list of str, length m
    obstacle_clearance : array, shape (k,)
        Per obstacle, ``min_e d_{b,e} - member_radius``.
    min_clearance : float
        Smallest member clearance (``+inf`` without obstacles).
    required_clearance : float
    min_self_clearance : float
        Smallest surface distance between members of modules two or more apart
        (``+inf`` without such pairs; :mod:`vgt.kernels.self_clearance`).
    required_self_clearance : float
    normal : array, shape (3,)
        End-plate normal ``R_n n0``.
    normal_error_deg : float
        Angle to the normal goal in degrees (NaN without a goal).
    violations : list of (str, float)
        Each failed constraint and by how much (length unit; degrees for the
        normal; force unit for an actuator's force limit), empty when every
        constraint holds to :data:`CHECK_TOL` (the force limit to
        :data:`vgt.loads.FORCE_TOL` times ``actuator_force_max``).
    actuator_forces : array, shape (n, 3) or None
        With ``[loads]`` in the scene: each actuator's axial force under the
        load (:func:`vgt.loads.actuator_forces`, ``J^T w``), tension positive.
    force_margin : float or None
        With ``[loads] actuator_force_max``: the least ``actuator_force_max - |f|``.
    self_pair : (str, str) or None
        Labels of the two members at ``min_self_clearance`` (None without self pairs).
    min_adjacent_clearance : float
        Smallest surface distance between members of adjacent modules that
        share no joint (``+inf`` without such pairs), judged against
        ``required_clearance`` (the violation "adjacent-module clearance of
        ..."; docs/conventions.md, *Adjacent modules*).
    adjacent_pair : (str, str) or None
        Labels of the two members at ``min_adjacent_clearance``.
    """

    actuators: np.ndarray
    nodes: np.ndarray
    tip: np.ndarray
    tip_error: float
    actuator_margin: np.ndarray
    stroke_margin: float
    member_clearance: np.ndarray
    member_labels: list[str]
    obstacle_clearance: np.ndarray
    min_clearance: float
    required_clearance: float
    min_self_clearance: float
    required_self_clearance: float
    normal: np.ndarray
    normal_error_deg: float
    violations: list[tuple[str, float]]
    actuator_forces: np.ndarray | None = None
    force_margin: float | None = None
    self_pair: tuple[str, str] | None = None
    min_adjacent_clearance: float = float("inf")
    adjacent_pair: tuple[str, str] | None = None

    @property
    def max_violation(self) -> float:
        """Largest violation among the length-unit constraints (tip, clearance, stroke)."""
        vals = [
            self.tip_error,
            self.required_clearance - self.min_clearance,
            self.required_self_clearance - self.min_self_clearance,
            self.required_clearance - self.min_adjacent_clearance,
            -self.stroke_margin,
            0.0,
        ]
        return float(max(v for v in vals if np.isfinite(v)))


def check_configuration(
    scene: Scene,
    target,
    actuators,
    *,
    check_tip: bool = True,
    tol: float = CHECK_TOL,
    packed: tuple[np.ndarray, np.ndarray] | None = None,
) -> PhysicalCheck:
    """Check a configuration against the default planner's constraints, from scratch.

    The measurements of :func:`check_state`, turned into the verdict.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
    actuators : array, shape (n, 3)
    check_tip : bool
        Count a tip error above ``tol`` as a violation.
    tol : float
        Tolerance of every check.
    packed : (kinds, params), optional
        :func:`~vgt.distance.pack_obstacles` of ``scene.obstacles``, if the
        caller has it (packed here otherwise).

    Returns
    -------
    PhysicalCheck

    Raises
    ------
    AssemblyError
        If the actuators cannot be assembled.
    InputError
        If ``target`` is not 3 numbers, or the actuators not ``n`` finite rows.
    """
    act = np.asarray(actuators, dtype=float).reshape(scene.n_modules, 3)
    state = check_state(scene, target, act, packed=packed)
    labels = member_table(scene.n_modules, scene.module.joint_offset > 0).label
    return _physical_check(scene, act, state, labels, check_tip, tol)


def check_state(
    scene: Scene,
    target,
    actuators,
    *,
    packed: tuple[np.ndarray, np.ndarray] | None = None,
) -> CheckState:
    """The physical check's measurements of one configuration, from a cold start.

    One call of the compiled kernel: forward kinematics as
    :func:`vgt.chain.chain_fk` (each module's Newton from the symmetric
    module of its mean length, with its continuation), the joints as
    :func:`vgt.truss.world_joints`, every member x obstacle clearance as
    :func:`vgt.distance.member_clearances`; then the stroke margins
    (:func:`vgt.module.stroke_margin`) and the tip error.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
        Tip target.
    actuators : array, shape (n, 3)
        Actuator lengths (length unit of the scene).
    packed : (kinds, params), optional
        As :func:`check_configuration`.

    Returns
    -------
    CheckState

    Raises
    ------
    AssemblyError
        If a module cannot be assembled, or its kinematics does not close to
        :data:`RESIDUAL_TOL` (naming the module).
    InputError
        As :func:`check_configuration`.
    """
    PARAM_SIZE = kernels.distance.PARAM_SIZE

    geom = scene.module
    goal = np.asarray(target, dtype=float)
    if goal.shape != (3,):
        raise InputError("target", f"array of shape {goal.shape}", "expected 3 numbers")
    n = scene.n_modules
    act = np.array(actuators, dtype=float).reshape(n, 3)
    if not np.isfinite(act).all():
        chain_fk(geom, act)  # raises the InputError naming the value
    if packed is None:
        packed = pack_obstacles(scene.obstacles)
    if packed is None:  # a shape without compiled kernels: measured below by its own
        kinds, params = np.zeros(0, dtype=np.int64), np.zeros((0, PARAM_SIZE))
    else:
        kinds, params = packed
    table = member_table(n, geom.joint_offset > 0)
    ends = table.ends
    k, m = kinds.shape[0], ends.shape[0]
    theta, nodes, rots, parent = (
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((n, 3, 3)),
        np.empty((n, 3, 3)),
    )
    points, status = np.empty((9 * n + 3, 3)), np.empty(n, dtype=np.uint8)
    clear, per_member, per_obstacle = np.empty((k, m)), np.empty(m), np.empty(k)
    radius = scene.planner.member_radius
    first, residual, smallest, worst = kernels.check.check_state(
        geom.packed, act, ends, kinds, params, radius,
        theta, nodes, rots, points, parent, status, clear, per_member, per_obstacle,
    )  # fmt: skip
    if first >= 0:
        chain_fk(geom, act)  # the same kinematics: raises its AssemblyError
        raise AssemblyError(first, act[first], "forward kinematics found no assembly")
    if not residual <= RESIDUAL_TOL:  # name the module that did not close
        per_module = np.asarray(mod.forward(geom, act).residual, dtype=float).reshape(-1)
        i = int(np.argmax(per_module))
        raise AssemblyError(
            i, act[i], f"forward kinematics did not close (residual {per_module[i]:.3g})"
        )
    if packed is None:  # shapes with their own distances: measured on the kernel's joints
        clear, per_member, per_obstacle, smallest, worst = member_clearances(
            scene.obstacles, points, ends, radius
        )
    self_min, self_a, self_b = kernels.self_clearance.self_minimum(
        points, ends, table.module, radius
    )
    near_min, near_a, near_b = kernels.self_clearance.self_minimum(
        points, ends, table.module, radius, gap=1
    )
    margin = stroke_margin(geom, act)
    worst_actuator = int(np.argmin(margin))
    tip = nodes[-1]
    return CheckState(
        nodes,
        rots[-1][:, 0].copy(),
        math.dist(tip.tolist(), goal.tolist()),
        margin,
        float(margin.flat[worst_actuator]),
        worst_actuator,
        clear,
        per_member,
        per_obstacle,
        float(smallest),
        int(worst),
        float(residual),
        float(self_min),
        (int(self_a), int(self_b)),
        float(near_min),
        (int(near_a), int(near_b)),
    )


def _pair_labels(pair: tuple[int, int], labels: Sequence[str]) -> tuple[str, str] | None:
    """The labels of a self pair's members (None for ``(-1, -1)``: no self pairs)."""
    return None if pair[0] < 0 else (labels[pair[0]], labels[pair[1]])


def _physical_check(
    scene: Scene,
    act: np.ndarray,
    state: CheckState,
    labels: Sequence[str],
    check_tip: bool,
    tol: float,
) -> PhysicalCheck:
    """The verdict on the measurements ``state`` of ``act`` (n, 3); ``labels`` of the members."""
    opts = scene.planner
    violations: list[tuple[str, float]] = []
    if check_tip and state.tip_error > tol:
        violations.append(("tip", state.tip_error))
    if state.min_margin < -tol:
        i, k = divmod(state.worst_actuator, 3)
        violations.append((f"stroke of m{i + 1} actuator l{k + 1}", -state.min_margin))
    if scene.obstacles and state.min_clearance < opts.clearance - tol:
        b, e = divmod(state.worst_pair, state.clearance.shape[1])
        violations.append(
            (
                f"clearance of {labels[e]} to obstacle {b} ({scene.obstacles[b].kind})",
                float(opts.clearance - state.min_clearance),
            )
        )
    need_self = opts.required_self_clearance
    if state.min_self_clearance < need_self - tol:
        a, b = state.worst_self_pair
        violations.append(
            (
                f"self-clearance of {labels[a]} to {labels[b]}",
                float(need_self - state.min_self_clearance),
            )
        )
    # adjacent modules' members that share no joint: ``self_clearance`` is for modules two
    # or more apart (docs/conventions.md), so these keep the scene's ``clearance``
    if state.min_adjacent_clearance < opts.clearance - tol:
        a, b = state.worst_adjacent_pair
        violations.append(
            (
                f"adjacent-module clearance of {labels[a]} to {labels[b]}",
                float(opts.clearance - state.min_adjacent_clearance),
            )
        )
    nerr = np.nan
    if opts.normal is not None:
        cosang = float(np.clip(state.normal @ np.asarray(opts.normal, float), -1.0, 1.0))
        nerr = float(np.degrees(np.arccos(cosang)))
        hard = opts.normal_weight == 0.0
        limit = float(np.cos(np.radians(opts.normal_tolerance_deg)))
        if hard and cosang < limit - tol:
            violations.append(("end-plate normal", nerr - opts.normal_tolerance_deg))
    forces, margin = None, None
    loads = scene.loads
    if loads is not None:
        forces = actuator_forces(scene, act)
        if loads.actuator_force_max is not None:
            margin, worst = force_margin(scene, forces)
            if margin < -FORCE_TOL * loads.actuator_force_max:
                i, k = divmod(worst, 3)
                violations.append((f"force of m{i + 1} actuator l{k + 1}", -margin))
    return PhysicalCheck(
        act.copy(),
        state.nodes,
        state.nodes[-1],
        state.tip_error,
        state.margin,
        state.min_margin,
        state.member_clearance,
        list(labels),
        state.obstacle_clearance,
        state.min_clearance,
        float(opts.clearance),
        state.min_self_clearance,
        need_self,
        state.normal,
        nerr,
        violations,
        forces,
        margin,
        _pair_labels(state.worst_self_pair, labels),
        state.min_adjacent_clearance,
        _pair_labels(state.worst_adjacent_pair, labels),
    )
