r"""Clearance of a configuration and its continuous certification along a straight move.

*Margin.* For actuator lengths ``q`` (shape (n, 3)) the margin is

.. math::
    m(q) = \min_{\text{members } e,\ \text{obstacles } o} \; d_o(e(q)) - r - c,

``d_o`` the signed segment distance (:func:`vgt.distance.segment_distance`),
``r`` the member radius and ``c`` the required clearance (both from
``scene.planner``). The arm against itself adds the *self margin*
``m_s(q) = sigma(q) - c_s``: ``sigma`` the least surface distance between
members of modules two or more apart (:func:`vgt.truss.self_clearance`),
``c_s`` the required ``planner.required_self_clearance``. A pair's distance
moves with four member end points, twice as fast as an obstacle's with two, so
the margin used below is ``min(m(q), m_s(q) / 2)``: it changes no faster than
the fastest member end point, and the configuration is clear of everything
when it is ``>= 0``.

*Continuous check of a straight move* ``q(s) = q_a + s (q_b - q_a)``, ``s`` in
``[0, 1]``. The signed distance of a segment is 1-Lipschitz in each end point
(it is a minimum of 1-Lipschitz point distances), so if no member end point
moves faster than ``L`` (length per unit ``s``) on ``[s_0, s_1]`` then for every
``s`` there

.. math::
    m(q(s)) \ge \max(m_0 - L (s - s_0),\; m_1 - L (s_1 - s))
            \ge \tfrac12 (m_0 + m_1 - L (s_1 - s_0)).

The end point speed ``|dP/ds| = |J_P(q) (q_b - q_a)|`` is evaluated (central
differences, step ``1e-3`` length units in actuator space) at both ends of each
interval, and ``L`` is taken as ``safety * max(v_0, v_1)``. The kinematics is
smooth and its speed changes slowly on the small intervals used, so this is a
*conservative* bound, not an interval-arithmetic proof: the documented
assumption is that the largest end-point speed inside an interval is at most
``safety`` (default 1.5) times the larger of the speeds at its ends, and the
interval is subdivided further whenever those two speeds differ by more than
``speed_ratio`` (default 1.25), which keeps the assumption far from its edge.
An interval whose lower bound is negative is bisected until it is certified,
a sample is found with ``m < 0`` (a collision), or it is shorter than
``min_step`` (too close to call: reported as not certified).

Actuator lengths are linear in ``s``, so the stroke holds on the whole move
exactly when it holds at both ends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._checks import check_array
from ..chain import chain_fk
from ..distance import distances
from ..errors import InputError
from ..module import stroke_margin as module_stroke_margin
from ..scene import Scene
from ..truss import member_table, members_self_clearance, truss_members

__all__ = [
    "SegmentCertificate",
    "certify_segment",
    "clearance",
    "combined_margin",
    "margin",
    "sample_clearances",
    "segment_clearances",
    "stroke_margin",
    "unclear",
]

_FD_STEP = 1e-3  # actuator-space step (length unit) of the end-point speed differences


def member_segments(scene: Scene, actuators: np.ndarray) -> np.ndarray:
    """Member end points, shape (..., m, 2, 3)."""
    return truss_members(scene.module, pose=chain_fk(scene.module, actuators)).segments


def segment_clearances(scene: Scene, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(clearance, self_clearance)`` from member segments (..., m, 2, 3), each of shape (...).

    ``clearance`` as :func:`clearance` (``inf`` without obstacles),
    ``self_clearance`` by :func:`vgt.truss.members_self_clearance` (``inf`` for
    a single module).
    """
    if scene.obstacles:
        clear = distance_table(scene, segments).min(axis=(0, -1))
    else:
        clear = np.full(segments.shape[:-3], np.inf)
    module = member_table(scene.n_modules, scene.module.joint_offset > 0).module
    return clear, members_self_clearance(segments, module, scene.planner.member_radius)


def segment_margins(scene: Scene, segments: np.ndarray) -> np.ndarray:
    """:func:`margin` of configurations from their member segments (k, m, 2, 3), shape (k,)."""
    clear, own = segment_clearances(scene, segments)
    return combined_margin(scene, clear - scene.planner.clearance, own)


def distance_table(scene: Scene, segments: np.ndarray) -> np.ndarray:
    """Signed distance of every member surface to every obstacle, shape (k, ..., m)."""
    d, _, _ = distances(scene.obstacles, segments[..., 0, :], segments[..., 1, :])
    return d - scene.planner.member_radius


