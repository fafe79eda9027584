r"""Continuous clearance check along a curved path in actuator space.

The same certificate as :func:`vgt.motion.clearance.certify_segment`, for a
path ``q(s)``, ``s`` in ``[0, L]``, that is not a straight line (a spline).
The margin ``m(q(s))`` changes no faster than the fastest member end point:
with ``L_i = safety * max(v(s_i), v(s_{i+1}))`` and ``v(s) = max |dP/ds|`` over
the member end points ``P``,

.. math::
    m(q(s)) \ge \tfrac12 \left(m(s_i) + m(s_{i+1}) - L_i (s_{i+1} - s_i)\right)
    \quad \text{on } [s_i, s_{i+1}].

``dP/ds`` is a central difference along the curve (actuator step about
``1e-3`` length units). Intervals whose bound is negative, or whose end speeds
differ by more than ``speed_ratio``, are bisected, exactly as for a straight
move (the module docstring of :mod:`vgt.motion.clearance` states the
assumption behind the bound). The stroke is checked separately and exactly on
the spline (:meth:`vgt.motion.spline.ActuatorSpline.stroke_margin`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..scene import Scene
from .clearance import SegmentCertificate, member_segments, refine_certificate, segment_margins

__all__ = ["certify_curve"]

_FD_STEP = 1e-3  # actuator-space step (length unit) of the end-point speed differences


def _evaluate(scene: Scene, curve: Callable, s: np.ndarray, h: float, s_end: float, checker=None):
    """Margin and largest member end-point speed ``|dP/ds|`` at parameters ``s`` (k,)."""
    lo = np.clip(s - h, 0.0, s_end)
    hi = np.clip(s + h, 0.0, s_end)
    k = s.size
    q = curve(np.concatenate([s, hi, lo]))
    width = np.where(hi - lo > 0, hi - lo, 1.0)
    if checker is not None:  # the compiled margins and speeds: the same numbers
        c = np.ascontiguousarray
        m, speed = checker.margin_speeds(c(q[:k]), c(q[k : 2 * k]), c(q[2 * k :]), width)
        if not (np.isnan(m).any() or np.isnan(speed).any()):
            return m, speed  # else one does not assemble: the model below raises, naming it
    seg = member_segments(scene, q)
    m = segment_margins(scene, seg[:k])
    vel = (seg[k : 2 * k] - seg[2 * k :]) / width[:, None, None, None]
    speed = np.sqrt((vel * vel).sum(axis=-1)).max(axis=(-2, -1))
    return m, speed


def certify_curve(
    scene: Scene,
    curve: Callable[[np.ndarray], np.ndarray],
    s_end: float,
    *,
    rate: float,
    safety: float = 1.5,
    speed_ratio: float = 1.25,
    initial: int = 32,
    min_step: float = 1e-7,
    max_evaluations: int = 200_000,
    checker=None,
) -> SegmentCertificate:
    """Check continuously that every configuration ``curve(s)``, ``0 <= s <= s_end``, is clear.

    Parameters
    ----------
    scene : Scene
    curve : callable
        ``curve(s)`` for ``s`` of shape (k,) returns actuator lengths, shape (k, n, 3).
    s_end : float
        End of the parameter interval.
    rate : float
        An upper bound of ``max |dq/ds|`` (actuator length per unit ``s``),
        used to size the difference step.
    safety, speed_ratio, initial, min_step, max_evaluations
        As :func:`vgt.motion.clearance.certify_segment` (``min_step`` relative to ``s_end``).
    checker : vgt.kernels.detour.Checker, optional
        The scene's compiled checker (:func:`vgt.motion.detour.compiled_checker`):
        the margins and speeds are then its ``margin_speeds`` (the same
        numbers, compiled); default the numpy chain model's.

    Returns
    -------
    SegmentCertificate
        Breakpoints ``s`` in the curve's own parameter; ``reason`` is
        ``"certified"``, ``"collision"``, ``"undecided"`` or ``"assembly"``.
    """
    empty = np.empty(0)
    s = np.linspace(0.0, s_end, initial + 1)
    h = _FD_STEP / rate if rate > 0 else 0.0
    if not scene.obstacles and scene.n_modules < 2:  # nothing to come near
        inf = np.full(s.size, np.inf)
        return SegmentCertificate(
            True, "certified", s, inf, inf[:-1], np.zeros(s.size), safety, s.size
        )
    try:
        m, v = _evaluate(scene, curve, s, h, s_end, checker)
    except ValueError:  # AssemblyError is a ValueError
        return SegmentCertificate(False, "assembly", empty, empty, empty, empty, safety, 0)
    return refine_certificate(
        lambda pts: _evaluate(scene, curve, pts, h, s_end, checker),
        s,
        m,
        v,
        s.size,
        safety=safety,
        speed_ratio=speed_ratio,
        min_step=min_step * s_end,
        max_evaluations=max_evaluations,
    )
