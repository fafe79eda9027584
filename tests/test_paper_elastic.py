"""Algorithm 1's elastic mode: starts inside spheres, saddles of the violation, infeasible scenes.

The references are independent of Algorithm 1: scipy SLSQP on the same problem (17)
from several starts (``tests.support.paper_oracle``), and, for the infeasible
scenes, the reach bound ``|O_n| <= n rod_max`` and the closed-form least violation
of a one-rod problem.
"""

import json

import numpy as np
import pytest

from vgt.cli import main
from vgt.planning import PaperProblem, solve_paper_sqp

from tests.support.paper_oracle import slsqp_best, slsqp_objectives
from tests.support.paper_scenes import SCENE, SCENE_X0, off_axis_starts, random_scene


def plan_cli(tmp_path, capsys, center, radius, target):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(cx=center[0], cy=center[1], cz=center[2], r=radius))
    args = ["plan", "--config", str(path), "--target", *map(str, target), "--method", "paper"]
    code = main([*args, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_cli_issue_scene_solves_problem_17(tmp_path, capsys):
    # The issue's scene: X_0's node 1 (795, 0, 0) is 5 mm from the centre of the sphere
    # (800, 0, 0), r = 120. It used to end qp_failure ("row 4 needs slack 1.38e+04").
    target = (2300.0, 100.0, 100.0)
    code, out = plan_cli(tmp_path, capsys, (800.0, 0.0, 0.0), 120.0, target)
    assert out["termination"] == "converged", out["message"]
    assert out["diagnostics"]["elastic_steps"] >= 1
    assert out["max_violation"] <= 1e-6
    p = PaperProblem.paper_example(target, spheres=[((800.0, 0, 0), 120.0)])
    best = slsqp_best(p, off_axis_starts(target, np.random.default_rng(0)))
    assert out["objective"] == pytest.approx(best, rel=1e-7)
    # The optimum of the rod model bends module 2 past its stroke: the physical check
    # says so (as for targets 1 and 8 of Table 2), so the exit code is 1.
    assert code == 1 and out["status"] == "stroke_violation" and "Module 2" in out["message"]


def test_cli_start_inside_a_sphere_succeeds(tmp_path, capsys):
    target = (2300.0, 100.0, 100.0)
    code, out = plan_cli(tmp_path, capsys, (800.0, 0.0, 0.0), 60.0, target)
    assert code == 0 and out["success"] is True, out["message"]
    assert out["diagnostics"]["elastic_steps"] >= 1
    p = PaperProblem.paper_example(target, spheres=[((800.0, 0, 0), 60.0)])
    assert p.max_violation(SCENE_X0) > 0  # the start is inside
    best = slsqp_best(p, off_axis_starts(target, np.random.default_rng(1)))
    assert out["objective"] <= best * (1 + 1e-7)


def test_random_spheres_covering_the_start_nodes():
    # Algorithm 1 is a local method: the reference for each scene is SLSQP from the
    # same start, and the best of SLSQP from 8 other starts shows how often that
    # local optimum is the best known. The second-order correction (as `vgt
    # reproduce` uses) keeps the ordering rows' Maratos effect from stalling a few
    # runs at the iteration limit (2 of 48 such scenes without it).
    rng = np.random.default_rng(4)
    elastic = best_found = 0
    for case in range(16):
        p = random_scene(rng)
        assert p.max_violation(p.x0) > 0
        res = solve_paper_sqp(p, eps2=1e-7, second_order_correction=True)  # vgt.plan's eps2
        assert res.success, (case, res.message)
        same = slsqp_objectives(p, [p.x0])
        if same:
            assert res.objective <= same[0] * (1 + 1e-6), case
        best = slsqp_best(p, off_axis_starts(p.target, rng))
        best_found += res.objective <= best * (1 + 1e-6)
        elastic += res.diagnostics["elastic_steps"] > 0
    assert elastic >= 8  # most of these starts need the elastic step
    assert best_found >= 14  # case 13 ends in another basin, as SLSQP from its start does


@pytest.mark.parametrize("target", [(2400.0, 0.0, 0.0), (2560.0, 0.0, 0.0)])
def test_a_saddle_of_the_violation_on_the_axis_is_left(target):
    # Target, start and sphere centre on the x axis: by symmetry the iterates stay on
    # it, where node 1 cannot clear the sphere within its rods (a stationary point of
    # the violation, but a saddle: it decreases off the axis).
    p = PaperProblem.paper_example(target, spheres=[((800.0, 0, 0), 120.0)], x0=SCENE_X0)
    res = solve_paper_sqp(p, eps2=1e-7)
    assert res.success, res.message
    assert res.diagnostics["elastic_escapes"] >= 1
    best = slsqp_best(p, off_axis_starts(target, np.random.default_rng(2)))
    assert res.objective <= best * (1 + 1e-6)


def assert_local_infeasibility(res):
    assert res.status == "infeasible" and not res.success
    assert res.termination == "solver_failure" and res.verdict == "infeasible"
    assert "Point of local infeasibility" in res.message and "stationary" in res.message


def test_one_rod_inside_a_sphere_about_the_base_ends_infeasible():
    # |O_1| <= 850 and |O_1| >= 900: no feasible point. The violation
    # (|O|^2 - 850^2)+ + (740^2 - |O|^2)+ + (900^2 - |O|^2)+ is least, 900^2 - 850^2,
    # exactly on 850 <= |O| <= 900.
    p = PaperProblem((100.0, 0, 0), 1, 740.0, 850.0, spheres=[((0, 0, 0), 900.0)])
    res = solve_paper_sqp(p)
    assert_local_infeasibility(res)
    g = p.constraints(res.X)
    assert np.sum(np.maximum(0.0, -g)) == pytest.approx(900.0**2 - 850.0**2, rel=1e-9)
    assert 850.0 - 1e-6 <= np.linalg.norm(res.X) <= 900.0 + 1e-6


def test_a_sphere_over_the_whole_reach_ends_infeasible():
    # |O_3| <= 3 rod_max = 2550 < 2600, so node 3 is inside the sphere wherever it is.
    p = PaperProblem.paper_example((2300.0, 0, 0), spheres=[((0, 0, 0), 2600.0)], x0=SCENE_X0)
    assert_local_infeasibility(solve_paper_sqp(p))


def test_cli_infeasible_scene_exits_1(tmp_path, capsys):
    code, out = plan_cli(tmp_path, capsys, (0.0, 0.0, 0.0), 2600.0, (2300.0, 100.0, 100.0))
    assert code == 1 and out["status"] == "infeasible" and out["success"] is False
    assert "Point of local infeasibility" in out["message"]
