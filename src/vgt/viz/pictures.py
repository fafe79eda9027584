"""Pictures of a workspace map: slices by status and clearance, the reached set in 3D, the viewer.

Drawn from a :class:`~vgt.maps.api.WorkspaceResult` (the maps layer computes,
this module draws: :func:`vgt.workspace` calls :func:`write_map_pictures`).
matplotlib is imported inside the functions (extra ``plot``). Each slice is
the grid layer through the middle of an axis (for a grid), or the samples
within a tenth of the box of the mid-plane (for samples).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..maps.view_data import MAX_VIEW_POINTS, view_index, view_labels
from .plots import plot_configuration, pyplot, save_figure

__all__ = [
    "STATUS_COLORS",
    "plot_load_slice",
    "plot_reachable_3d",
    "plot_slice",
    "write_load_slices",
    "write_map_pictures",
    "write_reachable_3d",
    "write_reachable_html",
    "write_slices",
]

#: Colour of each plan status in the pictures.
STATUS_COLORS = {
    "reached": "#2e9e4f",
    "converged, tip short": "#f1c40f",
    "unreachable": "#bdc3c7",
    "stroke_violation": "#e67e22",
    "infeasible": "#c0392b",
    "iteration_limit": "#8e44ad",
    "qp_failure": "#34495e",
    "line_search_failure": "#7f8c8d",
}


def _slab(res, axis: int) -> np.ndarray:
    """Bool mask of the targets in the slice through the middle of ``axis``."""
    pts = res.points
    lo, hi = res.targets.lower[axis], res.targets.upper[axis]
    if res.targets.kind == "grid":
        layers = np.unique(pts[:, axis])
        mid = layers[len(layers) // 2]
        return pts[:, axis] == mid
    mid = 0.5 * (lo + hi)
    return np.abs(pts[:, axis] - mid) <= 0.05 * (hi - lo)


def plot_slice(res, axis: int = 2, axes=None):
    """Draw the slice normal to ``axis`` (0, 1, 2 = x, y, z): status left, clearance right.

    Parameters
    ----------
    res : WorkspaceResult
    axis : int
    axes : pair of matplotlib Axes, optional

    Returns
    -------
    pair of matplotlib Axes
    """
    axes, mask, (u, v), size = _slice_frame(res, axis, axes)
    pts = res.points[mask]
    reached = res.column("reached")[mask]
    label = np.where(reached, "reached", res.column("status")[mask]).astype(object)
    label[(label == "converged")] = "converged, tip short"  # the paper's k trades reach
    ax = axes[0]
    for name in sorted(set(label.tolist())):
        sel = label == name
        color = STATUS_COLORS.get(name, "#1f5fa8")
        ax.scatter(
            pts[sel, u],
            pts[sel, v],
            s=size,
            marker="s",
            color=color,
            label=f"{name} ({int(sel.sum())})",
        )
    if label.size:  # a slice with no targets has nothing to label
        ax.legend(fontsize=7, loc="best")
    ax.set_title("status")
    _clearance_panel(
        axes[1],
        pts[:, [u, v]],
        res.column("success")[mask],
        res.column("min_clearance")[mask],
        size,
    )
    lo, hi = res.targets.lower[axis], res.targets.upper[axis]
    if res.targets.kind == "grid":
        where = f"{'xyz'[axis]} = {pts[0, axis]:.6g}" if len(pts) else "empty"
    else:
        where = f"|{'xyz'[axis]} - {0.5 * (lo + hi):.6g}| <= {0.05 * (hi - lo):.6g}"
    return _finish_slice(axes, u, v, f"{res.method} map, slice {where}")


def _slice_frame(res, axis: int, axes):
    """The two panels (new if None), the slice's mask, its in-plane axes and the marker size."""
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    mask = _slab(res, axis)
    size = max(2.0, min(60.0, 12000.0 / max(int(mask.sum()), 1)))
    return axes, mask, [a for a in range(3) if a != axis], size


def _finish_slice(axes, u: int, v: int, title: str):
    """Label both panels' axes, make them equal, and give the figure its title."""
    for a in axes:
        a.set_xlabel("xyz"[u])
        a.set_ylabel("xyz"[v])
        a.set_aspect("equal", adjustable="datalim")
    axes[0].figure.suptitle(title)
    return axes


def _clearance_panel(ax, uv: np.ndarray, success: np.ndarray, clear: np.ndarray, size: float):
    """Successful plans coloured by their clearance; the other targets in light grey."""
    ax.scatter(uv[~success, 0], uv[~success, 1], s=size, marker="s", color="#eeeeee")
    shown = success & np.isfinite(clear)
    if shown.any():
        sc = ax.scatter(
            uv[shown, 0], uv[shown, 1], s=size, marker="s", c=clear[shown], cmap="viridis"
        )
        ax.figure.colorbar(sc, ax=ax, label="min clearance of the plan")
        ax.set_title("clearance of successful plans")
    elif success.any():
        ax.scatter(uv[success, 0], uv[success, 1], s=size, marker="s", color="#2e9e4f")
        ax.set_title("successful plans (no obstacle: clearance unbounded)")
    else:
        ax.set_title("clearance (no successful plan in this slice)")


def write_slices(res, folder) -> dict[str, Path]:
    """Write ``slice_x.png``, ``slice_y.png`` and ``slice_z.png``; return their paths."""
    return _write_three(res, folder, plot_slice, "slice")


