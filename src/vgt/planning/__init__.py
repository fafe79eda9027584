"""Planning of a final configuration: problems (built, inspectable) and their solvers.

- :class:`PaperProblem` -- the paper's problem (17) in node-position space;
- :func:`solve_paper_sqp` -- the paper's SQP method (Algorithm 1) for it;
- :func:`solve_paper_fast` -- the structured solver for the same problem;
- :func:`plan_paper_batch` -- many targets of problem (17) in one call;
- :func:`plan_default` -- the physically valid planner (real stroke, whole truss clear);
- :class:`PlanResult` -- what every planner returns.
"""

from .batch import BatchResult, plan_paper_batch
from .fast import solve_paper_fast
from .many import plan_many
from .paper_problem import PaperProblem
from .physical import PhysicalPlanResult, plan_default
from .result import FEASIBILITY_TOL, STATUS_MESSAGES, PlanResult
from .sqp import solve_paper_sqp

__all__ = [
    "FEASIBILITY_TOL",
    "STATUS_MESSAGES",
    "BatchResult",
    "PaperProblem",
    "PhysicalPlanResult",
    "PlanResult",
    "plan_default",
    "plan_many",
    "plan_paper_batch",
    "solve_paper_fast",
    "solve_paper_sqp",
]
