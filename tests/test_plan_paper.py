"""vgt.plan(method="paper"): Table 2, physical consistency, honest statuses."""

import numpy as np
import pytest

import vgt
from vgt.planning.api import paper_problem
from vgt.planning.paper import data as pd
from vgt.reproduce import reproduce_paper


@pytest.fixture(scope="module")
def rep():
    return reproduce_paper(repeats=1)


def test_table2_reproduced(rep):
    np.testing.assert_allclose(rep.ours, pd.PAPER_OUTPUTS, atol=0.01)
    np.testing.assert_allclose(rep.ours, rep.closed_form, atol=1e-6)
    assert round(100 * rep.er, 4) == 0.5464  # printed as 0.546 %
    assert round(rep.ea, 4) == 8.1527  # the closed form gives 8.1527 too
    assert f"{100 * rep.er:.2f}" == "0.55" and abs(rep.ea - pd.PAPER_EA) < 2e-3


def test_paper_nodes_for_2433_85_100(scene):
    res = vgt.plan(scene, (2433, -85, 100), method="paper", x0=pd.PAPER_X0, lambda0=0.003)
    want = [[808.31, -28.24, 33.22], [1616.61, -56.48, 66.45], [2424.92, -84.72, 99.67]]
    np.testing.assert_allclose(res.nodes, want, atol=0.01)
    assert res.success


def test_actuators_put_through_fk_land_on_the_plan(rep, scene):
    for res in rep.results:
        assert res.actuators is not None
        np.testing.assert_allclose(vgt.fk(scene, res.actuators).nodes, res.nodes, atol=1e-6)


def test_real_stroke_violations_are_not_success(rep):
    # targets 1 and 8: the rod limits hold but a bent module needs an actuator past its stroke
    status = [r.status for r in rep.results]
    assert status[0] == "stroke_violation" and status[7] == "stroke_violation"
    assert not rep.results[0].success
    for r in rep.results:
        if r.success:
            assert r.diagnostics["stroke_margin"] >= -1e-9


def test_iteration_limit_is_reported(scene):
    s = vgt.Scene(scene.module, 3, obstacles=(vgt.Sphere([1600.0, 30.0, 0.0], 150.0),))
    res = vgt.plan(s, (2300, 100, -50), method="paper", max_iter=1)
    assert res.status == "iteration_limit" and not res.success


def test_paper_method_rejects_non_spheres(scene):
    s = vgt.Scene(scene.module, 3, obstacles=(vgt.Capsule([0, 0, 0], [1, 1, 1], 5.0),))
    with pytest.raises(vgt.InputError, match="spheres only"):
        vgt.plan(s, (2400, 0, 0), method="paper")


@pytest.mark.parametrize("target", [(np.nan, 0, 0), (1, 2), (np.inf, 1, 1)])
def test_bad_target(scene, target):
    with pytest.raises(vgt.InputError):
        vgt.plan(scene, target, method="paper")


def test_unknown_method(scene):
    with pytest.raises(vgt.InputError, match="method"):
        vgt.plan(scene, (2400, 0, 0), method="magic")


def test_problem_is_inspectable_before_solving(scene):
    prob = paper_problem(scene, (2400, 0, 0))
    assert prob.m == 2 * 3 + 1
    assert prob.constraints(prob.x0).shape == (7,)


def test_rods_at_their_bound_are_a_success(scene):
    """Regression: rods at rod_max put actuators at actuator_min up to rounding (was a
    spurious stroke_violation at 6e-9), and eps2 is tight enough for success."""
    res = vgt.plan(scene, (9000.0, 0.0, 0.0), method="paper")
    assert res.success, res.message
    np.testing.assert_allclose(res.actuators, scene.module.actuator_min, atol=1e-6)
