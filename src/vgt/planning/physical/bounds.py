"""Proofs that a target cannot be reached, found without a search.

- :func:`max_reach` / :func:`reach_refusal`: a target beyond the sum over the
  modules of the largest possible top-centre displacement;
- :func:`target_blocked`: a target so deep inside an obstacle that an
  end-plate batten would be inside it.

Both are numpy only (no compiled code), so a plan they answer is answered
before the search is imported.
"""

from __future__ import annotations

import numpy as np

from ...distance import point_distance
from ...scene import Scene
from .chain_model import obstacle_bounding_spheres

__all__ = ["max_reach", "reach_refusal", "target_blocked"]


def target_blocked(scene: Scene, target: np.ndarray) -> str | None:
    """Why no configuration can have its tip at ``target``, or None if none is proved.

    The tip is the centre of the end plate, whose battens lie within the
    circumradius ``l0 / sqrt(3)`` of it. Signed distances are 1-Lipschitz, so if
    an obstacle's signed distance at the target is below
    ``clearance + member_radius - l0 / sqrt(3)``, every point of every end-plate
    batten is closer than the required clearance: the goal is infeasible.

    An obstacle lies inside its bounding sphere, so its signed distance is at
    least the sphere's: only the obstacles whose sphere is not clearly farther
    than the bound are measured (:func:`vgt.distance.point_distance`).
    """
    reach = scene.module.batten / np.sqrt(3.0)
    need = scene.planner.clearance + scene.planner.member_radius
    if not scene.obstacles:
        return None
    target = np.asarray(target, dtype=float)
    for k, depth in _depths(scene, target, need - reach):
        if depth < need - reach:
            ob = scene.obstacles[k]
            return (
                f"it lies {-depth:.6g} inside obstacle {k} ({ob.kind}), deeper than the end "
                f"plate's circumradius {reach:.6g} less the clearance and member radius "
                f"{need:g}, so an end-plate batten would be inside it (proved, not searched)."
            )
    return None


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
