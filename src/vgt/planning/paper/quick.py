"""The paper method with little around the solve: a problem template per scene, plain-Python ik.

``vgt.plan(scene, target, method="paper", solver="fast")`` builds problem (17),
solves it in tens of microseconds, then runs the chain's inverse kinematics
and the stroke check. The building and the ik cost far more than the solve
when done with numpy on three modules, so:

- :func:`paper_problem_for` keeps one validated :class:`PaperProblem` per
  scene object (scenes are immutable) and hands out shallow copies with the
  new target (the solvers read the problem, never write it);
- :func:`attach_actuators_quick` runs the explicit chain ik (the
  ``R_i = (I - 2 u u^T) R_{i-1} diag(-1, 1, 1)`` frames and the closed-form
  face angles of :func:`vgt.module.inverse_angles`) on Python floats for short
  chains, and the same verdicts as :func:`~vgt.planning.api.attach_actuators`;
  anything unusual (an unreachable module, a non-converged result, a long
  chain) goes to that function, so messages and statuses are the same.
"""

from __future__ import annotations

import copy
import math
import weakref

import numpy as np

from ...module import PAIRS
from ...scene import Scene
from ..api import STROKE_TOL, attach_actuators, paper_problem
from ..result import FEASIBILITY_TOL, PlanResult
from .problem import PaperProblem

__all__ = ["QUICK_MAX_MODULES", "attach_actuators_quick", "chain_ik_quick", "paper_problem_for"]

#: Longest chain the plain-Python ik handles (numpy is faster beyond).
QUICK_MAX_MODULES = 8

_TEMPLATES: dict[int, tuple[weakref.ref, PaperProblem]] = {}
_PAIRS = [(int(i), int(k)) for i, k in zip(range(3), PAIRS[:, 1], strict=True)]


def paper_problem_for(scene: Scene, target: np.ndarray) -> PaperProblem:
    """Problem (17) for ``scene`` and ``target`` (shape (3,), already checked).

    The first call for a scene object builds and validates it
    (:func:`~vgt.planning.api.paper_problem`); later calls copy that template
    and set the target.
    """
    key = id(scene)
    hit = _TEMPLATES.get(key)
    if hit is None or hit[0]() is not scene:
        if len(_TEMPLATES) > 64:
            _TEMPLATES.clear()
        _TEMPLATES[key] = (weakref.ref(scene), paper_problem(scene, target))
        hit = _TEMPLATES[key]
    problem = copy.copy(hit[1])
    problem.target = np.array(target, dtype=float)
    return problem


def chain_ik_quick(geom, nodes) -> list[list[float]] | None:
    """Actuator lengths (n lists of 3) of the chain through ``nodes`` (n, 3), or None.

    None when a module cannot reach its node (then :func:`vgt.chain.chain_ik`
    says why). Same equations as :func:`vgt.chain.chain_ik`, on Python floats.
    """
    (w0x, w0y, w0z), (w1x, w1y, w1z), (w2x, w2y, w2z) = geom.inward.tolist()
    big_n, off = geom.N, geom.joint_offset
    ratio = geom.r / big_n
    n2 = big_n * big_n
    quarter = geom.batten**2 / 4.0 + 2.0 * n2
    nr3 = 3.0 * big_n * geom.r
    # frame R_{i-1} by its columns (the module's base axes in the world)
    e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px = py = pz = 0.0
    out = []
    for ox, oy, oz in nodes.tolist():
        dx, dy, dz = ox - px, oy - py, oz - pz
        tx = e1x * dx + e1y * dy + e1z * dz  # R^T d: the top centre in the base frame
        ty = e2x * dx + e2y * dy + e2z * dz
        tz = e3x * dx + e3y * dy + e3z * dz
        rho = math.sqrt(tx * tx + ty * ty + tz * tz)
        if not (rho > 0.0 and tx > 0.0):
            return None
        ux, uy, uz = tx / rho, ty / rho, tz / rho
        b = big_n * ux
        half = 0.5 * (rho - off)
        cs, sn = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for j, (wx, wy, wz) in enumerate(((w0x, w0y, w0z), (w1x, w1y, w1z), (w2x, w2y, w2z))):
            a = big_n * (ux * wx + uy * wy + uz * wz)
            c = half + ratio * a
            r2 = a * a + b * b
            disc = r2 - c * c
            if not disc >= 0.0:
                return None
            w = math.sqrt(disc)
            cos_p, sin_p = (a * c - b * w) / r2, (b * c + a * w) / r2
            cos_m, sin_m = (a * c + b * w) / r2, (b * c - a * w) / r2
            if sin_p > 0.0 and not (sin_m > 0.0 and cos_m < cos_p):
                cs[j], sn[j] = cos_p, sin_p
            elif sin_m > 0.0:
                cs[j], sn[j] = cos_m, sin_m
            else:
                return None
        out.append(
            [
                math.sqrt(
                    quarter + n2 * (cs[i] * cs[k] - 2.0 * sn[i] * sn[k]) - nr3 * (cs[i] + cs[k])
                )
                for i, k in _PAIRS
            ]
        )
        # next frame R_i = (I - 2 u u^T) R_{i-1} diag(-1, 1, 1), u the world chord
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / norm, dy / norm, dz / norm
        f1 = 2.0 * (ux * e1x + uy * e1y + uz * e1z)
        f2 = 2.0 * (ux * e2x + uy * e2y + uz * e2z)
        f3 = 2.0 * (ux * e3x + uy * e3y + uz * e3z)
        e1x, e1y, e1z = f1 * ux - e1x, f1 * uy - e1y, f1 * uz - e1z  # mirrored column
        e2x, e2y, e2z = e2x - f2 * ux, e2y - f2 * uy, e2z - f2 * uz
        e3x, e3y, e3z = e3x - f3 * ux, e3y - f3 * uy, e3z - f3 * uz
        px, py, pz = ox, oy, oz
    return out


def attach_actuators_quick(result: PlanResult, scene: Scene) -> PlanResult:
    """As :func:`~vgt.planning.api.attach_actuators`, on Python floats for short chains."""
    geom = scene.module
    if (
        result.status != "converged"
        or not result.max_violation <= FEASIBILITY_TOL
        or scene.n_modules > QUICK_MAX_MODULES
    ):
        return attach_actuators(result, scene)
    act = chain_ik_quick(geom, result.nodes)
    if act is None:
        return attach_actuators(result, scene)
    lo, hi = geom.actuator_min, geom.actuator_max
    worst, where = math.inf, (0, 0)
    for i, row in enumerate(act):
        for k, v in enumerate(row):
            m = min(v - lo, hi - v)
            if m < worst:
                worst, where = m, (i, k)
    result.actuators = np.array(act)
    result.diagnostics["stroke_margin"] = float(worst)
    if worst < -STROKE_TOL:
        i, k = where
        result.set_status(
            "stroke_violation",
            f"Module {i + 1} actuator l{k + 1} = {act[i][k]:.6g} is outside the stroke "
            f"[{lo:.6g}, {hi:.6g}] by {-worst:.3g}.",
        )
    return result
