r"""A certified outer bound of what the stroke lets the tip reach, computed once per design.

:func:`~vgt.planning.physical.bounds.max_reach` bounds the tip by ``n (2 l + s)``
whatever the actuators. With the stroke the bound is much smaller, and it is
proved here by interval branch and bound on one module's face angles (no
sampling decides anything):

- A module's top centre is ``Ot = (2 d + s) U`` with ``U`` the middle plane's
  unit normal and ``d = G_1 . U`` (:mod:`vgt.module.pose`). The plane contains
  the centroid ``c = (G_1 + G_2 + G_3) / 3``, so ``|d| = |c . U| <= |c|`` and
  ``|Ot| <= 2 |c| + s``, with equality for a straight module.
- With ``G_i = M_i + N (cos t_i e_i + sin t_i n0)``, ``sum M_i = 0``,
  ``e_i . e_j = -1/2`` (``i != j``) and ``n0`` normal to the ``e_i``:
  ``9 |c|^2 / N^2 = F = sum C_i^2 - (C_1 C_2 + C_2 C_3 + C_3 C_1) + (S_1 + S_2 + S_3)^2``
  (``C_i = cos t_i``, ``S_i = sin t_i``), and actuator ``k`` (middle nodes
  ``k``, ``k' = k + 1 mod 3``) has
  ``l_k^2 = |a_k|^2 + 2 N (C_k' a_k . e_k' - C_k a_k . e_k) + N^2 (C_k^2 + C_k'^2 + C_k C_k')
  + N^2 (S_k' - S_k)^2``, ``a_k = M_k' - M_k``.
- Over boxes of ``t`` in ``[-pi, pi]^3`` (every angle, whatever the assembly
  mode), interval arithmetic bounds ``F`` above and every ``l_k^2`` on both
  sides. A box is dropped when some ``l_k`` is surely outside
  ``[actuator_min, actuator_max]`` or its bound on ``F`` is below ``F`` at a
  stroke-feasible point already found; the rest are halved in every angle
  until the largest bound is within ``gap`` of the best point.

The module bound ``R_1 = 2 (N / 3) sqrt(F_max) + s`` (``F_max`` the largest
remaining bound, widened by ``1e-9`` for rounding) holds for every module
whose actuators are in the stroke; the tip of ``n`` modules is within
``n R_1`` of the base centre (triangle inequality along the top centres), the
support function of the reachable tip set bounded in every direction by its
largest value. The best point found is a witness: a module at ``R_1`` less
``gap`` (relative) exists, so the bound is nearly tight.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ...geometry import ModuleGeometry
from ...scene import Scene

__all__ = ["chain_stroke_reach", "module_stroke_reach", "stroke_reach_refusal"]

#: Relative gap of the branch and bound: the bound on ``|c|^2`` stops within this
#: fraction of the best stroke-feasible point found.
REACH_GAP = 1e-5
_ROUNDING = 1e-9  # relative widening of the final bound, far above the rounding of F


def _cos_sin_ranges(lo: np.ndarray, hi: np.ndarray):
    """Exact ranges of cos and sin over ``[lo, hi]`` (elementwise, ``hi - lo <= 2 pi``)."""
    c_lo = np.minimum(np.cos(lo), np.cos(hi))
    c_hi = np.maximum(np.cos(lo), np.cos(hi))
    s_lo = np.minimum(np.sin(lo), np.sin(hi))
    s_hi = np.maximum(np.sin(lo), np.sin(hi))

    def has(point):  # an angle point + 2 pi k inside [lo, hi]
        k = np.ceil((lo - point) / (2.0 * math.pi))
        return point + 2.0 * math.pi * k <= hi

    c_hi = np.where(has(0.0), 1.0, c_hi)
    c_lo = np.where(has(math.pi), -1.0, c_lo)
    s_hi = np.where(has(math.pi / 2), 1.0, s_hi)
    s_lo = np.where(has(-math.pi / 2), -1.0, s_lo)
    return (c_lo, c_hi), (s_lo, s_hi)


def _mul(x, y):
    p = np.stack([x[0] * y[0], x[0] * y[1], x[1] * y[0], x[1] * y[1]])
    return p.min(axis=0), p.max(axis=0)


def _sq(x):
    lo2, hi2 = x[0] * x[0], x[1] * x[1]
    low = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(lo2, hi2))
    return low, np.maximum(lo2, hi2)


def _add(*xs):
    return sum(x[0] for x in xs), sum(x[1] for x in xs)


def _scale(x, a):
    return (a * x[0], a * x[1]) if a >= 0 else (a * x[1], a * x[0])


def _terms(geom: ModuleGeometry, lo: np.ndarray, hi: np.ndarray):
    """Interval bounds ``(F, [l_k^2 for k])`` on boxes ``[lo, hi]`` (K, 3) of face angles."""
    C, S = [], []
    for i in range(3):
        c, s = _cos_sin_ranges(lo[:, i], hi[:, i])
        C.append(c)
        S.append(s)
    F = _add(
        *(_sq(C[i]) for i in range(3)),
        _scale(_add(_mul(C[0], C[1]), _mul(C[1], C[2]), _mul(C[2], C[0])), -1.0),
        _sq(_add(S[0], S[1], S[2])),
    )
    return F, [_length_sq(geom, k, C, S) for k in range(3)]


def _length_sq(geom: ModuleGeometry, k: int, C, S):
    """Interval ``l_k^2`` (the module docstring's expansion) from intervals of cos and sin."""
    kp = (k + 1) % 3
    M, e, N = geom.midpoints, geom.inward, geom.N
    a = M[kp] - M[k]
    const = float(a @ a)
    lin = _add(_scale(C[kp], 2.0 * N * float(a @ e[kp])), _scale(C[k], -2.0 * N * float(a @ e[k])))
    quad = _scale(_add(_sq(C[k]), _sq(C[kp]), _mul(C[k], C[kp])), N * N)
    side = _scale(_sq(_add(S[kp], _scale(S[k], -1.0))), N * N)
    total = _add(lin, quad, side)
    return total[0] + const, total[1] + const


def _exact(geom: ModuleGeometry, theta: np.ndarray):
    """``F`` and the actuator lengths ``l_k`` at face angles ``theta`` (K, 3), by the formulas."""
    pt = np.stack([theta, theta], axis=0)
    F, ls = _terms(geom, pt[0], pt[1])
    return F[1], np.sqrt(np.maximum(np.stack([l[1] for l in ls], axis=1), 0.0))


@functools.lru_cache(maxsize=64)
def _module_bound(l0: float, l: float, s: float, a_min: float, a_max: float, gap: float):
    geom = ModuleGeometry(l0, l, s, a_min, a_max)
    # the stroke widened by far more than rounding, so no box is dropped on a rounding error
    amin2, amax2 = a_min * a_min * (1.0 - _ROUNDING), a_max * a_max * (1.0 + _ROUNDING)
    edges = np.linspace(-math.pi, math.pi, 17)
    grid = np.stack(np.meshgrid(*(np.arange(16),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    lo, hi = edges[grid], edges[grid + 1]
    best, witness = -math.inf, None
    while True:
        F, ls = _terms(geom, lo, hi)
        keep = np.ones(len(lo), dtype=bool)
        for low, high in ls:
            keep &= (high >= amin2) & (low <= amax2)
        mid = 0.5 * (lo + hi)
        f_mid, l_mid = _exact(geom, mid)
        ok = keep & np.all((l_mid >= a_min) & (l_mid <= a_max), axis=1)
        if np.any(ok):
            j = int(np.argmax(np.where(ok, f_mid, -math.inf)))
            if f_mid[j] > best:
                best, witness = float(f_mid[j]), mid[j].copy()
        keep &= F[1] > best
        lo, hi, upper = lo[keep], hi[keep], F[1][keep]
        if len(lo) == 0:  # every box below the best point: it is the maximum
            return best * (1.0 + _ROUNDING), best, witness
        top = float(upper.max())
        if top <= best * (1.0 + gap):
            return top * (1.0 + _ROUNDING), best, witness
        # halve every angle of the boxes that can still hold a better point
        half = 0.5 * (hi - lo)
        corners = np.stack(np.meshgrid(*([0.0, 1.0],) * 3, indexing="ij"), axis=-1)
        corners = corners.reshape(-1, 3)
        lo = (lo[:, None, :] + corners[None, :, :] * half[:, None, :]).reshape(-1, 3)
        hi = lo + np.repeat(half, 8, axis=0)


def module_stroke_reach(geom: ModuleGeometry, gap: float = REACH_GAP) -> tuple[float, float]:
    """A proved bound on one module's ``|Ot|`` over its stroke, and a reached value (length unit).

    Returns
    -------
    bound : float
        ``|Ot| <= bound`` for every configuration with every actuator in
        ``[actuator_min, actuator_max]`` (module docstring).
    witness : float
        ``2 |c| + s`` at a stroke-feasible configuration found: the bound is
        at most about ``gap`` (relative, on ``|c|^2``) above the best such value.
    """
    F_up, F_best, _ = _module_bound(
        geom.batten, geom.longeron, geom.joint_offset, geom.actuator_min, geom.actuator_max, gap
    )
    radius = geom.N / 3.0
    return 2.0 * radius * math.sqrt(F_up) + geom.joint_offset, (
        2.0 * radius * math.sqrt(F_best) + geom.joint_offset
    )


def chain_stroke_reach(scene: Scene) -> float:
    """A proved bound on ``|tip - base centre|`` with every actuator in its stroke (length unit).

    ``n_modules`` times :func:`module_stroke_reach`; cached per design.
    """
    return scene.n_modules * module_stroke_reach(scene.module)[0]


def stroke_reach_refusal(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is beyond what the stroke lets the tip reach, or None if not proved."""
    bound = chain_stroke_reach(scene)
    dist = float(np.linalg.norm(target))
    if dist <= bound:
        return None
    return (
        f"|target| = {dist:.6g} exceeds the stroke-limited reach {bound:.6g} = "
        f"{scene.n_modules} modules x {bound / scene.n_modules:.6g}, the largest top-centre "
        "displacement of a module with its actuators in the stroke, proved by interval "
        "branch and bound on the face angles (no search)."
    )
