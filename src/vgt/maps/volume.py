r"""Reachable volume of a map, with its uncertainty.

- **Uniform samples.** ``k`` of ``N`` samples reached: the fraction is a
  binomial proportion, so the volume is ``V_box k / N`` with the exact
  (Clopper-Pearson) interval
  ``[V_box B^{-1}(a/2; k, N-k+1), V_box B^{-1}(1-a/2; k+1, N-k)]``
  (``B^{-1}`` the beta quantile, ``a = 1 - confidence``), which covers the
  true volume with probability at least ``confidence``.
- **Grid.** Each target is the centre of a cell of volume ``h_x h_y h_z``;
  the volume is the cell count ``V = k h_x h_y h_z`` (the midpoint rule of
  the set's indicator). The bound is deterministic: call a reached cell
  *inner* if its six face neighbours inside the box are reached too, and an
  unreached cell *outer-boundary* if one of them is reached. If the set has
  no feature thinner than a cell (every cell the boundary crosses is, or
  touches across a face, a cell of the other status) the inner cells lie in
  the set and the set lies in the reached plus outer-boundary cells, so
  ``(k - B_in) cell <= V_true <= (k + B_out) cell``, ``B_in`` the reached
  cells that are not inner. The interval shrinks with the boundary's area
  times ``h``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["VolumeEstimate", "grid_volume", "sample_volume"]


@dataclass(frozen=True)
class VolumeEstimate:
    """A reachable volume and its interval (length unit cubed).

    Attributes
    ----------
    value : float
        The estimate.
    low, high : float
        The interval.
    method : str
        ``"binomial"`` (Clopper-Pearson interval at ``confidence``) or
        ``"grid"`` (the cell-count bound of :mod:`vgt.maps.volume`).
    confidence : float or None
        Coverage of the binomial interval; None for the grid bound.
    box_volume : float
        Volume of the box the targets fill.
    """

    value: float
    low: float
    high: float
    method: str
    confidence: float | None
    box_volume: float

    @property
    def fraction(self) -> float:
        """``value / box_volume``."""
        return self.value / self.box_volume

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``value, low, high, method, confidence, box_volume, fraction``."""
        return {
            "value": self.value,
            "low": self.low,
            "high": self.high,
            "method": self.method,
            "confidence": self.confidence,
            "box_volume": self.box_volume,
            "fraction": self.fraction,
        }


def sample_volume(
    n_reached: int, n_total: int, box_volume: float, confidence: float = 0.95
) -> VolumeEstimate:
    """Volume from ``n_reached`` of ``n_total`` uniform samples, Clopper-Pearson interval."""
    from scipy.stats import beta

    k, n = int(n_reached), int(n_total)
    alpha = 1.0 - confidence
    low = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return VolumeEstimate(
        box_volume * k / n, box_volume * low, box_volume * high, "binomial", confidence, box_volume
    )


def grid_volume(reached: np.ndarray, cell_volume: float, box_volume: float) -> VolumeEstimate:
    """Volume of the reached cells of a grid, with the boundary bound.

    Parameters
    ----------
    reached : array of bool, shape (nx, ny, nz)
    cell_volume, box_volume : float
    """
    r = np.asarray(reached, dtype=bool)
    other_near = np.zeros_like(r)  # a face neighbour (inside the box) has the other status
    for axis in range(3):
        for shift in (1, -1):
            nb = np.roll(r, shift, axis=axis)
            edge: list[slice | int] = [slice(None)] * 3
            edge[axis] = 0 if shift == 1 else -1
            nb[tuple(edge)] = r[tuple(edge)]  # no neighbour beyond the box: no difference
            other_near |= nb != r
    k = int(r.sum())
    b_in = int((r & other_near).sum())
    b_out = int((~r & other_near).sum())
    return VolumeEstimate(
        k * cell_volume,
        (k - b_in) * cell_volume,
        (k + b_out) * cell_volume,
        "grid",
        None,
        box_volume,
    )
