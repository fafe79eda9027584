"""Actuator forces by virtual work on the truss oracle (a truss solved from member lengths alone).

``f_k = w . d(tip twist) / d l_k`` by central differences of the oracle's tip
position and end-plate rotation: no code of ``vgt.loads`` or ``vgt.chain``.
"""

from __future__ import annotations

import numpy as np

from tests.support.truss_oracle import solve_truss_chain


def oracle_forces(scene, act: np.ndarray, h: float = 1e-3) -> np.ndarray:
    """``f = J^T w`` of one configuration (n, 3) under ``scene.loads``, shape (n, 3)."""
    g = scene.module
    wrench = np.concatenate([scene.loads.tip_force, scene.loads.tip_moment])
    act = np.asarray(act, dtype=float)
    out = np.empty(act.size)
    for c in range(act.size):
        step = np.zeros(act.size)
        step[c] = h
        p = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act + step.reshape(act.shape))
        m = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act - step.reshape(act.shape))
        turn = p.rotations[-1] @ m.rotations[-1].T
        omega = 0.5 * np.array(
            [turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0], turn[1, 0] - turn[0, 1]]
        )
        twist = np.concatenate([p.nodes[-1] - m.nodes[-1], omega]) / (2 * h)
        out[c] = wrench @ twist
    return out.reshape(act.shape)


def oracle_margin(scene, act: np.ndarray) -> float:
    """``actuator_force_max - max |f|`` of one configuration by :func:`oracle_forces`."""
    return float(scene.loads.actuator_force_max - np.abs(oracle_forces(scene, act)).max())
