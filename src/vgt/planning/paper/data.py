"""The paper's data and constants (:mod:`vgt.paper_data`), and its scaling instance.

Every name of :mod:`vgt.paper_data` is importable from here too (its documented
old home); :func:`scaling_problem` builds a :class:`~vgt.planning.PaperProblem`,
so it lives in the planning layer.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...paper_data import *  # noqa: F403  (the documented old home of every name)
from ...paper_data import PAPER_ROD_MAX, PAPER_ROD_MIN, PAPER_WEIGHT, paper_x0
from ...paper_data import __all__ as _DATA

if TYPE_CHECKING:
    from .problem import PaperProblem

__all__ = [*_DATA, "scaling_problem"]


def scaling_problem(n: int) -> PaperProblem:
    """Target ``(800n, 40n, -24n)``; a sphere of radius 200 centred 60 off node ``ceil(n/2)``.

    The centre is offset from that node of the straight optimum along the part
    of ``(0, 1, 0)`` perpendicular to the target; other data as in the paper.
    """
    from .problem import PaperProblem  # scipy: not loaded by importing the data

    S = np.array([800.0 * n, 40.0 * n, -24.0 * n])
    rods = (PAPER_ROD_MIN, PAPER_ROD_MAX, PAPER_WEIGHT)
    straight = PaperProblem(S, n, *rods).closed_form_optimum().reshape(n, 3)
    e = np.array([0.0, 1.0, 0.0]) - S * S[1] / (S @ S)
    center = straight[math.ceil(n / 2) - 1] + 60.0 * e / np.linalg.norm(e)
    return PaperProblem(S, n, *rods, spheres=[(center, 200.0)], x0=paper_x0(n))
