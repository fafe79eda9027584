r"""A certified hole in what the stroke lets the tip reach: a lower bound on ``|tip - base|``.

A chain with every actuator in its stroke cannot fold its tip back to the
base: with ``n`` modules of lengths ``740 .. 850`` (the paper's design) the
tip stays beyond about ``2140`` of the base centre. This module proves such
a radius, once per design and chain length (cached like
:mod:`~vgt.planning.physical.stroke_reach`), so a target inside it is refused
without a search (:func:`stroke_hole_refusal`).

The proof, over the physical modes (face angles in ``[0, pi]``):

- Module ``i`` moves the tip by ``v_i = r_i b_i`` with ``r_i = 2 d_i + s > 0``
  and ``b_i`` the world image of its middle plane's normal ``U_i``
  (:mod:`vgt.module.pose`). Its top axis ``Q n0 = 2 (U . n0) U - n0`` is
  ``n0`` mirrored about ``U``, so ``b_i`` bisects the module's base axis
  ``a_i`` and top axis ``a_{i+1}``, at the angle ``beta_i`` (``cos beta_i =
  U_i . n0``) from each. Along ``a_1, b_1, a_2, b_2, ...`` consecutive
  directions are ``beta_i`` apart.
- For any unit ``m``, ``|tip| >= tip . m = sum r_i (b_i . m)``. With ``m``
  one of those directions, ``b_i . m >= cos(theta_i)``, ``theta_i`` the sum
  of the steps between them (capped at ``pi``).
- Per module, ``beta <= gamma`` and ``r`` is bounded below by
  ``kappa (1 - cos beta) - M_kappa`` for a few ``kappa >= 0``
  (:data:`KAPPAS`, ``M_kappa`` the maximum of ``kappa (1 - U . n0) - r``)
  and by ``2 d_min + s``; above by the module reach ``R_1``
  (:func:`~vgt.planning.physical.stroke_reach.module_stroke_reach`). Each
  of ``gamma``, ``d_min`` and ``M_kappa`` is proved by interval branch and
  bound on the face angles with a mean-value enclosure (interval
  derivatives): a box's range is its centre's value plus the interval
  gradient times its half widths, intersected with plain interval
  arithmetic, for the objective and for the actuator lengths that drop a box
  outside the stroke.
- The smallest ``sum r_i cos(theta_i)`` (``r_i`` at its lower bound where
  the cosine is positive, at ``R_1`` where it is negative) over every
  ``beta_i`` in ``[0, gamma]`` is found by dynamic programming on a grid of
  :data:`HOLE_STEP` (each ``beta`` rounded down in ``r`` and up in the angles,
  so the grid only loosens the bound). The largest over the reference
  directions ``m`` is the hole's radius.

A target closer to the base centre than that radius less the check's
tolerance (:data:`~vgt.planning.physical.check.CHECK_TOL`) is refused: a tip
the check accepts is within that tolerance of the target.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ...geometry import ModuleGeometry
from ...scene import Scene
from .check import CHECK_TOL
from .stroke_reach import (
    _ROUNDING,
    _add,
    _cos_sin_ranges,
    _maximise,
    _mul,
    _on_disk,
    _scale,
    _sq,
    module_stroke_reach,
)

__all__ = ["hole_module_bounds", "stroke_hole", "stroke_hole_refusal"]

#: ``kappa / longeron`` of the module inequalities ``r >= kappa (1 - cos beta) - M_kappa``.
KAPPAS = (0.0, 3.0, 6.0, 12.0, 24.0)
#: Absolute tolerance (times the longeron) of the branch and bounds on ``d`` and ``M_kappa``.
HOLE_TOL = 2e-4
#: Absolute tolerance of the branch and bound on ``U . n0`` (the tilt ``gamma``).
HOLE_TILT_TOL = 5e-4
#: Grid step (rad) of the dynamic programme over the modules' tilts.
HOLE_STEP = math.radians(0.05)
#: A branch and bound here stops (with a looser, still valid bound) past this many boxes.
HOLE_MAX_BOXES = 2_000_000


class _Dual:
    """An interval ``v = (lo, hi)`` and interval partial derivatives ``g`` in the 3 face angles."""

    __slots__ = ("g", "v")

    def __init__(self, v, g) -> None:
        self.v, self.g = v, g


def _d_add(*xs: _Dual) -> _Dual:
    return _Dual(_add(*(x.v for x in xs)), [_add(*(x.g[i] for x in xs)) for i in range(3)])


def _d_scale(x: _Dual, a: float) -> _Dual:
    return _Dual(_scale(x.v, a), [_scale(gi, a) for gi in x.g])


def _d_shift(x: _Dual, a: float) -> _Dual:
    return _Dual((x.v[0] + a, x.v[1] + a), x.g)


def _d_mul(x: _Dual, y: _Dual) -> _Dual:
    g = [_add(_mul(x.v, y.g[i]), _mul(y.v, x.g[i])) for i in range(3)]
    return _Dual(_mul(x.v, y.v), g)


def _d_square(x: _Dual) -> _Dual:
    return _Dual(_sq(x.v), [_scale(_mul(x.v, gi), 2.0) for gi in x.g])


def _d_recip(y: _Dual) -> _Dual:
    """``1 / y`` for ``y.v[0] > 0``."""
    inv = (1.0 / y.v[1], 1.0 / y.v[0])
    inv_sq = (inv[0] * inv[0], inv[1] * inv[1])
    return _Dual(inv, [_scale(_mul(gi, inv_sq), -1.0) for gi in y.g])


def _d_sqrt(x: _Dual) -> _Dual:
    """``sqrt(x)`` for ``x.v[0] > 0``."""
    root = (np.sqrt(x.v[0]), np.sqrt(x.v[1]))
    half_inv = (0.5 / root[1], 0.5 / root[0])
    return _Dual(root, [_mul(gi, half_inv) for gi in x.g])


def _module_duals(geom: ModuleGeometry, lo: np.ndarray, hi: np.ndarray):
    """Duals of ``U . n0``, ``d`` and the ``l_k^2`` on boxes ``[lo, hi]`` (K, 3) of face angles.

    Also a mask of the boxes where ``|w|`` (the middle plane's unnormalised
    normal) is bounded away from 0; elsewhere the first two are meaningless.
    """
    K = len(lo)
    zero = (np.zeros(K), np.zeros(K))
    M, e, N = geom.midpoints, geom.inward, geom.N
    G = []
    for i in range(3):
        (c_lo, c_hi), (s_lo, s_hi) = _cos_sin_ranges(lo[:, i], hi[:, i])
        cos = _Dual((c_lo, c_hi), [zero, zero, zero])
        sin = _Dual((s_lo, s_hi), [zero, zero, zero])
        cos.g[i], sin.g[i] = (-s_hi, -s_lo), (c_lo, c_hi)
        G.append(
            [_d_scale(sin, N)] + [_d_shift(_d_scale(cos, N * e[i, k]), M[i, k]) for k in (1, 2)]
        )
    A = [_d_add(G[1][k], _d_scale(G[0][k], -1.0)) for k in range(3)]
    B = [_d_add(G[2][k], _d_scale(G[0][k], -1.0)) for k in range(3)]
    w = [
        _d_add(
            _d_mul(A[(k + 1) % 3], B[(k + 2) % 3]),
            _d_scale(_d_mul(A[(k + 2) % 3], B[(k + 1) % 3]), -1.0),
        )
        for k in range(3)
    ]
    norm_sq = _d_add(*(_d_square(w[k]) for k in range(3)))
    safe = norm_sq.v[0] > 0
    norm_sq.v = (np.where(safe, norm_sq.v[0], 1.0), np.where(safe, norm_sq.v[1], 1.0))
    inv = _d_recip(_d_sqrt(norm_sq))
    centroid = [_d_scale(_d_add(G[0][k], G[1][k], G[2][k]), 1.0 / 3.0) for k in range(3)]
    tilt = _d_mul(w[0], inv)
    dist = _d_mul(_d_add(*(_d_mul(centroid[k], w[k]) for k in range(3))), inv)
    lengths = []
    for k in range(3):
        kp = (k + 1) % 3
        diff = [_d_add(G[kp][j], _d_scale(G[k][j], -1.0)) for j in range(3)]
        lengths.append(_d_add(*(_d_square(diff[j]) for j in range(3))))
    return tilt, dist, lengths, safe


def _enclose(box: _Dual, centre: _Dual, half: np.ndarray):
    """Mean-value enclosure ``(lo, hi)`` of a dual on boxes of half widths ``half`` (K, 3).

    The centre's value plus the interval gradient times the half widths,
    intersected with the plain interval ``box.v``.
    """
    spread = sum(
        np.maximum(np.abs(box.g[i][0]), np.abs(box.g[i][1])) * half[:, i] for i in range(3)
    )
    return (
        np.maximum(box.v[0], centre.v[0] - spread),
        np.minimum(box.v[1], centre.v[1] + spread),
    )


def _bound(geom: ModuleGeometry, objective, tol: float) -> tuple[float, float]:
    """``(bound, best)`` of ``objective(tilt, dist)`` (duals to a dual) over the physical modes.

    :func:`~vgt.planning.physical.stroke_reach._maximise` with the mean-value
    enclosures of the objective and of the actuator lengths. A box where ``|w|``
    may vanish keeps an infinite bound: it is halved, never dropped for its
    objective.
    """

    def parts(lo, hi):
        t, d, lengths, safe = _module_duals(geom, lo, hi)
        mid = 0.5 * (lo + hi)
        tc, dc, lc, _ = _module_duals(geom, mid, mid)
        half = 0.5 * (hi - lo)
        return objective(t, d), objective(tc, dc), lengths, lc, half, safe

    def upper(lo, hi):
        box, centre, _, _, half, safe = parts(lo, hi)
        return np.where(safe, _enclose(box, centre, half)[1], np.inf)

    def lengths_sq(lo, hi):
        _, _, lengths, lc, half, _ = parts(lo, hi)
        return [_enclose(lengths[k], lc[k], half) for k in range(3)]

    def exact(theta):
        t, d, _, _ = _module_duals(geom, theta, theta)
        return objective(t, d).v[1]

    return _maximise(
        geom,
        (0.0, math.pi),
        upper,
        exact,
        lambda best: tol,
        lengths_sq=lengths_sq,
        max_boxes=HOLE_MAX_BOXES,
    )


def _axial_offset(geom: ModuleGeometry):
    def r(t, d):  # 2 d + s
        return _d_shift(_d_scale(d, 2.0), geom.joint_offset)

    return r


@functools.lru_cache(maxsize=64)
def hole_module_bounds(
    geom: ModuleGeometry,
) -> tuple[float, float, tuple[tuple[float, float], ...]]:
    """The per-module facts of the proof: ``(gamma, r_min, ((kappa, M_kappa), ...))``.

    ``gamma`` (rad) bounds the angle between ``U`` and ``n0``, ``r_min`` bounds
    ``2 d + s`` below and ``r >= kappa (1 - U . n0) - M_kappa`` for each pair,
    over the physical modes with every actuator in the stroke (widened by
    ``CHECK_TOL``). ``gamma`` is ``pi`` when no tilt below ``pi / 2`` is proved; then, or
    with ``r_min <= 0``, no pairs are computed.
    """
    l = geom.longeron
    args = (geom.batten, l, geom.joint_offset, geom.actuator_min, geom.actuator_max)
    r = _axial_offset(geom)

    def compute_tilt():
        neg_cos = _bound(geom, lambda t, d: _d_scale(t, -1.0), HOLE_TILT_TOL)[0]
        r_up = -_bound(geom, lambda t, d: _d_scale(r(t, d), -1.0), HOLE_TOL * l)[0]
        return -neg_cos - _ROUNDING, r_up * (1.0 - _ROUNDING) - _ROUNDING * l

    cos_lb, r_min = _on_disk("hole_tilt", (*args, HOLE_TILT_TOL, HOLE_TOL), compute_tilt)
    gamma = math.acos(min(1.0, cos_lb)) if cos_lb > 0.0 else math.pi
    pairs: list[tuple[float, float]] = []
    if not (gamma < math.pi / 2 and r_min > 0.0):
        return gamma, r_min, ()  # no hole is proved (:func:`stroke_hole`): nothing more to bound
    for k in KAPPAS:
        kappa = k * l

        def compute(kappa=kappa):
            def obj(t, d):  # kappa (1 - U . n0) - r
                return _d_add(_d_shift(_d_scale(t, -kappa), kappa), _d_scale(r(t, d), -1.0))

            m = _bound(geom, obj, HOLE_TOL * l)[0]
            return m + _ROUNDING * (abs(m) + kappa + l), 0.0

        pairs.append((kappa, _on_disk("hole_kappa", (*args, kappa, HOLE_TOL), compute)[0]))
    return gamma, r_min, tuple(pairs)


@functools.lru_cache(maxsize=256)
def _hole(geom: ModuleGeometry, n: int) -> float:
    """The hole's radius for ``n`` modules of design ``geom`` (length unit; 0: none proved)."""
    args = (geom.batten, geom.longeron, geom.joint_offset, geom.actuator_min, geom.actuator_max)
    return _on_disk("hole", (*args, n, HOLE_STEP), lambda: (_hole_programme(geom, n), 0.0))[0]


