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

Two grids if needed. First, where some boxes' axes are the grid's, cells of
``1 / 2.2`` (:data:`COARSE`) of the thinnest obstacle, and no distance measured
for those boxes: a box lengthened along one of its axes by ``need`` lies
within ``need`` of it, so the cells inside one of those three slabs are
blocked (index arithmetic, :func:`_slabs`); the other obstacles' corners are
measured. If that proves nothing, or only that the plates the obstacles do
not cut are enclosed, the grid of cells of a third of the thinnest obstacle
with every obstacle's corners measured (the proof as it was before the first
grid). Every blocked cell is a true one on either grid: any proof found is
sound.

On numpy, with the obstacles' distances (:mod:`vgt.distance`, the one compiled
kernel loaded): the free cells are packed 64 to a word along one axis, and a
region is grown from its cells a layer of neighbours at a time by shifts and
ors of the words (:func:`_fill`), so a plan this proof answers is answered
before the search, or SciPy, is imported.
"""

from __future__ import annotations

import numpy as np

from ...distance import distances, point_distance
from ...obstacles import Box, Capsule, Sphere
from ...scene import Scene
from .chain_model import obstacle_bounding_spheres

__all__ = ["enclosure_proof"]

#: Largest number of cells along one axis of the proof's grid.
MAX_CELLS = 128

#: The words of the weakest verdict (the end plates that fit are enclosed, not every one).
ENCLOSE_EVERY = "enclose every end plate"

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
    frame = np.eye(3) if not boxes else boxes[0].rotation
    if any(not np.array_equal(b.rotation, frame) for b in boxes[1:]):  # else any is the nearest
        frame = min(boxes, key=lambda b: float(point_distance(b, target)[0])).rotation
    return _flood(scene, target, near, near_obs, frame, need, plate)


def _free_ray(near_obs, centre, radius, target: np.ndarray, far_end: np.ndarray, need) -> bool:
    """Whether some segment ``target``-``far_end[i]`` keeps ``need`` from every obstacle.

    An obstacle lies in its bounding sphere (``centre`` (k, 3), ``radius``
    (k,)), so its signed distance to a segment is at least the sphere's: a
    segment that clears the sphere by ``need`` clears the obstacle. The exact
    distances (:func:`vgt.distance.distances`, one call) are measured only for
    the obstacles whose sphere some ray does not clear, and count only for
    those pairs; the answer is the one of measuring every pair.
    """
    ray = far_end - target
    rel = centre - target
    s = np.clip((rel @ ray.T) / (ray * ray).sum(axis=1), 0.0, 1.0)  # (k, r)
    gap = np.linalg.norm(rel[:, None, :] - s[..., None] * ray, axis=-1) - radius[:, None]
    unsure = ~(gap >= need)  # (k, r): the pairs whose sphere does not clear the ray
    rows = np.flatnonzero(unsure.any(axis=1))
    if rows.size == 0 or not unsure.any(axis=0).all():
        return True  # some ray clears every bounding sphere
    d = distances([near_obs[b] for b in rows], np.broadcast_to(target, far_end.shape), far_end)[0]
    return bool(np.any(np.all((d >= need) | ~unsure[rows], axis=0)))


def _flood(scene, target, near, near_obs, frame, need, plate) -> str | None:
    """The grid part of :func:`enclosure_proof`.

    Twice when needed: first, where some boxes are aligned with the grid, on
    cells of :data:`COARSE` of the thinnest obstacle with those boxes blocking
    the cells of their :func:`_slabs` (no distance measured); then, if that
    proves nothing or only the weakest verdict, on cells of a third of it with
    every obstacle's corners measured.
    """
    ext = [_frame_extent(ob, frame, max(need, 0.0)) for ob in near_obs]
    lo = np.min([e[0] for e in ext], axis=0)
    hi = np.max([e[1] for e in ext], axis=0)
    t = frame.T @ target
    # the grid holds the end plate about the target too (its battens' test below)
    lo, hi = np.minimum(lo, t - plate), np.maximum(hi, t + plate)
    size = float(np.max(hi - lo))
    thin = min(_thickness(ob, need) for ob in near_obs)
    answer = None
    for share, measured in ((COARSE, False), (3.0, True)):
        h = max(thin / share, size / MAX_CELLS)
        cells = np.ceil((hi - lo) / h).astype(int) + 2  # one free layer each side
        low = lo - h
        reach = np.maximum(np.abs(low), np.abs(low + h * cells))  # |coordinates| at most
        slabs = None if measured else _slabs(near_obs, frame, need, reach)
        if slabs is not None and not any(slabs[0]):
            continue
        rings, words = _grid(scene, near, frame, need, plate, t, low, h, cells)
        blocked = _blocked(near_obs, ext, frame, need, low, h, cells, slabs)
        answer = _verdict(blocked, rings, words) or answer
        if answer is not None and ENCLOSE_EVERY not in answer:
            break
    return answer


#: Cells across the thinnest near obstacle on the first grid (a box's slab is ``2 need``
#: thicker than it, so at least one layer of cells lies inside each).
COARSE = 2.2


def _grid(scene, near, frame, need, plate, t, lo, h, cells):
    """The packed cells of the end plate and the base (for :func:`_verdict`), and its words.

    The cells that an end-plate vertex (the plate's radius from the target
    ``t``) and a batten midpoint (half that) may lie in, and the grid's
    boundary layer and the base vertices' cells.
    """
    half_diag = 0.5 * np.sqrt(3.0) * h + CHECK_SLACK  # the tip may be that far from the target
    vertex, middle = _rings(lo, h, cells, t, (plate, 0.5 * plate), half_diag)
    outer = np.zeros(tuple(cells), dtype=bool)
    outer[[0, -1]] = outer[:, [0, -1]] = outer[:, :, [0, -1]] = True
    idx = np.floor((scene.module.vertices @ frame - lo) / h).astype(int)  # frame coordinates
    for row in idx[np.all((idx >= 0) & (idx < cells), axis=1)].tolist():
        outer[tuple(row)] = True
    words = (
        ", ".join(str(int(i)) for i in near),
        f"{cells[0]}x{cells[1]}x{cells[2]} cells of {h:.3g}",
        need + CHECK_SLACK,
        plate,
    )
    return tuple(_pack(np.stack([vertex, middle, outer]))), words


def _verdict(blocked: np.ndarray, rings, words) -> str | None:
    """The proof's answer for the ``blocked`` cells.

    ``rings`` are the end plate's and the base's cells (packed, :func:`_pack`),
    ``words`` the message's obstacles, grid, clearance and plate radius.
    """
    vertex, middle, outer = rings
    ids, grid, keep, plate = words
    where = "on the end plate's circle"
    free = _pack(~blocked)
    seeds, middles = vertex & free, middle & free
    if not seeds.any():
        return (
            f"obstacles {ids} leave no room for an end-plate vertex {where} of radius "
            f"{plate:.6g} about it (flood fill of free space, {grid}; proved, not searched)."
        )
    inner = _fill(seeds, free)  # every free region holding a vertex's cell
    if not (inner & middles).any():
        return (
            f"obstacles {ids} cut every end plate centred at it: no free region holds both "
            f"a vertex {where} of radius {plate:.6g} about it and a batten midpoint "
            f"{0.5 * plate:.6g} from it, as each batten joins one to the other keeping "
            f"{keep:g} from them (flood fill of free space, {grid}; proved, not searched)."
        )
    joined = outer & inner
    if joined.any():
        # the regions of ``inner`` joined to the base: does one of them hold a midpoint's cell?
        if (_fill(joined, inner, stop=middles) & middles).any():
            return None
        return (
            f"obstacles {ids} {ENCLOSE_EVERY} centred at it that they do not cut: "
            f"the free regions holding both a vertex {where} of radius {plate:.6g} about it "
            f"and a batten midpoint {0.5 * plate:.6g} from it are not joined to the base "
            f"keeping {keep:g} from them (flood fill of free space, {grid}; proved, not "
            "searched)."
        )
    return (
        f"it is enclosed by obstacles {ids}: no path keeping {keep:g} from "
        f"them joins the base to an end-plate vertex {where} of radius {plate:.6g} about it "
        f"(flood fill of free space, {grid}; proved, not searched)."
    )


def _blocked(near_obs, ext, frame, need, lo, h, cells, slabs) -> np.ndarray:
    """Cells (bool, ``cells``) that hold no point ``need`` or farther from one obstacle.

    Those whose eight corners are closer than ``need`` to an obstacle (module
    docstring), or, with ``slabs = (covered, (a, b))`` (:func:`_slabs`), for
    the ``covered`` obstacles those inside one of the boxes ``a``-``b``.
    """
    blocked = np.zeros(tuple(cells), dtype=bool)
    covered, (a, b) = slabs or ([False] * len(near_obs), ((), ()))
    if len(a):  # the cells between the corners at or past a and b
        first = np.maximum(0, np.ceil((a - lo) / h + _INDEX_SLACK).astype(int)).tolist()
        stop = np.minimum(cells, np.floor((b - lo) / h - _INDEX_SLACK).astype(int)).tolist()
        for f, e in zip(first, stop, strict=True):
            blocked[f[0] : e[0], f[1] : e[1], f[2] : e[2]] = True
    for ob, (elo, ehi), done in zip(near_obs, ext, covered, strict=True):
        if done:
            continue
        first = np.maximum(0, np.floor((elo - lo) / h).astype(int))
        stop = np.minimum(cells + 1, np.ceil((ehi - lo) / h).astype(int) + 1)
        if np.any(stop - first < 2):
            continue
        # the corners in the obstacle's extent, world coordinates (frame @ grid coordinates)
        x, y, z = (lo[i] + h * np.arange(first[i], stop[i]) for i in range(3))
        q = (
            x[:, None, None, None] * frame[:, 0]
            + y[None, :, None, None] * frame[:, 1]
            + z[None, None, :, None] * frame[:, 2]
        )
        inside = point_distance(ob, q)[0] < need
        corner = inside[1:] & inside[:-1]  # all eight corners inside, one axis at a time
        corner = corner[:, 1:] & corner[:, :-1]
        corner = corner[:, :, 1:] & corner[:, :, :-1]
        blocked[tuple(slice(first[i], stop[i] - 1) for i in range(3))] |= corner
    return blocked


#: Cell indices of a slab are rounded inwards by this much (of a cell) more.
_INDEX_SLACK = 1e-9

#: Largest deviation of a box's axes from the grid's (entries of ``frame.T @ rotation`` from
#: a signed permutation) for :func:`_slabs`.
_ALIGNED = 1e-6

_EYE = np.eye(3)


def _slabs(near_obs, frame, need, reach) -> tuple[list[bool], tuple[np.ndarray, np.ndarray]]:
    """Which obstacles are boxes aligned with the grid, and boxes ``(a, b)`` closer than ``need``.

    A box is aligned when its axes are the grid's to :data:`_ALIGNED`; ``a``,
    ``b`` (m, 3) are the low and high corners (frame coordinates) of boxes of
    points closer than ``need`` to one of them. Grid point ``q`` (world ``frame
    @ q``) has box coordinates ``u = M.T q - rotation.T center``, ``M =
    frame.T rotation``; with ``P`` the signed permutation nearest ``M``, ``|u -
    (P.T q - rotation.T center)| <= eps sum |q|`` (``eps`` the largest entry of
    ``M - P``, ``|q| <= reach`` (3,) over the grid), so the box holds the
    grid-aligned box of the same half extents less that margin (and 1e-12 of
    the grid's size, for rounding). A point of the box lengthened along one of
    its axes by ``need`` lies within ``need`` of the box (its projection on
    the box is there, along that axis): with ``need > 0`` each of the three
    lengthened boxes (less the margin once more) is closer than ``need``; with
    ``need <= 0`` the box shortened by ``|need|`` on every axis (and the
    margin) is deeper than ``|need|``.
    """
    covered = [False] * len(near_obs)
    which = [i for i, ob in enumerate(near_obs) if isinstance(ob, Box)]
    empty = (np.zeros((0, 3)), np.zeros((0, 3)))
    if not which:
        return covered, empty
    rot = np.array([near_obs[i].rotation for i in which])  # (k, 3, 3)
    m = frame.T @ rot
    p = np.round(m)
    ap = np.abs(p)
    eps = np.max(np.abs(m - p), axis=(1, 2))
    aligned = (eps <= _ALIGNED) & np.all(ap.sum(axis=1) == 1, axis=1)
    aligned &= np.all(ap.sum(axis=2) == 1, axis=1)
    if not aligned.any():
        return covered, empty
    rot, p, ap, eps = rot[aligned], p[aligned], ap[aligned], eps[aligned]
    boxes = [near_obs[i] for i in np.array(which)[aligned]]
    margin = (eps * float(reach.sum()) + 1e-12 * float(reach.max()))[:, None, None]
    inner = rot.transpose(0, 2, 1) @ np.array([b.center for b in boxes])[:, :, None]
    centre = (p @ inner).transpose(0, 2, 1)  # (k, 1, 3): rotation.T c in frame coordinates
    half = (ap @ np.array([b.half_extents for b in boxes])[:, :, None]).transpose(0, 2, 1)
    grown = half - margin + (need - margin) * (_EYE if need > 0.0 else np.ones((1, 3)))
    keep = np.all(grown > 0.0, axis=2)  # (k, 3 or 1)
    for i in np.array(which)[aligned].tolist():
        covered[i] = True
    centre = np.broadcast_to(centre, grown.shape)
    return covered, (centre[keep] - grown[keep], centre[keep] + grown[keep])


def _rings(lo, h, cells, t, radii, slack) -> list[np.ndarray]:
    """Cells near spheres about ``t`` (grid coordinates).

    Per radius ``r`` of ``radii``, the cells (bool, ``cells``) whose centre is
    within ``slack`` of the sphere of radius ``r``.
    """
    r = max(radii)
    first = np.maximum(0, np.floor((t - r - slack - lo) / h).astype(int))
    stop = np.maximum(first, np.minimum(cells, np.ceil((t + r + slack - lo) / h).astype(int) + 1))
    mid = [lo[i] + h * (np.arange(first[i], stop[i]) + 0.5) - t[i] for i in range(3)]
    dist = np.sqrt(
        mid[0][:, None, None] ** 2 + mid[1][None, :, None] ** 2 + mid[2][None, None, :] ** 2
    )
    box = tuple(slice(first[i], stop[i]) for i in range(3))
    out = []
    for radius in radii:
        ring = np.zeros(tuple(cells), dtype=bool)
        ring[box] = np.abs(dist - radius) <= slack
        out.append(ring)
    return out


def _pack(cells: np.ndarray) -> np.ndarray:
    """Cells (bool, (..., nx, ny, nz)) as bits along the last axis.

    Returns (..., nx, ny, words) little-endian uint64, cell ``k`` of a row in bit
    ``k % 64`` of word ``k // 64``.
    """
    nz = cells.shape[-1]
    width = -(-nz // 64) * 64
    padded = np.zeros((*cells.shape[:-1], width), dtype=bool)
    padded[..., :nz] = cells
    return np.packbits(padded, axis=-1, bitorder="little").view("<u8")


def _fill(start: np.ndarray, free: np.ndarray, stop: np.ndarray | None = None) -> np.ndarray:
    """The cells of ``free`` 26-connected to ``start`` inside ``free`` (packed, :func:`_pack`).

    Grown one layer of neighbours at a time until nothing changes, or until it
    meets ``stop`` (then only part of the answer, but meeting ``stop``).
    """
    one, top = np.uint64(1), np.uint64(63)
    words = free.shape[2] > 1
    reached = start & free
    while True:
        grown = reached << one  # the neighbours along the last axis
        grown |= reached >> one
        grown |= reached
        if words:  # the carries between words
            grown[:, :, 1:] |= reached[:, :, :-1] >> top
            grown[:, :, :-1] |= reached[:, :, 1:] << top
        # then along the other two: in place, each row or's in its neighbour's (already or'ed
        # with its own other neighbour's) value: the three rows' or
        grown[:, 1:] |= grown[:, :-1]
        grown[:, :-1] |= grown[:, 1:]
        grown[1:] |= grown[:-1]
        grown[:-1] |= grown[1:]
        grown &= free
        if np.array_equal(grown, reached) or (stop is not None and (grown & stop).any()):
            return grown
        reached = grown
