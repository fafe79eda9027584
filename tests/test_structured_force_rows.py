"""The structured SQP's force rows (issue 26): their values and gradients, and plans by them.

Values against the virtual-work forces of the truss oracle (tests/support/force_oracle.py),
gradients against central differences of the forces, plans re-checked from scratch on the
oracle's kinematics and forces and compared with scipy's SLSQP on the same problem
(``solver="slsqp"``, the reference planner with its own force rows).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import vgt
from vgt.loads import actuator_forces
from vgt.planning.physical.structured_sqp import FORCE_SCREEN, StructuredProblem

from tests.support.check_oracle import check_reference
from tests.support.force_oracle import oracle_forces

LOAD = [0.0, 0.0, -2000.0]


def _with_limit(scene: vgt.Scene, limit: float | None) -> vgt.Scene:
    loads = scene.loads or vgt.Loads(tip_force=LOAD)
    return dataclasses.replace(scene, loads=dataclasses.replace(loads, actuator_force_max=limit))


@pytest.mark.parametrize("n", [3, 5])
def test_force_rows_values_and_gradients(rng, n):
    geom = vgt.paper_example().module
    loads = vgt.Loads(tip_force=[30.0, -400.0, -2000.0], tip_moment=[2.0e4, -1.0e5, 6.0e4])
    scene = vgt.Scene(geom, n, loads=loads)
    act = rng.uniform(520.0, 630.0, (n, 3))
    forces = oracle_forces(scene, act).ravel()
    # a limit that screens some actuators in and leaves others out
    limit = float(np.median(np.abs(forces))) / FORCE_SCREEN * 0.9
    scene = _with_limit(scene, limit)
    prob = StructuredProblem(scene, np.zeros(3), act, 0.0, 10.0)
    pt = prob.evaluate(act.ravel())
    c, jac, viol = prob.force_rows(pt)
    keep = np.flatnonzero(np.abs(forces) >= FORCE_SCREEN * limit)
    assert 0 < len(keep) < 3 * n and len(c) == len(keep)
    sign = np.sign(forces[keep])
    np.testing.assert_allclose(c, 1.0 - sign * forces[keep] / limit, atol=1e-7)
    over = np.maximum(np.abs(forces) / limit - 1.0, 0.0).sum()
    assert viol == pytest.approx(over, abs=1e-7)
    # d c / d y, y the scaled actuators, by central differences of the forces
    h = 1e-5
    fd = np.empty((len(keep), 3 * n))
    for k in range(3 * n):
        step = np.zeros(3 * n)
        step[k] = h * prob.width
        up = actuator_forces(scene, (act.ravel() + step).reshape(n, 3)).ravel()[keep]
        down = actuator_forces(scene, (act.ravel() - step).reshape(n, 3)).ravel()[keep]
        fd[:, k] = -sign * (up - down) / (2 * h) / limit
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6 * np.abs(fd).max())


def _paper_scene(share: float):
    target = (2433.0, -85.0, 100.0)
    free = vgt.plan(_with_limit(vgt.paper_example(), None), target)
    worst = np.abs(oracle_forces(_with_limit(vgt.paper_example(), None), free.actuators)).max()
    return _with_limit(vgt.paper_example(), share * worst), target, free


def _chain_scene(n: int):
    target = (790.0 * n, -120.0, 160.0)
    scene = vgt.Scene(vgt.paper_example().module, n, loads=vgt.Loads(tip_force=LOAD))
    free = vgt.plan(scene, target)
    return _with_limit(scene, 0.92 * float(np.abs(free.actuator_forces).max())), target, free


def _normal_scene():
    """4 modules, a moment besides the force, a hard end-plate normal row beside the force rows."""
    target = (3160.0, -120.0, 160.0)
    loads = vgt.Loads(tip_force=LOAD, tip_moment=[0.0, 3.0e5, 0.0])
    scene = vgt.Scene(vgt.paper_example().module, 4, loads=loads)
    planner = dataclasses.replace(
        scene.planner, normal=(1.0, 0.0, 0.0), normal_weight=0.0, normal_tolerance_deg=20.0
    )
    scene = dataclasses.replace(scene, planner=planner)
    free = vgt.plan(scene, target)
    return _with_limit(scene, 0.9 * float(np.abs(free.actuator_forces).max())), target, free


CASES = {
    "4 modules, moment, hard normal": _normal_scene,
    "paper 0.92": lambda: _paper_scene(0.92),
    "paper 0.85": lambda: _paper_scene(0.85),
    **{f"{n} modules": (lambda n=n: _chain_scene(n)) for n in (3, 4, 5, 6)},
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_least_motion_overload_is_planned_by_the_structured_sqp_within_the_limit(case):
    scene, target, free = CASES[case]()
    limit = scene.loads.actuator_force_max
    # the least-motion plan without the limit overloads an actuator
    assert np.abs(oracle_forces(scene, free.actuators)).max() > limit * 1.01
    res = vgt.plan(scene, target)
    assert res.success, res.message
    assert res.diagnostics["planner"] == "structured"
    assert res.diagnostics["force_rows"] is True
    assert res.diagnostics["force_fallback"] is False
    assert res.diagnostics["force_rows_active"] is True
    # from scratch, on the oracle's kinematics and distances, and the oracle's forces
    chk = check_reference(scene, target, res.actuators)
    assert chk is not None and not [v for v in chk.violations if not v[0].startswith("force")]
    forces = oracle_forces(scene, res.actuators)
    assert np.abs(forces).max() <= limit * (1 + 1e-6)
    assert np.abs(forces).max() >= limit * (1 - 1e-4)  # on the limit: the row is active
    start = scene.start_actuators
    assert np.linalg.norm(res.actuators - start) > np.linalg.norm(free.actuators - start)
    # SLSQP with its own force rows, from its own starts, ends at the same optimum
    ref = vgt.plan(scene, target, solver="slsqp")
    assert ref.success and ref.diagnostics["planner"] == "slsqp"
    assert res.objective == pytest.approx(ref.objective, rel=1e-5)


def test_a_limit_that_moves_the_target_out_of_reach_is_unreachable_within_it():
    scene, target, _ = _paper_scene(0.8)
    res = vgt.plan(scene, target)
    assert not res.success and res.status == "unreachable"
    assert "actuator force limit" in res.message
    limit = scene.loads.actuator_force_max
    assert np.abs(oracle_forces(scene, res.actuators)).max() <= limit * (1 + 1e-6)


def test_the_step_by_step_path_on_the_numpy_model_keeps_the_limit_too():
    from vgt.planning.physical.structured_sqp import sqp_solve

    from tests.support.stepwise_sqp import StepwiseProblem

    scene, target, free = _chain_scene(4)
    limit = scene.loads.actuator_force_max
    ends = []
    for fused in (True, False):
        args = (scene, np.array(target), scene.start_actuators, 1e-6, 50.0)
        prob = StructuredProblem(*args) if fused else StepwiseProblem(*args, numpy_model=True)
        assert prob.forced and not prob.lifted
        r = sqp_solve(prob, free.actuators.ravel(), "exact", kkt_tol=1e-9)
        assert r.converged, r.message
        ends.append(r.x)
        forces = oracle_forces(scene, r.x.reshape(-1, 3))
        assert np.abs(forces).max() <= limit * (1 + 1e-6)
        np.testing.assert_allclose(r.point.tip, target, atol=1e-6)
    np.testing.assert_allclose(ends[0], ends[1], atol=1e-6)