def _hole_programme(geom: ModuleGeometry, n: int) -> float:
    """The dynamic programme of the module docstring over the modules' tilts."""
    gamma, r_min, pairs = hole_module_bounds(geom)
    reach = module_stroke_reach(geom)[0]
    if not (gamma < math.pi / 2 and r_min > 0.0):
        return 0.0
    step = HOLE_STEP
    bins = math.ceil(gamma / step)
    low = step * np.arange(bins)  # bin j holds beta in [j step, (j + 1) step]
    r_lo = np.full(bins, r_min)
    for kappa, m in pairs:
        r_lo = np.maximum(r_lo, kappa * (1.0 - np.cos(low)) - m)
    ok = r_lo <= reach  # a tilt whose smallest r exceeds the reach does not occur
    r_lo, up = r_lo[ok], np.arange(1, bins + 1)[ok]  # up: the bin's upper end, in steps
    if len(up) == 0:
        return 0.0
    # angles in steps, from the reference direction; from pi on every module costs -reach
    # whatever comes next, so the angle is held at pi (``cap``)
    cap = math.ceil(math.pi / step)
    a = np.arange(cap + 1)
    c = np.cos(np.minimum(a[None, :] + up[:, None], cap) * step)
    cost = np.where(c >= 0.0, r_lo[:, None] * c, reach * c)  # (bins, angles): r_i cos(theta_i)
    after = np.minimum(a[None, :] + 2 * up[:, None], cap)  # the angle the next module starts at
    # V[m][a]: the least sum over m modules beyond a reference direction a steps away
    V = [np.zeros(cap + 1)]
    for _ in range(n):
        V.append(np.min(cost + V[-1][after], axis=0))
    bounds = [V[k - 1][0] + V[n - k + 1][0] for k in range(1, n + 2)]  # m = a_k
    for k in range(1, n + 1):  # m = b_k
        bounds.append(float(np.min(r_lo + V[k - 1][up] + V[n - k][up])))
    return max(0.0, float(max(bounds)) * (1.0 - _ROUNDING))


