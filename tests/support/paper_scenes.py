"""Scenes of the paper's arm with start nodes inside spheres (tests and benchmarks).

Shared by ``tests/test_paper_elastic.py`` and ``benchmarks/bench_paper_elastic.py``.
"""

from __future__ import annotations

import numpy as np

from vgt.planning import PaperProblem
from vgt.planning.paper.data import PAPER_TARGETS

#: The scene's start (``PaperProblem``'s default, as ``vgt plan`` uses): straight, rods at
#: mid-range 795, nodes (795 i, 0, 0).
SCENE_X0 = (np.arange(1, 4)[:, None] * np.array([795.0, 0.0, 0.0])).ravel()

SCENE = """
[module]
batten = 475.0
longeron = 475.0
joint_offset = 82.0
actuator_min = 493.0156550976865
actuator_max = 665.2069674438327
[chain]
modules = 3
[paper]
rod_min = 740.0
rod_max = 850.0
weights = 0.01
[[obstacles]]
type = "sphere"
center = [{cx}, {cy}, {cz}]
radius = {r}
"""


def off_axis_starts(target, rng, k=8):
    """SLSQP starts: the straight chain towards ``target`` (rods 795) plus noise (mm)."""
    u = np.asarray(target, float) / np.linalg.norm(target)
    base = (np.arange(1, 4)[:, None] * 795.0 * u).ravel()
    return [base + rng.normal(scale=100.0, size=9) for _ in range(k)]


def random_scene(rng):
    """A Table 2 target and one or two spheres, each covering a node of SCENE_X0."""
    target = PAPER_TARGETS[rng.integers(len(PAPER_TARGETS))]
    nodes = SCENE_X0.reshape(3, 3)
    spheres = []
    for _ in range(rng.integers(1, 3)):
        radius = rng.uniform(60.0, 300.0)
        offset = rng.normal(size=3)
        offset *= rng.uniform(0.0, 0.8) ** 3 * radius / np.linalg.norm(offset)  # often central
        spheres.append((nodes[rng.integers(3)] + offset, radius))
    return PaperProblem.paper_example(target, spheres=spheres, x0=SCENE_X0)
