"""Matplotlib plots of a configuration and of a motion (optional extra ``plot``).

matplotlib is imported inside the functions; every function takes ``ax=None``
(a new figure is made) and returns the axes it drew on.
"""

from __future__ import annotations

import numpy as np

from ..chain import chain_fk
from ..obstacles import Box, Capsule, Sphere
from ..scene import Scene
from ..truss import MEMBER_KINDS, truss_members
from .viewer import KIND_COLORS

__all__ = [
    "plot_actuators",
    "plot_clearance",
    "plot_configuration",
    "plot_motion_summary",
    "plot_velocities",
    "save_snapshot",
]


def _axes(ax, projection=None):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 5))
    return fig.add_subplot(projection=projection)


def _sphere_mesh(center, radius, n=24):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    return (
        center[0] + radius * np.cos(u) * np.sin(v),
        center[1] + radius * np.sin(u) * np.sin(v),
        center[2] + radius * np.cos(v),
    )


def _draw_obstacle(ax, ob, color="#c0392b", alpha=0.25):
    if isinstance(ob, Sphere):
        ax.plot_surface(*_sphere_mesh(ob.center, ob.radius), color=color, alpha=alpha, lw=0)
    elif isinstance(ob, Capsule):
        for c in (ob.a, ob.b):
            ax.plot_surface(*_sphere_mesh(c, ob.radius, 16), color=color, alpha=alpha, lw=0)
        axis = ob.b - ob.a
        u = axis / (np.linalg.norm(axis) or 1.0)
        e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        th, s = np.meshgrid(np.linspace(0, 2 * np.pi, 24), [0.0, 1.0])
        pts = (
            ob.a[:, None, None]
            + axis[:, None, None] * s
            + ob.radius * (e1[:, None, None] * np.cos(th) + e2[:, None, None] * np.sin(th))
        )
        ax.plot_surface(*pts, color=color, alpha=alpha, lw=0)
    elif isinstance(ob, Box):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        corners = ob.center + (signs * ob.half_extents) @ np.asarray(ob.rotation).T
        faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
        poly = Poly3DCollection([corners[f] for f in faces], facecolor=color, alpha=alpha)
        poly.set_edgecolor(color)
        ax.add_collection3d(poly)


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
        pts.append(np.vstack([ob.a, ob.b]) if isinstance(ob, Capsule) else ob.center[None])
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