def stroke_hole(scene: Scene) -> float:
    """A proved lower bound on ``|tip - base centre|`` over the stroke's physical modes.

    Length unit; 0 when nothing is proved. Cached per design and chain length
    (module docstring).
    """
    return _hole(scene.module, scene.n_modules)


def stroke_hole_refusal(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is closer to the base than any stroke-limited tip, or None if not proved."""
    dist = float(np.linalg.norm(target))
    if dist >= _witness_floor(scene.module, scene.n_modules):
        return None  # a straight chain's tip is that close: no hole bound can exceed it
    hole = stroke_hole(scene)
    if dist >= hole - CHECK_TOL:
        return None
    return (
        f"|target| = {dist:.6g} is inside the stroke-limited hole: every tip with the "
        f"actuators in the stroke is at least {hole:.6g} from the base centre, each module "
        "moving it along its middle plane's normal, which bisects the module's base and top "
        "axes, proved by interval branch and bound on the face angles (no search)."
    )


@functools.lru_cache(maxsize=256)
def _witness_floor(geom: ModuleGeometry, n: int) -> float:
    """``|tip|`` of the straight chain with every actuator at ``actuator_max`` (n times r there).

    An upper bound on the hole (a tip there exists), known without a branch and
    bound: targets beyond it never trigger the hole's computation. NaN (every
    target computes the hole) where that chain does not assemble. Cached on disk
    with the bounds: measured, it loads the kinematics kernel and takes about
    2 ms, most of a proof's time in a new process.
    """

    def compute():
        theta = _symmetric_theta(geom, geom.actuator_max)
        _, d, _, _ = _module_duals(geom, theta, theta)
        return n * float(2.0 * d.v[1][0] + geom.joint_offset), 0.0

    args = (geom.batten, geom.longeron, geom.joint_offset, geom.actuator_min, geom.actuator_max)
    return _on_disk("hole_witness", (*args, n), compute)[0]


def _symmetric_theta(geom: ModuleGeometry, length: float) -> np.ndarray:
    from ...module.equations import symmetric_angle

    return np.full((1, 3), float(np.asarray(symmetric_angle(geom, length)).reshape(-1)[0]))
