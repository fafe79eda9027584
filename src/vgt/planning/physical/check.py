"""From-scratch verification of a configuration against every physical constraint.

The planner's answer is re-checked here with nothing carried over from the
solve: forward kinematics of the actuators (:func:`vgt.chain.chain_fk`, cold
start), every member (:func:`vgt.truss.truss_members`) and exact segment
distances to every obstacle (:func:`vgt.distance.distances`). A plan is
reported ``"converged"`` only if this check passes to :data:`CHECK_TOL`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import module as mod
from ...chain import chain_fk
from ...distance import distances
from ...errors import AssemblyError
from ...module import stroke_margin
from ...scene import Scene
from ...truss import truss_members

__all__ = ["CHECK_TOL", "PhysicalCheck", "check_configuration"]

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
    scene: Scene, target, actuators, *, check_tip: bool = True, tol: float = CHECK_TOL
) -> PhysicalCheck:
    """Check a configuration against the default planner's constraints, from scratch.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
    actuators : array, shape (n, 3)
    check_tip : bool
        Count a tip error above ``tol`` as a violation.
    tol : float
        Tolerance of every check.

    Returns
    -------
    PhysicalCheck

    Raises
    ------
    AssemblyError
        If the actuators cannot be assembled.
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
    opts = scene.planner
    seg = members.segments
    if scene.obstacles:
        d, _, _ = distances(scene.obstacles, seg[:, 0], seg[:, 1])
        clear = d - opts.member_radius  # (k, m)
        per_member = clear.min(axis=0)
        per_obstacle = clear.min(axis=1)
    else:
        clear = np.zeros((0, seg.shape[0]))
        per_member = np.full(seg.shape[0], np.inf)
        per_obstacle = np.zeros(0)
    min_clear = float(per_member.min()) if per_member.size else np.inf
    margin = stroke_margin(geom, act)
    tip = pose.tip
    tip_err = float(np.linalg.norm(tip - target))
    normal = pose.rotations[-1][:, 0]
    violations: list[tuple[str, float]] = []
    if check_tip and tip_err > tol:
        violations.append(("tip", tip_err))
    if float(margin.min()) < -tol:
        i, k = (int(v) for v in np.unravel_index(int(np.argmin(margin)), margin.shape))
        violations.append((f"stroke of m{i + 1} actuator l{k + 1}", float(-margin.min())))
    if scene.obstacles and min_clear < opts.clearance - tol:
        b, e = np.unravel_index(int(np.argmin(clear)), clear.shape)
        violations.append(
            (
                f"clearance of {members.label[e]} to obstacle {b} ({scene.obstacles[b].kind})",
                float(opts.clearance - min_clear),
            )
        )
    nerr = np.nan
    if opts.normal is not None:
        cosang = float(np.clip(normal @ np.asarray(opts.normal, float), -1.0, 1.0))
        nerr = float(np.degrees(np.arccos(cosang)))
        hard = opts.normal_weight == 0.0
        limit = float(np.cos(np.radians(opts.normal_tolerance_deg)))
        if hard and cosang < limit - tol:
            violations.append(("end-plate normal", nerr - opts.normal_tolerance_deg))
    return PhysicalCheck(
        act.copy(),
        pose.nodes,
        tip,
        tip_err,
        margin,
        float(margin.min()),
        per_member,
        list(members.label),
        per_obstacle,
        min_clear,
        float(opts.clearance),
        normal,
        nerr,
        violations,
    )
