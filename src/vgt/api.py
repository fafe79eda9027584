"""Scene-level entry points: ``fk``, ``ik``, ``plan``, ``track`` and ``servo``."""

from __future__ import annotations

import functools
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_array
from .chain import ChainPose, chain_fk, chain_ik
from .errors import InputError
from .scene import Scene

if TYPE_CHECKING:
    from .motion.servo import Servo, ServoOptions
    from .motion.trajectory import Trajectory
    from .planning.options import DefaultOptions, PaperOptions
    from .planning.result import PlanResult

__all__ = ["fk", "ik", "plan", "servo", "track"]


def _check_n(scene: Scene, arr: np.ndarray, name: str) -> None:
    if arr.ndim < 2 or arr.shape[-2] != scene.n_modules:
        raise InputError(
            name, f"array of shape {arr.shape}", f"expected shape (..., {scene.n_modules}, 3)"
        )


def fk(scene: Scene, actuators: ArrayLike) -> ChainPose:
    """Forward kinematics of the scene's chain.

    Parameters
    ----------
    scene : Scene
    actuators : array, shape (..., n, 3)
        Actuator lengths ``(l1, l2, l3)`` per module.

    Returns
    -------
    ChainPose
        ``.nodes`` (..., n, 3), ``.rotations`` (..., n, 3, 3), ``.tip`` (..., 3).
    """
    act = check_array(actuators, "actuators", (3,))
    _check_n(scene, act, "actuators")
    return chain_fk(scene.module, act)


def ik(scene: Scene, nodes: ArrayLike) -> np.ndarray:
    """Inverse kinematics of the scene's chain from node positions.

    Parameters
    ----------
    scene : Scene
    nodes : array, shape (..., n, 3)
        World positions of the top centres ``O_1 .. O_n``.

    Returns
    -------
    actuators : array, shape (..., n, 3)
    """
    arr = check_array(nodes, "nodes", (3,))
    _check_n(scene, arr, "nodes")
    return chain_ik(scene.module, arr)


def plan(
    scene: Scene,
    target: ArrayLike,
    method: str = "default",
    options: DefaultOptions | PaperOptions | None = None,
    **legacy_options: Any,
) -> PlanResult:
    """Plan a configuration whose tip reaches ``target``: the one way to plan a scene.

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
        Requested tip position, world frame (scene length unit).
    method : {"default", "paper"}
        ``"default"``: the physically valid planner (real stroke, every member
        clear); ``"paper"``: the paper's problem (17), its rod model.
    options : DefaultOptions or PaperOptions, optional
        The method's options (:class:`~vgt.planning.DefaultOptions` for
        ``"default"``, :class:`~vgt.planning.PaperOptions` for ``"paper"``);
        default: every field's default.
    **legacy_options
        The same fields by keyword, e.g. ``vgt.plan(scene, t, solver="slsqp")``
        or ``vgt.plan(scene, t, method="paper", solver="fast")``; they
        override ``options``' fields.

    Returns
    -------
    PlanResult
        ``success`` only for a plan that passed the method's checks;
        ``status``, ``termination`` and ``verdict`` say what happened
        (``vgt.planning.result``).

    Raises
    ------
    InputError
        An unknown method, a bad target, an option the method does not have,
        an option of the other solver, or a bad value (naming it).
    """
    return _planning_api().plan(scene, target, method, options, **legacy_options)


@functools.cache
def _planning_api() -> ModuleType:
    """The module :mod:`vgt.planning.api`, imported on first use and cached.

    It loads scipy, which ``import vgt`` does not; the cache spares each plan an
    ``import`` statement (about 2 us).
    """
    from .planning import api

    return api


def track(scene: Scene, path: ArrayLike, **options: Any) -> Trajectory:
    """Move the tip along a polyline, the arm clear of the obstacles, within the limits.

    Parameters
    ----------
    scene : Scene
        The trajectory starts at ``scene.start_actuators`` (``[planner] start``).
    path : array_like, shape (k, 3) or (k, 6)
        Polyline vertices (world frame), optionally with an end-plate normal per vertex.
    **options
        ``tolerance`` (default 0.1), ``speed``, ``rate_hz``, ``limits``,
        ``options``: see :func:`vgt.motion.tracking.track`.

    Returns
    -------
    Trajectory
        ``success``, ``status``, ``message``, ``t`` (m,), ``actuators`` (m, n, 3),
        ``tip`` (m, 3), ``tip_error`` (m,), ``write_csv``/``write_json``; on a
        failure ``info["failure"]`` has the arc length and the reason.
    """
    from .motion.tracking import track as _track

    return _track(scene, path, **options)


def servo(
    scene: Scene,
    start: ArrayLike | None = None,
    rate_hz: float = 500.0,
    options: ServoOptions | None = None,
) -> Servo:
    """A real-time servo: ``servo.step(tip, normal=None)`` gives the next command, once per tick.

    Each tick solves one small QP in the actuator step (tip and normal
    tracking, least squares with damping) within the stroke, the velocity
    and acceleration limits of ``[motion]`` per tick, and velocity dampers
    that keep every member clear of the obstacles
    (:mod:`vgt.motion.servo`).

    Parameters
    ----------
    scene : Scene
    start : array_like, shape (n, 3), optional
        Start actuator lengths (default ``[planner] start``, mid-stroke without it);
        within the stroke and clear.
    rate_hz : float
        Ticks per second (> 0).
    options : ServoOptions, optional
        Gains and margins (:class:`vgt.motion.servo.ServoOptions`).

    Returns
    -------
    Servo
        ``.step(tip, normal=None)`` returns a ``ServoCommand``: ``.actuators``
        (n, 3) and ``.status`` (``"tracking"``, ``"settled"``, ``"blocked"``
        or ``"limit"``), with the commanded ``tip``, ``nodes``, ``tip_error``
        and ``clearance``.

    Raises
    ------
    InputError
        A bad rate or start (naming it).
    """
    from .motion.servo import Servo as _Servo

    return _Servo(scene, start, rate_hz, options)
