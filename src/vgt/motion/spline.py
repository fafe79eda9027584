"""A C2 path in actuator space: a cubic spline through configurations.

``q(s)`` interpolates the configurations ``q_0 .. q_K`` at their cumulative
chord lengths ``s_i`` (Euclidean, in actuator space), with natural end
conditions (``q''(0) = q''(L) = 0``). It is twice continuously differentiable
and its third derivative is bounded (constant on each piece), so a path
velocity profile with bounded jerk gives actuator jerk that is bounded.

Because every piece is a cubic, the extremes of each actuator over the whole
path are found exactly (the roots of ``q'``), so the stroke is checked
exactly, not on samples.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ..scene import Scene
from .clearance import SegmentCertificate
from .curve_check import certify_curve

__all__ = ["ActuatorSpline"]


class ActuatorSpline:
    """C2 cubic spline through configurations, parameterised by chord length.

    Parameters
    ----------
    configs : array, shape (K + 1, n, 3)
        Configurations to pass through, in order (length unit); consecutive
        ones must differ.

    Attributes
    ----------
    configs : array, shape (K + 1, n, 3)
    knots : array, shape (K + 1,)
        Chord-length parameters ``s_i`` of the configurations (length unit).
    length : float
        ``s_K``.
    """

    def __init__(self, configs):
        q = np.asarray(configs, dtype=float)
        self.configs = q
        self.shape = q.shape[1:]
        flat = q.reshape(len(q), -1)
        chord = np.linalg.norm(np.diff(flat, axis=0), axis=1)
        if np.any(chord <= 0):
            raise ValueError("consecutive configurations of a spline must differ")
        self.knots = np.concatenate([[0.0], np.cumsum(chord)])
        self.length = float(self.knots[-1])
        self._spline = CubicSpline(self.knots, flat, bc_type="natural")
        self._derivs = [self._spline.derivative(k) for k in (1, 2, 3)]

    @property
    def dof(self) -> int:
        """Number of actuators ``3 n``."""
        return int(np.prod(self.shape))

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """Actuator lengths (``order`` 0) or their ``order``-th derivative, shape (k, n, 3)."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        fun = self._spline if order == 0 else self._derivs[order - 1]
        return fun(s).reshape(s.size, *self.shape)

    def flat(self, s, order: int = 0) -> np.ndarray:
        """As :meth:`__call__`, flattened to shape (k, 3n)."""
        return self(s, order).reshape(np.size(s), -1)

    @property
    def pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """The cubic pieces of :meth:`flat`: breakpoints (K + 1,), coefficients (4, K, 3n).

        In ``scipy.interpolate.PPoly``'s layout (highest power first).
        """
        return self._spline.x, self._spline.c

    def piece_extremes(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact smallest and largest length of every actuator on every piece.

        Returns
        -------
        lo, hi : arrays, shape (K, 3n)
            Over ``[s_i, s_{i+1}]``: the end values and the values at the
            roots of ``q'`` inside (each piece is a cubic).
        """
        flat = self.configs.reshape(len(self.configs), -1)
        lo = np.minimum(flat[:-1], flat[1:])
        hi = np.maximum(flat[:-1], flat[1:])
        c0, c1, c2, c3 = self._spline.c  # each (K, 3n): q = ((c0 h + c1) h + c2) h + c3
        width = np.diff(self.knots)[:, None]
        a, b = 3.0 * c0, 2.0 * c1  # q' = a h^2 + b h + c2
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = b * b - 4.0 * a * c2
            half = -0.5 * (b + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b))
            for h in (half / a, c2 / half):  # both roots, without cancellation
                ok = (disc >= 0.0) & np.isfinite(h) & (h > 0.0) & (h < width)
                val = np.where(ok, ((c0 * h + c1) * h + c2) * h + c3, np.nan)
                lo = np.fmin(lo, val)
                hi = np.fmax(hi, val)
        return lo, hi

    def extremes(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact smallest and largest length of every actuator over the path, each (n, 3)."""
        lo, hi = self.piece_extremes()
        return lo.min(axis=0).reshape(self.shape), hi.max(axis=0).reshape(self.shape)

    def piece_stroke_margin(self, scene: Scene) -> np.ndarray:
        """Exact smallest distance to either stroke end on each piece, shape (K,)."""
        lo, hi = self.piece_extremes()
        a, b = scene.module.stroke
        return np.minimum((lo - a).min(axis=1), (b - hi).min(axis=1))

    def stroke_margin(self, scene: Scene) -> float:
        """Exact smallest distance of any actuator to either end of its stroke on the path."""
        return float(self.piece_stroke_margin(scene).min())

    def max_rate(self) -> float:
        """Largest ``|dq/ds|`` of any actuator plus 10 %, for a difference step.

        Exact: on each piece ``q'`` is a quadratic, so ``|q'|`` is largest at
        an end of the piece or at the quadratic's vertex inside it.
        """
        c0, c1, c2, _ = self._spline.c  # q' = a h^2 + b h + c2 on [0, width]
        a, b = 3.0 * c0, 2.0 * c1
        width = np.diff(self.knots)[:, None]
        top = np.maximum(np.abs(c2), np.abs((a * width + b) * width + c2))
        with np.errstate(divide="ignore", invalid="ignore"):
            h = -0.5 * b / a
            inside = np.isfinite(h) & (h > 0.0) & (h < width)
            top = np.where(inside, np.maximum(top, np.abs((a * h + b) * h + c2)), top)
        return 1.1 * float(top.max())

    def certify(self, scene: Scene, **options) -> SegmentCertificate:
        """Continuous clearance check of the whole path (:func:`certify_curve`)."""
        return certify_curve(scene, self, self.length, rate=self.max_rate(), **options)
