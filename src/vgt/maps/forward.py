"""The forward map: sampled configurations binned by their tips, each bin's witness checked.

Capability maps run the kinematics forwards: sample configurations, keep the
clear ones, and bin their tips. Here the samples are uniform in the actuator
box (``[actuator_min, actuator_max]`` for each of the ``3 n`` actuators,
``numpy.random.default_rng([seed, 24])``). Each sample is screened in two batch
calls of the compiled core: ``vgt.kernels.motion.capped_sample_margins`` (the
forward kinematics and every member against every obstacle, less the scene's
``clearance``) and :func:`vgt.truss.self_clearance` (the arm against itself,
less ``self_clearance``). The tips of those that pass and lie in the box are
binned on cells of the map's grid (for sample targets, about one cell per
target: :func:`binning_shape`). In each cell the sample with the
largest margin is then checked from scratch
(``vgt.planning.physical.check.check_configuration``, the planner's own
check, tip not counted; the next one if it fails, up to
:data:`CHECK_PER_CELL`): a cell with a configuration that passes holds a
reachable tip, with that configuration as its certificate, the **witness**.
Obstacles without a compiled distance are not screened: every sample then goes
to the check from scratch.

A witness certifies its own tip, not the cell's centre (a map's target): a
map uses witnesses as warm starts (:func:`vgt.maps.workspace` with
``reuse=True``), never as a row's verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..distance import pack_obstacles
from ..errors import AssemblyError, InputError
from ..scene import Scene
from ..truss import member_table, self_clearance
from .targets import TargetSet

__all__ = ["CHECK_PER_CELL", "ForwardMap", "binning_shape", "forward_covered", "forward_map"]

#: Samples of a cell checked from scratch, best screened margin first, before the
#: cell is given up (the batch screen leaves out the adjacent modules, the normal
#: goal and the loads, which the check judges).
CHECK_PER_CELL = 3

#: Samples screened per kernel call (bounds the memory of a batch).
CHUNK = 4096


@dataclass(frozen=True)
class ForwardMap:
    """Witnesses of the cells of a box, from sampled configurations.

    Attributes
    ----------
    actuators : array, shape (k, n, 3)
        One witness configuration per certified cell (length unit), each
        passing the from-scratch check but for the tip.
    tips : array, shape (k, 3)
        Their tips (length unit), inside the box.
    cells : array of int64, shape (k,)
        Their cells: flat C-order indices into ``shape``.
    shape : tuple of 3 int
        Cells per axis of the binning grid.
    lower, upper : array, shape (3,)
        Corners of the box (length unit).
    n_samples : int
        Configurations sampled.
    n_screened : int
        Samples that passed the batch screen (any tip, in the box or not).
    n_in_box : int
        Of those, the ones whose tip lies in the box.
    n_checked : int
        From-scratch checks run.
    seconds : float
        Wall-clock time of the whole map (s).
    screen_seconds : float
        Of which the sampling and the batch screen (s).
    """

    actuators: np.ndarray
    tips: np.ndarray
    cells: np.ndarray
    shape: tuple[int, int, int]
    lower: np.ndarray
    upper: np.ndarray
    n_samples: int
    n_screened: int
    n_in_box: int
    n_checked: int
    seconds: float
    screen_seconds: float

    @property
    def n_cells(self) -> int:
        """Certified cells (witnesses)."""
        return len(self.cells)

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready counts and times (what a map's summary records)."""
        return {
            "n_samples": self.n_samples,
            "n_screened": self.n_screened,
            "n_in_box": self.n_in_box,
            "n_checked": self.n_checked,
            "n_cells": self.n_cells,
            "seconds": self.seconds,
            "screen_seconds": self.screen_seconds,
        }


def binning_shape(targets: TargetSet) -> tuple[int, int, int]:
    """The cells a forward map bins on: the grid's, or about one cell per sample target."""
    if targets.kind == "grid":
        return targets.shape
    span = np.subtract(targets.upper, targets.lower)
    h = (targets.box_volume / targets.n) ** (1.0 / 3.0)
    nx, ny, nz = (max(1, int(np.ceil(s / h - 1e-9))) for s in span)
    return (nx, ny, nz)


def _screen(scene: Scene, act: np.ndarray, packed) -> np.ndarray:
    """Least margin of each sample (k, n, 3): obstacles less ``clearance``, self less its need.

    NaN for a sample that does not assemble.
    """
    opts = scene.planner
    geom = scene.module
    k = len(act)
    margin = np.full(k, np.inf)
    ok = np.ones(k, dtype=bool)
    if packed is not None:
        kinds, params = packed
        ends = np.ascontiguousarray(member_table(scene.n_modules, geom.joint_offset > 0).ends)
        out = np.empty((k, len(kinds)))
        first = 0
        while first < k:  # the kernel stops at a sample that does not assemble: skip it
            bad, _ = kernels.motion.capped_sample_margins(
                geom.packed, act[first:], ends, kinds, params,
                opts.member_radius, float(opts.clearance), np.inf, out[first:],
            )  # fmt: skip
            if bad < 0:
                break
            ok[first + bad] = False
            first += bad + 1
        margin = np.where(ok, out.min(axis=1, initial=np.inf), np.nan)
    if scene.n_modules >= 3:
        own = np.full(k, np.nan)
        rows = np.flatnonzero(ok)
        try:
            own[rows] = self_clearance(geom, act[rows], opts.member_radius)
        except AssemblyError:  # obstacles had no kernel to sort these out: one at a time
            for j in rows:
                try:
                    own[j] = self_clearance(geom, act[j], opts.member_radius)
                except AssemblyError:
                    pass
        margin = np.minimum(margin, own - opts.required_self_clearance)
    return margin


