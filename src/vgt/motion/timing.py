"""Time parameterisation of straight moves in actuator space with Ruckig.

Each straight move between two waypoints is one rest-to-rest Ruckig trajectory
(``Synchronization.Phase``): every actuator follows the same normalised jerk-
limited profile scaled to its own distance, so the configuration stays on the
straight line in actuator space and all actuators start and stop together.
The community Ruckig has no intermediate waypoints, so the arm stops at each
waypoint. For a rest-to-rest move with equal limits per actuator, phase
synchronisation is always possible and the duration equals the 1-DOF time-
optimal duration of the actuator with the longest move
(:func:`time_optimal_duration`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PlanningError
from ..scene import MotionLimits

__all__ = ["StraightMove", "time_optimal_duration"]


def time_optimal_duration(distance: float, v_max: float, a_max: float, j_max: float) -> float:
    """Shortest rest-to-rest duration of one axis with velocity, acceleration and jerk limits.

    The closed-form bound against which the Ruckig durations are compared: a
    symmetric profile that accelerates to a peak speed ``v_p <= v_max`` and
    back. Reaching speed ``v`` from rest takes ``T(v) = 2 sqrt(v / j)`` if
    ``v <= a^2 / j`` and ``v / a + a / j`` otherwise, covering ``v T(v) / 2``.

    Parameters
    ----------
    distance : float
        ``|goal - start|`` (length unit).
    v_max, a_max, j_max : float
        Limits (length unit per s, s^2, s^3), all ``> 0``.

    Returns
    -------
    duration : float
        Seconds.
    """
    d = abs(float(distance))
    if d == 0:
        return 0.0

    def t_acc(v: float) -> float:
        return (
            2.0 * math.sqrt(v / j_max) if v <= a_max * a_max / j_max else v / a_max + a_max / j_max
        )

    ta = t_acc(v_max)
    if d >= v_max * ta:  # cruise at v_max
        return 2.0 * ta + (d - v_max * ta) / v_max
    lo, hi = 0.0, v_max
    for _ in range(200):  # distance v T(v) is increasing in v
        mid = 0.5 * (lo + hi)
        if mid * t_acc(mid) < d:
            lo = mid
        else:
            hi = mid
    return 2.0 * t_acc(0.5 * (lo + hi))


class StraightMove:
    """One rest-to-rest, phase-synchronised Ruckig trajectory between two configurations.

    Parameters
    ----------
    start, goal : array, shape (n, 3)
        Actuator lengths (length unit).
    limits : MotionLimits
        Per-actuator limits.

    Attributes
    ----------
    start, goal : array, shape (n, 3)
    duration : float
        Seconds.
    max_jerk_used : float
        Largest ``|jerk|`` of any actuator in the Ruckig profiles (length unit per s^3).
    """

    def __init__(self, start, goal, limits: MotionLimits):
        import ruckig  # optional extra "motion"

        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.shape = self.start.shape
        dofs = self.start.size
        self._dofs = dofs
        if np.array_equal(self.start, self.goal):
            self._traj = None
            self.duration = 0.0
            self.max_jerk_used = 0.0
            return
        inp = ruckig.InputParameter(dofs)
        inp.current_position = self.start.ravel().tolist()
        inp.current_velocity = [0.0] * dofs
        inp.current_acceleration = [0.0] * dofs
        inp.target_position = self.goal.ravel().tolist()
        inp.target_velocity = [0.0] * dofs
        inp.target_acceleration = [0.0] * dofs
        inp.max_velocity = [limits.max_velocity] * dofs
        inp.max_acceleration = [limits.max_acceleration] * dofs
        inp.max_jerk = [limits.max_jerk] * dofs
        inp.synchronization = ruckig.Synchronization.Phase
        traj = ruckig.Trajectory(dofs)
        try:
            result = ruckig.Ruckig(dofs).calculate(inp, traj)
        except RuntimeError as err:  # ruckig raises on invalid input
            raise PlanningError(f"Ruckig failed: {err}") from err
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise PlanningError(f"Ruckig failed with {result}")
        self._traj = traj
        self.duration = float(traj.duration)
        self.max_jerk_used = max(
            (abs(j) for section in traj.profiles for p in section for j in p.j), default=0.0
        )

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations at times ``t`` (k,) in ``[0, duration]``.

        Returns three arrays of shape (k, n, 3); the last sample at ``t >=
        duration`` is exactly ``goal`` with zero velocity and acceleration.
        """
        t = np.asarray(t, dtype=float)
        k = t.size
        pos = np.empty((k, self._dofs))
        vel = np.zeros((k, self._dofs))
        acc = np.zeros((k, self._dofs))
        for i, ti in enumerate(t):
            if self._traj is None or ti >= self.duration:
                pos[i] = self.goal.ravel()
            elif ti <= 0:
                pos[i] = self.start.ravel()
            else:
                p, v, a = self._traj.at_time(float(ti))
                pos[i], vel[i], acc[i] = p, v, a
        shape = (k, *self.shape)
        return pos.reshape(shape), vel.reshape(shape), acc.reshape(shape)
