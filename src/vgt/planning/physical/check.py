"""From-scratch verification of a configuration against every physical constraint.

The planner's answer is re-checked here with nothing carried over from the
solve: forward kinematics of the actuators from the cold start of
:func:`vgt.chain.chain_fk`, every member (:func:`vgt.truss.truss_members`) and
the exact segment distance of every member to every obstacle, with no
screening. A plan is reported ``"converged"`` only if this check passes to
:data:`CHECK_TOL`.

Two implementations measure the same quantities: the compiled one
(:func:`vgt.compiled.check.check_state`, one kernel call), used when every
obstacle has a compiled distance and the kinematics closes, and the numpy
reference :func:`check_reference` (:func:`~vgt.chain.chain_fk`,
:func:`vgt.distance.distances`), which serves every other case and raises
the :class:`~vgt.errors.AssemblyError`. One function turns either's
measurements into the verdict.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ... import module as mod
from ..._check_state import CheckState
from ...chain import ChainPose, chain_fk
from ...distance import distances
from ...errors import AssemblyError
from ...module import stroke_margin
from ...scene import Scene
from ...truss import member_table, truss_members

__all__ = ["CHECK_TOL", "PhysicalCheck", "check_configuration", "check_reference"]

#: Tolerance (length unit; dimensionless for the normal's cosine) of the final check.
CHECK_TOL = 1e-6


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
    normal : array, shape (3,)
        End-plate normal ``R_n n0``.
    normal_error_deg : float
        Angle to the normal goal in degrees (NaN without a goal).
    violations : list of (str, float)
        Each failed constraint and by how much (length unit; degrees for the
        normal), empty when every constraint holds to :data:`CHECK_TOL`.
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
    normal: np.ndarray
    normal_error_deg: float
    violations: list[tuple[str, float]]

    @property
    def max_violation(self) -> float:
        """Largest violation among the length-unit constraints (tip, clearance, stroke)."""
        vals = [
            self.tip_error,
            self.required_clearance - self.min_clearance,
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

    Runs the compiled check (:func:`vgt.compiled.check.check_state`: one
    kernel call) when every obstacle has a compiled distance and the
    kinematics closes from the cold start; otherwise the numpy reference
    (:func:`check_reference`), which also raises the errors. Both give the
    same result to rounding.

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
        :func:`~vgt.compiled.distance.pack_obstacles` of ``scene.obstacles``,
        if the caller has it (packed here otherwise).

    Returns
    -------
    PhysicalCheck

    Raises
    ------
    AssemblyError
        If the actuators cannot be assembled.
    """
    act = np.asarray(actuators, dtype=float).reshape(scene.n_modules, 3)
    goal = np.asarray(target, dtype=float)
    check, distance = _compiled()
    if packed is None and goal.shape == (3,):
        packed = distance.pack_obstacles(scene.obstacles)
    if packed is not None and goal.shape == (3,):
        state = check.check_state(scene.module, act, *packed, scene.planner.member_radius, goal)
        if state is not None:
            labels = member_table(scene.n_modules, scene.module.joint_offset > 0).label
            return _physical_check(scene, act, state, labels, check_tip, tol)
    return check_reference(scene, target, act, check_tip=check_tip, tol=tol)


@functools.cache
def _compiled() -> tuple[ModuleType, ModuleType]:
    """:mod:`vgt.compiled.check` and :mod:`vgt.compiled.distance` (numba), imported once.

    :func:`check_reference` loads no compiled code, so a target proved
    unreachable is answered before numba loads; the cache spares each check
    an ``import`` statement.
    """
    from ...compiled import check, distance

    return check, distance


def check_reference(
    scene: Scene, target, actuators, *, check_tip: bool = True, tol: float = CHECK_TOL
) -> PhysicalCheck:
    """:func:`check_configuration` in numpy only: the reference of the compiled check.

    Forward kinematics by :func:`vgt.chain.chain_fk` (cold start, with its
    continuation), members by :func:`vgt.truss.truss_members`, distances by
    :func:`vgt.distance.distances`. Parameters, result and errors as
    :func:`check_configuration`; it serves obstacles without a compiled
    distance, configurations the compiled kinematics does not close, and the tests.
    """
    geom = scene.module
    act = np.asarray(actuators, dtype=float).reshape(scene.n_modules, 3)
    target = np.asarray(target, dtype=float)
    pose = chain_fk(geom, act)
    if not np.all(pose.residual <= 1e-9):  # name the module that did not close
        per_module = np.asarray(mod.forward(geom, act).residual, dtype=float).reshape(-1)
        i = int(np.argmax(per_module))
        raise AssemblyError(
            i, act[i], f"forward kinematics did not close (residual {per_module[i]:.3g})"
        )
    members = truss_members(geom, pose=pose)
    state = _reference_state(scene, act, target, pose, members.segments)
    return _physical_check(scene, act, state, members.label, check_tip, tol)


def _reference_state(
    scene: Scene, act: np.ndarray, target: np.ndarray, pose: ChainPose, seg: np.ndarray
) -> CheckState:
    """The measurements of :func:`check_reference` (numpy), ``seg`` the members (m, 2, 3)."""
    if scene.obstacles:
        d, _, _ = distances(scene.obstacles, seg[:, 0], seg[:, 1])
        clear = d - scene.planner.member_radius  # (k, m)
        per_member = clear.min(axis=0)
        per_obstacle = clear.min(axis=1)
        worst_pair = int(np.argmin(clear))
    else:
        clear = np.zeros((0, seg.shape[0]))
        per_member = np.full(seg.shape[0], np.inf)
        per_obstacle = np.zeros(0)
        worst_pair = -1
    min_clear = float(per_member.min()) if per_member.size else np.inf
    margin = stroke_margin(scene.module, act)
    return CheckState(
        pose.nodes,
        pose.rotations[-1][:, 0],
        float(np.linalg.norm(pose.tip - target)),
        margin,
        float(margin.min()),
        int(np.argmin(margin)),
        clear,
        per_member,
        per_obstacle,
        min_clear,
        worst_pair,
        float(np.max(pose.residual)),
    )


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
    nerr = np.nan
    if opts.normal is not None:
        cosang = float(np.clip(state.normal @ np.asarray(opts.normal, float), -1.0, 1.0))
        nerr = float(np.degrees(np.arccos(cosang)))
        hard = opts.normal_weight == 0.0
        limit = float(np.cos(np.radians(opts.normal_tolerance_deg)))
        if hard and cosang < limit - tol:
            violations.append(("end-plate normal", nerr - opts.normal_tolerance_deg))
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
        state.normal,
        nerr,
        violations,
    )
