"""Plots (matplotlib, optional extra ``plot``) and the self-contained HTML viewer.

Nothing heavy is imported here: ``vgt.viz.plots`` imports matplotlib when used,
``vgt.viz.viewer`` needs only numpy.
"""

from __future__ import annotations

__all__ = ["write_viewer_html"]


def write_viewer_html(path, scene, motion=None, target=None, **options):
    """Write the HTML viewer; see :func:`vgt.viz.viewer.write_viewer_html`."""
    from .viewer import write_viewer_html as _write

    return _write(path, scene, motion, target, **options)
