"""The paper method's cheap path gives what the numpy path gives.

``vgt.plan(scene, target, method="paper", solver="fast")`` uses a per-scene
problem template and the plain-Python chain ik for short chains; both are
compared here with a freshly built problem and the batched (numpy) chain ik
and stroke margin.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.chain import chain_ik
from vgt.module import stroke_margin
from vgt.planning.api import STROKE_TOL
from vgt.planning.paper.data import PAPER_TARGETS
from vgt.planning.paper.fast import solve_paper_fast
from vgt.planning.paper.scene_problem import build_paper_problem


@pytest.mark.parametrize("target", PAPER_TARGETS)
def test_cheap_plan_equals_the_numpy_path(target):
    scene = vgt.paper_example()
    g = scene.module
    cheap = vgt.plan(scene, target, method="paper", solver="fast")
    solved = solve_paper_fast(build_paper_problem(scene, np.asarray(target, dtype=float)))
    np.testing.assert_array_equal(cheap.nodes, solved.nodes)
    act = chain_ik(g, solved.nodes[None])[0]  # batched: the numpy path
    margin = float(stroke_margin(g, act).min())
    assert np.allclose(cheap.actuators, act, rtol=0, atol=1e-9)
    assert cheap.diagnostics["stroke_margin"] == pytest.approx(margin, abs=1e-9)
    want = "stroke_violation" if margin < -STROKE_TOL else solved.status
    assert cheap.status == want
    assert cheap.success == (want == "converged")
