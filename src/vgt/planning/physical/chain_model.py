"""The structured physical planner's chain: its index arrays and its evaluated points.

The model itself is :class:`~vgt.planning.physical.compiled_model.CompiledChainModel`
(the kernels of :mod:`vgt.kernels`); its formulas are derived in the docstring of the
tests' numpy oracle of it, tests/support/chain_model_oracle.py. Here: the
obstacles' bounding spheres (:func:`obstacle_bounding_spheres`), the chain's
index arrays (:func:`chain_structure`) and a point of the model (:class:`ChainPoint`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...obstacles import Box, Capsule, Sphere
from ...truss import joint_levels, member_table

__all__ = ["ChainPoint", "chain_structure", "obstacle_bounding_spheres"]


def obstacle_bounding_spheres(obstacles) -> tuple[np.ndarray, np.ndarray]:
    """Centre (k, 3) and radius (k,) of a sphere holding each obstacle."""
    centres, radii = [], []
    for ob in obstacles:
        if isinstance(ob, Sphere):
            centres.append(ob.center)
            radii.append(ob.radius)
        elif isinstance(ob, Capsule):
            centres.append(0.5 * (ob.a + ob.b))
            radii.append(0.5 * float(np.linalg.norm(ob.b - ob.a)) + ob.radius)
        elif isinstance(ob, Box):
            centres.append(ob.center)
            radii.append(float(np.linalg.norm(ob.half_extents)))
        else:  # a shape without a bound: never screened out
            centres.append(np.zeros(3))
            radii.append(np.inf)
    return np.array(centres).reshape(-1, 3), np.array(radii, dtype=float)


@functools.lru_cache(maxsize=64)
def chain_structure(n: int, with_offset: bool) -> tuple[np.ndarray, ...]:
    """The index arrays of an ``n``-module chain, shared by its models (never written).

    Returns ``(member_index (m, 2), member_module (m,), level (9n+3,), local
    (9n+3,))``, all int64 and C-contiguous: the moving members' joint indices
    and modules (:func:`vgt.truss.member_table`), and per joint ``level`` and ``local``
    (:func:`vgt.truss.joint_levels`). Cached:
    the same for every scene of that length, and a model is built per plan.
    """
    table = member_table(n, with_offset)
    moving = table.module >= 0
    c = np.ascontiguousarray
    member_index = c(np.asarray(table.ends)[moving], dtype=np.int64)
    member_module = c(np.asarray(table.module)[moving], dtype=np.int64)
    return member_index, member_module, *joint_levels(n)


@dataclass
class ChainPoint:
    """Values and first derivatives at one configuration (length units, actuators ``x``).

    Attributes
    ----------
    x : array, shape (3n,)
    nodes : array, shape (n, 3)
    tip : array, shape (3,)
    tip_jacobian : array, shape (3, 3n)
    normal : array, shape (3,)
    normal_jacobian : array, shape (3, 3n)
    omega : array, shape (3, 3n)
        World angular velocity of frame ``j`` per unit rate of its actuators (column ``3j+k``).
    pairs : array of int, shape (r, 2)
        ``(obstacle, member)`` of the screened-in pairs (member index into the moving members).
    clearance : array, shape (r,)
        ``d - member_radius`` of those pairs.
    clearance_jacobian : array, shape (r, 3n)
    chords : array, shape (n, 3)
        Each module's top centre in its own base frame (``Ot_i``).
    chord_jacobian : array, shape (n, 3, 3)
        ``d Ot_i / d l_i`` (column k: actuator k), local frame.
    complete : bool
        False for a values-only point: its Jacobians are shared read-only
        zeros until the model's ``complete`` fills them in.
    pose : ChainPose or None
        The forward kinematics (the compiled model keeps it only where
        :func:`~vgt.chain.chain_fk` solved the pose with continuation).
    kernel_values : tuple or None
        The compiled model's values tuple of these arrays
        (:mod:`vgt.kernels.chain_point`); None on the tests' numpy model.
    """

    x: np.ndarray
    nodes: np.ndarray
    tip: np.ndarray
    tip_jacobian: np.ndarray
    normal: np.ndarray
    normal_jacobian: np.ndarray
    omega: np.ndarray
    pairs: np.ndarray
    clearance: np.ndarray
    clearance_jacobian: np.ndarray
    chords: np.ndarray
    chord_jacobian: np.ndarray
    angles: np.ndarray
    parent: np.ndarray
    local_omega: np.ndarray
    # filled by the model as they are needed (None until then)
    pose: Any = None
    points: Any = None
    pair_ga: Any = None
    pair_gb: Any = None
    dg: Any = None
    dh: Any = None
    d2g: Any = None
    d2h: Any = None
    w_pos: Any = None  # world rates of the module frames (compiled model only)
    w_rot: Any = None
    complete: bool = True  # False: values only, Jacobians zero (model.complete)
    kernel_values: Any = None
