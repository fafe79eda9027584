"""Sampling-based detours: OMPL's RRT-Connect in actuator space, then shortcutting.

Used where the compiled search (:func:`~vgt.motion.detour.find_detour`)
finds nothing. The state space is the box of strokes (``3 n`` lengths); a
state is valid when its margin is ``>= 0``, and a motion between two states is
valid when its straight move passes the continuous check: by default the
compiled ones of ``vgt.kernels.detour`` (the same numbers as
:func:`~vgt.motion.clearance.margin` and
:func:`~vgt.motion.clearance.certify_segment`, which ``validator="numpy"``
uses). OMPL's planner and its path simplifier (shortcutting, vertex
reduction) both use that validator, so every edge they return is certified.
The C2 smoothing of the resulting polyline is
:func:`~vgt.motion.smooth.fit_clear_spline`.

Needs the optional extra ``motion`` (``ompl``).
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from ..errors import InputError
from ..scene import Scene
from .clearance import certify_segment, margin
from .detour import compiled_checker, edge_certificate
from .path import PathResult

__all__ = ["sample_path"]

_SEEDED: list[int] = []  # OMPL takes one seed per process, before its first draw


def _space(scene: Scene, dim: int):
    import ompl.base as ob  # optional extra "motion"

    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    lo, hi = scene.module.stroke
    bounds.setLow(float(lo))
    bounds.setHigh(float(hi))
    space.setBounds(bounds)
    return space


def sample_path(
    scene: Scene,
    start,
    goal,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    simplify: bool = True,
    validator: str = "compiled",
) -> PathResult:
    """A certified polyline from ``start`` to ``goal`` found by RRT-Connect.

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Clear, in-stroke actuator lengths (length unit).
    time_limit : float
        Planning time limit (s).
    seed : int
        OMPL's random seed; OMPL takes it once per process (the first call's), later
        calls continue its stream.
    simplify : bool
        Shortcut and reduce the path with OMPL's simplifier (same validator).
    validator : {"compiled", "numpy"}
        The state and motion checks: ``vgt.kernels.detour``'s, or
        :func:`~vgt.motion.clearance.margin` and
        :func:`~vgt.motion.clearance.certify_segment`.

    Returns
    -------
    PathResult
        ``method="rrt_connect"``; ``success`` False when OMPL found no exact solution.
    """
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    if validator not in ("compiled", "numpy"):
        raise InputError("validator", validator, 'expected "compiled" or "numpy"')
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    if not _SEEDED:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL rejects 0
        _SEEDED.append(int(seed))
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    shape, dim = start.shape, start.size
    space = _space(scene, dim)
    si = ob.SpaceInformation(space)

    def config(state) -> np.ndarray:
        return np.asarray(state[0:dim], dtype=float).reshape(shape)

    if validator == "compiled":
        checker = compiled_checker(scene)

        def valid(state) -> bool:
            return bool(checker.margins(config(state)[None])[0] >= 0)  # NaN: no assembly

        def clear(qa, qb) -> bool:
            return bool(edge_certificate(checker, qa, qb).certified)
    else:

        def valid(state) -> bool:
            try:
                return bool(margin(scene, config(state)) >= 0)
            except ValueError:  # does not assemble
                return False

        def clear(qa, qb) -> bool:
            return bool(certify_segment(scene, qa, qb).certified)

    class _Certified(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):
            return clear(config(s1), config(s2))

    si.setStateValidityChecker(valid)
    validator = _Certified(si)
    si.setMotionValidator(validator)
    si.setup()
    setup = og.SimpleSetup(si)
    a, b = space.allocState(), space.allocState()
    for state, q in ((a, start), (b, goal)):
        for i, x in enumerate(q.ravel()):
            state[i] = float(x)
    setup.setStartAndGoalStates(a, b)
    setup.setPlanner(og.RRTConnect(si))
    t0 = time.perf_counter()
    status = setup.solve(float(time_limit))
    exact = setup.haveExactSolutionPath()
    if not exact:
        msg = f"RRT-Connect found no clear path in {time_limit:g} s ({status.asString()})"
        return PathResult(np.stack([start, goal]), [], False, "none", msg, 0, [msg])
    if simplify:
        setup.simplifySolution()
    sol = setup.getSolutionPath()
    wp = np.stack([config(sol.getState(i)) for i in range(sol.getStateCount())])
    wp[0], wp[-1] = start, goal
    keep = np.concatenate([[True], np.abs(np.diff(wp, axis=0)).reshape(len(wp) - 1, -1).max(1) > 0])
    wp = wp[keep]
    certs = [
        edge_certificate(checker, p, q) if validator == "compiled" else certify_segment(scene, p, q)
        for p, q in itertools.pairwise(wp)
    ]
    ok = all(c.certified for c in certs)
    msg = (
        f"RRT-Connect path over {len(wp) - 2} waypoint(s) in {time.perf_counter() - t0:.2f} s"
        + (", shortcut" if simplify else "")
        + ("; every edge passes the continuous check" if ok else "; an edge failed the re-check")
    )
    return PathResult(wp, certs, ok, "rrt_connect" if ok else "none", msg, 0, [msg])
