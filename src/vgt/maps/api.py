"""The reachable map of a scene over a box, planned on Dask (what ``vgt.workspace`` runs).

This module computes and writes the map's data; its pictures are drawn above
it, by :func:`vgt.workspace` (:func:`vgt.viz.pictures.write_map_pictures`).
"""

from __future__ import annotations

import contextlib
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..scene import Scene
from .engine import EngineStats, dask_client, run_batches
from .forward import ForwardMap, forward_covered, forward_map
from .store import RunStore, canonical
from .targets import TargetSet, make_targets
from .tasks import METHODS, plan_range
from .volume import VolumeEstimate, grid_volume, sample_volume

__all__ = ["WorkspaceResult", "workspace"]


@dataclass
class WorkspaceResult:
    """A workspace map.

    Attributes
    ----------
    table : pyarrow.Table
        One row per target, sorted by ``target_index``: ``x, y, z, status,
        success, reached, tip_error, min_clearance, min_self_clearance,
        stroke_margin, tip_x, tip_y, tip_z, solve_time, l<module>_<k>`` (see
        :mod:`vgt.maps.tasks`).
    targets : TargetSet
    method : str
    counts : dict of str to int
        Targets per status.
    volume : VolumeEstimate
        Volume of the reached targets' region, with its interval.
    resumed : int
        Targets taken from an earlier, interrupted run in the folder.
    cluster : dict
        The Dask cluster it ran on (kind, scheduler, workers, threads, dask).
    stats : EngineStats
        Tasks, batch size, planning and wall time of this run.
    forward : ForwardMap or None
        With ``reuse``: the forward map whose witnesses were the warm starts.
    folder : Path or None
        Where it was written (None for an in-memory map).
    files : dict of str to Path
        ``points``, ``summary``, ``manifest``, ``reachable``; with the pictures
        of :func:`vgt.workspace`, also ``slice_x``, ``slice_y``, ``slice_z``,
        ``reachable_3d``, ``viewer``.
    """

    table: Any
    targets: TargetSet
    method: str
    counts: dict[str, int]
    volume: VolumeEstimate
    resumed: int
    cluster: dict[str, Any]
    stats: EngineStats
    forward: ForwardMap | None = None
    folder: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def n_targets(self) -> int:
        """Number of targets."""
        return self.table.num_rows

    @property
    def n_success(self) -> int:
        """Targets whose plan succeeded."""
        return int(self.column("success").sum())

    @property
    def n_reached(self) -> int:
        """Targets reached: success and tip within ``tip_tol``."""
        return int(self.column("reached").sum())

    def column(self, name: str) -> np.ndarray:
        """One column of :attr:`table` as a numpy array, shape (n_targets,)."""
        return self.table.column(name).to_numpy(zero_copy_only=False)

    @property
    def points(self) -> np.ndarray:
        """Targets, shape (n_targets, 3)."""
        return np.column_stack([self.column(c) for c in "xyz"])

    def summary(self) -> dict[str, Any]:
        """What ``DIR/summary.json`` holds (JSON-ready)."""
        return {
            "n_targets": self.n_targets,
            "n_success": self.n_success,
            "n_reached": self.n_reached,
            "counts": self.counts,
            "volume": self.volume.to_dict(),
            "cluster": self.cluster,
            "resumed": self.resumed,
            "method": self.method,
            "targets": self.targets.to_dict(),
            "run": self.stats.to_dict(),
            **({} if self.forward is None else {"reuse": self.reuse_summary()}),
            "files": {k: str(v) for k, v in self.files.items()},
        }

    def reuse_summary(self) -> dict[str, Any]:
        """With ``reuse``: the forward map's counts and times, and the rows per ``start``.

        ``starts`` counts the rows by the start that answered
        (:data:`vgt.maps.tasks.START_LABELS`; ``"none"`` for no witness near).
        ``forward_cells_reached`` counts reached targets in a cell with a
        forward-map witness.
        """
        if self.forward is None:
            raise InputError("reuse", False, "the map was planned without reuse")
        starts = self.column("start")
        labels, counts = np.unique(np.where(starts == "", "none", starts), return_counts=True)
        out: dict[str, Any] = dict(self.forward.to_dict())
        out["starts"] = {str(k): int(c) for k, c in zip(labels, counts, strict=True)}
        out["forward_cells_reached"] = int(forward_covered(self.forward, self.points)
                                           [self.column("reached")].sum())  # fmt: skip
        return out

    def write_summary(self) -> Path:
        """Write ``DIR/summary.json`` (:meth:`summary`), e.g. again after files were added.

        Raises
        ------
        InputError
            For an in-memory map (no ``folder``).
        """
        if self.folder is None:
            raise InputError("folder", None, "an in-memory map has no folder to write to")
        self.files["summary"] = Path(self.folder) / "summary.json"
        return RunStore.write_json_file(self.files["summary"], self.summary())


