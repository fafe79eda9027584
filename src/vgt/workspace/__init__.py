"""Workspace maps and design sweeps, planned on Dask.

- :func:`workspace` -- plan every target of a grid or of uniform samples in a
  box; the per-target table (Parquet), counts per status, the reachable volume
  with its interval, slice pictures;
- :func:`sweep` -- the same map for every design of a parameter grid.

Importing this package imports neither Dask nor pyarrow (extra ``workspace``);
they are imported when a map runs.
"""

from __future__ import annotations

from .api import WorkspaceResult, workspace
from .sweep import PARAMETERS, SweepResult, design_scene, sweep
from .targets import MAX_UNCONFIRMED, TargetSet, make_targets
from .volume import VolumeEstimate, grid_volume, sample_volume

__all__ = [
    "MAX_UNCONFIRMED",
    "PARAMETERS",
    "SweepResult",
    "TargetSet",
    "VolumeEstimate",
    "WorkspaceResult",
    "design_scene",
    "grid_volume",
    "make_targets",
    "sample_volume",
    "sweep",
    "workspace",
]
