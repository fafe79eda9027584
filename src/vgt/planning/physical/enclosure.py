r"""Proof that obstacles enclose a target: flood fill of free space at the end plate's scale.

Every member of a valid plan keeps ``d_b >= need`` (clearance plus member
radius, less the check's tolerance) from every obstacle ``b``, the truss is
connected and holds the fixed base, and an end-plate vertex lies on the
circle of radius ``l0 / sqrt(3)`` about the tip. So some point ``V`` with
``|V - S_t| = l0 / sqrt(3)`` is joined to the base by a path in the free set
``F = {p : d_b(p) >= need for all b}``.

The proof covers a box around the target with cubic cells (axes of the
nearest box obstacle, so its walls are aligned with the grid). A cell is
*blocked* when its eight corners are closer than ``need`` to one obstacle:
``{d_b < need}`` is convex (signed distances to convex shapes are convex), so
then the whole cell is, and no point of ``F`` lies in it. A path in ``F``
only visits free cells, each next one sharing at least a corner with the
last (26-connectivity). If no 26-connected component of free cells that
meets the sphere of radius ``l0 / sqrt(3)`` about the target touches the
box's boundary or holds a base vertex, no path exists: the target is
unreachable, whatever the search would say.

The same grid proves what a cage smaller than the end plate does: each batten
is a path in ``F`` from a vertex, ``l0 / sqrt(3)`` from the tip, to its
midpoint, at the inradius ``l0 / (2 sqrt(3))`` from it, so some component of
free cells meets both spheres (widened by half a cell's diagonal and the
check's tip tolerance). If none does, no end plate centred at the target
clears the obstacles; if none that does touches the box's boundary or holds a
base vertex, no such plate is joined to the base.

Before the grid, two cheap tests end the attempt: fewer than two obstacles
near the target (one convex obstacle encloses nothing), or a straight ray
from the target that clears every obstacle by ``need`` (free space then
reaches far away).

On numpy, the obstacles' distances (:mod:`vgt.distance`, the one compiled
kernel loaded) and ``scipy.ndimage``'s labelling (imported when a grid is
needed), so a plan this proof answers is answered before the search is imported.
"""

from __future__ import annotations

import numpy as np

from ...distance import point_distance, segment_distance
from ...obstacles import Box, Capsule, Sphere
from ...scene import Scene
from .chain_model import obstacle_bounding_spheres

__all__ = ["enclosure_proof"]

#: Largest number of cells along one axis of the proof's grid.
MAX_CELLS = 128

#: Tolerance of the from-scratch check (a member may be this much short of ``need``).
CHECK_SLACK = 2e-6


