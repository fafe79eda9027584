r"""Differential inverse kinematics as a quadratic programme, one step at a time.

For configuration ``q`` (``3 n`` lengths) and a tip target ``p^*`` (optionally
an end-plate normal ``n^*``) the step ``dq`` solves

.. math::
    \min_{dq}\; \|J_p dq - (p^* - p)\|^2 + w_n \|J_n dq - (n^* - n)\|^2
      + w_m \|dq - \alpha (q_{mid} - q)\|^2 + w_r \|dq\|^2
      - w_r c\, r \sum_e \phi_e \hat g_e^T dq

subject to the stroke ``lo <= q + dq <= hi``, a step bound ``|dq| <= r``
(the linearisation's trust region and the per-step rate limit), and one
*velocity damper* per member-obstacle pair ``e`` closer than ``influence``:

.. math::
    g_e^T dq \ge -\gamma\, m_e,

``m_e`` that pair's margin and ``g_e`` its exact gradient: to first order a
margin shrinks by at most the fraction ``gamma`` per step, so it never
reaches zero. ``J_p`` (tip) and ``J_n = -[n]_\times \Omega_n`` (normal) are the
analytic Jacobians (:func:`vgt.jacobians.joint_jacobians`: the tip's and
those of the near members' ends only, the rows of
:func:`vgt.jacobians.truss_point_jacobians`). The
secondary terms are the redundancy's goals: mid-stroke (``w_m``), least
motion (``w_r``) and clearance: a push along the unit gradients ``\hat g_e``
of the margins within ``influence``, weighted by ``phi_e = 1 - m_e /
influence``, which alone would move the arm by about ``c r`` per step in the
null space of the tip task (``c`` the ``clearance`` weight, ``r`` the step
bound). The QP is solved by ``qpsolvers`` with a maintained solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..chain import chain_fk
from ..distance import distances
from ..errors import PlanningError
from ..jacobians import joint_jacobians, joint_points, member_point_index
from ..scene import Scene

__all__ = ["IKStep", "StepWeights", "ik_step"]

#: The step QP's solver (a ``qpsolvers`` name): DAQP, a dual active-set method.
DEFAULT_SOLVER = "daqp"


@dataclass(frozen=True)
class StepWeights:
    """Weights and bounds of the step QP (see the module docstring)."""

    normal: float = 1e4
    mid_stroke: float = 1e-4
    mid_gain: float = 0.05
    least_motion: float = 1e-3
    clearance: float = 0.05
    gamma: float = 0.5
    influence: float = 0.15  # fraction of the batten
    stroke_pad: float = 1e-6  # fraction of the stroke kept free at each end


@dataclass(frozen=True)
class IKStep:
    """One solved step.

    Attributes
    ----------
    dq : array, shape (n, 3)
        Actuator change (length unit).
    tip : array, shape (3,)
        Tip before the step.
    normal : array, shape (3,)
        End-plate normal before the step.
    margin : float
        Smallest member-obstacle margin before the step (``inf`` without obstacles).
    active : str
        What limited the step: ``""``, ``"stroke"``, ``"obstacle"`` or ``"step"``.
    """

    dq: np.ndarray
    tip: np.ndarray
    normal: np.ndarray
    margin: float
    active: str


@dataclass(frozen=True)
class _Linearisation:
    """What a step needs of configuration ``q``: the tip, its Jacobians, the near pairs."""

    jp: np.ndarray  # (3, 3n) tip Jacobian
    omega: np.ndarray  # (3, 3n) tip frame's angular rate
    tip: np.ndarray
    nrm: np.ndarray
    m_e: np.ndarray  # margins of the pairs within the influence distance
    g_e: np.ndarray  # their exact gradients, (pairs, 3n)
    m_min: float


_CACHE: dict = {}  # the last linearisation: consecutive steps often start where one ended


def _linearise(scene: Scene, q: np.ndarray, weights: StepWeights) -> _Linearisation:
    """Tip, Jacobians and dampers at ``q`` (the last one is reused for the same inputs)."""
    key = (q.tobytes(), q.shape, weights)
    hit = _CACHE.get("last")
    if hit is not None and hit[0] is scene and hit[1] == key:
        return hit[2]
    geom = scene.module
    pose = chain_fk(geom, q)
    m_e, m_min, joints = np.empty(0), np.inf, np.empty(0, dtype=int)
    if scene.obstacles:
        idx = member_point_index(q.shape[0], geom.joint_offset > 0)
        points = joint_points(geom, pose)
        d, ga, gb = distances(scene.obstacles, points[idx[:, 0]], points[idx[:, 1]])
        m = d - scene.planner.member_radius - scene.planner.clearance  # (o, m)
        near = np.argwhere(m < weights.influence * geom.batten)
        m_min = float(m.min())
        o, e = near[:, 0], near[:, 1]
        joints = np.unique(idx[e])
    jj = joint_jacobians(geom, q, joints, pose)
    g_e = np.empty((0, q.size))
    if joints.size:
        row = {int(j): r for r, j in enumerate(jj.joints)}
        ra = np.array([row[int(j)] for j in idx[e, 0]])
        rb = np.array([row[int(j)] for j in idx[e, 1]])
        g_e = np.einsum("kc,kcj->kj", ga[o, e], jj.jacobian[ra]) + np.einsum(
            "kc,kcj->kj", gb[o, e], jj.jacobian[rb]
        )
        m_e = m[o, e]
    out = _Linearisation(
        jj.tip_jacobian, jj.tip_omega, pose.nodes[-1], pose.rotations[-1][:, 0], m_e, g_e, m_min
    )
    _CACHE["last"] = (scene, key, out)
    return out


def ik_step(
    scene: Scene,
    q: np.ndarray,
    target: np.ndarray,
    normal: np.ndarray | None = None,
    *,
    max_step: float,
    weights: StepWeights | None = None,
    solver: str = DEFAULT_SOLVER,
    secondary: bool = True,
) -> IKStep:
    """Solve one differential-IK step towards ``target`` (see the module docstring).

    Parameters
    ----------
    scene : Scene
    q : array, shape (n, 3)
        Current actuator lengths (length unit).
    target : array, shape (3,)
        Tip target (world frame).
    normal : array, shape (3,), optional
        Unit end-plate normal target.
    max_step : float
        Bound on every ``|dq_j|`` (length unit).
    weights : StepWeights, optional
    solver : str
        A ``qpsolvers`` solver name (:data:`DEFAULT_SOLVER` by default).
    secondary : bool
        Include the mid-stroke and clearance goals (corrector steps leave them
        out, so that they converge onto the path).

    Returns
    -------
    IKStep

    Raises
    ------
    PlanningError
        If the QP solver finds no solution (the dampers and the stroke conflict).
    """
    import qpsolvers

    w = weights or StepWeights()
    q = np.asarray(q, dtype=float)
    lin_q = _linearise(scene, q, w)
    dim = q.size
    jp, tip, nrm = lin_q.jp, lin_q.tip, lin_q.nrm
    lo, hi = scene.module.stroke
    mid = 0.5 * (lo + hi)
    qf = q.ravel()
    ep = target - tip
    w_mid = w.mid_stroke if secondary else 0.0
    hess = jp.T @ jp + (w_mid + w.least_motion) * np.eye(dim)
    lin = -jp.T @ ep - w_mid * w.mid_gain * (mid - qf)
    if normal is not None:
        skew = np.array([[0, -nrm[2], nrm[1]], [nrm[2], 0, -nrm[0]], [-nrm[1], nrm[0], 0]])
        jn = -skew @ lin_q.omega
        hess += w.normal * jn.T @ jn
        lin -= w.normal * jn.T @ (normal - nrm)
    m_e, g_e, m_min = lin_q.m_e, lin_q.g_e, lin_q.m_min
    if (
        m_e.size and secondary
    ):  # null-space push away from the near obstacles, at most ~clearance * max_step
        reach = w.influence * scene.module.batten
        phi = np.clip(1.0 - m_e / reach, 0.0, 1.0)
        unit = g_e / np.maximum(np.linalg.norm(g_e, axis=1, keepdims=True), 1e-12)
        lin -= w.least_motion * w.clearance * max_step * (phi[:, None] * unit).sum(axis=0)
    pad = w.stroke_pad * (hi - lo)
    lb = np.maximum(lo + pad - qf, -max_step)
    ub = np.minimum(hi - pad - qf, max_step)
    lb = np.minimum(lb, 0.0)  # a configuration at the pad may stay where it is
    ub = np.maximum(ub, 0.0)
    g_mat = -g_e if m_e.size else None
    h_vec = w.gamma * m_e if m_e.size else None  # m_e < 0: pushed back out
    dq = qpsolvers.solve_qp(hess, lin, g_mat, h_vec, lb=lb, ub=ub, solver=solver)
    if dq is None:
        raise PlanningError(f"the step QP ({solver}) found no solution")
    active = ""
    if m_e.size and np.any(g_e @ dq <= -w.gamma * m_e + 1e-9 * scene.module.batten):
        active = "obstacle"
    elif np.any(np.isclose(qf + dq, lo + pad) | np.isclose(qf + dq, hi - pad)):
        active = "stroke"
    elif np.any(np.abs(dq) >= max_step * (1 - 1e-9)):
        active = "step"
    return IKStep(dq.reshape(q.shape), tip, nrm, m_min, active)