def _check(scene: Scene, method: str, tip_tol) -> float:
    if not isinstance(scene, Scene):
        raise InputError("scene", type(scene).__name__, "expected a vgt.Scene")
    if method not in METHODS:
        raise InputError("method", method, f"expected one of {', '.join(METHODS)}")
    if method == "paper":
        from ..planning.api import paper_problem

        paper_problem(scene, np.ones(3))  # the paper's model: spheres only
    tol = 1e-6 * scene.module.batten if tip_tol is None else tip_tol
    if isinstance(tol, bool) or not isinstance(tol, int | float) or not tol >= 0:
        raise InputError("tip_tol", tip_tol, "expected a number >= 0 (length unit)")
    return float(tol)


#: Configurations of a map's forward map with ``reuse`` (about 11 us each on the
#: paper's scene, benchmarks/README.md).
FORWARD_SAMPLES = 20_000


def _check_reuse(reuse, forward_samples, method: str) -> None:
    if not isinstance(reuse, bool):
        raise InputError("reuse", reuse, "expected True or False")
    if (
        isinstance(forward_samples, bool)
        or not isinstance(forward_samples, int | np.integer)
        or forward_samples < 0
    ):
        raise InputError("forward_samples", forward_samples, "expected an integer >= 0")
    if reuse and method != "default":
        raise InputError("reuse", reuse, f'warm starts are for method "default", not "{method}"')


def workspace(
    scene: Scene,
    box,
    step=None,
    *,
    samples: int | None = None,
    seed: int = 0,
    method: str = "default",
    out=None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    confirm: bool = False,
    tip_tol: float | None = None,
    batch_size: int | None = None,
    options: dict[str, Any] | None = None,
    progress: bool = True,
    client=None,
    connect_timeout: float = 10.0,
    reuse: bool = False,
    forward_samples: int = FORWARD_SAMPLES,
) -> WorkspaceResult:
    """Plan every target of a grid or of uniform samples in ``box``; map what is reached.

    Parameters
    ----------
    scene : Scene
    box : array_like, 6 numbers
        ``(x0, y0, z0, x1, y1, z1)`` (length unit).
    step : float or 3 floats, optional
        Grid step (the targets are cell centres; see :mod:`vgt.maps.targets`).
    samples : int, optional
        Number of uniform samples instead of a grid; ``seed`` seeds them.
    seed : int
    method : {"default", "paper"}
        ``"default"``: the physically valid planner per target; ``"paper"``:
        problem (17) through its vectorised batch solver, with the actuator
        checks :func:`vgt.plan` applies.
    out : path, optional
        Output folder: ``points.parquet``, ``summary.json``, ``manifest.json``,
        ``parts/`` and ``reachable.json`` (:func:`vgt.workspace` adds the
        pictures). None: in memory only.
    workers : int, optional
        Worker processes of the embedded local cluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler to run on instead.
    resume : bool
        Continue the folder's interrupted run: finished targets are not planned again.
    confirm : bool
        Allow more than :data:`~vgt.maps.targets.MAX_UNCONFIRMED` targets.
    tip_tol : float, optional
        Largest tip error of a reached target (default ``1e-6 * batten``).
    batch_size : int, optional
        Targets per task; default: measured (overhead under 10 % of planning).
    options : dict, optional
        Planner options (:func:`vgt.plan`'s for "default"; the batch
        solver's for "paper").
    progress : bool
        Show a progress bar.
    client : distributed.Client, optional
        Use this client (``workers`` and ``scheduler`` are then ignored).
    connect_timeout : float
        Seconds to wait for ``scheduler`` (s).
    reuse : bool
        Reuse what was found (method "default" only): first a forward map
        (:func:`vgt.maps.forward.forward_map`, ``forward_samples``
        configurations, seeded by ``seed``) gives clear witness
        configurations in the box's cells; then each target that the single
        :func:`vgt.plan` refuses without a proof, and with a witness within
        :data:`~vgt.maps.tasks.REUSE_RADIUS` battens (the forward map's, or a
        target reached earlier in the same task), is planned once more from
        it (``start``); that plan is the row if it succeeds, the single plan
        otherwise. **With reuse a row may reach
        a target that** :func:`vgt.plan` **alone refuses** (a bounded local
        search, "not a proof"); it never fails where the single plan
        succeeds, and every success passed the check from scratch. The
        ``start`` column and ``summary.json``'s ``reuse`` say which rows a
        warm start answered. Default False: every row is what a single
        :func:`vgt.plan` says.
    forward_samples : int
        Configurations of the forward map with ``reuse`` (0: neighbours only).

    Returns
    -------
    WorkspaceResult

    Raises
    ------
    InputError
        Bad box, step, samples, method, options, workers, scheduler, reuse or
        forward_samples (reuse with method "paper").
    RunMismatchError
        ``out`` holds a run of another scene or options, or a run and no ``resume``.
    """
    tol = _check(scene, method, tip_tol)
    targets = make_targets(box, step, samples, seed, confirm)
    opts = dict(options or {})
    if batch_size is not None and (
        isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1
    ):
        raise InputError("batch_size", batch_size, "expected an integer >= 1")
    _check_reuse(reuse, forward_samples, method)
    plan_range(scene, targets, 0, 1, method, opts, tol)  # bad options fail here, not on a worker
    request = {
        "scene": canonical(scene.to_dict()),  # the scene-file form: stable, readable
        "method": method,
        "options": canonical(opts),
        "targets": canonical(targets.to_dict()),
        "tip_tol": canonical(tol),
    }
    forward = None
    if reuse:
        request["reuse"] = {"forward_samples": int(forward_samples)}
        forward = forward_map(scene, targets, int(forward_samples), targets.seed)
    job = _Job(scene, targets, method, opts, tol, batch_size, progress, forward)
    connect = {
        "client": client,
        "workers": workers,
        "scheduler": scheduler,
        "timeout": connect_timeout,
    }
    if out is None:
        with tempfile.TemporaryDirectory(prefix="vgt-workspace-") as tmp:
            res = _run(job, RunStore(tmp, request), False, connect)
            res.table = res.table.combine_chunks()  # read before the folder goes
            res.folder = None
            return res
    store = RunStore(out, request)
    res = _run(job, store, resume, connect)
    _write(res, store)
    return res


