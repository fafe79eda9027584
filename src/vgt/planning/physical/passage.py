r"""A start threaded through free space: the chain laid along a free path to the target.

Local solvers cannot find a passage the start configuration misses. A member
that crosses a thin wall has the same signed distance (minus the wall's
half-thickness) wherever it crosses it, so the clearance constraint gives no
direction towards the hole, and every start that crosses the wall stays
stuck there. This start is built from the free space instead:

1. A grid of cubic cells around the segment from the base to the target
   (cells of ``max(batten / 4, |S_t| / 80)``, ``-0.1 .. 1.1`` of the segment
   along it, ``0.4 |S_t|`` on either side), a cell *free* when its centre is
   farther than ``need`` (clearance plus member radius) from every obstacle.
2. The cheapest 26-connected path of free cells from the base's centre to
   the target (:func:`scipy.sparse.csgraph.dijkstra`), a step costing its
   length times ``1 + (batten / (d - need))^2``: it keeps to the middle of a
   passage.
3. The chain laid along the path module by module: each module aims its top
   centre at the first path point one chord farther on (the chord being the
   remaining path length shared over the remaining modules, within the
   middle 60 % of the straight module's range), bent back towards its own
   axis and mid-stroke chord until the explicit ik puts its lengths in the
   stroke.

The result is only a start: ``reach`` then ``exact`` solve from it and the
from-scratch check judges the answer, as for every other start.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ...chain import chain_fk, chain_ik
from ...distance import point_distance
from ...errors import VGTError
from ...scene import Scene

__all__ = ["free_path", "threaded_start"]

#: Neighbour offsets of a cell, one per undirected edge of the 26-connected grid.
_OFFSETS = [
    (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1),
    (0, 1, 1), (0, 1, -1), (1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1),
]  # fmt: skip


def _grid(scene: Scene, target: np.ndarray) -> tuple[np.ndarray, tuple[int, ...], float]:
    """Cell centres (m, 3) in world coordinates, the grid's shape and cell size."""
    length = float(np.linalg.norm(target))
    e = target / length
    v = np.cross(e, [1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.cross(e, [0.0, 1.0, 0.0])
    v /= np.linalg.norm(v)
    frame = np.column_stack([e, v, np.cross(e, v)])
    h = max(scene.module.batten / 4.0, length / 80.0)
    side = np.arange(-0.4 * length, 0.4 * length + h, h)
    axes = [np.arange(-0.1 * length, 1.1 * length + h, h), side, side]
    shape = tuple(len(a) for a in axes)
    cells = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3) @ frame.T
    return cells, shape, h


def free_path(scene: Scene, target, via=None) -> np.ndarray | None:
    """Points (k, 3) of a free path from the base's centre to ``target``, or None.

    ``via`` (3,), optional: a first point after the base's centre, the
    search starting from it (the top centre of a straight first module, so
    that the path leaves the base along its axis).

    None when the target is too close to the base for a grid, or no path of
    free cells joins them (module docstring, steps 1-2).
    """
    target = np.asarray(target, dtype=float)
    if float(np.linalg.norm(target)) < scene.module.batten or not scene.obstacles:
        return None
    cells, shape, h = _grid(scene, target)
    d = np.full(cells.shape[0], np.inf)
    for ob in scene.obstacles:
        d = np.minimum(d, point_distance(ob, cells)[0])
    need = scene.planner.clearance + scene.planner.member_radius
    free = d > need
    cost = 1.0 + (scene.module.batten / np.maximum(d - need, 1e-3 * h)) ** 2
    idx = np.arange(cells.shape[0]).reshape(shape)
    rows, cols, vals = [], [], []
    for off in _OFFSETS:
        a = idx[tuple(slice(max(0, -o), s - max(0, o)) for o, s in zip(off, shape, strict=True))]
        b = idx[tuple(slice(max(0, o), s - max(0, -o)) for o, s in zip(off, shape, strict=True))]
        a, b = a.ravel(), b.ravel()
        ok = free[a] & free[b]
        a, b = a[ok], b[ok]
        rows.append(a)
        cols.append(b)
        vals.append(0.5 * (cost[a] + cost[b]) * h * float(np.linalg.norm(off)))
    m = cells.shape[0]
    graph = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (m, m))
    ends = []
    first = np.zeros(3) if via is None else np.asarray(via, dtype=float)
    for p in (first, target):
        k = int(np.argmin(np.where(free, np.linalg.norm(cells - p, axis=1), np.inf)))
        if not free[k]:
            return None
        ends.append(k)
    dist, pred = dijkstra(graph.tocsr(), directed=False, indices=ends[0], return_predecessors=True)
    if not np.isfinite(dist[ends[1]]):
        return None
    path = [ends[1]]
    while path[-1] != ends[0]:
        path.append(int(pred[path[-1]]))
    return np.vstack([np.zeros(3), first, cells[path[::-1]], target])


