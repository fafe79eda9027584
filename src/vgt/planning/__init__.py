"""Planning of a final configuration: problems (built, inspectable) and their solvers.

- :class:`PaperProblem` -- the paper's problem (17) in node-position space;
- :func:`solve_paper_sqp` -- the paper's SQP method (Algorithm 1) for it;
- :class:`PlanResult` -- what every planner returns.
"""

from .paper_problem import PaperProblem
from .result import FEASIBILITY_TOL, STATUS_MESSAGES, PlanResult
from .sqp import solve_paper_sqp

__all__ = ["FEASIBILITY_TOL", "STATUS_MESSAGES", "PaperProblem", "PlanResult", "solve_paper_sqp"]