def _write_three(res, folder, plot, stem: str) -> dict[str, Path]:
    """``plot(res, axis)`` for the three axes, written to ``folder/<stem>_<axis>.png``."""
    pyplot()
    return {
        f"{stem}_{name}": save_figure(
            plot(res, axis)[0].figure, Path(folder) / f"{stem}_{name}.png"
        )
        for axis, name in enumerate("xyz")
    }


def plot_reachable_3d(res, scene, ax=None, max_points: int = 20_000):
    """The arm at its start, the obstacles, and the reached targets (by clearance) in 3D.

    Returns
    -------
    mpl_toolkits.mplot3d.Axes3D
    """
    ax = plot_configuration(scene, ax=ax)
    reached = np.flatnonzero(res.column("reached"))
    if reached.size:
        pick = reached[
            np.unique(
                np.linspace(0, reached.size - 1, min(reached.size, max_points))
                .round()
                .astype(np.int64)
            )
        ]
        pts = res.points[pick]
        clear = res.column("min_clearance")[pick]
        finite = np.isfinite(clear)
        if finite.any():
            sc = ax.scatter(*pts[finite].T, c=clear[finite], s=2, cmap="viridis", alpha=0.5)
            ax.figure.colorbar(sc, ax=ax, shrink=0.6, label="min clearance")
        if (~finite).any():
            ax.scatter(*pts[~finite].T, s=2, color="#2e9e4f", alpha=0.5, label="reached")
    ax.set_title(f"reached targets: {int(reached.size)} of {res.n_targets} ({res.method} method)")
    return ax


def write_reachable_3d(res, scene, folder) -> Path:
    """Write ``reachable_3d.png`` (:func:`plot_reachable_3d`); return its path."""
    pyplot()
    return save_figure(plot_reachable_3d(res, scene).figure, Path(folder) / "reachable_3d.png")


def write_reachable_html(res, scene, folder, max_points: int = MAX_VIEW_POINTS) -> Path:
    """Write ``reachable.html``: the 3D viewer with the arm and the map's targets by status.

    The targets proved or found ``"unreachable"`` are left out (they would hide
    the reachable set; the title gives their count), unless every target is;
    a map of more than ``max_points`` targets is evenly decimated.
    """
    from .viewer import write_viewer_html

    labels = view_labels(res)
    keep = np.flatnonzero(labels != "unreachable")
    if keep.size == 0:
        keep = np.arange(res.n_targets)
    keep = keep[view_index(keep.size, max_points)]
    hidden = int((labels == "unreachable").sum()) if keep.size < res.n_targets else 0
    return write_viewer_html(
        Path(folder) / "reachable.html",
        scene,
        points=res.points[keep],
        statuses=labels[keep],
        title=f"vgt workspace map ({res.method} method): {res.n_reached} reached, "
        f"{hidden} unreachable not drawn",
    )


def _value_panel(ax, uv, success, values, size: float, label: str, what: str) -> None:
    """Successful plans coloured by ``values``; the other targets (and NaN values) light grey."""
    shown = success & np.isfinite(values)
    ax.scatter(uv[~shown, 0], uv[~shown, 1], s=size, marker="s", color="#eeeeee")
    if shown.any():
        sc = ax.scatter(
            uv[shown, 0], uv[shown, 1], s=size, marker="s", c=values[shown], cmap="viridis"
        )
        ax.figure.colorbar(sc, ax=ax, label=label)
        ax.set_title(f"{what} of successful plans")
    else:
        ax.set_title(f"{what} (none in this slice)")


def plot_load_slice(res, axis: int = 2, axes=None):
    """Draw the slice normal to ``axis``: force margin left, tip deflection right.

    For a map of a scene with ``[loads]`` (its ``force_margin`` and
    ``deflection`` columns, :func:`vgt.maps.tasks.load_columns`).

    Parameters
    ----------
    res : WorkspaceResult
    axis : int
    axes : pair of matplotlib Axes, optional

    Returns
    -------
    pair of matplotlib Axes
    """
    axes, mask, (u, v), size = _slice_frame(res, axis, axes)
    uv = res.points[mask][:, [u, v]]
    success = res.column("success")[mask]
    margin = res.column("force_margin")[mask]
    _value_panel(axes[0], uv, success, margin, size, "actuator_force_max - max |f|", "force margin")
    deflection = res.column("deflection")[mask]
    _value_panel(axes[1], uv, success, deflection, size, "|tip deflection|", "tip deflection")
    return _finish_slice(
        axes, u, v, f"{res.method} map under the load, slice normal to {'xyz'[axis]}"
    )


def write_load_slices(res, folder) -> dict[str, Path]:
    """Write ``loads_x.png``, ``loads_y.png``, ``loads_z.png`` (:func:`plot_load_slice`)."""
    return _write_three(res, folder, plot_load_slice, "loads")


def write_map_pictures(res, scene, folder) -> dict[str, Path]:
    """Write every picture of a map into ``folder``; return their paths by name.

    ``slice_x``, ``slice_y``, ``slice_z`` (:func:`write_slices`), ``reachable_3d``
    (:func:`write_reachable_3d`) and ``viewer`` (``reachable.html``,
    :func:`write_reachable_html`); for a scene with ``[loads]`` also
    ``loads_x``, ``loads_y``, ``loads_z`` (:func:`write_load_slices`).
    """
    out = write_slices(res, folder)
    if "force_margin" in res.table.column_names:
        out.update(write_load_slices(res, folder))
    out["reachable_3d"] = write_reachable_3d(res, scene, folder)
    out["viewer"] = write_reachable_html(res, scene, folder)
    return out
