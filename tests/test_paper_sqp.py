"""Tests of the paper's SQP (Algorithm 1) and of PlanResult.

Reference data: the paper's Table 2 and its (2433, -85, 100) example
(docs/conventions.md, problem (17)), and obstacle-active cases whose best known objectives
come from our speed issue.
"""

import json

import numpy as np
import pytest
from scipy.optimize import minimize

from vgt.errors import InputError
from vgt.planning import PaperProblem, PlanResult, solve_paper_sqp
from vgt.planning.paper.sqp import _merit, _merit_derivative
from vgt.planning.result import Termination

from tests.support.numerics import PLAN_JSON_KEYS
from tests.support.paper_oracle import slsqp_objectives

# Table 2: target S_t -> the paper's printed O_3 (mm).
TABLE2 = [
    ((2300, -150, -150), (2292.36, -149.50, -149.50)),
    ((2350, -126, -126), (2342.19, -125.58, -125.58)),
    ((2450, -115, -105), (2441.86, -114.62, -104.65)),
    ((2500, -85, -100), (2491.69, -84.72, -99.67)),
    ((2380, 50, -120), (2372.09, 49.83, -119.60)),
    ((2480, 150, 0), (2471.76, 149.50, 0.0)),
    ((2560, 0, 0), (2550.0, 0.0, 0.0)),
    ((2240, 20, -20), (2232.56, 19.93, -19.93)),
    ((2433, -128, 59), (2424.92, -127.57, 58.80)),
    ((2356, -23, 123), (2348.17, -22.92, 122.59)),
]
TARGETS = np.array([t for t, _ in TABLE2], float)
PAPER_O3 = np.array([o for _, o in TABLE2], float)

# (sphere centre, radius, target, best known objective); n = 3, paper's other data.
OBSTACLE_CASES = [
    ((1600, 30, 0), 150, (2400, 0, 0), 19349.119),
    ((1600, 30, 0), 150, (2300, 100, -50), 17675.285),
    ((800, 50, 50), 300, (2400, 0, 0), 19923.390),
]


def error_measures(O3, S):
    """Er and Ea of docs/conventions.md (problem (17)) over rows of tips O3 and targets S."""
    rel = [
        np.sqrt(np.sum(((o[s != 0] - s[s != 0]) / s[s != 0]) ** 2))
        for o, s in zip(O3, S, strict=True)
    ]
    return float(np.mean(rel)), float(np.mean(np.linalg.norm(O3 - S, axis=1)))


@pytest.fixture(scope="module")
def table2_runs():
    out = []
    for target in TARGETS:
        p = PaperProblem.paper_example(target)
        out.append((p, solve_paper_sqp(p), solve_paper_sqp(p, second_order_correction=True)))
    return out


def test_paper_example_parameters():
    p = PaperProblem.paper_example(TARGETS[0])
    np.testing.assert_array_equal(p.x0, [800, 0, 0, 1600, 0, 0, 2400, 0, 0])
    np.testing.assert_array_equal(p.lambda0, np.full(7, 0.003))
    np.testing.assert_array_equal(p.weights, np.full(3, 0.01))
    assert (p.rod_min, p.rod_max, p.m) == (740.0, 850.0, 7)


def test_table2_reproduced_by_faithful_algorithm(table2_runs):
    for (p, res, _), paper in zip(table2_runs, PAPER_O3, strict=True):
        assert res.status == "converged" and res.success, res
        np.testing.assert_allclose(res.tip, paper, rtol=0, atol=0.01)
        # The stopping test ||d||_1 <= eps1 = 1e-4 bounds the distance to the
        # optimum by about eps1 when the full step is cut to 1/2 (Maratos effect).
        np.testing.assert_allclose(res.X, p.closed_form_optimum(), rtol=0, atol=1e-4)
        assert res.kkt_residual <= 1e-5
        assert res.diagnostics["hessian_shifts"] == 0  # Theorem 2's regime: W stays PD


