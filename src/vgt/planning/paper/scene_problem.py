"""Problem (17) of a scene: the scene's rod model, modules and spheres, for a target.

:func:`paper_problem` is what ``vgt.plan(..., method="paper")`` and
:func:`~vgt.planning.paper.batch.plan_paper_batch` solve; it lives with the
paper's method so that both import it from here.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from ...errors import InputError
from ...scene import Scene
from .._options import check_target
from .problem import PaperProblem

__all__ = ["build_paper_problem", "paper_problem", "scene_problem"]


#: id(scene) -> (weak reference to the scene, its problem (17) for some target).
_TEMPLATES: dict[int, tuple[weakref.ref, PaperProblem]] = {}


def paper_problem(scene: Scene, target, **overrides: Any) -> PaperProblem:
    """Problem (17) for ``scene`` and ``target``, built and not yet solved.

    Without ``overrides`` the problem is a re-targeted copy of one built and
    validated once per scene (scenes are immutable), so planning many targets
    pays the building once.

    Raises
    ------
    InputError
        If the scene has a capsule or box: the paper's model knows spheres only.
    """
    return scene_problem(scene, check_target(target), overrides)


def scene_problem(scene: Scene, target: np.ndarray, overrides: dict[str, Any]) -> PaperProblem:
    """:func:`paper_problem` for a target already checked (shape (3,), finite)."""
    if not overrides:
        hit = _TEMPLATES.get(id(scene))
        if hit is not None and hit[0]() is scene:
            return hit[1].retargeted(target)
        problem = build_paper_problem(scene, target)
        key = id(scene)
        _TEMPLATES[key] = (weakref.ref(scene, lambda _: _TEMPLATES.pop(key, None)), problem)
        return problem
    return build_paper_problem(scene, target, **overrides)


def build_paper_problem(scene: Scene, target, **overrides: Any) -> PaperProblem:
    """Problem (17) of ``scene`` for ``target``, built anew (``overrides``: its keywords).

    Raises
    ------
    InputError
        If the scene has a capsule or box: the paper's model knows spheres only.
    """
    for k, ob in enumerate(scene.obstacles):
        if ob.as_sphere() is None:
            raise InputError(
                f"obstacles[{k}]",
                ob.kind,
                'the paper\'s model (method "paper") handles spheres only',
            )
    params: dict[str, Any] = {
        "target": target,
        "n_modules": scene.n_modules,
        "rod_min": scene.paper.rod_min,
        "rod_max": scene.paper.rod_max,
        "weights": scene.paper.weights,
        "spheres": scene.spheres,
    }
    params.update(overrides)
    return PaperProblem(**params)
