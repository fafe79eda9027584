"""Detour scenes and a known clear family of configurations for the trajectory tests.

``detour_scene`` puts one sphere on the straight move of the paper's arm from
mid-stroke to ``GOAL``; ``bump`` is a smooth actuator curve between the same
two configurations that bends module 1 away from it (its clearance is checked
by the tests with the truss oracle, so a failure to follow it is the planner's).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import vgt

__all__ = ["GOAL", "bump", "detour_scene"]

GOAL = np.array([[520.0, 640, 640], [520, 640, 640], [579.1, 579.1, 579.1]])


def bump(scene, s) -> np.ndarray:
    """Configurations (k, n, 3) at ``s`` (k,) in [0, 1]: the straight move, module 1 bent."""
    start = scene.start_actuators
    s = np.asarray(s, float)[:, None, None]
    w = np.zeros_like(start)
    w[0] = [40.0, -20.0, -20.0]
    return start + s * (GOAL - start) + np.sin(np.pi * s) * w


def detour_scene(offset=(100.0, 0.0, 0.0), radius: float = 60.0):
    """The paper's arm (clearance 5, member radius 10) and a sphere near the middle of the
    straight move's tip path, at ``offset`` from it."""
    sc0 = vgt.paper_example()
    mid_tip = vgt.fk(sc0, 0.5 * (sc0.start_actuators + GOAL)).tip
    sphere = vgt.Sphere(mid_tip + np.asarray(offset, dtype=float), radius)
    planner = replace(sc0.planner, clearance=5.0, member_radius=10.0)
    return replace(sc0, obstacles=(sphere,), planner=planner)