@dataclass
class _Job:
    """What to plan: the scene, the targets, the method and its options."""

    scene: Scene
    targets: TargetSet
    method: str
    options: dict[str, Any]
    tip_tol: float
    batch: int | None
    progress: bool
    forward: ForwardMap | None = None


@contextlib.contextmanager
def _cluster(client, workers, scheduler, timeout):
    """The given client, or one :func:`dask_client` opens (and closes)."""
    if client is not None:
        from .engine import describe_cluster

        yield client, describe_cluster(client, "given")
        return
    with dask_client(workers, scheduler, timeout) as pair:
        yield pair


def _run(job: _Job, store: RunStore, resume: bool, connect: dict[str, Any]) -> WorkspaceResult:
    targets = job.targets
    store.open(resume)
    pending = ~store.done(targets.n)
    resumed = targets.n - int(pending.sum())
    stats = EngineStats(cluster={"kind": "none", "workers": 0})  # nothing left to plan
    if pending.any():
        with _cluster(**connect) as (cl, info):
            stats.cluster = info
            run_batches(
                cl,
                job.scene,
                targets,
                pending,
                store,
                job.method,
                job.options,
                job.tip_tol,
                batch=job.batch,
                progress=job.progress,
                stats=stats,
                reuse=job.forward,
            )
    table = store.read_all()
    import pyarrow as pa
    import pyarrow.compute as pc

    tally = pc.value_counts(table.column("status").cast(pa.string())).to_pylist()
    reached = table.column("reached").to_numpy(zero_copy_only=False)
    if targets.kind == "grid":
        volume = grid_volume(
            reached.reshape(targets.shape), targets.cell_volume, targets.box_volume
        )
    else:
        volume = sample_volume(int(reached.sum()), targets.n, targets.box_volume)
    return WorkspaceResult(
        table=table,
        targets=targets,
        method=job.method,
        counts={t["values"]: int(t["counts"]) for t in sorted(tally, key=lambda t: t["values"])},
        volume=volume,
        resumed=resumed,
        cluster=stats.cluster,
        stats=stats,
        forward=job.forward,
        folder=store.folder,
    )


def _write(res: WorkspaceResult, store: RunStore) -> None:
    from .view_data import reachable_data

    res.files["manifest"] = store.manifest_path
    res.files["points"] = store.write_table(res.table)
    res.files["reachable"] = store.write_json("reachable.json", reachable_data(res), compact=True)
    res.write_summary()