def _rays() -> np.ndarray:
    d = np.array(
        [[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if i or j or k],
        dtype=float,
    )
    return d / np.linalg.norm(d, axis=1)[:, None]


_RAYS = _rays()


def _frame_extent(ob, frame: np.ndarray, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (low, high) of the obstacle grown by ``grow``, in frame coordinates."""
    if isinstance(ob, Sphere):
        c = frame.T @ ob.center
        return c - ob.radius - grow, c + ob.radius + grow
    if isinstance(ob, Capsule):
        a, b = frame.T @ ob.a, frame.T @ ob.b
        return np.minimum(a, b) - ob.radius - grow, np.maximum(a, b) + ob.radius + grow
    c = frame.T @ ob.center
    half = np.abs(frame.T @ ob.rotation) @ ob.half_extents
    return c - half - grow, c + half + grow


def _thickness(ob, need: float) -> float:
    if isinstance(ob, Box):
        return 2.0 * (float(np.min(ob.half_extents)) + need)
    return 2.0 * (float(ob.radius) + need)


def enclosure_proof(scene: Scene, target: np.ndarray) -> str | None:
    """Why obstacles enclose ``target`` (module docstring), or None if no proof is found."""
    obs = scene.obstacles
    if len(obs) < 2:
        return None
    need = scene.planner.clearance + scene.planner.member_radius - CHECK_SLACK
    plate = scene.module.batten / np.sqrt(3.0)
    target = np.asarray(target, dtype=float)
    centre, radius = obstacle_bounding_spheres(obs)
    gap = np.linalg.norm(centre - target, axis=1) - radius
    near = np.flatnonzero(gap < plate + max(need, 0.0) + scene.module.batten)
    if near.size < 2:
        return None
    reach = float(np.max(radius[np.isfinite(radius)], initial=0.0)) * 2.0 + plate + need
    near_obs = [obs[i] for i in near]
    far_end = target + (reach + float(np.max(np.abs(centre - target)))) * _RAYS
    if _free_ray(near_obs, centre[near], radius[near], target, far_end, need):
        return None  # a straight ray to far away is free
    boxes = [ob for ob in near_obs if isinstance(ob, Box)]
    frame = (
        min(boxes, key=lambda b: float(point_distance(b, target)[0])).rotation
        if boxes
        else np.eye(3)
    )
    return _flood(scene, target, near, near_obs, frame, need, plate)


def _free_ray(near_obs, centre, radius, target: np.ndarray, far_end: np.ndarray, need) -> bool:
    """Whether some segment ``target``-``far_end[i]`` keeps ``need`` from every obstacle.

    An obstacle lies in its bounding sphere (``centre`` (k, 3), ``radius``
    (k,)), so its signed distance to a segment is at least the sphere's: a
    segment that clears the sphere by ``need`` clears the obstacle. The exact
    distance (:func:`vgt.distance.segment_distance`) is measured only for the
    other (ray, obstacle) pairs, of rays not yet blocked; the answer is the
    one of measuring every pair.
    """
    ray = far_end - target
    rel = centre - target
    s = np.clip((rel @ ray.T) / np.einsum("ij,ij->i", ray, ray), 0.0, 1.0)  # (k, r)
    gap = np.linalg.norm(rel[:, None, :] - s[..., None] * ray, axis=-1) - radius[:, None]
    free = np.ones(len(far_end), dtype=bool)
    for b, ob in enumerate(near_obs):
        rays = np.flatnonzero(free & ~(gap[b] >= need))
        if rays.size:
            d = segment_distance(ob, np.broadcast_to(target, (rays.size, 3)), far_end[rays])[0]
            free[rays[~(d >= need)]] = False
            if not free.any():
                return False
    return bool(free.any())


def _flood(scene, target, near, near_obs, frame, need, plate) -> str | None:
    """The grid part of :func:`enclosure_proof`."""
    from scipy import ndimage

    ext = [_frame_extent(ob, frame, max(need, 0.0)) for ob in near_obs]
    lo = np.min([e[0] for e in ext], axis=0)
    hi = np.max([e[1] for e in ext], axis=0)
    t = frame.T @ target
    # the grid holds the end plate about the target too (its battens' test below)
    lo, hi = np.minimum(lo, t - plate), np.maximum(hi, t + plate)
    size = float(np.max(hi - lo))
    h = max(min(_thickness(ob, need) for ob in near_obs) / 3.0, size / MAX_CELLS)
    cells = np.ceil((hi - lo) / h).astype(int) + 2  # one free layer each side
    lo = lo - h
    axes = [lo[i] + h * np.arange(cells[i] + 1) for i in range(3)]
    blocked = np.zeros(tuple(cells), dtype=bool)
    for ob, (elo, ehi) in zip(near_obs, ext, strict=True):
        sl = [
            slice(
                max(0, int(np.floor((elo[i] - lo[i]) / h))),
                min(cells[i] + 1, int(np.ceil((ehi[i] - lo[i]) / h)) + 1),
            )
            for i in range(3)
        ]
        q = np.stack(np.meshgrid(*(axes[i][sl[i]] for i in range(3)), indexing="ij"), -1)
        if min(q.shape[:3]) < 2:
            continue
        inside = point_distance(ob, q @ frame.T)[0] < need
        corner = inside[:-1, :-1, :-1].copy()
        for di in (0, 1):
            for dj in (0, 1):
                for dk in (0, 1):
                    corner &= inside[
                        di : inside.shape[0] - 1 + di,
                        dj : inside.shape[1] - 1 + dj,
                        dk : inside.shape[2] - 1 + dk,
                    ]
        cs = tuple(slice(s.start, s.start + corner.shape[i]) for i, s in enumerate(sl))
        blocked[cs] |= corner
    labels, _ = ndimage.label(~blocked, structure=np.ones((3, 3, 3), dtype=int))
    mids = [lo[i] + h * (np.arange(cells[i]) + 0.5) for i in range(3)]
    dist = np.sqrt(
        (mids[0][:, None, None] - t[0]) ** 2
        + (mids[1][None, :, None] - t[1]) ** 2
        + (mids[2][None, None, :] - t[2]) ** 2
    )
    half_diag = 0.5 * np.sqrt(3.0) * h + CHECK_SLACK  # the tip may be that far from the target
    seeds = (dist - half_diag <= plate) & (dist + half_diag >= plate) & ~blocked
    # cells that a point at the plate's inradius (a batten midpoint) may lie in
    middles = (dist - half_diag <= 0.5 * plate) & (dist + half_diag >= 0.5 * plate) & ~blocked
    where = "on the end plate's circle"
    ids = ", ".join(str(int(i)) for i in near)
    grid = f"{cells[0]}x{cells[1]}x{cells[2]} cells of {h:.3g}"
    if not seeds.any():
        return (
            f"obstacles {ids} leave no room for an end-plate vertex {where} of radius "
            f"{plate:.6g} about it (flood fill of free space, {grid}; proved, not searched)."
        )
    inner = set(np.unique(labels[seeds]).tolist()) - {0}
    halfway = set(np.unique(labels[middles]).tolist())
    if not inner & halfway:
        return (
            f"obstacles {ids} cut every end plate centred at it: no free region holds both "
            f"a vertex {where} of radius {plate:.6g} about it and a batten midpoint "
            f"{0.5 * plate:.6g} from it, as each batten joins one to the other keeping "
            f"{need + CHECK_SLACK:g} from them (flood fill of free space, {grid}; proved, not "
            "searched)."
        )
    edge = np.zeros_like(blocked)
    edge[[0, -1], :, :] = edge[:, [0, -1], :] = edge[:, :, [0, -1]] = True
    outer = set(np.unique(labels[edge]).tolist())
    base = frame.T @ scene.module.vertices.T  # (3, 3): base vertices, frame coordinates
    idx = np.floor((base.T - lo) / h).astype(int)
    for row in idx:
        if np.all(row >= 0) and np.all(row < cells):
            outer.add(int(labels[tuple(row)]))
    if inner & outer & halfway:
        return None
    if inner & outer:  # a vertex may reach the base, but not with its battens free
        return (
            f"obstacles {ids} enclose every end plate centred at it that they do not cut: "
            f"the free regions holding both a vertex {where} of radius {plate:.6g} about it "
            f"and a batten midpoint {0.5 * plate:.6g} from it are not joined to the base "
            f"keeping {need + CHECK_SLACK:g} from them (flood fill of free space, {grid}; "
            "proved, not searched)."
        )
    return (
        f"it is enclosed by obstacles {ids}: no path keeping {need + CHECK_SLACK:g} from "
        f"them joins the base to an end-plate vertex {where} of radius {plate:.6g} about it "
        f"(flood fill of free space, {grid}; proved, not searched)."
    )
