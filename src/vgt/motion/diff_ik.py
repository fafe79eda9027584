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
analytic Jacobians (:func:`vgt.jacobians.truss_point_jacobians`). The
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

from ..distance import distances
from ..errors import PlanningError
from ..jacobians import member_point_index, truss_point_jacobians
from ..scene import Scene

__all__ = ["IKStep", "StepWeights", "ik_step"]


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


def _dampers(scene: Scene, tp, weights: StepWeights):
    """Margins and gradients of the member-obstacle pairs within the influence distance."""
    dim = tp.jacobian.shape[-1]
    if not scene.obstacles:
        return np.empty(0), np.empty((0, dim)), np.inf
    n = dim // 3
    idx = member_point_index(n, scene.module.joint_offset > 0)
    a, b = tp.points[idx[:, 0]], tp.points[idx[:, 1]]
    d, ga, gb = distances(scene.obstacles, a, b)  # (o, m), (o, m, 3)
    m = d - scene.planner.member_radius - scene.planner.clearance
    near = np.argwhere(m < weights.influence * scene.module.batten)
    if near.size == 0:
        return np.empty(0), np.empty((0, dim)), float(m.min())
    o, e = near[:, 0], near[:, 1]
    grad = np.einsum("kc,kcj->kj", ga[o, e], tp.jacobian[idx[e, 0]]) + np.einsum(
        "kc,kcj->kj", gb[o, e], tp.jacobian[idx[e, 1]]
    )
    return m[o, e], grad, float(m.min())


def ik_step(
    scene: Scene,
    q: np.ndarray,
    target: np.ndarray,
    normal: np.ndarray | None = None,
    *,
    max_step: float,
    weights: StepWeights | None = None,
    solver: str = "quadprog",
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
        A ``qpsolvers`` solver name.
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
    tp = truss_point_jacobians(scene.module, q)
    dim = q.size
    jp = tp.node_jacobian[-1]
    tip = tp.pose.nodes[-1]
    nrm = tp.pose.rotations[-1][:, 0]
    lo, hi = scene.module.stroke
    mid = 0.5 * (lo + hi)
    qf = q.ravel()
    ep = target - tip
    w_mid = w.mid_stroke if secondary else 0.0
    hess = jp.T @ jp + (w_mid + w.least_motion) * np.eye(dim)
    lin = -jp.T @ ep - w_mid * w.mid_gain * (mid - qf)
    if normal is not None:
        skew = np.array([[0, -nrm[2], nrm[1]], [nrm[2], 0, -nrm[0]], [-nrm[1], nrm[0], 0]])
        jn = -skew @ tp.omega[-1]
        hess += w.normal * jn.T @ jn
        lin -= w.normal * jn.T @ (normal - nrm)
    m_e, g_e, m_min = _dampers(scene, tp, w)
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
