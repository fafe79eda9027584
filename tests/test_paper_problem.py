"""Tests of PaperProblem: values, derivatives, the closed-form optimum, validation."""

import numpy as np
import pytest
from scipy.optimize import minimize

from vgt.errors import InputError, PlanningError
from vgt.obstacles import Sphere
from vgt.planning import PaperProblem

from tests.support.numerics import central_diff

PAPER_TARGET = (2300.0, -150.0, -150.0)


def random_problem(rng, n=4, n_spheres=2):
    spheres = [(rng.uniform(-500, 2500, 3), rng.uniform(50, 400)) for _ in range(n_spheres)]
    return PaperProblem(
        rng.uniform(1000, 3000, 3),
        n,
        740.0,
        850.0,
        weights=rng.uniform(0.0, 0.1, n),
        spheres=spheres,
        lambda0=rng.uniform(0, 0.1, n + 1 + n * n_spheres),
    )


def loop_constraints(p, X):
    """Independent oracle: problem (17)'s constraints written out one by one."""
    O = np.vstack([np.zeros(3), X.reshape(-1, 3)])
    ls = [np.linalg.norm(O[i] - O[i - 1]) for i in range(1, p.n + 1)]
    g = [p.rod_max**2 - ls[-1] ** 2, ls[0] ** 2 - p.rod_min**2]
    g += [ls[i + 1] ** 2 - ls[i] ** 2 for i in range(p.n - 1)]
    for c, r in zip(p.sphere_centers, p.sphere_radii, strict=True):
        g += [np.sum((O[i] - c) ** 2) - r**2 for i in range(1, p.n + 1)]
    f = np.sum((p.target - O[-1]) ** 2) + sum(k * l**2 for k, l in zip(p.weights, ls, strict=True))
    return f, np.array(g)


def assert_rel_close(a, b, rel=1e-6):
    scale = max(1.0, float(np.max(np.abs(b))))
    assert np.max(np.abs(a - b)) <= rel * scale, np.max(np.abs(a - b)) / scale


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_values_match_loop_oracle(seed):
    rng = np.random.default_rng(seed)
    p = random_problem(rng, n=int(rng.integers(1, 6)), n_spheres=int(rng.integers(0, 3)))
    X = rng.uniform(-2000, 2000, 3 * p.n)
    f, g = loop_constraints(p, X)
    assert p.m == p.n + 1 + p.n * p.n_spheres == len(p.constraint_names)
    assert np.isclose(p.objective(X), f, rtol=1e-12)
    np.testing.assert_allclose(p.constraints(X), g, rtol=1e-12, atol=1e-6)
    assert p.max_violation(X) == pytest.approx(max(0.0, -g.min()))


def test_paper_problem_has_2n_plus_1_constraints():
    p = PaperProblem.paper_example(PAPER_TARGET)
    assert p.m == 7
    assert p.constraint_names[:3] == ["rod_max[3]", "rod_min[1]", "order[1,2]"]
    assert p.jacobian(p.x0).shape == (7, 9)
    assert p.constraint_hessians().shape == (7, 9, 9)


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_derivatives_match_central_differences(seed):
    rng = np.random.default_rng(seed)
    p = random_problem(rng, n=4, n_spheres=2)
    X = rng.uniform(-1500, 1500, 3 * p.n)
    lam = rng.uniform(0, 0.2, p.m)
    h = 1e-2
    assert_rel_close(p.gradient(X), central_diff(p.objective, X, h))
    assert_rel_close(p.jacobian(X), central_diff(p.constraints, X, h))
    assert_rel_close(p.hessian(X), central_diff(p.gradient, X, h))
    Hg = central_diff(p.jacobian, X, h)  # (m, 3n, 3n)
    assert_rel_close(p.constraint_hessians(X), Hg)
    assert_rel_close(p.lagrangian_gradient(X, lam), p.gradient(X) - p.jacobian(X).T @ lam)
    W = p.lagrangian_hessian(X, lam)
    assert_rel_close(W, central_diff(lambda x: p.lagrangian_gradient(x, lam), X, h))
    assert_rel_close(W, p.hessian(X) - np.einsum("j,jab->ab", lam, Hg))
    np.testing.assert_array_equal(W, W.T)


def test_kkt_components_definition():
    rng = np.random.default_rng(5)
    p = random_problem(rng, n=3, n_spheres=1)
    X = rng.uniform(-1000, 1000, 9)
    lam = rng.uniform(-0.1, 0.1, p.m)
    g = p.constraints(X)
    c = p.kkt_components(X, lam)
    assert c["stationarity"] == pytest.approx(np.abs(p.gradient(X) - p.jacobian(X).T @ lam).max())
    assert c["complementarity"] == pytest.approx(np.abs(lam * g).max())
    assert c["dual_infeasibility"] == pytest.approx(max(0.0, -lam.min()))
    assert c["primal_infeasibility"] == pytest.approx(max(0.0, -g.min()))
    assert p.kkt_residual(X, lam) == max(c.values())


