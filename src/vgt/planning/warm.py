"""Import what a plan imports, up front (the planners' kernels are compiled at install).

The top of the planning layer: it plans through ``vgt.planning.api.plan`` (what
:func:`vgt.plan` calls), and nothing else in :mod:`vgt.planning` imports it. The
map engine (:mod:`vgt.maps`) runs it in the client and on every worker.
"""

from __future__ import annotations

import time

__all__ = ["warm_up"]


def warm_up() -> float:
    """One small physical plan, before the timed work.

    Every planner kernel is Cython (``vgt.kernels``, compiled when the package
    is installed), so nothing is compiled here: the plan imports the search,
    SciPy's optimisers and the QP solvers (about 0.1-0.3 s on a 2-core machine),
    so that the first timed plan (or a map worker's first plan) pays none of
    that. (Touching the off-fast-path kernels too saves nothing measurable:
    they are compiled at install.)

    Returns
    -------
    float
        Seconds taken.
    """
    import numpy as np

    from ..obstacles import Box, Capsule, Sphere
    from ..scene import Scene, paper_example
    from .api import plan

    t0 = time.perf_counter()
    paper = paper_example()
    # a sphere on the straight path (contact: every term of the SQP), the other shapes near it
    obstacles = (
        Sphere(np.array([800.0, 0.0, 0.0]), 120.0),
        Capsule(np.array([1200.0, 400.0, -300.0]), np.array([1200.0, 400.0, 300.0]), 40.0),
        Box(np.array([1600.0, -450.0, 0.0]), np.array([60.0, 60.0, 60.0])),
    )
    scene = Scene(paper.module, paper.n_modules, obstacles=obstacles)
    target = np.array([2300.0, 100.0, 100.0])
    plan(scene, target)
    return time.perf_counter() - t0
