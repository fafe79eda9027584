"""Plots (matplotlib, optional extra ``plot``) and the self-contained 3D viewer (three.js).

Nothing heavy is imported here: ``vgt.viz.plots`` imports matplotlib when used,
``vgt.viz.viewer`` needs only numpy and scipy.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["write_viewer_html"]


def write_viewer_html(
    path: str | Path, scene: Scene, motion: Any = None, target: Any = None, **options: Any
) -> Path:
    """Write the HTML viewer; see :func:`vgt.viz.viewer.write_viewer_html`."""
    from .viewer import write_viewer_html as _write

    return _write(path, scene, motion, target, **options)
