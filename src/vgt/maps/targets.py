"""The targets of a workspace map: a grid of cell centres or uniform samples in a box.

A :class:`TargetSet` never holds its coordinates: target ``i`` is computed
from its index, so a map of any size is described by a few numbers, a batch
of targets is shipped to a worker as an index range, and a resumed run finds
exactly the same targets again.

- **Grid** (``step``): each axis of the box is cut into
  ``n_a = ceil((upper_a - lower_a) / step_a)`` equal cells (so the actual step
  ``h_a = (upper_a - lower_a) / n_a`` is at most the one asked for, and the
  cells tile the box exactly); the targets are the cell centres, in C order
  (``x`` slowest).
- **Samples** (``samples=N``, ``seed``): uniform in the box; sample ``i`` is
  row ``i % BLOCK`` of block ``i // BLOCK``, drawn by
  ``numpy.random.default_rng([seed, i // BLOCK])``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._checks import check_array
from ..errors import InputError

__all__ = ["BLOCK", "MAX_UNCONFIRMED", "TargetSet", "make_targets"]

#: Samples drawn per random block (the unit of reproducible sampling).
BLOCK = 65536

#: More targets than this need ``confirm=True`` (``--yes``): a typo in a step can
#: ask for billions of plans.
MAX_UNCONFIRMED = 1_000_000


@dataclass(frozen=True)
class TargetSet:
    """Targets in the box ``[lower, upper]`` (length unit), computed from their index.

    Attributes
    ----------
    kind : {"grid", "samples"}
    lower, upper : tuple of 3 float
        Corners of the box.
    shape : tuple of 3 int
        Cells per axis (grid); ``(0, 0, 0)`` for samples.
    n : int
        Number of targets.
    seed : int
        Seed of the samples (0 for a grid).
    """

    kind: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    shape: tuple[int, int, int]
    n: int
    seed: int = 0

    def __len__(self) -> int:
        return self.n

    @property
    def box_volume(self) -> float:
        """Volume of the box (length unit cubed)."""
        return float(np.prod(np.subtract(self.upper, self.lower)))

    @property
    def steps(self) -> np.ndarray:
        """Actual grid step per axis, shape (3,) (grid only)."""
        return (np.subtract(self.upper, self.lower)) / np.asarray(self.shape, dtype=float)

    @property
    def cell_volume(self) -> float:
        """Volume of one grid cell (grid only)."""
        return float(np.prod(self.steps))

    def coords(self, start: int, stop: int) -> np.ndarray:
        """Targets ``start .. stop - 1``, shape (stop - start, 3)."""
        if not 0 <= start <= stop <= self.n:
            raise InputError("targets", (start, stop), f"expected 0 <= start <= stop <= {self.n}")
        lo = np.asarray(self.lower)
        if self.kind == "grid":
            idx = np.unravel_index(np.arange(start, stop, dtype=np.int64), self.shape)
            cells = np.column_stack(idx).astype(float)
            return lo + (cells + 0.5) * self.steps
        span = np.subtract(self.upper, self.lower)
        out = np.empty((stop - start, 3))
        b = start // BLOCK
        while b * BLOCK < stop:
            u = np.random.default_rng([self.seed, b]).random((BLOCK, 3))
            a, z = max(start, b * BLOCK), min(stop, (b + 1) * BLOCK)
            out[a - start : z - start] = lo + span * u[a - b * BLOCK : z - b * BLOCK]
            b += 1
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (what the run manifest records)."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "lower": list(self.lower),
            "upper": list(self.upper),
            "n_targets": self.n,
        }
        if self.kind == "grid":
            out["shape"] = list(self.shape)
            out["step"] = self.steps.tolist()
        else:
            out["seed"] = self.seed
        return out


def _box(box) -> tuple[np.ndarray, np.ndarray]:
    arr = check_array(box, "box")
    if arr.size != 6:
        raise InputError("box", arr.tolist(), "expected 6 numbers: x0 y0 z0 x1 y1 z1")
    lower, upper = arr.reshape(2, 3)
    for a, name in enumerate("xyz"):
        if not upper[a] > lower[a]:
            raise InputError(
                "box",
                arr.ravel().tolist(),
                f"is empty: on axis {name} the upper corner {upper[a]:g} must exceed "
                f"the lower one {lower[a]:g}",
            )
    return lower, upper


def _count(n: int, what: str, value: Any, confirm: bool) -> None:
    if n > MAX_UNCONFIRMED and not confirm:
        raise InputError(
            what,
            value,
            f"gives {n:,} targets, more than {MAX_UNCONFIRMED:,}: pass confirm=True "
            "(--yes) to plan that many",
        )


def make_targets(
    box,
    step=None,
    samples: int | None = None,
    seed: int = 0,
    confirm: bool = False,
) -> TargetSet:
    """Build the targets of a map: a grid (``step``) or ``samples`` uniform samples.

    Parameters
    ----------
    box : array_like, 6 numbers
        ``(x0, y0, z0, x1, y1, z1)``, lower then upper corner (length unit).
    step : float or array_like of 3 floats, optional
        Largest grid step per axis (length unit), > 0.
    samples : int, optional
        Number of uniform samples, >= 1.
    seed : int
        Seed of the samples (integer >= 0).
    confirm : bool
        Allow more than :data:`MAX_UNCONFIRMED` targets.

    Returns
    -------
    TargetSet

    Raises
    ------
    InputError
        An empty box, not exactly one of ``step`` / ``samples``, a step that
        is not finite and > 0, a bad sample count or seed, or too many
        targets without ``confirm``.
    """
    lower, upper = _box(box)
    if (step is None) == (samples is None):
        raise InputError("step", step, "give exactly one of step (a grid) or samples (uniform)")
    if step is not None:
        h = check_array(step, "step")
        if h.size not in (1, 3):
            raise InputError("step", h.tolist(), "expected one number or 3 (per axis)")
        h = np.broadcast_to(h.ravel(), (3,))
        if np.any(h <= 0):
            raise InputError("step", h.tolist(), "must be > 0")
        span = upper - lower
        # cells per axis; a ratio rounding error of 1e-9 does not add a sliver cell
        nx, ny, nz = (
            max(1, math.ceil(float(min(s / d, 1e30)) - 1e-9)) for s, d in zip(span, h, strict=True)
        )
        shape = (nx, ny, nz)
        n = math.prod(shape)
        _count(n, "step", h.tolist(), confirm)
        return TargetSet("grid", tuple(lower.tolist()), tuple(upper.tolist()), shape, n)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise InputError("samples", samples, "expected an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError("seed", seed, "expected an integer >= 0")
    _count(int(samples), "samples", int(samples), confirm)
    return TargetSet(
        "samples", tuple(lower.tolist()), tuple(upper.tolist()), (0, 0, 0), int(samples), int(seed)
    )
