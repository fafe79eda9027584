r"""The actuator force limit along a timed motion: every sample, and between the samples.

With ``[loads] actuator_force_max`` the scene's end-plate load must not drive
any actuator beyond ``f_max`` anywhere on a motion, a smooth move or a track.
The *force margin* of a configuration ``q`` is

.. math::
    m_f(q) = f_{max} - \max_i |f_i(q)|, \qquad f = J(q)^T w

(:func:`vgt.loads.actuator_forces`); a configuration keeps the limit when
``m_f >= -FORCE_TOL f_max`` (:data:`vgt.loads.FORCE_TOL`, the tolerance of
the plans' check).

*Between samples.* The forces are smooth in the actuators: along a timed
motion ``q(t)``, ``df_i/dt = sum_j (df_i/dl_j) dq_j/dt``, with the exact force
Jacobian ``df/dl`` (``vgt.planning.physical.force_rows.force_jacobian``).
An actuator's rate changes no faster than the acceleration limit ``a`` and
never exceeds the velocity limit ``v`` of the motion (``MotionLimits``), so
within ``Delta`` (the longest interval between samples) of a time ``t``,
``|dq_j/dt| <= min(v, |dq_j(t)/dt| + a Delta)``, and ``m_f`` changes no faster
than

.. math::
    r(t) = \max_i \sum_j |\partial f_i / \partial l_j(t)| \,
           \min(v, |\dot q_j(t)| + a \Delta).

(The actual rate ``(df/dl) dq/dt`` alone would not do: at rest, at the ends
of a move, it is zero at both ends of an interval that can hold a peak.) On
the interval between two evaluated times ``t_a < t_b`` the margin is then at
least

.. math::
    \tfrac12 \left(m_f(t_a) + m_f(t_b) - \text{safety} \max(r(t_a), r(t_b)) (t_b - t_a)\right),

under the same documented assumption as the clearance certificate
(``vgt.motion.clearance``), here for the force Jacobian alone: its row
sums inside an interval are at most ``safety`` (1.5) times the larger at its
ends, and an interval whose end rates differ by more than 1.25 is halved.
Intervals whose bound is below the tolerance are halved too (the motion's
continuous form is evaluated at the midpoints) until every one is proved, a
time where an actuator is overloaded is found, or an interval is shorter than
``1e-9`` of the duration (undecided: not a success either). The bisection is
``vgt.motion.clearance.refine_certificate``'s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..chain import chain_fk, chain_jacobian
from ..loads import FORCE_TOL, actuator_forces
from ..scene import MotionLimits, Scene
from .clearance import refine_certificate

__all__ = [
    "ForceCheck",
    "certify_forces",
    "force_fields",
    "force_limit",
    "force_rates",
    "overloaded",
    "sample_force_margins",
]

#: ``times -> (positions, velocities)``, arrays (k, n, 3), of a timed motion.
PositionsAndRates = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def force_limit(scene: Scene) -> float | None:
    """``[loads] actuator_force_max`` of the scene, None without one."""
    loads = scene.loads
    return None if loads is None else loads.actuator_force_max


def sample_force_margins(scene: Scene, actuators) -> np.ndarray | None:
    """The force margin ``f_max - max |f|`` of configurations (..., n, 3), shape (...).

    None when the scene has no force limit. Force unit; negative where an
    actuator is overloaded.
    """
    limit = force_limit(scene)
    if limit is None:
        return None
    forces = actuator_forces(scene, np.asarray(actuators, dtype=float))
    return limit - np.abs(forces).max(axis=(-2, -1))


def _worst(scene: Scene, q: np.ndarray) -> tuple[int, int, float]:
    """(module, actuator, force) of the most loaded actuator of one configuration (n, 3)."""
    forces = actuator_forces(scene, q)
    i, k = np.unravel_index(int(np.argmax(np.abs(forces))), forces.shape)
    return int(i), int(k), float(forces[i, k])


def _describe(scene: Scene, q: np.ndarray) -> str:
    limit = force_limit(scene)
    i, k, f = _worst(scene, q)
    return (
        f"module {i + 1} actuator l{k + 1} carries {f:.6g} (tension positive), "
        f"beyond actuator_force_max {limit:.6g} by {abs(f) - limit:.6g}"  # type: ignore[operator]
    )


def overloaded(scene: Scene, actuators) -> str | None:
    """Why one configuration (n, 3) overloads an actuator under the scene's load, or None.

    ``"module 1 actuator l1 carries 8668.91 (tension positive), beyond
    actuator_force_max 8000 by 668.91"``; None without a force limit or
    within it (to :data:`vgt.loads.FORCE_TOL`).
    """
    q = np.asarray(actuators, dtype=float)
    margin = sample_force_margins(scene, q)
    limit = force_limit(scene)
    if margin is None or limit is None or float(margin) >= -FORCE_TOL * limit:
        return None
    return _describe(scene, q)


def force_rates(scene: Scene, actuators, rates, limits: MotionLimits, spacing: float) -> np.ndarray:
    """The bound ``r`` on ``|d m_f / dt|`` near configurations (k, n, 3) moving at rates (k, n, 3).

    ``max_i sum_j |df_i/dl_j| min(v, |dl_j/dt| + a spacing)`` (module
    docstring) with the exact force Jacobian under the scene's load, the
    velocity limit ``v`` and acceleration limit ``a`` of ``limits``, and
    ``spacing`` the longest interval the bound is used on (s). Shape (k,),
    force unit per s.
    """
    from ..planning.physical.force_rows import force_jacobian

    act = np.asarray(actuators, dtype=float)
    speed = np.abs(np.asarray(rates, dtype=float)).reshape(act.shape[0], -1)
    speed = np.minimum(limits.max_velocity, speed + limits.max_acceleration * spacing)
    wrench = np.zeros(6) if scene.loads is None else scene.loads.wrench
    geom = scene.module
    out = np.empty(act.shape[0])
    for k in range(act.shape[0]):
        pose = chain_fk(geom, act[k])
        jac = chain_jacobian(geom, act[k], pose)
        dfdl = force_jacobian(geom, act[k], pose, jac[:3], jac[3:], wrench)
        out[k] = (np.abs(dfdl) @ speed[k]).max()
    return out


@dataclass(frozen=True)
class ForceCheck:
    """The force limit judged along a timed motion (:func:`certify_forces`).

    Attributes
    ----------
    certified : bool
        Every time of the motion keeps the limit (the samples exactly, the
        times between them by the bound of the module docstring).
    reason : str
        ``"certified"``, ``"overload"`` (a time where an actuator is over the
        limit), ``"undecided"`` (no proof on an interval shorter than the
        smallest step) or ``"assembly"``.
    min_sample_margin : float
        Least force margin at the motion's samples (force unit).
    min_lower_bound : float
        Least proved margin between the evaluated times (force unit; ``-inf``
        when not certified).
    worst_time : float
        When the margin is least among the evaluated times (s).
    evaluations : int
        Configurations evaluated between the samples.
    message : str
        Which actuator, when and by how much, for a motion that is not
        certified; empty otherwise.
    """

    certified: bool
    reason: str
    min_sample_margin: float
    min_lower_bound: float
    worst_time: float
    evaluations: int
    message: str

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        lb = self.min_lower_bound
        return {
            "certified": self.certified,
            "reason": self.reason,
            "min_sample_margin": self.min_sample_margin,
            "min_lower_bound": lb if np.isfinite(lb) else None,
            "worst_time_s": self.worst_time,
            "evaluations": self.evaluations,
            "message": self.message,
        }


def certify_forces(
    scene: Scene,
    t: np.ndarray,
    actuators: np.ndarray,
    velocities: np.ndarray,
    evaluate: PositionsAndRates | None,
    margins: np.ndarray,
    limits: MotionLimits,
    *,
    safety: float = 1.5,
    speed_ratio: float = 1.25,
    max_evaluations: int = 20_000,
) -> ForceCheck:
    """Check the force limit at every sample of a timed motion and between them.

    Parameters
    ----------
    scene : Scene
        With ``[loads] actuator_force_max``.
    t : array, shape (k,)
        Sample times (s), increasing.
    actuators, velocities : array, shape (k, n, 3)
        Actuator lengths and rates at the samples.
    evaluate : callable or None
        ``times -> (positions, velocities)`` of the motion's continuous form,
        for the times between samples; None: the samples alone are judged.
    margins : array, shape (k,)
        The samples' force margins (:func:`sample_force_margins`).
    limits : MotionLimits
        The velocity and acceleration limits the motion keeps.
    safety, speed_ratio : float
        The bound's factors (module docstring).
    max_evaluations : int
        Give up (``"undecided"``) after this many configurations.

    Returns
    -------
    ForceCheck
    """
    limit = force_limit(scene)
    if limit is None:
        raise ValueError("certify_forces needs a scene with [loads] actuator_force_max")
    tol = FORCE_TOL * limit
    t = np.asarray(t, dtype=float)
    m = np.asarray(margins, dtype=float)
    k_min = int(np.argmin(m))
    if m[k_min] < -tol:
        msg = f"at t = {t[k_min]:.6g} s {_describe(scene, actuators[k_min])}"
        return ForceCheck(False, "overload", float(m[k_min]), -np.inf, float(t[k_min]), 0, msg)
    if t.size < 2 or evaluate is None:
        low = float(m[k_min])
        return ForceCheck(True, "certified", low, low, float(t[k_min]), 0, "")
    ev = evaluate
    spacing = float(np.diff(t).max())

    def judge(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = ev(times)
        margin = sample_force_margins(scene, pos)
        assert margin is not None
        return margin + tol, force_rates(scene, pos, vel, limits, spacing)

    v = force_rates(scene, actuators, velocities, limits, spacing)
    cert = refine_certificate(
        judge,
        t,
        m + tol,
        v,
        t.size,
        safety=safety,
        speed_ratio=speed_ratio,
        min_step=1e-9 * float(t[-1] - t[0]),
        max_evaluations=max_evaluations,
    )
    margin = cert.sample_margin - tol
    k_min = int(np.argmin(margin))
    worst = float(cert.s[k_min])
    lower = cert.min_lower_bound - tol if cert.certified else -np.inf
    extra = cert.evaluations - t.size
    if cert.certified:
        return ForceCheck(True, "certified", float(m.min()), lower, worst, extra, "")
    if cert.reason == "collision":  # a time between the samples with an overloaded actuator
        pos, _ = ev(np.array([worst]))
        msg = f"at t = {worst:.6g} s (between samples) {_describe(scene, pos[0])}"
        return ForceCheck(False, "overload", float(m.min()), lower, worst, extra, msg)
    j = int(np.argmin(cert.lower_bound))
    msg = (
        f"the force limit is not proved between t = {cert.s[j]:.6g} and {cert.s[j + 1]:.6g} s "
        f"({cert.reason}; least sampled margin {float(margin.min()):.6g})"
    )
    return ForceCheck(False, cert.reason, float(m.min()), lower, float(cert.s[j]), extra, msg)


def force_fields(margins: np.ndarray | None, check: ForceCheck | None) -> dict:
    """``min_force_margin`` and ``force_check`` of a sampled result's JSON; ``{}`` without."""
    if margins is None:
        return {}
    low = float(np.min(margins)) if np.size(margins) else None
    return {"min_force_margin": low, "force_check": None if check is None else check.to_dict()}
