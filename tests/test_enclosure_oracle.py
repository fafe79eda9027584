"""The enclosure proof's verdict against a brute-force oracle on random cages.

The oracle (no vgt distance or grid code): the obstacles' signed distances of
``tests/support/physical_oracle.py`` (written independently) on a fine lattice
of spacing ``g``, and the 26-connected components of its free points by
``scipy.ndimage.label``. A point whose distance is at least ``need + g sqrt(3)
/ 2`` is *surely free*: the distance is 1-Lipschitz, so the segment to any of
its 26 neighbours that is surely free too keeps ``need`` from every obstacle.
A chain of them is a path in the free set.

- A free end plate (its three battens keep ``need + 1e-6``, measured by the
  brute-force segment distance; random orientations at the target) whose
  vertex's nearest lattice point is surely free and joined to the lattice's
  boundary (beyond every obstacle, so joined to the base, which lies outside
  the lattice too) is a plate the proof claims cannot exist or cannot be
  reached: the proof must not answer.
- With the free set widened to ``need - g sqrt(3) / 2``, a path in the true
  free set has its nearest lattice points there (each within ``g sqrt(3) /
  2`` of it), each 26-adjacent to the next: if no lattice point near the
  plate's circle is joined to the boundary through the widened set, no path
  leaves, and the proof must answer.

The cages: six walls about the target in a random frame (as
``cage_walls``), of random size and thickness, some with a slit cut through
one wall, a window in one wall behind a cover (no straight ray leaves, a
path does: the grid decides), the walls tilted a little off the grid's frame
(so the grid measures them by distances, not slabs), or a sphere added.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

import vgt
from vgt.planning.physical import enclosure
from vgt.planning.physical.enclosure import _flood, enclosure_proof
from vgt.scene import PaperModel, PlannerOptions, Scene

from tests.support.physical_oracle import (
    cage_walls,
    point_sdf,
    random_rotation,
    segment_sdf_bruteforce,
)

NEED = 10.0  # clearance 5 + member radius 5


def _slit(wall, width: float, rng) -> list:
    """``wall`` cut in two across one of its long axes by a slit ``width`` wide."""
    thin = int(np.argmin(wall.half_extents))
    axis = int(rng.choice([k for k in range(3) if k != thin]))
    half = wall.half_extents[axis]
    parts = []
    for side in (-1.0, 1.0):
        ext = wall.half_extents.copy()
        ext[axis] = 0.5 * (half - 0.5 * width)
        offset = np.zeros(3)
        offset[axis] = side * (0.5 * width + ext[axis])
        parts.append(vgt.Box(wall.center + wall.rotation @ offset, ext, wall.rotation))
    return parts


def _window(wall, centre, rng) -> list:
    """``wall`` with a square window at its middle, and outside it a cover, a channel away.

    No straight line from near ``centre`` leaves through the window (the cover
    is wider than the window's shadow on it), but a path does: through the
    window, then between the wall and the cover, out at the cover's edge.
    """
    thin = int(np.argmin(wall.half_extents))
    b, c = (k for k in range(3) if k != thin)
    rot, h = wall.rotation, wall.half_extents
    a = rng.uniform(90.0, 120.0)  # the window's half side
    parts = []
    for side in (-1.0, 1.0):  # two full strips beside the window, two short ones above, below
        for axis, other, span in ((b, c, h[c]), (c, b, a)):
            ext = h.copy()
            ext[axis] = 0.5 * (h[axis] - a)
            ext[other] = span
            offset = np.zeros(3)
            offset[axis] = side * (a + ext[axis])
            parts.append(vgt.Box(wall.center + rot @ offset, ext, rot))
    normal = rot[:, thin] * np.sign(rot[:, thin] @ (wall.center - centre))
    gap = rng.uniform(80.0, 120.0)
    ext = h.copy()
    ext[b] = ext[c] = a + 250.0
    cover = wall.center + normal * (2.0 * h[thin] + gap)
    parts.append(vgt.Box(cover, ext, rot))
    return parts


def _cage(seed: int):
    """A random cage scene about a reachable tip, and the target in it."""
    rng = np.random.default_rng(seed)
    base = vgt.paper_example().module
    act = np.full((4, 3), 0.5 * (base.actuator_min + base.actuator_max))
    centre = vgt.chain.chain_fk(base, act).tip
    kind = ["closed", "slit", "window", "tilted", "sphere"][seed % 5]
    inner = rng.uniform(120.0, 500.0) if kind != "window" else rng.uniform(350.0, 500.0)
    thick = rng.uniform(25.0, 45.0)  # walls 50-90 thick: a widened lattice point inside each
    rot = random_rotation(rng)
    walls = cage_walls(centre, inner, thick, rot)
    if kind == "slit":
        k = int(rng.integers(6))
        walls = walls[:k] + _slit(walls[k], rng.uniform(60.0, 250.0), rng) + walls[k + 1 :]
    elif kind == "window":
        k = int(rng.integers(6))
        walls = walls[:k] + _window(walls[k], centre, rng) + walls[k + 1 :]
    elif kind == "tilted":  # each wall turned by up to 2 degrees about a random axis
        tilted = []
        for w in walls:
            axis = rng.normal(size=3)
            angle = np.radians(rng.uniform(0.0, 2.0))
            k = np.cross(np.eye(3), axis / np.linalg.norm(axis))
            turn = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
            tilted.append(vgt.Box(w.center, w.half_extents, turn @ w.rotation))
        walls = tilted
    elif kind == "sphere":
        walls.append(vgt.Sphere(centre + rot @ rng.uniform(-0.5, 0.5, 3) * inner, 0.3 * inner))
    target = centre + rng.uniform(-0.3, 0.3, 3) * max(inner - 280.0, 0.0)
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(
        base, 4, paper=PaperModel(weights=np.float64(0.01)), planner=planner, obstacles=tuple(walls)
    )
    return scene, target


def _lattice(scene, g: float):
    """Lattice points (nx, ny, nz, 3) over every obstacle grown by ``NEED + 3 g``, and the least
    signed distance to the obstacles at each."""
    corners = []
    for ob in scene.obstacles:
        if ob.kind == "sphere":
            corners += [ob.center - ob.radius, ob.center + ob.radius]
        else:  # a box: its eight corners
            signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
            corners += list(ob.center + (signs * ob.half_extents) @ ob.rotation.T)
    lo = np.min(corners, axis=0) - NEED - 3 * g
    hi = np.max(corners, axis=0) + NEED + 3 * g
    axes = [np.arange(lo[i], hi[i] + g, g) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    dist = np.min([point_sdf(ob, pts) for ob in scene.obstacles], axis=0)
    return pts, dist, lo, g


def _joined_to_boundary(free: np.ndarray) -> np.ndarray:
    """Free lattice points (bool) 26-connected, through free points, to the lattice's boundary."""
    labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), dtype=int))
    edge = np.zeros_like(free)
    edge[[0, -1]] = edge[:, [0, -1]] = edge[:, :, [0, -1]] = True
    out = np.setdiff1d(np.unique(labels[edge & free]), [0])
    return np.isin(labels, out) & free


