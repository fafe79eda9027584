r"""Detours for a motion that does not stop: a compiled search, certified edge by edge.

A motion that never stops cruises along its path, so its duration is about
the path's length in the max-norm of actuator space divided by the velocity
limit. The detour is a polyline ``start, w_1, ..., w_K, goal`` found by the
compiled search of :mod:`vgt.kernels.detour` (:meth:`~vgt.kernels.detour.Checker.plan`):

1. **RRT-Connect** in the box of strokes (seeded: deterministic for a seed),
   every tree edge certified by the continuous check of
   :func:`vgt.motion.clearance.certify_segment` (the same bound, compiled),
   its margins taken less a small buffer so that the C2 curve fitted later
   has room;
2. **shortcuts** between random points of the path, kept when the max-norm
   length drops and the new edge is certified, then **vertex removal**;
3. **pulls**: each vertex moves towards the closest point that adds nothing
   to the max-norm length of its two edges, by halving steps, each move kept
   only with both new edges certified.

Every edge of the result is then certified again with no buffer and the
defaults of :func:`~vgt.motion.clearance.certify_segment` (the compiled
certificate gives its breakpoints, margins and speeds); a polyline with an
edge that fails is not a result. With ``score`` (the smooth planner's
duration of the fitted, timed curve), up to ``tries`` seeds are searched
while the best score is over ``good_enough``, and the best is kept.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Callable

import numpy as np

from ..distance import pack_obstacles
from ..errors import InputError
from ..kernels import detour as kdetour
from ..kernels.distance import PARAM_SIZE
from ..planning.physical.chain_model import obstacle_bounding_spheres
from ..scene import Scene
from ..truss import member_table
from .clearance import SegmentCertificate, certify_segment, clearance
from .path import PathResult

__all__ = ["KERNEL_STAGES", "compiled_checker", "edge_certificate", "find_detour"]

#: The stages of the compiled search whose wall times :func:`find_detour` reports.
KERNEL_STAGES = ("rrt", "shortcut", "pull")


def compiled_checker(scene: Scene) -> kdetour.Checker:
    """The compiled margins, edge certificates and search of ``scene`` (:mod:`vgt.kernels.detour`).

    Raises
    ------
    InputError
        An obstacle without a compiled distance (only Sphere, Capsule, Box have one).
    """
    obstacles = tuple(scene.obstacles)
    packed = pack_obstacles(obstacles)
    if packed is None:
        j = next(j for j, ob in enumerate(obstacles) if pack_obstacles([ob]) is None)
        raise InputError(
            f"scene.obstacles[{j}]", type(obstacles[j]).__name__,
            "the compiled detour search has distances for Sphere, Capsule and Box only",
        )  # fmt: skip
    kinds, params = packed
    centre, radius = obstacle_bounding_spheres(obstacles)
    if not obstacles:
        kinds, params = np.empty(0, dtype=np.int64), np.empty((0, PARAM_SIZE))
    geom, plan = scene.module, scene.planner
    table = member_table(scene.n_modules, geom.joint_offset > 0)
    lo, hi = geom.stroke
    return kdetour.Checker(
        geom.packed, scene.n_modules, np.ascontiguousarray(table.ends, dtype=np.int64),
        np.ascontiguousarray(table.module, dtype=np.int64), kinds, params,
        np.ascontiguousarray(centre, dtype=float), np.ascontiguousarray(radius, dtype=float),
        float(plan.member_radius), float(plan.clearance), float(plan.required_self_clearance),
        float(lo), float(hi),
    )  # fmt: skip


def edge_certificate(
    checker: kdetour.Checker, qa, qb, *, safety: float = 1.5, **options
) -> SegmentCertificate:
    """The continuous check of the straight move ``qa -> qb`` by the compiled certificate.

    The bound and the breakpoints of :func:`~vgt.motion.clearance.certify_segment`
    (its options: ``safety``, ``speed_ratio``, ``initial``, ``min_step``,
    ``max_evaluations``). A certified edge gets every breakpoint; one that is
    not gets those visited up to the first interval that failed.
    """
    qa = np.ascontiguousarray(qa, dtype=float)
    qb = np.ascontiguousarray(qb, dtype=float)
    code, s, m, lb, v, evals = checker.certify(qa, qb, 0.0, safety, **options)
    ok = code == kdetour.CERTIFIED
    return SegmentCertificate(ok, kdetour.REASONS[code], s, m, lb, v, safety, int(evals))


def find_detour(
    scene: Scene,
    start,
    goal,
    *,
    seed: int = 0,
    tries: int = 3,
    step: float | None = None,
    factors=(2.0, np.inf),
    max_nodes: int = 300,
    shortcuts: int = 30,
    partials: int = 60,
    sweeps: int = 4,
    screen: float = 0.3,
    buffer: float | None = None,
    score: Callable[[np.ndarray], float] | None = None,
    good_enough: float = -np.inf,
    stage=None,
) -> PathResult:
    """A certified polyline ``start -> goal``: the straight move if it is clear, else a detour.

    Parameters
    ----------
    scene : Scene
    start, goal : array, shape (n, 3)
        Clear, in-stroke actuator lengths (length unit).
    seed : int
        Seed of the first search; later tries take ``seed + 1``, ...
    tries : int
        Largest number of searches (each with its own seed).
    step : float, optional
        Largest RRT-Connect edge, Euclidean in actuator space (length unit);
        default a quarter of the stroke.
    factors : sequence of float
        The search's cones (:meth:`vgt.kernels.detour.Checker.plan`): the
        detour's max-norm length is first sought within the first times the
        straight move's, ...; ``inf`` for no bound.
    max_nodes : int
        Nodes of both trees together before a search gives up a cone.
    shortcuts : int
        Random shortcut tries per search.
    partials : int
        Random partial shortcut tries per search (one actuator or module).
    sweeps : int
        Largest number of pull sweeps per search.
    screen : float
        The search's margins are capped at ``screen * batten`` (the same
        certificate on a lower bound; pairs farther are not measured).
    buffer : float, optional
        Margin kept by the search's edges (length unit); default
        ``0.01 * batten``, at most half the start's and the goal's clearance margins.
    score : callable, optional
        ``score(waypoints) -> float`` ranks the certified detours (smaller is
        better; ``inf`` rejects one); default their max-norm length. Another
        seed is searched while the best score is over ``good_enough``.
    good_enough : float
        A score at or below which no further seed is tried.
    stage : callable, optional
        ``stage(name)`` returns a context manager that times a stage; the
        edge certificates are timed as ``"certify"``.

    Returns
    -------
    PathResult
        ``method`` is ``"straight"`` or ``"waypoints"`` on success;
        ``attempts`` the number of searches; ``stage_times_s`` the kernel's
        wall time in each of :data:`KERNEL_STAGES` (s).
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    timed = stage if stage is not None else (lambda name: contextlib.nullcontext())
    straight = np.stack([start, goal])
    try:
        checker = compiled_checker(scene)
    except InputError:  # an obstacle without a compiled distance: only the straight move
        with timed("certify"):
            cert = certify_segment(scene, start, goal)
        if cert.certified:
            return PathResult(straight, [cert], True, "straight", "the straight move is clear")
        raise
    with timed("certify"):
        cert = edge_certificate(checker, start, goal)
    if cert.certified:
        return PathResult(straight, [cert], True, "straight", "the straight move is clear")
    geom = scene.module
    if buffer is None:
        m_ends = float(min(clearance(scene, start), clearance(scene, goal)))
        buffer = min(0.01 * geom.batten, 0.5 * (m_ends - scene.planner.clearance))
    lo, hi = geom.stroke
    step = 0.25 * (hi - lo) if step is None else float(step)
    history, best, attempts = [f"straight move: {cert.reason}"], None, 0
    seconds = dict.fromkeys(KERNEL_STAGES, 0.0)
    for k in range(max(1, int(tries))):
        attempts += 1
        status, wp, info = checker.plan(
            np.ascontiguousarray(start), np.ascontiguousarray(goal), int(seed) + k,
            step=step, factors=tuple(float(f) for f in factors), max_nodes=int(max_nodes),
            buffer=max(float(buffer), 0.0), shortcuts=int(shortcuts), partials=int(partials),
            sweeps=int(sweeps), cap=float(screen) * geom.batten,
        )  # fmt: skip
        for name in KERNEL_STAGES:
            seconds[name] += info[f"{name}_s"]
        if status != kdetour.PLAN_FOUND:
            why = "an end has less margin than the buffer" if status == kdetour.PLAN_BAD_END else (
                f"RRT-Connect met no connection in {info['nodes']} nodes")  # fmt: skip
            history.append(f"seed {int(seed) + k}: {why}")
            continue
        with timed("certify"):
            certs = [edge_certificate(checker, a, b) for a, b in itertools.pairwise(wp)]
        if not all(c.certified for c in certs):
            history.append(f"seed {int(seed) + k}: an edge fails the check without the buffer")
            continue
        length = float(np.abs(np.diff(wp, axis=0)).reshape(len(wp) - 1, -1).max(axis=1).sum())
        value = length if score is None else float(score(wp))
        history.append(
            f"seed {int(seed) + k}: {len(wp) - 2} waypoint(s) from {info['rrt_vertices']} "
            f"(RRT-Connect, {info['nodes']} nodes, {info['edges']} edge checks), "
            f"score {value:.4g}"
        )
        if np.isfinite(value) and (best is None or value < best[0]):
            best = (value, wp, certs)
        if best is not None and best[0] <= good_enough:
            break
    if best is None:
        with timed("certify"):
            cert = certify_segment(scene, start, goal)  # every breakpoint of the failure
        msg = f"no clear detour found: {attempts} compiled searches (RRT-Connect, shortcuts)"
        return PathResult(straight, [cert], False, "none", msg, attempts, history, seconds)
    value, wp, certs = best
    msg = (
        f"the straight move collides; a detour over {len(wp) - 2} waypoint(s) (score "
        f"{value:.4g}) passes the continuous check ({attempts} compiled searches)"
    )
    return PathResult(wp, certs, True, "waypoints", msg, attempts, history, seconds)