def test_table2_with_second_order_correction_hits_closed_form(table2_runs):
    for p, faithful, res in table2_runs:
        assert res.success
        np.testing.assert_allclose(res.X, p.closed_form_optimum(), rtol=0, atol=1e-6)
        assert res.iterations <= 4
        assert res.iterations <= faithful.iterations


def test_maratos_effect_slows_faithful_algorithm_on_target_1(table2_runs):
    """Regression: records why some Table 2 targets take ~20 iterations at alpha = 1/2."""
    _, faithful, soc = table2_runs[0]
    assert faithful.iterations >= 15
    assert np.all(np.array(faithful.history["alpha"][1:]) == 0.5)
    assert soc.diagnostics["corrections"] >= 1 and soc.iterations <= 4


def test_error_measures_of_table2(table2_runs):
    closed = np.array([p.closed_form_optimum()[6:] for p, _, _ in table2_runs])
    er_c, ea_c = error_measures(closed, TARGETS)
    assert round(er_c * 100, 4) == 0.5464  # % (the paper rounds it to 0.546 %)
    assert round(ea_c, 4) == 8.1527
    for k in (1, 2):
        tips = np.array([run[k].tip for run in table2_runs])
        er, ea = error_measures(tips, TARGETS)
        assert abs(er - er_c) <= 5e-7 and abs(ea - ea_c) <= 5e-5
    # The paper prints Er = 0.54 % (truncated) and Ea = 8.15218 mm: ours agrees
    # with its Ea to 4 significant digits only (8.1527 vs 8.1522).
    assert 0.54 <= er_c * 100 < 0.55
    assert abs(ea_c - 8.15218) < 1e-3


def test_paper_2433_example_nodes():
    p = PaperProblem.paper_example((2433, -85, 100))
    res = solve_paper_sqp(p)
    expected = [(808.31, -28.24, 33.22), (1616.61, -56.48, 66.45), (2424.92, -84.72, 99.67)]
    assert res.success
    np.testing.assert_allclose(res.nodes, expected, rtol=0, atol=0.01)


def slsqp(p):
    cons = [{"type": "ineq", "fun": p.constraints, "jac": p.jacobian}]
    return minimize(
        p.objective,
        p.x0,
        jac=p.gradient,
        method="SLSQP",
        constraints=cons,
        options={"ftol": 1e-12, "maxiter": 500},
    )


@pytest.mark.parametrize("soc", [False, True])
@pytest.mark.parametrize(("center", "radius", "target", "best"), OBSTACLE_CASES)
def test_obstacle_active_cases(center, radius, target, best, soc):
    p = PaperProblem.paper_example(target, spheres=[(center, radius)])
    assert p.max_violation(p.closed_form_optimum()) > 0  # the straight optimum is blocked
    res = solve_paper_sqp(p, second_order_correction=soc)
    assert res.status == "converged" and res.success
    assert np.all(p.constraints(res.X) >= -1e-6)
    assert res.kkt_residual <= 1e-4  # mm and mm^2: tiny against f ~ 2e4 mm^2
    assert res.multipliers[p.n + 1 :].max() > 0  # the sphere is active
    ref = slsqp(p)
    assert p.max_violation(ref.x) <= 1e-3
    assert res.objective <= ref.fun * (1 + 1e-6)
    assert res.objective == pytest.approx(best, rel=1e-6)


@pytest.mark.parametrize("safeguard", ["abs_eig", "shift"])
def test_hessian_safeguard_is_recorded(safeguard):
    center, radius, target, best = OBSTACLE_CASES[1]
    p = PaperProblem.paper_example(target, spheres=[(center, radius)])
    res = solve_paper_sqp(p, hessian_safeguard=safeguard)
    assert res.success and res.objective == pytest.approx(best, rel=1e-6)
    assert res.diagnostics["hessian_shifts"] >= 1
    assert res.diagnostics["max_hessian_shift"] > 0
    assert np.count_nonzero(res.history["shift"]) == res.diagnostics["hessian_shifts"]