def _module_lengths(scene: Scene, d: np.ndarray, mid: float) -> np.ndarray:
    """Lengths (3,) in the stroke putting the top centre near local ``d``.

    Each failed try bends ``d`` back towards the module's axis and its length
    towards ``mid`` (the straight mid-stroke chord); the last resort is the
    straight mid-stroke module.
    """
    g = scene.module
    axis = np.array([1.0, 0.0, 0.0])
    for _ in range(30):
        try:
            lengths = chain_ik(g, d[None, :])[0]
        except VGTError:
            lengths = None
        if (
            lengths is not None
            and np.all(lengths >= g.actuator_min)
            and np.all(lengths <= g.actuator_max)
        ):
            return lengths
        chord = 0.85 * float(np.linalg.norm(d)) + 0.15 * mid
        d = 0.85 * d / np.linalg.norm(d) + 0.15 * axis
        d *= chord / np.linalg.norm(d)
    return np.full(3, 0.5 * (g.actuator_min + g.actuator_max))


def threaded_start(scene: Scene, target) -> np.ndarray | None:
    """Actuators (n, 3) in the stroke laying the chain along :func:`free_path`, or None."""
    g, n = scene.module, scene.n_modules
    mid_node = chain_fk(g, np.full((1, 3), 0.5 * (g.actuator_min + g.actuator_max))).nodes[0]
    pts = free_path(scene, target, via=mid_node)
    if pts is None:
        return None
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    fine = np.linspace(0.0, s[-1], 50 * n)
    curve = np.column_stack([np.interp(fine, s, pts[:, i]) for i in range(3)])
    lo_a, hi_a = g.actuator_min, g.actuator_max
    chords = [float(np.linalg.norm(chain_fk(g, np.full((1, 3), a)).nodes[0])) for a in (lo_a, hi_a)]
    lo, hi = min(chords), max(chords)
    mid = float(np.linalg.norm(chain_fk(g, np.full((1, 3), 0.5 * (lo_a + hi_a))).nodes[0]))
    lo, hi = lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo)  # a bent module's chord is shorter
    pos, rot, j = np.zeros(3), np.eye(3), 0
    out = []
    for k in range(n):
        chord = float(np.clip((s[-1] - fine[j]) / (n - k), lo, hi))
        hit = np.flatnonzero(np.linalg.norm(curve[j:] - pos, axis=1) >= chord)
        j = j + int(hit[0]) if hit.size else len(curve) - 1
        d = rot.T @ (curve[j] - pos)
        if float(np.linalg.norm(d)) < 1e-9 * chord:
            d = np.array([1.0, 0.0, 0.0])
        lengths = _module_lengths(scene, chord * d / np.linalg.norm(d), mid)
        pose = chain_fk(g, lengths[None, :])
        pos = pos + rot @ pose.nodes[0]
        rot = rot @ pose.rotations[0]
        out.append(lengths)
    return np.array(out)
