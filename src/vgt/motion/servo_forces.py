r"""The servo's force-limit rows: ``|f + (df/dl) dl| <= actuator_force_max`` as velocity dampers.

With ``[loads] actuator_force_max`` (``f_max``) every servo command keeps each
actuator's force ``f = J^T w`` within the limit. Per actuator ``i``, with
``F_i = df_i/dl`` (the exact force Jacobian's row,
``vgt.planning.physical.force_rows.force_jacobian``), the linearised limit
is two one-sided rows

.. math::
    -F_i\, dl \ge -(f_{max} - f_i), \qquad F_i\, dl \ge -(f_{max} + f_i),

given to the servo's QP as rows ``g dl >= -rate(gap)`` with the gaps
``f_max -+ f_i - b`` (``b = buffer f_max``, ``ServoOptions.buffer``) and the
same damper as the clearance rows (``vgt.kernels.servo.tick_problem``):
``rate(gap) <= gap``, so a command that meets its damper rows meets the
linearised limit, and near the limit the approach slows so that the
acceleration bound can follow from tick to tick. A row that every step within
the acceleration bound meets is left out by the kernel, like a far pair.

Only the forces themselves are computed every tick (``J^T w`` from the
Jacobians the chain model already gives); the force Jacobian (the chain's
second derivatives) only on ticks whose least gap is within the servo's
screening distance of a row (``vgt.kernels.servo.screen_distance``, in force
units: the step just taken, the acceleration bound, and :data:`SCREEN` times
the last measured ``|F|_inf`` as the bound on a row's ``|g|_1``). From
farther, every force row is one the kernel would leave out. Every command's
forces are computed anew at it; one whose linearisation let an actuator
beyond the limit (or whose rows the screen left out) is solved again with the
rows, and with what each lost to the second-order terms asked of it (the
servo's ``CORRECTIONS``), as for the clearance.
"""

from __future__ import annotations

import numpy as np

from ..chain import chain_fk
from ..geometry import ModuleGeometry
from ..kernels import servo as ks
from ..loads import FORCE_TOL
from ..scene import Scene

__all__ = ["SCREEN", "ForceRows"]

#: The screen's bound on a force row's ``|g|_1``: this many times the last measured ``|F|_inf``.
SCREEN = 1.5


class ForceRows:
    """The force-limit rows of one servo (module docstring), for a scene with a force limit.

    Parameters
    ----------
    scene : Scene
        With ``[loads] actuator_force_max``.
    buffer : float
        Kept within the limit, times ``actuator_force_max``.
    max_change : float
        The acceleration bound per tick (length unit, ``PAR_MAX_CHANGE``).
    xi : float
        The dampers' rate near the floor (``ServoOptions.xi``).
    """

    def __init__(self, scene: Scene, buffer: float, max_change: float, xi: float) -> None:
        loads = scene.loads
        if loads is None or loads.actuator_force_max is None:
            raise ValueError("ForceRows needs a scene with [loads] actuator_force_max")
        self.geom: ModuleGeometry = scene.module
        self.limit = float(loads.actuator_force_max)
        self.wrench = np.asarray(loads.wrench, dtype=float)
        self.buffer = buffer * self.limit
        self.max_change, self.xi = max_change, xi
        self._norm = np.inf  # |F|_inf last measured: inf until the first, so it is measured

    def forces(self, pt) -> np.ndarray:
        """Actuator forces ``J^T w`` at a chain-model point, shape (3n,)."""
        return pt.tip_jacobian.T @ self.wrench[:3] + pt.omega.T @ self.wrench[3:]

    def jacobian(self, x: np.ndarray, pt) -> np.ndarray:
        """``df/dl`` (3n, 3n) at actuators ``x`` (3n,), the chain model's point ``pt`` there."""
        from ..planning.physical.force_rows import force_jacobian

        act = x.reshape(-1, 3)
        pose = chain_fk(self.geom, act)
        dfdl = force_jacobian(self.geom, act, pose, pt.tip_jacobian, pt.omega, self.wrench)
        self._norm = float(np.abs(dfdl).sum(axis=1).max())
        return dfdl

    def needed(self, forces: np.ndarray, last_step: float) -> bool:
        """A row can bind this tick: the least gap is within the screen (module docstring).

        ``last_step`` is the largest ``|dl|`` of the step just taken (length unit).
        """
        gap = self.limit - self.buffer - float(np.abs(forces).max())
        if not np.isfinite(self._norm):
            return True
        j1 = SCREEN * self._norm
        return gap <= ks.screen_distance(j1 * last_step, last_step, self.max_change, j1, self.xi)

    def rows(self, forces: np.ndarray, dfdl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Damper rows ``(g (2m, m), gap (2m,))``: ``-F``, then ``F`` (module docstring)."""
        return np.ascontiguousarray(np.concatenate([-dfdl, dfdl])), self.gaps(forces)

    def gaps(self, forces: np.ndarray) -> np.ndarray:
        """The rows' gaps at forces (3n,), in the order of :meth:`rows`, shape (2m,)."""
        return np.concatenate([self.limit - forces, self.limit + forces]) - self.buffer

    def kept(self, forces: np.ndarray) -> bool:
        """Every actuator within the limit (to :data:`vgt.loads.FORCE_TOL`)."""
        return float(np.abs(forces).max()) <= self.limit * (1.0 + FORCE_TOL)

    def margin(self, forces: np.ndarray) -> float:
        """``f_max - max |f|`` (force unit)."""
        return self.limit - float(np.abs(forces).max())
