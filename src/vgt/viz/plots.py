"""Matplotlib plots of a configuration and of a motion (optional extra ``plot``).

matplotlib is imported inside the functions; every function takes ``ax=None``
(a new figure is made) and returns the axes it drew on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..chain import chain_fk
from ..scene import Scene
from ..truss import MEMBER_KINDS, truss_members
from .viewer import KIND_COLORS

__all__ = [
    "plot_actuators",
    "plot_clearance",
    "plot_configuration",
    "plot_motion_summary",
    "plot_velocities",
    "pyplot",
    "save_figure",
    "save_snapshot",
]


def pyplot():
    """``matplotlib.pyplot``, on the off-screen Agg backend unless a backend is already in use."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 90) -> Path:
    """Write ``fig`` as a PNG to ``path``, close it, and return the path."""
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return Path(path)


def _axes(ax, projection=None):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 5))
    return fig.add_subplot(projection=projection)


def _draw_obstacle(ax, ob, color="#c0392b", alpha=0.25):
    for grid in ob.surface_grids():
        ax.plot_surface(*grid, color=color, alpha=alpha, lw=0)


def _equal_aspect(ax, points):
    lo, hi = points.min(axis=0), points.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def plot_configuration(scene: Scene, actuators=None, *, target=None, tip_path=None, ax=None):
    """Draw every member (coloured by kind), the obstacles, a target and a tip path in 3D.

    Parameters
    ----------
    scene : Scene
    actuators : array, shape (n, 3), optional
        Actuator lengths; default ``scene.start_actuators``.
    target : array_like, shape (3,), optional
        Tip target, drawn as a cross.
    tip_path : array, shape (k, 3), optional
        Tip positions over time.
    ax : mpl_toolkits.mplot3d.Axes3D, optional

    Returns
    -------
    ax
    """
    ax = _axes(ax, "3d")
    act = scene.start_actuators if actuators is None else np.asarray(actuators, dtype=float)
    mem = truss_members(scene.module, pose=chain_fk(scene.module, act))
    for kind in MEMBER_KINDS:
        sel = mem.kind == kind
        for j, seg in enumerate(mem.segments[sel]):
            lw = 2.2 if kind == "actuator" else 1.3
            ax.plot(*seg.T, color=KIND_COLORS[kind], lw=lw, label=kind if j == 0 else None)
    for ob in scene.obstacles:
        _draw_obstacle(ax, ob)
    pts = [mem.segments.reshape(-1, 3)]
    if tip_path is not None and len(tip_path):
        tip_path = np.asarray(tip_path, dtype=float)
        ax.plot(*tip_path.T, color="#16a085", lw=1.5, label="tip path")
        pts.append(tip_path)
    if target is not None:
        t = np.asarray(target, dtype=float)
        ax.scatter(*t, color="#8e44ad", marker="x", s=60, label="target")
        pts.append(t[None])
    for ob in scene.obstacles:
        pts.append(ob.bounds())
    _equal_aspect(ax, np.vstack(pts))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.legend(loc="upper left", fontsize=8)
    return ax


def _per_actuator(ax, t, values, ylabel):
    """One line per actuator ``l<module>_<k>`` of ``values`` (k, n, 3) against ``t``."""
    n = values.shape[1]
    for i in range(n):
        for k in range(3):
            ax.plot(t, values[:, i, k], label=f"l{i + 1}_{k + 1}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.legend(ncol=n, fontsize=7)
    return ax


def plot_actuators(motion, ax=None):
    """Actuator lengths over time (length unit vs s); returns ``ax``."""
    ax = _per_actuator(_axes(ax), motion.t, motion.actuators, "actuator length")
    for t0 in motion.segment_start_times()[1:]:
        ax.axvline(t0, color="0.6", ls=":", lw=1)
    return ax


def plot_velocities(motion, ax=None):
    """Actuator velocities over time with the limit dashed; returns ``ax``."""
    ax = _per_actuator(_axes(ax), motion.t, motion.velocities, "actuator velocity (per s)")
    v = motion.limits.max_velocity
    ax.axhline(v, color="k", ls="--", lw=1)
    ax.axhline(-v, color="k", ls="--", lw=1)
    return ax


def plot_clearance(motion, ax=None):
    """Smallest clearance over time with the required clearance dashed; returns ``ax``."""
    ax = _axes(ax)
    c = np.where(np.isfinite(motion.clearance), motion.clearance, np.nan)
    ax.plot(motion.t, c, color="#c0392b", label="smallest clearance (samples)")
    ax.axhline(motion.required_clearance, color="k", ls="--", lw=1, label="required")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("clearance")
    ax.legend(fontsize=8)
    return ax


def plot_motion_summary(motion, axes=None):
    """Actuators, velocities and clearance stacked; returns the three axes."""
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    plot_actuators(motion, axes[0])
    plot_velocities(motion, axes[1])
    plot_clearance(motion, axes[2])
    axes[0].figure.tight_layout()
    return axes


def save_snapshot(path, scene: Scene, actuators=None, *, target=None, tip_path=None, dpi=120):
    """Write a PNG of :func:`plot_configuration` (Agg backend, no display needed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    plot_configuration(scene, actuators, target=target, tip_path=tip_path, ax=ax)
    ax.view_init(elev=25, azim=-60)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
