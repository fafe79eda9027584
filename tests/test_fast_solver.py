"""Tests of the structured solver (planning.paper.fast, planning.paper.ipm) and batch planning.

References: Algorithm 1 (solve_paper_sqp), PaperProblem's own KKT residual,
and, independently, scipy SLSQP from several starts.
"""

from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import InputError
from vgt.obstacles import Sphere
from vgt.planning import PaperProblem, plan_paper_batch, solve_paper_sqp
from vgt.planning.paper import data as pd
from vgt.planning.paper.data import OBSTACLE_CASES, scaling_problem
from vgt.planning.paper.fast import closed_form_point, solve_paper_fast

from tests.support.paper_oracle import slsqp_best

PAPER_TARGETS = [tuple(t) for t in pd.PAPER_TARGETS]
NODE_ATOL = 1e-6 * 850.0  # 1e-6 of the rod scale, in mm


def sqp(p):
    return solve_paper_sqp(p, second_order_correction=True, max_iter=200, record_history=False)


def assert_certified(p, r):
    assert r.status == "converged" and r.success
    # the result's residual is PaperProblem's own, recomputed here with the dense Jacobian
    own = p.kkt_residual(r.X, r.multipliers)
    assert own == pytest.approx(r.kkt_residual, rel=1e-6, abs=1e-9)
    comp = p.kkt_components(r.X, r.multipliers)
    assert comp["stationarity"] <= 1e-6 * p.rod_max
    assert comp["complementarity"] <= 1e-6 * p.rod_max**2
    assert comp["dual_infeasibility"] == 0.0
    assert p.max_violation(r.X) <= 1e-6


@pytest.mark.parametrize("target", PAPER_TARGETS)
def test_paper_targets_agree_with_algorithm1(target):
    p = PaperProblem.paper_example(target)
    r, ref = solve_paper_fast(p), sqp(p)
    assert r.diagnostics["path"] == "closed_form"
    assert_certified(p, r)
    assert r.objective == pytest.approx(ref.objective, rel=1e-8)
    np.testing.assert_allclose(r.nodes, ref.nodes, atol=NODE_ATOL)


@pytest.mark.parametrize(("center", "radius", "target", "best"), OBSTACLE_CASES)
def test_obstacle_cases_reach_best_known_and_agree_with_algorithm1(center, radius, target, best):
    p = PaperProblem.paper_example(target, spheres=[(center, radius)])
    r, ref = solve_paper_fast(p), sqp(p)
    assert r.diagnostics["path"] == "single_contact"
    assert_certified(p, r)
    assert r.objective == pytest.approx(best, abs=1e-3)
    assert r.objective == pytest.approx(ref.objective, rel=1e-8)
    np.testing.assert_allclose(r.nodes, ref.nodes, atol=NODE_ATOL)


def random_obstacle_problem(rng, n):
    step = rng.uniform(760, 840)
    direction = np.array([1.0, *rng.uniform(-0.08, 0.08, 2)])
    target = step * (n + 0.01) * direction / np.linalg.norm(direction)
    straight = PaperProblem(target, n, 740, 850, 0.01).closed_form_optimum().reshape(n, 3)
    j = int(rng.integers(0, n - 1))
    offset = rng.normal(size=3)
    offset -= (offset @ direction) * direction / (direction @ direction)
    center = straight[j] + rng.uniform(20, 90) * offset / np.linalg.norm(offset)
    x0 = np.column_stack([800.0 * np.arange(1, n + 1), np.zeros(n), np.zeros(n)])
    return PaperProblem(target, n, 740, 850, 0.01, spheres=[(center, rng.uniform(150, 250))], x0=x0)


