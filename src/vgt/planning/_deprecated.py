"""The old ways to plan, kept as deprecated aliases of :func:`vgt.plan`.

Each warns (:class:`DeprecationWarning`) and calls :func:`vgt.plan` with the
solver it used to run; ``vgt.plan`` is the one way to plan a scene.
"""

from __future__ import annotations

import warnings
from typing import Any

from .result import PlanResult

__all__ = ["PhysicalPlanner", "plan", "plan_default", "plan_physical", "plan_structured"]


def _warn(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated; use {new}", DeprecationWarning, stacklevel=3)


def _plan(scene, target, method: str = "default", **options: Any) -> PlanResult:
    from .api import plan as vgt_plan

    return vgt_plan(scene, target, method, **options)


def plan(scene, target, method: str = "default", **options: Any) -> PlanResult:
    """Deprecated: ``vgt.plan(scene, target, method, **options)``."""
    _warn("vgt.planning.plan", "vgt.plan")
    return _plan(scene, target, method, **options)


def plan_structured(scene, target, **options: Any) -> PlanResult:
    """Deprecated: ``vgt.plan(scene, target, **options)``."""
    _warn("plan_structured", "vgt.plan(scene, target)")
    return _plan(scene, target, **options)


def plan_physical(scene, target, **options: Any) -> PlanResult:
    """Deprecated: ``vgt.plan(scene, target, solver="slsqp", **options)``."""
    _warn("plan_physical", 'vgt.plan(scene, target, solver="slsqp")')
    return _plan(scene, target, solver="slsqp", **options)


def plan_default(scene, target, **options: Any) -> PlanResult:
    """Deprecated: ``vgt.plan(scene, target, solver="slsqp", **options)``."""
    _warn("plan_default", 'vgt.plan(scene, target, solver="slsqp")')
    return _plan(scene, target, solver="slsqp", **options)


class PhysicalPlanner:
    """Deprecated: ``vgt.plan(scene, target, solver="slsqp", **options)``.

    ``PhysicalPlanner(scene, target, **options).plan()`` is that plan.
    """

    def __init__(self, scene, target, **options: Any) -> None:
        _warn("PhysicalPlanner", 'vgt.plan(scene, target, solver="slsqp")')
        self.scene, self.target, self.options = scene, target, options

    def plan(self) -> PlanResult:
        """The plan: ``vgt.plan(scene, target, solver="slsqp", **options)``."""
        return _plan(self.scene, self.target, solver="slsqp", **self.options)
