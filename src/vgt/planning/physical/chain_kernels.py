r"""One chain configuration on the compiled kinematics: state, first and second derivatives.

The structured planner's view of ``vgt.kernels.kinematics`` for one
configuration ``(n, 3)`` at a time:

- :func:`chain_state`: :func:`vgt.chain.chain_fk` by Newton alone from given
  face angles (no continuation), followed by :func:`vgt.truss.world_joints`;
  None where Newton misses the assembly branch, so that the caller falls back
  to :func:`~vgt.chain.chain_fk` (continuation, or the
  :class:`~vgt.errors.AssemblyError`);
- :func:`chain_derivatives`: :func:`vgt.module.pose_derivatives` of every module;
- :func:`chain_second`: the module second derivatives that the structured
  SQP's iteration takes (``vgt.kernels.chain_point.point_second``), exact (the
  tests' numpy ``ChainModel.local_second``, tests/support/chain_model_oracle.py,
  takes them by central differences).

The exact second derivatives differentiate the first-order formulas of
``vgt.module.derivatives`` once more (``,a`` is ``d / dl_a``, the
module's own actuator ``a``; ``c_m, s_m`` the cosine and sine of ``theta_m``):

- ``J theta_{,ab} = -(d^2F/dtheta^2)[theta_{,a}, theta_{,b}] + 8 delta_{ka} delta_{kb}``
  (``dF_k/dl_k = -8 l_k``; ``J = dF/dtheta`` is cyclic bidiagonal);
- ``G_{m,ab} = N (-c_m e_m - s_m n0) theta_{m,a} theta_{m,b} + N (-s_m e_m + c_m n0) theta_{m,ab}``;
- ``w_{,ab} = e21_{,ab} x e31 + e21_{,b} x e31_{,a} + e21_{,a} x e31_{,b} + e21 x e31_{,ab}``;
- ``U_{,ab} = (w_{,ab} - U_{,a} (U.w_{,b}) - U_{,b} (U.w_{,a})
  - U (U_{,a}.w_{,b} + U.w_{,ab})) / |w|``;
- ``Ot_{,ab} = 2 d_{,ab} U + 2 d_{,b} U_{,a} + 2 d_{,a} U_{,b} + (2d + s) U_{,ab}``;
- ``omega_{b,a} = 2 U_{,a} x U_{,b} + 2 U x U_{,ab}``; ``H_{,ab} = G_{,ab} + s U_{,ab}``.

The planner's other kernels call the same cores (``_chain_state_core``,
``_chain_derivatives_core``, ``_chain_second_core``, declared in
``kernels/kinematics.pxd``) on its packed geometry ``geom.packed``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ...errors import InputError
from ...geometry import ModuleGeometry
from ...kernels import kinematics as _k

__all__ = ["ChainState", "chain_derivatives", "chain_second", "chain_state"]


class ChainState(NamedTuple):
    """Forward kinematics and every joint of one configuration of ``n`` modules.

    Attributes
    ----------
    theta : array, shape (n, 3)
        Face angles (rad).
    nodes : array, shape (n, 3)
        World top centres ``O_1 .. O_n``.
    rotations : array, shape (n, 3, 3)
        World rotations ``R_1 .. R_n`` of the top frames.
    parent : array, shape (n, 3, 3)
        ``R_0 = I .. R_{n-1}``: the bottom frame of each module.
    points : array, shape (9 n + 3, 3)
        Every joint, in the order of :func:`vgt.truss.world_joints`.
    residual : float
        Largest relative actuator-length error over the modules (as ``ChainPose.residual``).
    """

    theta: np.ndarray
    nodes: np.ndarray
    rotations: np.ndarray
    parent: np.ndarray
    points: np.ndarray
    residual: float


def _chain_array(value: ArrayLike, name: str) -> np.ndarray:
    """A contiguous float64 (n, 3) copy-if-needed of ``value``."""
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise InputError(name, f"array of shape {arr.shape}", "expected shape (n, 3) with n >= 1")
    return arr


def _matching_angles(value: ArrayLike, lengths: np.ndarray, name: str) -> np.ndarray:
    """:func:`_chain_array` of angles of the shape of ``lengths`` (kernels do not check bounds)."""
    angles = _chain_array(value, name)
    if angles.shape != lengths.shape:
        raise InputError(name, f"array of shape {angles.shape}", f"expected {lengths.shape}")
    return angles


def chain_state(
    geom: ModuleGeometry, act: ArrayLike, theta0: ArrayLike | None = None
) -> ChainState | None:
    """Forward kinematics and every joint of one configuration, compiled.

    Parameters
    ----------
    geom : ModuleGeometry
    act : array, shape (n, 3)
        Actuator lengths (length units of ``geom``).
    theta0 : array, shape (n, 3), optional
        Face angles (rad) to start each module's Newton from (non-finite entries
        start at ``arccos(-1/3)``, as the kernels); default the symmetric module of
        the module's mean length, as :func:`vgt.chain.chain_fk`.

    Returns
    -------
    ChainState or None
        None if some module's lengths are not positive or break the triangle
        inequality, or Newton does not reach the assembly branch: use
        :func:`vgt.chain.chain_fk` then (continuation, or the error).

    Raises
    ------
    InputError
        For arrays of the wrong shape.
    """
    lengths = _chain_array(act, "act")
    start = lengths if theta0 is None else _matching_angles(theta0, lengths, "theta0")
    n = lengths.shape[0]
    theta, nodes = np.empty((1, n, 3)), np.empty((1, n, 3))
    rots, parent = np.empty((1, n, 3, 3)), np.empty((1, n, 3, 3))
    points, residual = np.empty((1, 9 * n + 3, 3)), np.empty(1)
    ok = np.empty(1, dtype=np.uint8)
    first = _k.chain_state(
        geom.packed, lengths[None], start[None], theta0 is None, theta, nodes, rots, parent,
        points, residual, ok,
    )  # fmt: skip
    if first >= 0:
        return None
    return ChainState(theta[0], nodes[0], rots[0], parent[0], points[0], float(residual[0]))


def chain_derivatives(
    geom: ModuleGeometry, act: ArrayLike, theta: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every module's pose derivatives w.r.t. its actuators, local frames, compiled.

    The fields ``top, omega, middle, offset`` of :func:`vgt.module.pose_derivatives`.

    Parameters
    ----------
    geom : ModuleGeometry
    act : array, shape (n, 3)
        Actuator lengths.
    theta : array, shape (n, 3)
        The matching face angles (rad), e.g. ``chain_state(...).theta``.

    Returns
    -------
    dtop : array, shape (n, 3, 3)
        ``dOt_i / dl_k`` (coord, k), length per length.
    omega : array, shape (n, 3, 3)
        Top frame's angular velocity per unit actuator rate (coord, k), rad per length.
    dg, dh : array, shape (n, 3, 3, 3)
        ``dG_m / dl_k`` and ``dH_m / dl_k`` (node, coord, k).

    A module whose closure Jacobian or middle plane is degenerate gets NaN.

    Raises
    ------
    InputError
        For arrays of the wrong shape.
    """
    lengths = _chain_array(act, "act")
    angles = _matching_angles(theta, lengths, "theta")
    n = lengths.shape[0]
    dtop, omega, dth, du = (np.empty((n, 3, 3)) for _ in range(4))
    dg, dh = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    _k.derivatives(geom.packed, lengths, angles, dth, dg, dh, du, dtop, omega)
    return dtop, omega, dg, dh


