"""Figures of ``vgt reproduce``: the paper's Figures 6-8, the error figures, a 3D arm.

Needs matplotlib (the ``plot`` extra); imported only by the command that draws.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..obstacles import Box, Capsule, Sphere
from ..truss import truss_members

__all__ = ["draw_arm_3d", "write_paper_figures"]

KIND_COLOURS = {
    "batten": "#1f77b4",
    "longeron": "#7f7f7f",
    "actuator": "#d62728",
    "offset": "#2ca02c",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_paper_figures(rep, out_dir: str | Path) -> list[Path]:
    """Write Figures 6-8 (given vs planned x, y, z), the error figure and a 3D arm as PNG.

    Parameters
    ----------
    rep : vgt.reproduce.PaperReproduction
    out_dir : path
        Created if missing.

    Returns
    -------
    list of Path
        The files written.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    idx = np.arange(1, len(rep.targets) + 1)
    for fig_no, axis, name in ((6, 0, "x"), (7, 1, "y"), (8, 2, "z")):
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(idx, rep.targets[:, axis], "o-", label=f"given {name} (target S_t)")
        ax.plot(idx, rep.ours[:, axis], "s--", label=f"planned {name} (ours, O_3)")
        ax.plot(idx, rep.paper[:, axis], "x", ms=9, label=f"planned {name} (paper's Table 2)")
        ax.set_xlabel("sampling point")
        ax.set_ylabel(f"{name} (mm)")
        ax.set_xticks(idx)
        ax.set_title(f"Figure {fig_no}: given and planned {name}")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        path = out / f"figure{fig_no}_{name}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    nz = rep.targets != 0
    rel = np.sqrt(
        np.sum(np.where(nz, (rep.ours - rep.targets) / np.where(nz, rep.targets, 1), 0) ** 2, 1)
    )
    ax1.bar(idx, 100 * rel)
    ax1.axhline(100 * rep.er, color="k", ls="--", label=f"Er = {100 * rep.er:.4f} %")
    ax1.set_xlabel("sampling point")
    ax1.set_ylabel("relative error (%)")
    ax1.legend()
    ax2.bar(idx, np.linalg.norm(rep.ours - rep.targets, axis=1), color="tab:orange")
    ax2.axhline(rep.ea, color="k", ls="--", label=f"Ea = {rep.ea:.4f} mm")
    ax2.set_xlabel("sampling point")
    ax2.set_ylabel("absolute error |O_3 - S_t| (mm)")
    ax2.legend()
    for a in (ax1, ax2):
        a.set_xticks(idx)
        a.grid(alpha=0.3)
    fig.suptitle("Errors of the planned tip against the targets")
    fig.tight_layout()
    path = out / "errors.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)

    j = len(rep.results) - 2  # target 9, (2433, -128, 59)
    res = rep.results[j]
    if res.actuators is not None:
        fig = plt.figure(figsize=(8, 6))
        ax = fig.add_subplot(projection="3d")
        draw_arm_3d(rep.scene, res.actuators, target=rep.targets[j], ax=ax)
        ax.set_title(
            f"Planned arm for target {j + 1}, S_t = {tuple(int(v) for v in rep.targets[j])}"
        )
        path = out / "arm_3d.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def draw_arm_3d(scene, actuators, target=None, ax=None):
    """Draw every truss member, the obstacles and the target on a 3D axis.

    Parameters
    ----------
    scene : vgt.Scene
    actuators : array, shape (n, 3)
    target : array, shape (3,), optional
    ax : matplotlib 3D axis, optional

    Returns
    -------
    ax
    """
    if ax is None:
        plt = _pyplot()
        ax = plt.figure().add_subplot(projection="3d")
    members = truss_members(scene.module, np.asarray(actuators, dtype=float))
    for kind, colour in KIND_COLOURS.items():
        first = True
        for seg in members.segments[members.kind == kind]:
            ax.plot(
                *seg.T,
                color=colour,
                lw=1.6 if kind == "actuator" else 1.0,
                label=kind if first else None,
            )
            first = False
    for ob in scene.obstacles:
        _draw_obstacle(ax, ob)
    if target is not None:
        ax.scatter(
            *np.asarray(target), color="gold", edgecolor="k", s=80, marker="*", label="target"
        )
    pts = members.segments.reshape(-1, 3)
    _equal_axes(ax, pts)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(loc="upper left", fontsize=8)
    return ax


def _draw_obstacle(ax, ob) -> None:
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    if isinstance(ob, Sphere):
        xyz = ob.center[:, None, None] + ob.radius * sphere
        ax.plot_surface(*xyz, color="tab:purple", alpha=0.25, linewidth=0)
    elif isinstance(ob, Capsule):
        for end in (ob.a, ob.b):
            xyz = end[:, None, None] + ob.radius * sphere
            ax.plot_surface(*xyz, color="tab:purple", alpha=0.2, linewidth=0)
        ax.plot(*np.stack([ob.a, ob.b]).T, color="tab:purple", lw=4, alpha=0.5)
    elif isinstance(ob, Box):
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        world = ob.center + (corners * ob.half_extents) @ ob.rotation.T
        for a in range(8):
            for b in range(a + 1, 8):
                if np.sum(corners[a] != corners[b]) == 1:
                    ax.plot(*world[[a, b]].T, color="tab:purple", lw=1.5)


def _equal_axes(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
