"""Planning of a final configuration: problems (built, inspectable) and their solvers.

Laid out by method:

- ``vgt.planning.paper`` -- the paper's method: problem (17)
  (:class:`PaperProblem`), its Algorithm 1 (:func:`solve_paper_sqp`), the
  structured solver (:func:`solve_paper_fast`), many targets at once
  (:func:`plan_paper_batch`), and the paper's data;
- ``vgt.planning.physical`` -- the physically valid planner
  (``method="default"``: real stroke, whole truss clear);
- shared: :class:`PlanResult` (``vgt.planning.result``), the options of
  each method (:class:`DefaultOptions`, :class:`PaperOptions`,
  ``vgt.planning.options``) and the dispatch behind :func:`vgt.plan`
  (``vgt.planning.api``).

:func:`vgt.plan` is the one way to plan a scene; the paper's solvers and its
batch solver are the lower-level API of ``method="paper"``. The old entry
points ``plan``, ``plan_structured``, ``plan_physical``, ``plan_default``
and ``PhysicalPlanner`` are deprecated aliases of :func:`vgt.plan`.

Many targets on the Dask engine: :func:`vgt.maps.plan_many` (the maps layer
sits above planning, so this package does not re-export it).

The names are loaded on first use (PEP 562), so ``import vgt.planning`` loads
no solver stack (scipy, qpsolvers) until one is needed.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the module (relative to this package) that defines it.
_EXPORTS: dict[str, str] = {
    "FEASIBILITY_TOL": ".result",
    "STATUS_MESSAGES": ".result",
    "TERMINATIONS": ".result",
    "VERDICTS": ".result",
    "PlanResult": ".result",
    "Termination": ".result",
    "Verdict": ".result",
    "DefaultOptions": ".options",
    "PaperOptions": ".options",
    "plan": "._deprecated",
    "BatchResult": ".paper.batch",
    "plan_paper_batch": ".paper.batch",
    "solve_paper_batch": ".paper.batch",
    "solve_paper_fast": ".paper.fast",
    "PaperProblem": ".paper.problem",
    "solve_paper_sqp": ".paper.sqp",
    "PhysicalPlanResult": ".physical.result",
    "PhysicalPlanner": "._deprecated",
    "plan_physical": "._deprecated",
    "plan_default": "._deprecated",
    "plan_structured": "._deprecated",
}

__all__ = [
    "FEASIBILITY_TOL",
    "STATUS_MESSAGES",
    "TERMINATIONS",
    "VERDICTS",
    "BatchResult",
    "DefaultOptions",
    "PaperOptions",
    "PaperProblem",
    "PhysicalPlanResult",
    "PlanResult",
    "Termination",
    "Verdict",
    "plan_paper_batch",
    "solve_paper_batch",
    "solve_paper_fast",
    "solve_paper_sqp",
]

if TYPE_CHECKING:
    from .options import DefaultOptions, PaperOptions
    from .paper.batch import BatchResult, plan_paper_batch, solve_paper_batch
    from .paper.fast import solve_paper_fast
    from .paper.problem import PaperProblem
    from .paper.sqp import solve_paper_sqp
    from .physical.result import PhysicalPlanResult
    from .result import (
        FEASIBILITY_TOL,
        STATUS_MESSAGES,
        TERMINATIONS,
        VERDICTS,
        PlanResult,
        Termination,
        Verdict,
    )


def __getattr__(name: str) -> Any:
    """Import the module defining ``name`` on first access (PEP 562)."""
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