def clearance(scene: Scene, actuators, *, per_obstacle: bool = False) -> np.ndarray:
    """Smallest distance from any member's surface to any obstacle.

    Parameters
    ----------
    scene : Scene
    actuators : array, shape (..., n, 3)
        Actuator lengths (length unit).
    per_obstacle : bool
        Return the smallest distance to each obstacle instead, shape (k, ...).

    Returns
    -------
    clearance : array, shape (...)
        ``min`` over members and obstacles of the signed segment distance minus
        ``scene.planner.member_radius``; negative inside; ``inf`` without obstacles.
    """
    act = np.asarray(actuators, dtype=float)
    if not scene.obstacles:
        shape = act.shape[:-2]
        return np.full((0, *shape) if per_obstacle else shape, np.inf)
    d = distance_table(scene, member_segments(scene, act)).min(axis=-1)
    return d if per_obstacle else d.min(axis=0)


def sample_clearances(scene: Scene, actuators) -> tuple[np.ndarray, np.ndarray]:
    """``(clearance, self_clearance)`` of configurations (..., n, 3), each of shape (...).

    One forward kinematics for both (:func:`segment_clearances`).
    """
    act = np.asarray(actuators, dtype=float)
    return segment_clearances(scene, member_segments(scene, act))


def combined_margin(scene: Scene, obstacle_margin, self_clear) -> np.ndarray:
    """``min(m, m_s / 2)`` of the module docstring, from ``m`` and the self-clearance."""
    need = scene.planner.required_self_clearance
    return np.minimum(obstacle_margin, 0.5 * (np.asarray(self_clear) - need))


def unclear(scene: Scene, actuators) -> str | None:
    """Why one configuration (n, 3) is not clear (``"clearance 3.1 < required 5"``), or None."""
    clear, own = (float(v) for v in sample_clearances(scene, actuators))
    need, need_self = scene.planner.clearance, scene.planner.required_self_clearance
    if clear < need:
        return f"clearance {clear:.6g} < required {need:.6g}"
    if own < need_self:
        return f"self-clearance {own:.6g} < required {need_self:.6g} (the arm meets itself)"
    return None


def margin(scene: Scene, actuators) -> np.ndarray:
    """The clearance margin of the module docstring, ``min(m, m_s / 2)``, shape (...).

    ``>= 0`` means the configuration keeps every member far enough from every
    obstacle and from the members of modules two or more apart.
    """
    clear, own = sample_clearances(scene, actuators)
    return combined_margin(scene, clear - scene.planner.clearance, own)


def stroke_margin(scene: Scene, actuators) -> np.ndarray:
    """Smallest distance of any actuator to either end of its stroke, shape (...)."""
    return module_stroke_margin(scene.module, actuators).min(axis=(-2, -1))


def check_actuators(scene: Scene, q, name: str) -> np.ndarray:
    """``q`` as actuator lengths (n, 3) of the scene's chain, inside the stroke, or InputError."""
    arr = check_array(q, name, (3,))
    if arr.shape != (scene.n_modules, 3):
        raise InputError(name, f"array of shape {arr.shape}", f"expected ({scene.n_modules}, 3)")
    if stroke_margin(scene, arr) < 0:
        lo, hi = scene.module.stroke
        raise InputError(name, arr.tolist(), f"actuator outside the stroke [{lo:g}, {hi:g}]")
    return arr


@dataclass(frozen=True)
class SegmentCertificate:
    """Result of the continuous clearance check of one straight move.

    Attributes
    ----------
    certified : bool
        True when every configuration on the move is proven (under the bound
        of the module docstring) to have margin ``>= 0`` and stroke holds.
    reason : str
        ``"certified"``, ``"collision"`` (a sample with negative margin),
        ``"undecided"`` (interval shorter than ``min_step`` without a proof),
        ``"stroke"`` (an end outside the stroke) or ``"assembly"``.
    s : array, shape (k,)
        Breakpoints of the final subdivision of ``[0, 1]``.
    sample_margin : array, shape (k,)
        Margin at the breakpoints (length unit).
    lower_bound : array, shape (k - 1,)
        Certified lower bound of the margin on each interval.
    speed : array, shape (k,)
        Largest member end-point speed ``|dP/ds|`` at the breakpoints.
    safety : float
        Factor applied to the sampled speeds.
    evaluations : int
        Configurations evaluated (each with two more for the differences).
    """

    certified: bool
    reason: str
    s: np.ndarray
    sample_margin: np.ndarray
    lower_bound: np.ndarray
    speed: np.ndarray
    safety: float
    evaluations: int

    @property
    def min_lower_bound(self) -> float:
        """Smallest certified margin over the move (length unit)."""
        return float(self.lower_bound.min()) if self.lower_bound.size else np.inf

    @property
    def intervals(self) -> int:
        """Number of intervals of the final subdivision."""
        return int(self.s.size - 1)


