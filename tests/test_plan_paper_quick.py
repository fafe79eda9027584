"""The paper method's quick path gives what the numpy path gives.

``vgt.plan(scene, target, method="paper", solver="fast")`` without options
uses a per-scene problem template and the plain-Python chain ik; both are
compared with the numpy implementations (:func:`vgt.chain.chain_ik`,
:func:`vgt.planning.api.attach_actuators` on a freshly built problem).
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk, chain_ik
from vgt.planning.api import attach_actuators, paper_problem
from vgt.planning.paper.data import PAPER_TARGETS
from vgt.planning.paper.fast import solve_paper_fast
from vgt.planning.paper.quick import chain_ik_quick, paper_problem_for


@pytest.mark.parametrize("n", [1, 3, 6])
def test_plain_python_ik_equals_chain_ik(n):
    rng = np.random.default_rng(n)
    g = vgt.paper_example().module
    for _ in range(20):
        act = rng.uniform(g.actuator_min, g.actuator_max, (n, 3))
        nodes = chain_fk(g, act).nodes
        quick = np.array(chain_ik_quick(g, nodes))
        assert np.allclose(quick, chain_ik(g, nodes), rtol=0, atol=1e-9)
        assert np.allclose(quick, act, rtol=0, atol=1e-8)


def test_unreachable_node_gives_none():
    g = vgt.paper_example().module
    assert chain_ik_quick(g, np.array([[5000.0, 0.0, 0.0]])) is None
    assert chain_ik_quick(g, np.array([[-800.0, 0.0, 0.0]])) is None


@pytest.mark.parametrize("target", PAPER_TARGETS)
def test_quick_plan_equals_the_numpy_path(target):
    scene = vgt.paper_example()
    quick = vgt.plan(scene, target, method="paper", solver="fast")
    slow = attach_actuators(solve_paper_fast(paper_problem(scene, np.asarray(target))), scene)
    assert quick.status == slow.status
    assert quick.message == slow.message
    assert np.allclose(quick.actuators, slow.actuators, rtol=0, atol=1e-9)
    assert quick.diagnostics["stroke_margin"] == pytest.approx(
        slow.diagnostics["stroke_margin"], abs=1e-9
    )


def test_template_is_per_scene_and_never_shares_the_target():
    scene = vgt.paper_example()
    a = paper_problem_for(scene, np.array(PAPER_TARGETS[0], float))
    b = paper_problem_for(scene, np.array(PAPER_TARGETS[1], float))
    assert not np.array_equal(a.target, b.target)
    other = vgt.paper_example()
    c = paper_problem_for(other, np.array(PAPER_TARGETS[0], float))
    assert c is not a and np.array_equal(c.target, a.target)