def test_abs_eig_safeguard_solves_a_target_behind_the_start():
    """Regression: the uniform shift stalls here (huge steps, tiny alpha); abs_eig does not."""
    target = (-3465.48208915, -397.90248508, -1484.35693486)
    weights = (0.11916844, 0.40083596, 0.29149886, 0.04797019, 0.21713034)
    p = PaperProblem(target, 5, 740.0, 850.0, weights=weights)
    res = solve_paper_sqp(p, max_iter=200)
    assert res.success
    assert res.objective == pytest.approx(p.objective(p.closed_form_optimum()), rel=1e-8)
    stalled = solve_paper_sqp(p, max_iter=200, hessian_safeguard="shift")
    assert stalled.status == "iteration_limit" and not stalled.success


def test_iteration_limit_status():
    p = PaperProblem.paper_example(TARGETS[0])
    res = solve_paper_sqp(p, max_iter=1)
    assert res.status == "iteration_limit" and res.success is False
    assert res.iterations == 1


def test_qp_failure_status():
    # The QP solver stopped after one iteration: neither the plain QP (infeasible
    # here: the scene's X_0 has node 1 inside the sphere) nor the elastic one is solved.
    p = PaperProblem.paper_example((2300.0, 100.0, 100.0), spheres=[((800.0, 0, 0), 120.0)])
    x0 = [795.0, 0, 0, 1590.0, 0, 0, 2385.0, 0, 0]
    res = solve_paper_sqp(p, x0=x0, qp_options={"iter_limit": 1})
    assert res.status == "qp_failure" and not res.success
    assert "iteration 0" in res.message and "elastic subproblem" in res.message


def test_line_search_failure_status():
    center, radius, target, _ = OBSTACLE_CASES[1]
    p = PaperProblem.paper_example(target, spheres=[(center, radius)])
    res = solve_paper_sqp(p, max_backtracks=1)
    assert res.status == "line_search_failure" and not res.success


def test_penalty_rule_and_fallback():
    p = PaperProblem.paper_example((2400, 0, 0), spheres=[((2400, 30, 0), 200)])
    ref = solve_paper_sqp(p, second_order_correction=True)
    # Large initial multipliers force the paper's sigma update.
    res = solve_paper_sqp(p, lambda0=10.0)
    assert res.diagnostics["penalty_updates"] >= 1 and res.success
    # A start just inside the sphere with a weak penalty (1/sigma = 0.05) and
    # lambda_0 = 0: the rule on lambda_k keeps sigma, the QP's lambda* ~ 0.85
    # is larger, so P'(X; d) >= 0 and the fallback must raise the penalty.
    x = ref.X.copy()
    c = np.array([2400.0, 30, 0])
    x[6:] = c + (x[6:] - c) * (1 - 1e-5)
    assert p.max_violation(x) > 0
    res = solve_paper_sqp(p, x0=x, sigma0=20.0, lambda0=0.0)
    assert res.diagnostics["penalty_fallbacks"] == 1 and res.success
    assert res.objective == pytest.approx(ref.objective, rel=1e-8)


def test_merit_directional_derivative_matches_one_sided_differences():
    rng = np.random.default_rng(42)
    p = PaperProblem.paper_example((2400, 0, 0), spheres=[((1600, 30, 0), 300)])
    X = p.x0 + rng.normal(scale=50, size=9)  # node 2 inside the sphere: some g < 0
    g = p.constraints(X)
    assert np.any(g < 0) and np.any(g > 0)
    for _ in range(5):
        d = rng.normal(size=9)
        exact = _merit_derivative(p.gradient(X), g, p.jacobian(X), d, 1.25)
        h = 1e-6
        fd = (_merit(p, X + h * d, 1.25) - _merit(p, X, 1.25)) / h
        assert exact == pytest.approx(fd, rel=1e-4, abs=1e-4)