def _tips(geom, act: np.ndarray) -> np.ndarray:
    """Tips of configurations (k, n, 3), shape (k, 3); NaN for one that does not assemble."""
    from ..chain import chain_fk

    try:
        return chain_fk(geom, act).nodes[:, -1]
    except AssemblyError:  # nothing screened it out (no obstacle, n < 3): one at a time
        out = np.full((len(act), 3), np.nan)
        for j, a in enumerate(act):
            try:
                out[j] = chain_fk(geom, a).nodes[-1]
            except AssemblyError:
                pass
        return out


def forward_map(
    scene: Scene,
    targets: TargetSet,
    samples: int,
    seed: int = 0,
) -> ForwardMap:
    """Sample configurations, screen them, bin their tips on the box's cells, check a witness each.

    Parameters
    ----------
    scene : Scene
    targets : TargetSet
        The map's targets: their box, and their grid's cells (for samples,
        :func:`binning_shape`).
    samples : int >= 0
        Configurations to sample, uniform in the actuator box.
    seed : int >= 0
        Seed of the samples.

    Returns
    -------
    ForwardMap

    Raises
    ------
    InputError
        A bad ``samples`` or ``seed``.
    """
    from ..planning.physical.check import check_configuration

    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 0:
        raise InputError("forward_samples", samples, "expected an integer >= 0")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError("seed", seed, "expected an integer >= 0")
    t0 = time.perf_counter()
    g, n = scene.module, scene.n_modules
    rng = np.random.default_rng([int(seed), 24])
    packed = pack_obstacles(scene.obstacles) if scene.obstacles else None
    lo, hi = np.asarray(targets.lower), np.asarray(targets.upper)
    shape = binning_shape(targets)
    keep_act, keep_tip, keep_margin = [], [], []
    n_screened = 0
    for a in range(0, int(samples), CHUNK):
        k = min(CHUNK, int(samples) - a)
        act = np.ascontiguousarray(g.actuator_min + (g.actuator_max - g.actuator_min)
                                   * rng.random((k, n, 3)))  # fmt: skip
        if scene.obstacles and packed is None:  # no compiled distance: every sample checked
            margin = np.zeros(k)
        else:
            margin = _screen(scene, act, packed)
        good = margin >= 0.0
        n_screened += int(good.sum())
        if not good.any():
            continue
        tips = _tips(g, act[good])
        inside = np.all((tips >= lo) & (tips <= hi), axis=1)
        keep_act.append(act[good][inside])
        keep_tip.append(tips[inside])
        keep_margin.append(margin[good][inside])
    screen_s = time.perf_counter() - t0
    if keep_tip:
        acts, tips, margins = (np.concatenate(x) for x in (keep_act, keep_tip, keep_margin))
    else:
        acts, tips, margins = np.zeros((0, n, 3)), np.zeros((0, 3)), np.zeros(0)
    steps = (hi - lo) / np.asarray(shape, dtype=float)
    ijk = np.minimum(((tips - lo) / steps).astype(np.int64), np.asarray(shape) - 1)
    cell = np.ravel_multi_index(ijk.T, shape) if len(tips) else np.zeros(0, dtype=np.int64)
    order = np.lexsort((-margins, cell))  # by cell, best margin first
    w_act, w_tip, w_cell = [], [], []
    n_checked = 0
    tried: dict[int, int] = {}
    done: set[int] = set()
    for j in order:
        c = int(cell[j])
        if c in done or tried.get(c, 0) >= CHECK_PER_CELL:
            continue
        tried[c] = tried.get(c, 0) + 1
        n_checked += 1
        try:
            chk = check_configuration(scene, tips[j], acts[j], check_tip=False, packed=packed)
        except AssemblyError:
            continue
        if chk.violations:
            continue
        done.add(c)
        w_act.append(acts[j])
        w_tip.append(chk.tip)
        w_cell.append(c)
    return ForwardMap(
        actuators=np.array(w_act).reshape(-1, n, 3),
        tips=np.array(w_tip).reshape(-1, 3),
        cells=np.array(w_cell, dtype=np.int64),
        shape=shape,
        lower=lo,
        upper=hi,
        n_samples=int(samples),
        n_screened=n_screened,
        n_in_box=len(tips),
        n_checked=n_checked,
        seconds=time.perf_counter() - t0,
        screen_seconds=screen_s,
    )


def forward_covered(forward: ForwardMap, points: np.ndarray) -> np.ndarray:
    """Whether each point (k, 3) lies in a cell of ``forward`` that has a witness, shape (k,)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not forward.n_cells or not len(pts):
        return np.zeros(len(pts), dtype=bool)
    lo, hi = forward.lower, forward.upper
    shape = np.asarray(forward.shape)
    inside = np.all((pts >= lo) & (pts <= hi), axis=1)
    ijk = np.clip(((pts - lo) / ((hi - lo) / shape)).astype(np.int64), 0, shape - 1)
    cell = np.ravel_multi_index(ijk.T, forward.shape)
    return inside & np.isin(cell, forward.cells)
