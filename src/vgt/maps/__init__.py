"""Workspace maps and design sweeps, planned on Dask.

- :func:`workspace` -- plan every target of a grid or of uniform samples in a
  box; the per-target table (Parquet), counts per status, the reachable volume
  with its interval;
- :func:`sweep` -- the same map for every design of a parameter grid;
- :func:`plan_many` -- a list of targets on the same engine, results in order;
- :func:`forward_map` -- sampled clear configurations binned by their tips, one
  checked witness per cell (the warm starts of ``workspace(..., reuse=True)``).

The data only: ``vgt.workspace`` and ``vgt.sweep`` (:mod:`vgt.mapping`) run
these and add the pictures (:mod:`vgt.viz.pictures`, :mod:`vgt.viz.sweep_plots`).

Importing this package imports neither Dask nor pyarrow (extra ``workspace``);
they are imported when a map runs.
"""

from __future__ import annotations

from .api import WorkspaceResult, workspace
from .forward import ForwardMap, forward_map
from .many import plan_many
from .sweep import PARAMETERS, SweepResult, design_scene, sweep
from .targets import MAX_UNCONFIRMED, TargetSet, make_targets
from .volume import VolumeEstimate, grid_volume, sample_volume

__all__ = [
    "MAX_UNCONFIRMED",
    "PARAMETERS",
    "ForwardMap",
    "SweepResult",
    "TargetSet",
    "VolumeEstimate",
    "WorkspaceResult",
    "design_scene",
    "forward_map",
    "grid_volume",
    "make_targets",
    "plan_many",
    "sample_volume",
    "sweep",
    "workspace",
]
