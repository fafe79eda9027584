"""``vgt.workspace`` and ``vgt.sweep``: a map (or a sweep of maps) and its pictures.

The maps layer (:mod:`vgt.maps`) plans and writes the data; the pictures are
drawn here, above both it and :mod:`vgt.viz`: the slices, the reached set in
3D and the viewer page of each map (:func:`vgt.viz.pictures.write_map_pictures`),
and a sweep's plots (:func:`vgt.viz.sweep_plots.write_sweep_plots`). Nothing
heavy is imported before a map runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .maps.api import WorkspaceResult
    from .maps.sweep import SweepResult
    from .scene import Scene

__all__ = ["sweep", "workspace"]


def workspace(
    scene: Scene, box: ArrayLike, step: Any = None, *, pictures: bool = True, **options: Any
) -> WorkspaceResult:
    """Plan every target of a grid or of uniform samples in ``box``; map what is reached.

    Parameters
    ----------
    scene : Scene
    box : array_like, 6 numbers
        ``(x0, y0, z0, x1, y1, z1)`` (length unit).
    step : float or 3 floats, optional
        Grid step; or ``samples=N`` (and ``seed``) in ``options``.
    pictures : bool
        With an ``out`` folder: also write ``slice_x.png``, ``slice_y.png``,
        ``slice_z.png``, ``reachable_3d.png`` (matplotlib, extra ``plot``) and
        ``reachable.html`` (the 3D viewer), listed in ``summary.json``; for a
        scene with ``[loads]`` also ``loads_x.png``, ``loads_y.png``,
        ``loads_z.png`` (force margin and tip deflection per target).
    **options
        As for :func:`vgt.maps.api.workspace` (``out``, ``samples``, ``method``,
        ``workers``, ``scheduler``, ``resume``, ...).

    Returns
    -------
    WorkspaceResult
    """
    from .maps.api import workspace as plan_map

    res = plan_map(scene, box, step, **options)
    if pictures:
        _draw(res, scene)
    return res


def sweep(
    scene: Scene,
    parameters: dict[str, Any],
    box: ArrayLike,
    step: Any = None,
    *,
    pictures: bool = True,
    **options: Any,
) -> SweepResult:
    """Map the workspace of every design of the ``parameters`` grid over the same targets.

    Parameters
    ----------
    scene : Scene
    parameters : dict
        ``{name: [values]}`` for names in :data:`vgt.maps.sweep.PARAMETERS`.
    box, step
        As for :func:`workspace`.
    pictures : bool
        With an ``out`` folder: each design's map pictures (as :func:`workspace`)
        and ``sweep_<metric>.png``, each metric against each parameter.
    **options
        As for :func:`vgt.maps.sweep.sweep`.

    Returns
    -------
    SweepResult
    """
    from .maps.sweep import design_scene
    from .maps.sweep import sweep as plan_sweep

    res = plan_sweep(scene, parameters, box, step, **options)
    if pictures and res.folder is not None:
        from .viz.sweep_plots import write_sweep_plots

        for design, one in zip(res.designs, res.maps, strict=True):
            _draw(one, design_scene(scene, design))
        res.files.update(write_sweep_plots(res, res.folder))
    return res


def _draw(res: WorkspaceResult, scene: Scene) -> None:
    """The map's pictures into its folder, then its summary again (it lists them)."""
    if res.folder is None:
        return
    from .viz.pictures import write_map_pictures

    res.files.update(write_map_pictures(res, scene, res.folder))
    res.write_summary()
