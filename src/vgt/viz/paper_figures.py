"""Figures of ``vgt reproduce``: the paper's Figures 6-8, the error figure, a 3D arm.

Needs matplotlib (the ``plot`` extra); imported only by the command that draws.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import plot_configuration, pyplot, save_figure

__all__ = ["write_paper_figures"]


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
    plt = pyplot()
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
        written.append(save_figure(fig, out / f"figure{fig_no}_{name}.png", dpi=120))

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
    written.append(save_figure(fig, out / "errors.png", dpi=120))

    j = len(rep.results) - 2  # target 9, (2433, -128, 59)
    res = rep.results[j]
    if res.actuators is not None:
        fig = plt.figure(figsize=(8, 6))
        ax = fig.add_subplot(projection="3d")
        plot_configuration(rep.scene, res.actuators, target=rep.targets[j], ax=ax)
        ax.set_title(
            f"Planned arm for target {j + 1}, S_t = {tuple(int(v) for v in rep.targets[j])}"
        )
        written.append(save_figure(fig, out / "arm_3d.png", dpi=120))
    return written