# ----------------------------------------------------------------- closed form
def test_closed_form_equal_weights_is_the_model_formula():
    p = PaperProblem.paper_example(PAPER_TARGET)
    S = np.asarray(PAPER_TARGET)
    L = np.clip(np.linalg.norm(S) / (3 + 0.01), 740, 850)
    expected = np.outer(np.arange(1, 4) * L, S / np.linalg.norm(S)).ravel()
    np.testing.assert_allclose(p.closed_form_optimum(), expected, rtol=0, atol=1e-9)
    # target 7 of Table 2 is clipped at rod_max
    p7 = PaperProblem.paper_example((2560.0, 0.0, 0.0))
    np.testing.assert_allclose(p7.closed_form_optimum()[6:], [2550.0, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_closed_form_is_kkt_and_beats_slsqp_unequal_weights(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    weights = rng.uniform(0.001, 0.5, n)  # unordered: exercises the pooling
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    target = direction * rng.uniform(n * 740.0, n * 900.0)
    p = PaperProblem(target, n, 740.0, 850.0, weights=weights)
    X = p.closed_form_optimum()
    assert p.max_violation(X) <= 1e-6
    lam = p.least_squares_multipliers(X)
    assert p.kkt_residual(X, lam) <= 1e-6 * max(1.0, np.abs(p.gradient(X)).max())
    cons = [{"type": "ineq", "fun": p.constraints, "jac": p.jacobian}]
    feasible = 0
    for _ in range(3):
        x0 = X + rng.normal(scale=100.0, size=X.size)
        res = minimize(
            p.objective,
            x0,
            jac=p.gradient,
            method="SLSQP",
            constraints=cons,
            options={"ftol": 1e-12, "maxiter": 500},
        )
        if p.max_violation(res.x) <= 1e-3:  # SLSQP stops near, not at, feasibility (mm^2)
            feasible += 1
            assert res.fun >= p.objective(X) * (1 - 1e-8)
    assert feasible >= 1


def test_closed_form_feasibility_with_spheres_is_the_callers_check():
    paper = PaperProblem.paper_example(PAPER_TARGET)
    assert paper.max_violation(paper.closed_form_optimum()) == 0.0  # paper's sphere is far
    blocked = PaperProblem.paper_example((2400.0, 0.0, 0.0), spheres=[((1600, 30, 0), 150)])
    X = blocked.closed_form_optimum()
    assert blocked.constraints(X)[blocked.n + 1 + 1] < 0  # node 2 inside the sphere


def test_closed_form_refuses_where_it_does_not_apply():
    with pytest.raises(PlanningError, match="rod_min"):
        PaperProblem((1000.0, 0, 0), 3, 740, 850).closed_form_optimum()
    with pytest.raises(PlanningError, match="weight"):
        PaperProblem((2400.0, 0, 0), 3, 740, 850, weights=[0.01, 0.0, 0.01]).closed_form_optimum()


# ------------------------------------------------------------------ validation
def test_defaults_and_accepted_forms():
    p = PaperProblem((2400, 0, 0), 3, 740, 850, spheres=[Sphere((400, 400, 400), 300)])
    np.testing.assert_allclose(p.x0.reshape(3, 3)[:, 0], [795, 1590, 2385])
    np.testing.assert_array_equal(p.lambda0, np.zeros(7))
    np.testing.assert_array_equal(p.sphere_radii, [300.0])
    q = PaperProblem((2400, 0, 0), 2, 740, 850, x0=np.ones((2, 3)), lambda0=[0.1, 0.2, 0.3])
    assert q.x0.shape == (6,)
    assert q.m == 3 and q.n_spheres == 0


GOOD = {"target": (2400, 0, 0), "n_modules": 3, "rod_min": 740, "rod_max": 850}


@pytest.mark.parametrize(
    ("override", "name"),
    [
        ({"target": (1, 2)}, "target"),
        ({"target": (1, np.nan, 2)}, "target"),
        ({"n_modules": 0}, "n_modules"),
        ({"n_modules": 2.5}, "n_modules"),
        ({"n_modules": True}, "n_modules"),
        ({"rod_min": 0.0}, "rod_min"),
        ({"rod_min": -1.0}, "rod_min"),
        ({"rod_min": 900.0}, "rod_max"),
        ({"rod_max": np.inf}, "rod_max"),
        ({"weights": -0.1}, "weights"),
        ({"weights": [0.1, 0.1]}, "weights"),
        ({"spheres": [((0, 0, 0), 0.0)]}, "spheres[0].radius"),
        ({"spheres": [((0, 0), 1.0)]}, "spheres[0].center"),
        ({"spheres": [(0, 0, 0)]}, "spheres[0]"),
        ({"x0": np.zeros(8)}, "x0"),
        ({"x0": np.full(9, np.inf)}, "x0"),
        ({"lambda0": -1.0}, "lambda0"),
        ({"lambda0": np.zeros(5)}, "lambda0"),
    ],
)
def test_bad_inputs_raise_input_error(override, name):
    with pytest.raises(InputError) as info:
        PaperProblem(**{**GOOD, **override})
    assert info.value.name == name


def test_bad_evaluation_arguments_raise_input_error():
    p = PaperProblem(**GOOD)
    with pytest.raises(InputError):
        p.objective(np.zeros(6))
    with pytest.raises(InputError):
        p.lagrangian_hessian(p.x0, np.zeros(3))