@pytest.mark.parametrize("seed", range(6))
def test_random_obstacle_cases_never_worse_than_algorithm1_or_slsqp(seed):
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(2, 6))
    p = random_obstacle_problem(rng, n)
    r, ref = solve_paper_fast(p), sqp(p)
    assert_certified(p, r)
    if ref.success:
        assert r.objective <= ref.objective * (1 + 1e-8)
        if abs(r.objective - ref.objective) <= 1e-8 * ref.objective:
            np.testing.assert_allclose(r.nodes, ref.nodes, atol=NODE_ATOL)
    starts = [p.x0, r.X + rng.normal(scale=20.0, size=r.X.size), p.closed_form_optimum()]
    assert r.objective <= slsqp_best(p, starts) * (1 + 1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_random_free_targets_agree_with_algorithm1(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    target = rng.uniform([n * 760, -200, -200], [n * 860, 200, 200])
    p = PaperProblem(target, n, 740, 850, rng.uniform(0.005, 0.05))
    r, ref = solve_paper_fast(p), sqp(p)
    assert_certified(p, r)
    assert r.objective == pytest.approx(ref.objective, rel=1e-8)
    np.testing.assert_allclose(r.nodes, ref.nodes, atol=NODE_ATOL)


def test_unequal_weights_closed_form_is_certified():
    p = PaperProblem((3200, 100, -50), 4, 740, 850, weights=[0.05, 0.01, 0.02, 0.01])
    r = solve_paper_fast(p)
    assert r.diagnostics["path"] == "closed_form"
    assert_certified(p, r)
    np.testing.assert_allclose(r.X, p.closed_form_optimum(), atol=1e-9)
    assert r.objective <= slsqp_best(p, [p.x0, p.closed_form_optimum()]) * (1 + 1e-6)


def test_infeasible_closed_form_is_not_returned():
    c, rad, target, _ = OBSTACLE_CASES[0]
    p = PaperProblem.paper_example(target, spheres=[(c, rad)])
    X_cf, _ = closed_form_point(p)
    assert p.max_violation(X_cf) > 1.0  # the closed form goes through the sphere
    r = solve_paper_fast(p)
    assert r.diagnostics["path"] == "single_contact"
    assert not np.allclose(r.X, X_cf)
    assert p.max_violation(r.X) <= 1e-6


def test_folded_chain_when_target_is_closer_than_n_rod_min():
    p = PaperProblem.paper_example((1000.0, 200.0, 0.0))
    r = solve_paper_fast(p)
    assert_certified(p, r)
    # global lower bound k n ls_min^2 is attained: tip on target, every rod at ls_min
    assert r.objective == pytest.approx(0.01 * 3 * 740.0**2, rel=1e-12)
    np.testing.assert_allclose(r.tip, p.target, atol=1e-9)


def _dense_f_g(p, X):
    """Problem (17)'s f and g written out from its definition (an oracle for the tests)."""
    nodes = X.reshape(p.n, 3)
    rods = nodes - np.vstack([np.zeros(3), nodes[:-1]])
    ls2 = (rods**2).sum(axis=1)
    f = ((p.target - nodes[-1]) ** 2).sum() + (p.weights * ls2).sum()
    rows = [p.rod_max**2 - ls2[-1], ls2[0] - p.rod_min**2, *(ls2[1:] - ls2[:-1])]
    for c, r in zip(p.sphere_centers, p.sphere_radii, strict=True):
        rows += list(((nodes - c) ** 2).sum(axis=1) - r**2)
    return f, np.array(rows)


def test_kkt_components_against_the_definition_and_central_differences():
    rng = np.random.default_rng(7)
    for n in (1, 2, 5):
        p = PaperProblem(
            rng.uniform(500, 900, 3) * n, n, 740, 850, 0.01, spheres=[((400, 0, 0), 100)] * 2
        )
        X = rng.normal(scale=500.0, size=3 * n)
        lam = rng.uniform(-0.1, 1.0, p.m)
        f, g = _dense_f_g(p, X)
        # L = f - lam g is quadratic: central differences are exact but for rounding
        step = np.eye(3 * n)
        lag = [
            (_dense_f_g(p, X + e)[0] - lam @ _dense_f_g(p, X + e)[1])
            - (_dense_f_g(p, X - e)[0] - lam @ _dense_f_g(p, X - e)[1])
            for e in step
        ]
        want = {
            "stationarity": np.max(np.abs(np.array(lag) / 2.0)),
            "complementarity": np.max(np.abs(lam * g)),
            "dual_infeasibility": max(0.0, -lam.min()),
            "primal_infeasibility": max(0.0, -g.min()),
        }
        got = p.kkt_components(X, lam)
        for key, val in want.items():
            assert got[key] == pytest.approx(val, rel=1e-8, abs=1e-6), key
        parts, obj = p.kkt_certificate(X.reshape(n, 3).copy(), lam)
        assert parts == got and obj == pytest.approx(f, rel=1e-12)
        np.testing.assert_allclose(p.constraints(X), g, rtol=1e-12, atol=1e-9)


def test_scaling_case_iterations_do_not_grow_with_n():
    """The banded IPM alone (closed forms off): iterations per start flat in n."""
    its = []
    for n in (10, 40, 160):
        p = scaling_problem(n)
        r = solve_paper_fast(p, use_single_contact=False)
        assert r.diagnostics["path"] == "interior_point"
        assert_certified(p, r)
        its.append(r.iterations / r.diagnostics["starts"])
    assert min(its) >= 5 and max(its) <= 2.0 * min(its)


def test_scaling_case_single_contact_matches_the_ipm():
    for n in (10, 40, 160):
        p = scaling_problem(n)
        fast, ipm = solve_paper_fast(p), solve_paper_fast(p, use_single_contact=False)
        assert fast.diagnostics["path"] == "single_contact"
        assert_certified(p, fast)
        assert fast.objective == pytest.approx(ipm.objective, rel=1e-9)


def test_batch_equals_per_target_solves():
    rng = np.random.default_rng(3)
    targets = np.column_stack(
        [rng.uniform(1900, 2650, 40), rng.uniform(-150, 150, 40), rng.uniform(-150, 150, 40)]
    )
    spheres = [((1600, 30, 0), 150)]
    targets[:3] = [(2400, 0, 0), (2300, 100, -50), (1000, 0, 0)]
    seen = []
    scene = replace(vgt.paper_example(), obstacles=(Sphere(np.array([1600.0, 30, 0]), 150.0),))
    b = plan_paper_batch(scene, targets, progress=lambda d, t: seen.append(d))
    assert len(b) == 40 and b.nodes.shape == (40, 3, 3) and b.multipliers.shape == (40, 7)
    assert seen[-1] == 40 and seen == sorted(seen)
    assert not b.closed_form[:2].all()
    for i, t in enumerate(targets):
        r = solve_paper_fast(PaperProblem.paper_example(t, spheres=spheres))
        assert b.status[i] == r.status
        np.testing.assert_allclose(b.nodes[i], r.nodes, atol=1e-9)
        assert b.objective[i] == pytest.approx(r.objective, rel=1e-12)
        assert b.kkt_residual[i] == pytest.approx(r.kkt_residual, rel=1e-6, abs=1e-9)
        np.testing.assert_allclose(b.tip[i], r.tip, atol=1e-9)
    assert b.success.all()


def test_batch_rejects_bad_targets():
    with pytest.raises(InputError):
        plan_paper_batch(vgt.paper_example(), np.zeros((4, 2)))


def test_bad_options_raise():
    p = PaperProblem.paper_example((2300, -150, -150))
    with pytest.raises(InputError):
        solve_paper_fast(p, kkt_tol=-1.0)
    with pytest.raises(InputError):
        solve_paper_fast(p, sides=0)
    with pytest.raises(TypeError):
        solve_paper_fast(p, no_such_option=1)
    with pytest.raises(InputError):
        solve_paper_fast("not a problem")


@pytest.mark.parametrize("seed", range(12))
def test_single_contact_closed_form_equals_the_interior_point_optimum(seed):
    """Guards the single-contact closed forms (free and pooled rods) against the banded IPM."""
    rng = np.random.default_rng(500 + seed)
    p = random_obstacle_problem(rng, int(rng.integers(3, 9)))
    fast, ipm = solve_paper_fast(p), solve_paper_fast(p, use_single_contact=False)
    assert ipm.diagnostics["path"] == "interior_point"
    assert_certified(p, fast)
    assert fast.objective <= ipm.objective * (1 + 1e-9)
    if fast.diagnostics["path"] == "single_contact":
        np.testing.assert_allclose(fast.nodes, ipm.nodes, atol=1e-4)
