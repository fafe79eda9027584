"""The record of the physical check's measurements.

:func:`vgt.planning.physical.check.check_state` fills it; it lives in the
core layer, below the planners, for whatever measures a configuration.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["CheckState"]


class CheckState(NamedTuple):
    """Everything the physical check measures at one configuration of ``n`` modules.

    ``m`` members (:func:`vgt.truss.member_table` order), ``k`` obstacles; lengths
    in the geometry's unit.

    Attributes
    ----------
    nodes : array, shape (n, 3)
        World top centres ``O_1 .. O_n``.
    normal : array, shape (3,)
        End-plate normal ``R_n[:, 0]``.
    tip_error : float
        ``|O_n - target|``.
    margin : array, shape (n, 3)
        ``min(l - actuator_min, actuator_max - l)``.
    min_margin : float
        Smallest entry of ``margin``.
    worst_actuator : int
        Row-major index of that entry.
    clearance : array, shape (k, m)
        Signed distance of member ``e`` to obstacle ``b``, minus the member radius.
    member_clearance : array, shape (m,)
        Per member, the smallest over the obstacles (``+inf`` without obstacles).
    obstacle_clearance : array, shape (k,)
        Per obstacle, the smallest over the members.
    min_clearance : float
        Smallest member clearance (``+inf`` without obstacles or members).
    worst_pair : int
        Row-major index into ``clearance`` of that entry (-1 without pairs).
    residual : float
        Largest relative actuator-length error of the kinematics.
    min_self_clearance : float
        Smallest surface distance between members of modules two or more apart
        (``+inf`` with fewer than three modules' worth of members).
    worst_self_pair : (int, int)
        Its two members (``-1, -1`` without such pairs).
    min_adjacent_clearance : float
        Smallest surface distance between members of adjacent modules that
        share no joint (``vgt.kernels.self_clearance.self_minimum`` with
        ``gap=1``; ``+inf`` without such pairs).
    worst_adjacent_pair : (int, int)
        Its two members (``-1, -1`` without such pairs).
    """

    nodes: np.ndarray
    normal: np.ndarray
    tip_error: float
    margin: np.ndarray
    min_margin: float
    worst_actuator: int
    clearance: np.ndarray
    member_clearance: np.ndarray
    obstacle_clearance: np.ndarray
    min_clearance: float
    worst_pair: int
    residual: float
    min_self_clearance: float
    worst_self_pair: tuple[int, int]
    min_adjacent_clearance: float = float("inf")
    worst_adjacent_pair: tuple[int, int] = (-1, -1)
