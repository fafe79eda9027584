"""Proofs that a target cannot be reached, found without a search.

- :func:`max_reach` / :func:`reach_refusal`: a target beyond the sum over the
  modules of the largest possible top-centre displacement;
- :func:`target_blocked`: a target where the end plate meets an obstacle in
  every orientation.

Both are numpy only (no compiled code), so a plan they answer is answered
before the search is imported.
"""

from __future__ import annotations

import numpy as np

from ...distance import point_distance
from ...obstacles import Box, Capsule, Sphere
from ...scene import Scene
from .chain_model import obstacle_bounding_spheres
from .check import CHECK_TOL

__all__ = ["max_reach", "reach_refusal", "target_blocked"]


def target_blocked(scene: Scene, target: np.ndarray) -> str | None:
    """Why the end plate at ``target`` meets an obstacle in every orientation, or None.

    The tip is the centre of the end plate, an equilateral triangle of battens
    of circumradius ``r = l0 / sqrt(3)``; every orientation of it has its three
    batten midpoints at ``r / 2`` from the tip (the inradius). A valid plan keeps
    every batten ``need`` (clearance plus member radius, less the check's
    tolerance ``CHECK_TOL``) from every obstacle, its tip within ``CHECK_TOL``
    of the target. Two proofs, per obstacle:

    - signed distances are 1-Lipschitz: if the obstacle's signed distance at
      the target is below ``need - r / 2 - CHECK_TOL``, a batten midpoint is
      closer than ``need``;
    - a ball of radius ``R`` about ``c`` inside the obstacle (the sphere
      itself; for a capsule the ball about the axis point nearest the target;
      for a box the largest ball, its centre the target clamped to the box
      shrunk by the smallest half extent): a batten of any triangle centred
      ``delta`` from ``c`` comes within ``sqrt(delta^2 + r^2 / 4)`` of ``c``
      (in the plate's plane ``c`` is either inside the triangle, at most the
      inradius ``r / 2`` from its edges, or outside it, at most ``|p| - r / 2``
      from them, ``p`` its offset from the centre), so if that is below
      ``R + need`` (``delta`` widened by ``CHECK_TOL``) every orientation
      meets the obstacle. For a sphere this is exact: the plate normal to
      ``c - target`` attains it.

    An obstacle lies inside its bounding sphere, so only the obstacles whose
    sphere comes within ``r + need`` of the target are measured
    (:func:`vgt.distance.point_distance`).
    """
    if not scene.obstacles:
        return None
    r = scene.module.batten / np.sqrt(3.0)
    need = scene.planner.clearance + scene.planner.member_radius - CHECK_TOL
    target = np.asarray(target, dtype=float)
    for k, depth in _depths(scene, target, need + CHECK_TOL):
        ob = scene.obstacles[k]
        centre, radius = _inner_ball(ob, target)
        delta = float(np.linalg.norm(target - centre)) + CHECK_TOL
        if depth < need - 0.5 * r - CHECK_TOL or delta**2 + 0.25 * r * r < (radius + need) ** 2:
            how = (
                f"it lies {-depth:.6g} inside obstacle {k} ({ob.kind})"
                if depth < 0.0
                else f"it is {depth:.6g} from obstacle {k} ({ob.kind})"
            )
            return (
                f"{how}: the end plate (circumradius {r:.6g}) centred there comes closer than "
                f"the clearance and member radius {need + CHECK_TOL:g} to it in every "
                "orientation (proved, not searched)."
            )
    return None


def _inner_ball(ob, target: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius of a ball inside obstacle ``ob``, near ``target``."""
    if isinstance(ob, Sphere):
        return ob.center, float(ob.radius)
    if isinstance(ob, Capsule):
        axis = ob.b - ob.a
        length_sq = float(axis @ axis)
        s = 0.0 if length_sq == 0.0 else float(np.clip((target - ob.a) @ axis / length_sq, 0, 1))
        return ob.a + s * axis, float(ob.radius)
    if isinstance(ob, Box):
        m = float(np.min(ob.half_extents))
        local = np.clip(
            ob.rotation.T @ (target - ob.center), m - ob.half_extents, ob.half_extents - m
        )
        return ob.center + ob.rotation @ local, m
    return target, 0.0  # no ball known: only the Lipschitz proof applies


def _depths(scene: Scene, target: np.ndarray, bound: float):
    """``(k, signed distance of obstacle k at target)`` for the obstacles that need measuring.

    In index order, those that their bounding sphere does not prove farther than ``bound``.
    """
    centre, radius = obstacle_bounding_spheres(scene.obstacles)
    sphere_gap = np.linalg.norm(centre - target, axis=1) - radius  # -inf: unbounded shape
    # a margin far above rounding keeps the screen from deciding a borderline case
    margin = 1e-9 * (scene.module.batten + float(np.abs(target).max()))
    for k in (int(i) for i in np.flatnonzero(~(sphere_gap >= bound + margin))):
        yield k, float(point_distance(scene.obstacles[k], target)[0])


def max_reach(scene: Scene) -> float:
    """A proved upper bound on ``|tip - base centre|`` over every configuration (length unit).

    Per module, top vertex ``T_a`` is joined to bottom vertex ``V_a`` through
    a top longeron, an offset link and a bottom longeron (``T_a - G'_j - G_j -
    V_a``, side ``j`` ending at ``a``), so ``|T_a - V_a| <= 2 longeron +
    joint_offset`` whatever the actuators; the top centre moves from the
    bottom centre by the mean of ``T_a - V_a``, at most that much. Summed
    over the ``n`` modules (triangle inequality), it bounds the tip for any
    actuator lengths, inside or outside the stroke.
    """
    g = scene.module
    return float(scene.n_modules * (2.0 * g.longeron + g.joint_offset))


def reach_refusal(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is beyond the arm's maximum reach (:func:`max_reach`), or None."""
    g = scene.module
    bound = max_reach(scene)
    dist = float(np.linalg.norm(target))
    if dist <= bound:
        return None
    return (
        f"|target| = {dist:.6g} exceeds the maximum reach {bound:.6g} = {scene.n_modules} "
        f"modules x (2 longerons {g.longeron:g} + joint offset {g.joint_offset:g}), "
        "a bound proved by the triangle inequality along the members (no search)."
    )