def _free_plate_vertices(scene, target, count: int, rng) -> np.ndarray:
    """Vertices (m, 3) of those of ``count`` random end plates at ``target`` that clear every
    obstacle by ``NEED``, one per plate."""
    r = scene.module.batten / np.sqrt(3.0)
    ang = 2.0 * np.pi / 3.0 * np.arange(3)
    local = r * np.stack([np.zeros(3), np.cos(ang), np.sin(ang)], axis=1)
    rot = np.array([random_rotation(rng) for _ in range(count)])
    verts = target + np.einsum("mij,kj->mki", rot, local)  # (count, 3, 3)
    segs = np.stack([verts, np.roll(verts, -1, axis=1)], axis=2).reshape(-1, 2, 3)
    near = np.full(len(segs), np.inf)
    for ob in scene.obstacles:
        near = np.minimum(near, segment_sdf_bruteforce(ob, segs, floor=NEED + 1e-3))
    clear = near.reshape(count, 3).min(axis=1) >= NEED + 1e-6
    return verts[clear].reshape(-1, 3)


def _oracle(scene, target, seed: int, g: float = 16.0) -> tuple[bool, bool]:
    """``(open, closed)``: a free plate with a vertex joined to the base by a sure path; no
    point near the plate's circle joined to the base even through the widened free set."""
    pts, dist, lo, _ = _lattice(scene, g)
    base = scene.module.vertices
    assert np.any((base < lo) | (base > pts[-1, -1, -1]), axis=1).all()  # outside the lattice
    surely = _joined_to_boundary(dist >= NEED + 0.5 * np.sqrt(3.0) * g)
    verts = _free_plate_vertices(scene, target, 150, np.random.default_rng(seed))
    idx = np.clip(np.rint((verts - lo) / g).astype(int), 0, np.array(dist.shape) - 1)
    widened = _joined_to_boundary(dist >= NEED - 0.5 * np.sqrt(3.0) * g)
    plate = scene.module.batten / np.sqrt(3.0)
    ring = np.abs(np.linalg.norm(pts - target, axis=-1) - plate) <= 0.5 * np.sqrt(3.0) * g
    return bool(np.any(surely[tuple(idx.T)])), not np.any(widened & ring)


def test_the_verdict_agrees_with_a_brute_force_lattice(monkeypatch):
    grids = []

    def flood(*args):
        grids.append(True)
        return _flood(*args)

    monkeypatch.setattr(enclosure, "_flood", flood)
    seen = {"open": 0, "closed": 0, "open, past the ray test": 0}
    for seed in range(10):
        scene, target = _cage(seed)
        grids.clear()
        got = enclosure_proof(scene, target)
        is_open, closed = _oracle(scene, target, seed)
        assert not (is_open and closed)  # the oracle's two claims never meet
        if is_open:  # a free plate, a vertex of it joined to the base: nothing encloses it
            assert got is None, (seed, got)
        if closed:  # no path leaves: the proof must see it
            assert got is not None and "proved" in got, seed
        seen["open"] += is_open
        seen["open, past the ray test"] += is_open and bool(grids)
        seen["closed"] += closed
    assert min(seen.values()) >= 2, seen  # both verdicts exercised, the grid's too


@pytest.mark.parametrize("shape", [(7, 9, 5), (12, 10, 64), (9, 11, 100), (6, 7, 130)])
def test_the_packed_fill_is_the_labelling_of_the_regions_it_starts_in(shape):
    # one word a row and several (the carries between words): the cells 26-connected to the
    # start cells through free cells, as scipy.ndimage.label's components holding them
    rng = np.random.default_rng(list(shape))
    for density in (0.45, 0.6, 0.75):
        free = rng.uniform(size=shape) < density
        start = np.zeros(shape, dtype=bool)
        start[tuple(rng.integers(0, shape, size=(3, 3)).T)] = True
        labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), dtype=int))
        want = np.isin(labels, np.setdiff1d(np.unique(labels[start & free]), [0])) & free
        got = enclosure._fill(enclosure._pack(start), enclosure._pack(free))
        bits = np.unpackbits(got.view(np.uint8), axis=-1, bitorder="little")[..., : shape[2]]
        np.testing.assert_array_equal(bits.astype(bool), want)
        assert want.sum() > start.sum() or not (start & free).any()  # it grew