def chain_second(
    geom: ModuleGeometry, act: ArrayLike, theta: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every module's exact second pose derivatives w.r.t. its actuators, local frames, compiled.

    The quantities of ``vgt.kernels.chain_point.point_second`` (the tests' numpy
    ``ChainModel.local_second`` takes them by central differences: its return
    values and the ``d2g``, ``d2h`` it stores), in its axis layout.

    Parameters
    ----------
    geom : ModuleGeometry
    act, theta : array, shape (n, 3)
        Actuator lengths and the matching face angles (rad).

    Returns
    -------
    d2top, domega : array, shape (n, 3, 3, 3)
        ``d^2 Ot_i / dl_a dl_b`` and ``d omega_b / dl_a``, indexed ``(i, a, coord, b)``.
    d2g, d2h : array, shape (n, 3, 3, 3, 3)
        ``d^2 G_m / dl_a dl_b`` and ``d^2 H_m / dl_a dl_b``, ``(i, a, node, coord, b)``.
        NaN for a module whose closure Jacobian or middle plane is degenerate.

    Raises
    ------
    InputError
        For arrays of the wrong shape.
    """
    lengths = _chain_array(act, "act")
    angles = _matching_angles(theta, lengths, "theta")
    n = lengths.shape[0]
    d2top, domega = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    d2g, d2h = np.empty((n, 3, 3, 3, 3)), np.empty((n, 3, 3, 3, 3))
    _k.second(geom.packed, lengths, angles, d2top, domega, d2g, d2h)
    return d2top, domega, d2g, d2h
