"""``vgt.sweep``: the same workspace map for every design of a parameter grid.

Parameters (each a list of values; the designs are their product):

- ``batten``, ``longeron``, ``joint_offset``: module lengths (length unit);
- ``stroke``: ``(actuator_min, actuator_max)`` pairs;
- ``modules``: number of modules.

Everything else comes from the scene (obstacles, planner options, the paper's
rod model). Design ``i`` is mapped into ``DIR/design-<i>/`` (a resumable map
of its own); ``DIR/sweep.parquet`` and ``DIR/sweep.csv`` have one row per
design. :func:`vgt.sweep` adds the pictures: ``sweep_<metric>.png``
(:mod:`vgt.viz.sweep_plots`) plot the reachable volume, the clearance and the
stroke margin of the reached targets against each parameter, and each design's
folder gets its map's pictures.
"""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import ModuleGeometry
from ..scene import Scene
from .api import WorkspaceResult, workspace

__all__ = ["PARAMETERS", "SweepResult", "design_scene", "sweep"]

#: The parameters a sweep can vary.
PARAMETERS = ("batten", "longeron", "joint_offset", "stroke", "modules")


@dataclass
class SweepResult:
    """A design sweep.

    Attributes
    ----------
    designs : list of dict
        Parameter values of each design (``stroke`` as a pair).
    rows : list of dict
        One per design: its parameters, ``n_reached``, ``volume``,
        ``volume_low``, ``volume_high``, ``fraction``, and over the reached
        targets ``clearance_min``, ``clearance_median``, ``stroke_margin_min``,
        ``stroke_margin_median`` (NaN when none is reached).
    maps : list of WorkspaceResult
    folder : Path or None
    files : dict of str to Path
    """

    designs: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    maps: list[WorkspaceResult]
    folder: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        """One column of :attr:`rows`, shape (n_designs,)."""
        return np.array([r[name] for r in self.rows])


def _values(name: str, values) -> list:
    if name not in PARAMETERS:
        raise InputError("parameters", name, f"unknown parameter (known: {', '.join(PARAMETERS)})")
    vals = list(values) if isinstance(values, list | tuple | np.ndarray) else [values]
    if not vals:
        raise InputError(f"parameters.{name}", values, "expected at least one value")
    out: list[Any] = []
    for v in vals:
        if name == "modules":
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise InputError("parameters.modules", v, "expected integers >= 1")
            out.append(int(v))
        elif name == "stroke":
            pair = np.asarray(v, dtype=float) if np.ndim(v) == 1 else None
            if pair is None or pair.shape != (2,) or not np.all(np.isfinite(pair)):
                raise InputError("parameters.stroke", v, "expected (actuator_min, actuator_max)")
            out.append((float(pair[0]), float(pair[1])))
        else:
            if isinstance(v, bool) or not isinstance(v, int | float | np.number):
                raise InputError(f"parameters.{name}", v, "expected numbers")
            out.append(float(v))
    return out


def design_scene(scene: Scene, design: dict[str, Any]) -> Scene:
    """The scene with one design's parameters.

    Raises
    ------
    InputError
        A design that is not a valid module (named with its values), or a
        change of ``modules`` that the scene's per-module data cannot follow.
    """
    g = scene.module
    lo, hi = design.get("stroke", g.stroke)
    try:
        geom = ModuleGeometry(
            design.get("batten", g.batten),
            design.get("longeron", g.longeron),
            design.get("joint_offset", g.joint_offset),
            lo,
            hi,
        )
    except InputError as err:
        raise InputError("parameters", design, f"not a valid module: {err}") from err
    n = design.get("modules", scene.n_modules)
    paper, planner = scene.paper, scene.planner
    if n != scene.n_modules:
        w = np.asarray(paper.weights)
        if not np.all(w == w[0]):
            raise InputError("parameters.modules", n, "the scene's paper weights differ per module")
        if planner.start is not None:
            raise InputError("parameters.modules", n, "the scene's planner.start has n rows")
        paper = replace(paper, weights=np.full(n, w[0]))
    return replace(scene, module=geom, n_modules=n, paper=paper, planner=planner)


def _row(design: dict[str, Any], res: WorkspaceResult) -> dict[str, Any]:
    reached = res.column("reached")
    clear = res.column("min_clearance")[reached]
    margin = res.column("stroke_margin")[reached]

    def stat(a, f):
        a = a[np.isfinite(a)]
        return float(f(a)) if a.size else float("nan")

    row: dict[str, Any] = {}
    for k, v in design.items():
        if k == "stroke":
            row["actuator_min"], row["actuator_max"] = v
        else:
            row[k] = v
    row.update(
        n_reached=res.n_reached,
        volume=res.volume.value,
        volume_low=res.volume.low,
        volume_high=res.volume.high,
        fraction=res.volume.fraction,
        clearance_min=stat(clear, np.min),
        clearance_median=stat(clear, np.median),
        stroke_margin_min=stat(margin, np.min),
        stroke_margin_median=stat(margin, np.median),
    )
    return row


def sweep(
    scene: Scene,
    parameters: dict[str, Any],
    box,
    step=None,
    *,
    out=None,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = 10.0,
    **map_options: Any,
) -> SweepResult:
    """Map the workspace of every design of the ``parameters`` grid over the same targets.

    Parameters
    ----------
    scene : Scene
        The base design and its world.
    parameters : dict
        ``{name: [values]}`` for names in :data:`PARAMETERS`.
    box, step
        As for :func:`vgt.maps.workspace` (and ``samples``, ``seed``,
        ``method``, ``resume``, ``tip_tol``, ``options``, ... in ``map_options``).
    out : path, optional
        Sweep folder; None: in memory only.
    workers, scheduler, connect_timeout
        The Dask cluster, opened once for every design.

    Returns
    -------
    SweepResult
    """
    from .engine import dask_client

    if not isinstance(parameters, dict) or not parameters:
        raise InputError("parameters", parameters, "expected a dict {name: [values]}")
    grid = {k: _values(k, v) for k, v in parameters.items()}
    designs = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]
    scenes = [design_scene(scene, d) for d in designs]  # every design checked before any map
    folder = None if out is None else Path(out)
    maps = []
    with dask_client(workers, scheduler, connect_timeout) as (client, _):
        for i, sc in enumerate(scenes):
            sub = None if folder is None else folder / f"design-{i:03d}"
            maps.append(workspace(sc, box, step, out=sub, client=client, **map_options))
    res = SweepResult(designs, [_row(d, m) for d, m in zip(designs, maps, strict=True)], maps)
    if folder is not None:
        res.folder = folder
        res.files.update(_write_table(res.rows, folder))
    return res


def _write_table(rows: list[dict[str, Any]], folder: Path) -> dict[str, Path]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder.mkdir(parents=True, exist_ok=True)
    names = list(rows[0])
    pq.write_table(pa.table({k: [r[k] for r in rows] for k in names}), folder / "sweep.parquet")
    with open(folder / "sweep.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=names)
        w.writeheader()
        w.writerows(rows)
    return {"table": folder / "sweep.parquet", "csv": folder / "sweep.csv"}
