"""The physical check's measurements in numpy only: the oracle of the compiled check.

The library's former numpy check (``check_reference``), rebuilt on the other
oracles of tests/support: forward kinematics and joints by
:mod:`tests.support.chain_oracle` (its own Newton and continuation), member
segments by :func:`vgt.truss.member_table`'s ends, distances by
:mod:`tests.support.distance_oracle`, the arm against itself by
:mod:`tests.support.self_oracle`, minima and margins by numpy. Only the
verdict (``_physical_check``, the same rule for any measurements) is the
library's.
"""

from __future__ import annotations

import numpy as np

from vgt._check_state import CheckState
from vgt.planning.physical.check import CHECK_TOL, PhysicalCheck, _physical_check
from vgt.scene import Scene
from vgt.truss import member_table

from . import chain_oracle, self_oracle
from . import distance_oracle as dist_oracle


def check_state(scene: Scene, target, actuators) -> CheckState | None:
    """The measurements of one configuration, or None if the oracle's kinematics fails."""
    geom = scene.module
    act = np.asarray(actuators, dtype=float).reshape(scene.n_modules, 3)
    target = np.asarray(target, dtype=float)
    nodes, rots, angles, residual, ok = chain_oracle.chain_fk(geom, act)
    if not np.all(ok):
        return None
    points, _ = chain_oracle.world_joints(geom, nodes, rots, angles)
    table = member_table(scene.n_modules, geom.joint_offset > 0)
    ends = table.ends
    seg = points[ends]
    if scene.obstacles:
        d, _, _ = dist_oracle.distances(scene.obstacles, seg[:, 0], seg[:, 1])
        clear = d - scene.planner.member_radius  # (k, m)
        per_member = clear.min(axis=0)
        per_obstacle = clear.min(axis=1)
        worst_pair = int(np.argmin(clear))
    else:
        clear = np.zeros((0, seg.shape[0]))
        per_member = np.full(seg.shape[0], np.inf)
        per_obstacle = np.zeros(0)
        worst_pair = -1
    min_clear = float(per_member.min()) if per_member.size else np.inf
    margin = np.minimum(act - geom.actuator_min, geom.actuator_max - act)
    return CheckState(
        nodes,
        rots[-1][:, 0],
        float(np.linalg.norm(nodes[-1] - target)),
        margin,
        float(margin.min()),
        int(np.argmin(margin)),
        clear,
        per_member,
        per_obstacle,
        min_clear,
        worst_pair,
        float(np.max(residual)),
        *self_oracle.self_minimum(points, ends, table.module, scene.planner.member_radius),
        *self_oracle.self_minimum(points, ends, table.module, scene.planner.member_radius, 1),
    )


def check_reference(
    scene: Scene, target, actuators, *, check_tip: bool = True, tol: float = CHECK_TOL
) -> PhysicalCheck | None:
    """``check_configuration`` on the oracle's measurements, or None where its kinematics fails."""
    act = np.asarray(actuators, dtype=float).reshape(scene.n_modules, 3)
    state = check_state(scene, target, act)
    if state is None:
        return None
    labels = member_table(scene.n_modules, scene.module.joint_offset > 0).label
    return _physical_check(scene, act, state, labels, check_tip, tol)
