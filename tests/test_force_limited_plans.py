"""Plans under [loads]: forces reported, the limit judged from scratch, force-limited planning.

Forces are recomputed here by virtual work on the truss oracle (a truss solved from member
lengths alone): ``f_k = w . d(tip twist) / d l_k`` by central differences.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk, chain_jacobian
from vgt.cli import main
from vgt.loads import actuator_forces
from vgt.planning.physical.force_rows import force_jacobian
from vgt.planning.physical.problem import PhysicalProblem

from tests.support.check_oracle import check_reference
from tests.support.force_oracle import oracle_forces as _oracle_forces

TARGET = (2433.0, -85.0, 100.0)
LOAD = [0.0, 0.0, -2000.0]


def _loaded(scene: vgt.Scene, force_max: float | None) -> vgt.Scene:
    return dataclasses.replace(scene, loads=vgt.Loads(tip_force=LOAD, actuator_force_max=force_max))


@pytest.mark.parametrize(("n", "s"), [(3, 82.0), (5, 82.0), (2, 0.0)])
def test_force_jacobian_is_the_derivative_of_the_forces(rng, n, s):
    geom = vgt.ModuleGeometry(475.0, 475.0, s, 493.0157, 665.207)
    loads = vgt.Loads(tip_force=[30.0, -400.0, 250.0], tip_moment=[2.0e4, -1.0e5, 6.0e4])
    scene = vgt.Scene(geom, n, loads=loads)
    act = rng.uniform(510.0, 640.0, (n, 3))
    pose = chain_fk(geom, act)
    jac = chain_jacobian(geom, act, pose)
    exact = force_jacobian(geom, act, pose, jac[:3], jac[3:], loads.wrench)
    h = 1e-4
    fd = np.empty((3 * n, 3 * n))
    for c in range(3 * n):
        step = np.zeros(3 * n)
        step[c] = h
        up = actuator_forces(scene, act + step.reshape(n, 3))
        down = actuator_forces(scene, act - step.reshape(n, 3))
        fd[:, c] = (up - down).ravel() / (2 * h)
    np.testing.assert_allclose(exact, fd, rtol=0, atol=1e-6 * np.abs(fd).max())


def test_the_problem_s_force_rows_and_their_jacobian(rng):
    scene = _loaded(vgt.paper_example(), 5000.0)
    prob = PhysicalProblem(scene, np.array(TARGET))
    y = rng.uniform(0.1, 0.9, 9)
    rows = prob.inequality(y)[-18:]
    forces = _oracle_forces(scene, prob.to_x(y).reshape(3, 3)).ravel()
    np.testing.assert_allclose(rows, np.concatenate([1 - forces / 5000, 1 + forces / 5000]),
                               atol=1e-7)  # fmt: skip
    jac = prob.inequality_jac(y)[-18:]
    h = 1e-6
    fd = np.stack(
        [(prob.inequality(y + h * e)[-18:] - prob.inequality(y - h * e)[-18:]) / (2 * h)
         for e in np.eye(9)], axis=1,
    )  # fmt: skip
    np.testing.assert_allclose(jac, fd, atol=1e-6 * np.abs(fd).max())


def test_a_plan_reports_its_forces_and_margin():
    scene = _loaded(vgt.paper_example(), 1.0e5)
    res = vgt.plan(scene, TARGET)
    assert res.success
    forces = _oracle_forces(scene, res.actuators)
    np.testing.assert_allclose(res.actuator_forces, forces, atol=1e-4 * np.abs(forces).max())
    assert res.force_margin == pytest.approx(1.0e5 - np.abs(forces).max(), abs=1e-2)
    out = res.to_json_dict()
    assert {"actuator_forces", "force_margin"} <= set(out)
    assert "actuator_forces" not in vgt.plan(vgt.paper_example(), TARGET).to_json_dict()


def test_where_the_least_motion_plan_overloads_the_plan_finds_one_within_the_limit():
    free = vgt.plan(_loaded(vgt.paper_example(), None), TARGET)
    assert free.success
    worst = np.abs(_oracle_forces(_loaded(vgt.paper_example(), None), free.actuators)).max()
    limit = 0.92 * worst  # the least-motion plan overloads an actuator by 8 %
    scene = _loaded(vgt.paper_example(), limit)
    res = vgt.plan(scene, TARGET)
    assert res.success, res.message
    # the structured SQP's own force rows found it (no SLSQP fallback), on the limit
    assert res.diagnostics["planner"] == "structured"
    assert res.diagnostics["force_fallback"] is False
    assert res.diagnostics["force_rows_active"] is True
    # re-checked from scratch: the oracle's kinematics and distances, the oracle's forces
    chk = check_reference(scene, TARGET, res.actuators)
    assert chk is not None and not [v for v in chk.violations if not v[0].startswith("force")]
    forces = _oracle_forces(scene, res.actuators)
    assert np.abs(forces).max() <= limit * (1 + 1e-6)
    assert res.force_margin >= -1e-6 * limit
    # it costs motion: farther from the start than the unconstrained plan
    start = scene.start_actuators
    assert np.linalg.norm(res.actuators - start) > np.linalg.norm(free.actuators - start)


def test_a_limit_no_configuration_meets_is_never_a_success():
    scene = _loaded(vgt.paper_example(), 2000.0)
    res = vgt.plan(scene, TARGET)
    assert not res.success
    if res.status == "force_violation":
        assert "force of" in res.message
    forces = _oracle_forces(scene, res.actuators)
    assert res.status in ("force_violation", "unreachable", "infeasible")
    if res.status == "unreachable":  # then the reported configuration keeps the limit
        assert np.abs(forces).max() <= 2000.0 * (1 + 1e-6)


def test_the_paper_method_judges_the_force_limit():
    res = vgt.plan(_loaded(vgt.paper_example(), 3000.0), TARGET, method="paper")
    assert res.status == "force_violation" and not res.success
    assert "actuator_force_max" in res.message
    ok = vgt.plan(_loaded(vgt.paper_example(), 1.0e5), TARGET, method="paper")
    assert ok.success and ok.force_margin > 0 and ok.actuator_forces.shape == (3, 3)


def test_plan_json_has_the_force_keys(tmp_path, capsys):
    path = tmp_path / "loads.toml"
    path.write_text(
        "[module]\nbatten = 475.0\nlongeron = 475.0\njoint_offset = 82.0\n"
        "actuator_min = 493.0157\nactuator_max = 665.207\n[chain]\nmodules = 3\n"
        "[[obstacles]]\ntype = 'sphere'\ncenter = [400.0, 400.0, 400.0]\nradius = 300.0\n"
        "[loads]\ntip_force = [0.0, 0.0, -2000.0]\nactuator_force_max = 100000.0\n"
    )
    argv = ["plan", "--target", *map(str, TARGET), "--config", str(path), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.array(out["actuator_forces"]).shape == (3, 3)
    assert out["force_margin"] == pytest.approx(1e5 - np.abs(out["actuator_forces"]).max())


def test_an_overloaded_plan_exits_1_and_says_so(tmp_path, capsys):
    path = tmp_path / "tight.toml"
    path.write_text(
        "[module]\nbatten = 475.0\nlongeron = 475.0\njoint_offset = 82.0\n"
        "actuator_min = 493.0157\nactuator_max = 665.207\n[chain]\nmodules = 3\n"
        "[loads]\ntip_force = [0.0, 0.0, -2000.0]\nactuator_force_max = 3000.0\n"
    )
    argv = ["plan", "--target", *map(str, TARGET), "--config", str(path), "--method", "paper"]
    assert main([*argv, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "force_violation" and out["force_margin"] < 0
    assert main(argv) == 1
    assert "force margin" in capsys.readouterr().out
