"""When reach ends agree on a refusal (structured_search._agree_unreachable).

The rule, on hand-made reach ends: three feasible ends not pressed against an
obstacle that end equally far from the target; at least AGREE_FAR reach_tol
away, two such, or three pressed against an obstacle or not. Ends that violate a
constraint, ends at the target and ends at different distances never agree.
"""

import numpy as np
import pytest

from vgt.planning.physical.structured_search import AGREE_FAR, _agree_unreachable, _ReachEnd

TOL = 1e-3


def end(dist, pressed=False, violated=False):
    clearance = 0.0 if pressed else 5.0
    return ("start", None, _ReachEnd(
        np.zeros(3), dist, clearance, 0.0, [("clearance", 1.0)] if violated else []
    ))  # fmt: skip


FAR = 2.0 * AGREE_FAR * TOL
NEAR = 0.5 * AGREE_FAR * TOL


@pytest.mark.parametrize(
    ("ends", "agree"),
    [
        ([end(NEAR), end(NEAR)], False),  # two near ends: a third is needed
        ([end(NEAR)] * 3, True),
        ([end(FAR), end(FAR)], True),  # two far ends suffice
        ([end(FAR), end(FAR * 1.01)], False),  # not equally far
        ([end(FAR, pressed=True)] * 2, False),  # two pressed ends never suffice
        ([end(FAR, pressed=True)] * 2 + [end(FAR)], True),  # three far, pressed or not
        ([end(NEAR, pressed=True)] * 3, False),  # pressed and near: never
        ([end(FAR), end(FAR, violated=True)], False),  # a violated end does not count
        ([end(0.5 * TOL)] * 3, False),  # at the target
        ([end(FAR * 0.9), end(FAR), end(FAR)], False),  # a closer end disagrees
    ],
)
def test_agreement_rule(ends, agree):
    assert _agree_unreachable(ends, TOL) is agree