def _evaluate(scene: Scene, qa: np.ndarray, dq: np.ndarray, s: np.ndarray):
    """Margin and largest end-point speed at parameters ``s`` (k,) of the move."""
    norm = float(np.abs(dq).max())
    h = _FD_STEP / norm if norm > 0 else 0.0
    ss = np.concatenate([s, s + h, s - h])
    q = qa + ss[:, None, None] * dq
    seg = member_segments(scene, q)
    k = s.size
    m = segment_margins(scene, seg[:k])
    if h > 0:
        vel = (seg[k : 2 * k] - seg[2 * k :]) / (2 * h)
        speed = np.sqrt((vel * vel).sum(axis=-1)).max(axis=(-2, -1))
    else:
        speed = np.zeros(k)
    return m, speed


def certify_segment(
    scene: Scene,
    qa,
    qb,
    *,
    safety: float = 1.5,
    speed_ratio: float = 1.25,
    initial: int = 8,
    min_step: float = 1e-6,
    max_evaluations: int = 200_000,
) -> SegmentCertificate:
    """Check continuously that the straight move ``qa -> qb`` in actuator space is clear.

    Parameters
    ----------
    scene : Scene
    qa, qb : array, shape (n, 3)
        Actuator lengths at the two ends (length unit).
    safety : float
        Factor on the sampled end-point speed (see the module docstring).
    speed_ratio : float
        Subdivide an interval whose end speeds differ by more than this factor.
    initial : int
        Number of intervals to start from.
    min_step : float
        Give up (``reason="undecided"``) on intervals shorter than this (in ``s``).
    max_evaluations : int
        Give up (``"undecided"``) after this many configurations.

    Returns
    -------
    SegmentCertificate
    """
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    dq = qb - qa
    empty = np.empty(0)
    if min(stroke_margin(scene, qa), stroke_margin(scene, qb)) < 0:
        return SegmentCertificate(False, "stroke", empty, empty, empty, empty, safety, 0)
    s = np.linspace(0.0, 1.0, initial + 1)
    try:
        m, v = _evaluate(scene, qa, dq, s)
    except ValueError:  # AssemblyError is a ValueError
        return SegmentCertificate(False, "assembly", empty, empty, empty, empty, safety, 0)
    evals = s.size
    if not np.isfinite(m).any():  # nothing to come near: no obstacle and a single module
        return SegmentCertificate(
            True, "certified", s, m, np.full(s.size - 1, np.inf), v, safety, evals
        )
    return refine_certificate(
        lambda pts: _evaluate(scene, qa, dq, pts),
        s,
        m,
        v,
        evals,
        safety=safety,
        speed_ratio=speed_ratio,
        min_step=min_step,
        max_evaluations=max_evaluations,
    )


def refine_certificate(
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    s: np.ndarray,
    m: np.ndarray,
    v: np.ndarray,
    evals: int,
    *,
    safety: float,
    speed_ratio: float,
    min_step: float,
    max_evaluations: int,
) -> SegmentCertificate:
    """Subdivide the breakpoints ``s`` until every interval is certified clear, or give up.

    The interval between breakpoints with margins ``m`` and speeds ``v`` is
    clear when ``(m_a + m_b - safety max(v_a, v_b) ds) / 2 >= 0``; an interval
    that is not, or whose end speeds differ by more than ``speed_ratio``, is
    halved (``evaluate(mid) -> (margin, speed)``) while it is longer than
    ``min_step`` and fewer than ``max_evaluations`` configurations were used.

    Returns
    -------
    SegmentCertificate
        ``reason``: ``"certified"``, ``"collision"`` (a sample inside),
        ``"undecided"`` or ``"assembly"`` (``evaluate`` raised a ValueError).
    """
    reason = "certified"
    while True:
        ds = np.diff(s)
        big = np.maximum(v[:-1], v[1:])
        lb = 0.5 * (m[:-1] + m[1:] - safety * big * ds)
        uneven = big > speed_ratio * np.minimum(v[:-1], v[1:]) + 1e-12
        split = ((lb < 0) | uneven) & (ds > min_step)
        if np.any(m < 0):
            reason = "collision"
            break
        if not split.any():
            if np.any(lb < 0):
                reason = "undecided"
            break
        if evals > max_evaluations:
            reason = "undecided"
            break
        mid = 0.5 * (s[:-1] + s[1:])[split]
        try:
            m_new, v_new = evaluate(mid)
        except ValueError:  # AssemblyError is a ValueError
            reason = "assembly"
            break
        evals += mid.size
        order = np.argsort(np.concatenate([s, mid]), kind="stable")
        s = np.concatenate([s, mid])[order]
        m = np.concatenate([m, m_new])[order]
        v = np.concatenate([v, v_new])[order]
    ds = np.diff(s)
    lb = 0.5 * (m[:-1] + m[1:] - safety * np.maximum(v[:-1], v[1:]) * ds)
    return SegmentCertificate(reason == "certified", reason, s, m, lb, v, safety, evals)