def test_success_needs_max_violation_below_tolerance():
    # Converged under the paper's eps2 = 1e-5 (a sum), but one violation > 1e-6.
    p = PaperProblem.paper_example((2400, 0, 0), spheres=[((1600, 30, 0), 300)])
    res = solve_paper_sqp(p, hessian_safeguard="shift")
    assert res.status == "converged"
    assert 1e-6 < res.max_violation <= 1e-5
    assert not res.success and "FEASIBILITY_TOL" in res.message
    assert solve_paper_sqp(p, hessian_safeguard="shift", eps2=1e-8).success


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("eta", 0.5),
        ("eta", 0.0),
        ("rho", 1.0),
        ("sigma0", 0.0),
        ("delta", -1.0),
        ("eps1", np.nan),
        ("max_iter", 0),
        ("max_iter", 2.5),
        ("qp_solver", "nope"),
        ("hessian_floor", 0.0),
        ("hessian_safeguard", "cholesky"),
        ("lambda0", -1.0),
        ("x0", np.zeros(4)),
    ],
)
def test_bad_options_raise_input_error(option, value):
    p = PaperProblem.paper_example(TARGETS[0])
    with pytest.raises(InputError):
        solve_paper_sqp(p, **{option: value})


def test_plan_result_status_success_and_json():
    p = PaperProblem.paper_example(TARGETS[0])
    res = solve_paper_sqp(p)
    data = res.to_json_dict()
    text = json.dumps(data)
    assert json.loads(text)["status"] == "converged"
    for key in PLAN_JSON_KEYS:
        assert key in data
    assert data["actuators"] is None and len(data["nodes"]) == 3
    res.judge("stroke_violation")
    assert res.status == "stroke_violation" and res.termination == "converged"
    assert not res.success and res.to_json_dict()["success"] is False
    assert json.loads(json.dumps(res.to_json_dict()))["verdict"] == "stroke_violation"
    with pytest.raises(InputError, match="verdict"):
        res.judge("fine")
    with pytest.raises(InputError, match="termination"):
        PlanResult(X=np.zeros(6), target=np.zeros(3), method="t", termination="done")
    r = PlanResult(
        X=np.zeros(6), target=np.zeros(3), method="t", termination="converged", max_violation=2e-6
    )
    assert r.nodes.shape == (2, 3) and not r.success and r.status == "converged"
    r.max_violation = 0.0
    assert r.success
    r.termination = Termination.ITERATION_LIMIT  # status is derived, never stored
    assert r.status == "iteration_limit" and not r.success


def test_elastic_subproblem_when_a_start_node_is_at_a_sphere_centre():
    # Node 1 of the paper's X_0 = (800, 0, 0) is the sphere's centre: the
    # linearised sphere row reads 0 >= r^2, so the plain QP is infeasible. The
    # violation is stationary there (its local maximum): the elastic mode leaves it
    # along its negative curvature.
    p = PaperProblem.paper_example((2300.0, 100.0, 100.0), spheres=[((800.0, 0, 0), 120.0)])
    res = solve_paper_sqp(p)
    assert res.success, res.message
    assert res.diagnostics["elastic_escapes"] >= 1
    assert res.objective == pytest.approx(17697.12, abs=0.01)
    rng = np.random.default_rng(5)
    starts = [p.closed_form_optimum() + rng.normal(scale=60.0, size=9) for _ in range(6)]
    starts.append(p.x0 + np.array([0, 130.0, 0, 0, 0, 0, 0, 0, 0]))
    found = slsqp_objectives(p, starts)
    assert len(found) >= 3  # the reference found feasible optima
    assert res.objective <= min(found) * (1 + 1e-7)


@pytest.mark.parametrize("target", TARGETS)
def test_elastic_subproblem_unused_on_the_paper_targets(target):
    res = solve_paper_sqp(PaperProblem.paper_example(target))
    assert res.diagnostics["elastic_steps"] == 0
