"""Plots of a design sweep: each metric against each swept parameter (matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["METRICS", "plot_metric", "write_sweep_plots"]

#: Plotted metrics: file stem -> (row key, low key, high key, axis label).
METRICS = {
    "volume": ("volume", "volume_low", "volume_high", "reachable volume"),
    "clearance": ("clearance_median", "clearance_min", None, "clearance of reached targets"),
    "stroke_margin": (
        "stroke_margin_median",
        "stroke_margin_min",
        None,
        "stroke margin of reached targets",
    ),
}


def _axis_values(res, name: str) -> tuple[np.ndarray, str]:
    if name == "stroke":
        lo, hi = res.column("actuator_min"), res.column("actuator_max")
        return hi - lo, "stroke length (actuator_max - actuator_min)"
    return res.column(name).astype(float), name


def plot_metric(res, metric: str, axes=None):
    """One panel per swept parameter: ``metric`` of every design against it.

    ``volume`` has its interval as error bars; the clearance and stroke margin
    show the median over the reached targets (dots) and the minimum (crosses).

    Returns
    -------
    array of matplotlib Axes
    """
    import matplotlib.pyplot as plt

    params = list(res.designs[0])
    if axes is None:
        _, axes = plt.subplots(
            1, len(params), figsize=(4.2 * len(params), 3.6), squeeze=False, constrained_layout=True
        )
        axes = axes[0]
    key, low, high, label = METRICS[metric]
    y = res.column(key).astype(float)
    for ax, name in zip(axes, params, strict=True):
        x, xlabel = _axis_values(res, name)
        if high is not None:
            err = np.vstack([y - res.column(low), res.column(high) - y])
            ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label="estimate, interval")
        else:
            ax.plot(x, y, "o", label="median")
            ax.plot(x, res.column(low).astype(float), "x", label="minimum")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return axes


def write_sweep_plots(res, folder) -> dict[str, Path]:
    """Write ``sweep_volume.png``, ``sweep_clearance.png``, ``sweep_stroke_margin.png``."""
    from .plots import pyplot, save_figure

    pyplot()
    return {
        f"sweep_{m}": save_figure(plot_metric(res, m)[0].figure, Path(folder) / f"sweep_{m}.png")
        for m in METRICS
    }
