"""The structured physical planner: its derivatives, its proofs, its plans.

Derivatives are compared with finite differences and with the independent
joint Jacobians of :func:`vgt.jacobians.truss_point_jacobians` (through
:class:`PhysicalProblem`); every success is judged by the truss oracle; the
enclosure proof must refuse a caged target and never fire where a witness
configuration exists.
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.errors import AssemblyError, InputError
from vgt.planning import DefaultOptions
from vgt.planning.paper.data import PAPER_TARGETS
from vgt.planning.physical.enclosure import _flood, enclosure_proof
from vgt.planning.physical.problem import PhysicalProblem
from vgt.planning.result import STATUS_MESSAGES
from vgt.scene import PaperModel, PlannerOptions, Scene

from tests.support.chain_model_oracle import ChainModel, chord_terms
from tests.support.physical_oracle import (
    cage_walls,
    independent_check,
    random_case,
    random_rotation,
)
from tests.support.stepwise_sqp import SteppedChainModel

H = 1e-4  # finite-difference step (mm of actuator)


MODELS = pytest.mark.parametrize("model_cls", [ChainModel, SteppedChainModel])


def _config(seed: int, n: int = 4, kinds=("sphere", "capsule", "box"), model_cls=ChainModel):
    rng = np.random.default_rng(seed)
    case = random_case(rng, n_modules=n, kinds=kinds)
    g = case.scene.module
    x = rng.uniform(g.actuator_min + 20, g.actuator_max - 20, 3 * n)
    return case, model_cls(case.scene), x, rng


@pytest.mark.parametrize("seed", [1, 2, 3])
@MODELS
def test_first_derivatives_match_the_problem_built_on_truss_jacobians(seed, model_cls):
    case, model, x, _ = _config(seed, model_cls=model_cls)
    pt = model.evaluate(x, 0.0, 1e12)  # every pair measured
    ev = PhysicalProblem(case.scene, case.target).evaluate(x)
    assert np.allclose(pt.tip, ev.tip, atol=1e-9)
    assert np.allclose(pt.tip_jacobian, ev.tip_jacobian, atol=1e-9)
    assert np.allclose(pt.normal_jacobian, ev.normal_jacobian, atol=1e-12)
    k = len(case.scene.obstacles)
    full = ev.clearance.reshape(k, -1)
    fjac = ev.clearance_jacobian.reshape(k, full.shape[1], -1)
    obs = pt.pairs[:, 0] >= 0  # the obstacle pairs (the compiled model's self pairs follow)
    assert obs.sum() == full.size
    sel = (pt.pairs[obs, 0], pt.pairs[obs, 1])
    assert np.allclose(pt.clearance[obs], full[sel], atol=1e-9)
    assert np.allclose(pt.clearance_jacobian[obs], fjac[sel], atol=1e-9)


@MODELS
def test_screen_keeps_every_pair_within_the_distance(model_cls):
    case, model, x, _ = _config(4, n=6, model_cls=model_cls)
    prob = PhysicalProblem(case.scene, case.target)
    every = prob.all_clearances(x)  # (k, m)
    for within in (0.0, 30.0, 200.0):
        pt = model.evaluate(x, 0.0, within)
        kept = set(map(tuple, pt.pairs.tolist()))
        need = set(map(tuple, np.argwhere(every < within).tolist()))
        assert need <= kept
        assert all(every[b, e] < within for b, e in kept)


def _fd_hessian(grad, x):
    out = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = H
        out[:, i] = (grad(x + e) - grad(x - e)) / (2 * H)
    return 0.5 * (out + out.T)


@pytest.mark.parametrize("seed", [5, 6])
@MODELS
def test_tip_and_normal_hessian_match_finite_differences(seed, model_cls):
    _, model, x, rng = _config(seed, model_cls=model_cls)
    mu, mun = rng.normal(size=3), rng.normal(size=3)
    pt = model.evaluate(x, 0.0, -np.inf)
    hess = model.weighted_hessian(pt, mu, mun)

    def grad(z):
        q = model.evaluate(z, 0.0, -np.inf)
        return mu @ q.tip_jacobian + mun @ q.normal_jacobian

    ref = _fd_hessian(grad, x)
    assert np.abs(hess - ref).max() <= 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("seed", [7, 8])
@MODELS
def test_clearance_hessian_matches_finite_differences(seed, model_cls):
    _, model, x, rng = _config(seed, model_cls=model_cls)
    pt = model.evaluate(x, 0.0, 1e12)
    r = int(np.sum(pt.pairs[:, 0] >= 0))  # the obstacle pairs (the compiled model's self follow)
    w = np.zeros(r)
    pick = rng.choice(r, 6, replace=False)
    w[pick] = rng.normal(size=6)
    extra, world = model.clearance_terms(pt, np.concatenate([w, np.zeros(len(pt.pairs) - r)]))
    hess = model.weighted_hessian(pt, np.zeros(3), np.zeros(3), extra=extra) + world
    keys = pt.pairs[:r, 0] * model.n_members + pt.pairs[:r, 1]

    def grad(z):
        q = model.evaluate(z, 0.0, 1e12)
        pairs = q.pairs[q.pairs[:, 0] >= 0]
        pos = np.searchsorted(pairs[:, 0] * model.n_members + pairs[:, 1], keys)
        return w @ q.clearance_jacobian[pos]

    ref = _fd_hessian(grad, x)
    assert np.abs(hess - ref).max() <= 1e-5 * np.abs(ref).max()


@MODELS
def test_rod_objective_hessian_matches_finite_differences(model_cls):
    case, model, x, _ = _config(9, model_cls=model_cls)
    k = np.linspace(0.5, 2.0, case.scene.n_modules)
    pt = model.evaluate(x, 0.0, -np.inf)
    _, _, hess = chord_terms(pt, k, model.local_second(pt))
    ref = _fd_hessian(lambda z: chord_terms(model.evaluate(z, 0.0, -np.inf), k)[1], x)
    assert np.abs(hess - ref).max() <= 1e-6 * np.abs(ref).max()


# ----------------------------------------------------------------------------- plans

#: The attempts of a plan found by the exact solve from the start (continued once).
DIRECT = ["exact from start", "exact continued from start"]


def test_random_scenes_every_success_passes_the_oracle():
    rng = np.random.default_rng(11)
    ok = 0
    for _ in range(12):
        case = random_case(rng)
        res = vgt.plan(case.scene, case.target, solver="structured")
        assert res.status in STATUS_MESSAGES
        if res.success:
            ok += 1
            chk = independent_check(case.scene, case.target, res.actuators)
            assert chk.passes(case.scene), (res.diagnostics, chk)
        else:
            assert res.message and res.message != STATUS_MESSAGES[res.status]
    assert ok >= 11


def test_structured_kkt_residual_is_the_problems():
    rng = np.random.default_rng(3)
    case = random_case(rng, n_modules=5, kinds=("sphere",))
    res = vgt.plan(case.scene, case.target, solver="structured", reference=False)
    assert res.success and res.diagnostics["planner"] == "structured"
    g = case.scene.module
    prob = PhysicalProblem(case.scene, case.target, margin=1e-6 * g.batten)
    prob.start = np.clip(prob.start, g.actuator_min, g.actuator_max)
    lam = res.multipliers
    assert lam.shape == (3 + prob.n_inequalities,)
    kkt = prob.kkt(res.actuators.ravel(), lam[:3], lam[3:])
    assert kkt.residual <= 1e-5
    assert abs(kkt.residual - res.kkt_residual) <= 1e-6


def test_large_chain_plan_passes_the_oracle():
    rng = np.random.default_rng([7, 20])
    case = random_case(rng, n_modules=20, kinds=("sphere",))
    res = vgt.plan(case.scene, case.target)
    assert res.success, res.message
    assert independent_check(case.scene, case.target, res.actuators).passes(case.scene)


def test_paper_targets_same_verdicts_as_the_reference():
    scene = vgt.paper_example()
    ok = [vgt.plan(scene, t, solver="structured").success for t in PAPER_TARGETS]
    assert ok == [True] * 6 + [False, False] + [True] * 2


def test_unknown_option_is_rejected():
    scene = vgt.paper_example()
    with pytest.raises(InputError, match="bogus"):
        vgt.plan(scene, PAPER_TARGETS[0], bogus=1)
    with pytest.raises(InputError, match="reference"):
        vgt.plan(scene, PAPER_TARGETS[0], reference="yes")
    with pytest.raises(InputError, match="solver"):
        vgt.plan(scene, PAPER_TARGETS[0], solver="newton")


# ----------------------------------------------------------------------------- proofs


def _caged_scene(seed: int, thick: float = 30.0):
    rng = np.random.default_rng(seed)
    base = vgt.paper_example().module
    n = 4
    act = np.full((n, 3), 0.5 * (base.actuator_min + base.actuator_max))
    target = vgt.chain.chain_fk(base, act).tip
    rot = random_rotation(rng)
    walls = cage_walls(target, 450.0, thick, rot)
    planner = PlannerOptions(clearance=5.0, member_radius=5.0)
    scene = Scene(base, n, paper=PaperModel(weights=np.float64(0.01)), planner=planner)
    return Scene(base, n, paper=scene.paper, planner=planner, obstacles=tuple(walls)), target


def test_caged_target_is_refused_by_proof():
    scene, target = _caged_scene(1)
    assert enclosure_proof(scene, target) is not None
    res = vgt.plan(scene, target)
    assert not res.success and res.status == "unreachable"
    assert "enclosed" in res.message and "proved" in res.message


def test_open_cage_is_not_a_proof():
    scene, target = _caged_scene(2)
    open_top = Scene(
        scene.module,
        scene.n_modules,
        paper=scene.paper,
        planner=scene.planner,
        obstacles=scene.obstacles[1:],  # one wall removed
    )
    assert enclosure_proof(open_top, target) is None
    # the flood fill itself (past the ray test) finds the way out too
    need = open_top.planner.clearance + open_top.planner.member_radius
    plate = open_top.module.batten / np.sqrt(3.0)
    obs = open_top.obstacles
    near = np.arange(len(obs))
    assert _flood(open_top, target, near, list(obs), obs[0].rotation, need, plate) is None
    walls = list(scene.obstacles)
    assert _flood(scene, target, np.arange(6), walls, obs[0].rotation, need, plate) is not None


def test_enclosure_proof_never_fires_where_a_witness_exists():
    rng = np.random.default_rng(2024)
    for _ in range(40):
        case = random_case(rng)
        assert independent_check(case.scene, case.target, case.witness).passes(case.scene)
        assert enclosure_proof(case.scene, case.target) is None


def test_enclosure_free_ray_screen_agrees_with_every_pair_measured():
    # the ray test's bounding-sphere screen against every (ray, obstacle) distance measured
    from vgt.distance import distances
    from vgt.planning.physical.chain_model import obstacle_bounding_spheres
    from vgt.planning.physical.enclosure import _RAYS, _free_ray

    rng = np.random.default_rng(7)
    answers = {True: 0, False: 0}
    for _ in range(80):
        case = random_case(rng)
        obs = list(case.scene.obstacles)
        if not obs:
            continue
        centre, radius = obstacle_bounding_spheres(obs)
        # about the target, or inside an obstacle's bounding sphere (most rays blocked)
        near = centre[rng.integers(len(obs))] if rng.uniform() < 0.5 else case.target
        target = near + rng.normal(scale=100.0, size=3)
        far = target + rng.uniform(200.0, 3000.0) * _RAYS
        for need in (0.0, 50.0, 400.0, 1500.0):
            d = distances(obs, np.broadcast_to(target, far.shape), far)[0]
            want = bool(np.any(np.all(d >= need, axis=0)))
            assert _free_ray(obs, centre, radius, target, far, need) == want
            answers[want] += 1
    assert min(answers.values()) > 20  # both answers exercised


# ----------------------------------------------------------------------------- dispatch


@pytest.mark.parametrize("n", [3, 14])
def test_vgt_plan_runs_the_structured_planner(n):
    rng = np.random.default_rng([7, n])
    case = random_case(rng, n_modules=n, kinds=("sphere",))
    res = vgt.plan(case.scene, case.target)
    assert res.diagnostics["planner"] == "structured" or res.diagnostics["fallback"]
    if res.success:
        assert independent_check(case.scene, case.target, res.actuators).passes(case.scene)


@pytest.mark.parametrize("solver", ["auto", "structured"])
def test_slsqp_answering_after_the_structured_search_is_a_fallback(solver, monkeypatch):
    from vgt.planning.physical import structured_search

    def unassemblable(prob, x0, *_args, **_kwargs):
        raise AssemblyError(0, x0, "refused by the test")

    scene = vgt.paper_example()
    target = PAPER_TARGETS[1]
    assert vgt.plan(scene, target, solver=solver).diagnostics["planner"] == "structured"
    monkeypatch.setattr(structured_search, "sqp_solve", unassemblable)  # every start fails
    res = vgt.plan(scene, target, solver=solver)
    assert res.diagnostics["planner"] == "slsqp" and res.diagnostics["fallback"] is True
    # chosen, not fallen back to: solver "slsqp", or a target beyond the reach (a proof)
    assert vgt.plan(scene, target, solver="slsqp").diagnostics["fallback"] is False
    far = vgt.plan(scene, np.array([1e5, 0.0, 0.0]), solver=solver)
    assert far.status == "unreachable" and far.diagnostics["fallback"] is False
    assert far.diagnostics["planner"] == "proof"


def test_slsqp_solver_is_the_reference_planner():
    from vgt.planning.physical.planner import SLSQPPlanner

    scene = vgt.paper_example()
    target = PAPER_TARGETS[1]
    ref = SLSQPPlanner(scene, target, DefaultOptions(solver="slsqp").slsqp).plan()
    via = vgt.plan(scene, target, solver="slsqp")
    assert via.status == ref.status and via.diagnostics["planner"] == "slsqp"
    assert np.array_equal(via.actuators, ref.actuators)
    # an option only the SLSQP planner knows never selects it: with the structured one
    # (the default) it is an error naming it
    for solver in ("structured", "auto", None):
        kw = {} if solver is None else {"solver": solver}
        with pytest.raises(InputError, match=r"ftol.*slsqp"):
            vgt.plan(scene, target, ftol=1e-10, **kw)
    with pytest.raises(InputError, match=r"kkt_tol.*structured"):
        vgt.plan(scene, target, solver="slsqp", kkt_tol=1e-8)


# ----------------------------------------------------------------------------- strategy


def test_exact_from_the_start_plans_free_space_targets_at_the_reference_optimum():
    from vgt.planning.physical.planner import SLSQPPlanner

    rng = np.random.default_rng(5)
    for n in (3, 5):
        case = random_case(rng, n_modules=n, kinds=("sphere",))
        bare = Scene(case.scene.module, n)  # no obstacles, no end-plate normal goal
        res = vgt.plan(bare, case.target)
        assert res.success and res.diagnostics["strategy"] == "exact from start"
        assert res.diagnostics["attempts"] == ["exact from start"]
        assert independent_check(bare, case.target, res.actuators).passes(bare)
        # scipy SLSQP on the same problem
        ref = SLSQPPlanner(bare, case.target, DefaultOptions(solver="slsqp").slsqp).plan()
        assert ref.success and res.objective <= ref.objective * (1 + 1e-6) + 1e-12


def test_an_active_elastic_slack_does_not_stall_the_exact_solve_from_the_start():
    # scenes 0, 6 and 8 of the benchmark's first nine: the first QPs of the exact solve from
    # the start leave the clearance slack active, at 1e6 a unit. When those multipliers
    # weighted the rows' curvature, the next QP Hessians' eigenvalues reached 1e14, the
    # steps 1e-8, and the solve gave up after 4-5 iterations ("no acceptable step"); the
    # reach solves then planned them in 13-27 iterations. Scene 1 is the next test's.
    from benchmarks.bench_physical_speed import mixed_cases

    for k, (scene, target, _) in enumerate(mixed_cases(9)):
        if k == 1:
            continue
        res = vgt.plan(scene, target)
        assert res.success, (k, res.message)
        # the exact solve from the start, continued from its end where it stopped
        # unconverged (a converged plan needs its KKT test met)
        assert res.diagnostics["attempts"] in (DIRECT, DIRECT[:1]), (k, res.diagnostics)
        assert independent_check(scene, target, res.actuators).passes(scene)


def test_a_member_through_a_slab_does_not_hide_the_other_violated_rows():
    # narrow passages 19, 20 and 27 of the benchmark (bench_hard_scenes family a, seed 7):
    # at the start a member crosses a thin wall slab through its mid-plane, where its
    # signed distance is flat (Jacobian row zero). Sharing the one elastic slack, that row
    # set the slack's floor, the other violated rows cost the QP nothing, and every solve
    # gave up: the SLSQP fallback planned them (0.07-1.6 s). The QP now takes such a row
    # as met (sqp_terms.qp_row_values), and the exact solve from the start plans them.
    from vgt.planning.physical.structured_sqp import StructuredProblem

    from benchmarks.bench_hard_scenes import make_cases

    cases = make_cases("a", 28, 7)
    for k in (19, 20, 27):
        case = cases[k]
        g = case.scene.module
        start = np.clip(case.scene.start_actuators, g.actuator_min, g.actuator_max)
        prob = StructuredProblem(case.scene, case.target, start, 1e-6 * g.batten, 0.5 * g.batten)
        pt = prob.evaluate(prob.start)
        flat = ~np.any(pt.clearance_jacobian != 0.0, axis=1) & (pt.clearance < prob.required)
        assert flat.any(), k  # the unchangeable row is there
        res = vgt.plan(case.scene, case.target)
        assert res.success and res.diagnostics["planner"] == "structured", (k, res.diagnostics)
        # the exact solve from the start, continued from its end where it stopped
        # unconverged (a converged plan needs its KKT test met). Passage 20: since the line
        # search's tip correction holds the actuators on a bound that it pushes against it,
        # its exact solve from the start ends unconverged, and the obstacle homotopy plans
        # it, to the same objective (2e-9 relative), in 6 solves (benchmarks/README.md,
        # "Near full extension")
        attempts = res.diagnostics["attempts"]
        if k == 20:
            assert attempts[0] == "exact from start", (k, res.diagnostics)
            assert attempts[-1] == "exact after reach from obstacle homotopy", (k, attempts)
        else:
            assert attempts in (DIRECT, DIRECT[:1]), (k, res.diagnostics)
        assert independent_check(case.scene, case.target, res.actuators).passes(case.scene)


def test_a_chain_on_the_wrong_side_of_an_obstacle_is_planned_by_the_reach_solves():
    # the 21st seeded 3-6 module scene below (3 modules, 2 capsules and 2 boxes): the exact
    # solve from the start gives up, and so do the reach solves from the other starts; the
    # obstacle homotopy plans it. (The speed benchmark's 2nd mixed scene did this while the
    # short chains' QP was quadprog's; the exact solve from the start now plans it.)
    rng = np.random.default_rng(2025)
    for _ in range(21):
        case = random_case(rng, n_modules=int(rng.integers(3, 7)))
    scene, target = case.scene, case.target
    res = vgt.plan(scene, target)
    assert res.success, res.message
    attempts = res.diagnostics["attempts"]
    assert attempts[0] == "exact from start" and len(attempts) > 2
    assert res.diagnostics["strategy"] == "exact after reach from obstacle homotopy"
    assert independent_check(scene, target, res.actuators).passes(scene)


def test_a_narrow_passage_with_a_witness_is_not_refused_by_the_bounded_search():
    # a narrow passage (bench_hard_scenes family a, seed 0, case 0) with a witness: the
    # structured search's reach ends within reach_tol of the target from a random start but
    # its exact solve fails the check, and the other starts stay stuck on the walls. The
    # bounded search must not refuse it: its free-path start plans it (SLSQP, the fallback
    # for a reach end at the target, planned it before the search had that start)
    from benchmarks.bench_hard_scenes import make_cases

    case = make_cases("a", 1, 0)[0]
    assert case.witness is not None
    res = vgt.plan(case.scene, case.target)
    assert res.success, res.message
    assert independent_check(case.scene, case.target, res.actuators).passes(case.scene)


def test_a_searched_refusal_is_bounded_and_agrees_with_the_slsqp_planner():
    # targets of the refusal benchmark's box (n = 3, one sphere) that no proof refuses:
    # the structured search answers "unreachable" itself ("not a proof") within its one
    # budget of solves, and the SLSQP planner from its own starts finds no plan either
    # (150 targets: the stroke-limited hole proves most of the box's refusals)
    from benchmarks.bench_physical_speed import refusal_box

    opts = DefaultOptions()
    budget = 2 + 3 * (opts.structured["n_starts"] + 3)
    searched = 0
    for scene, target, _ in refusal_box(3, 150):
        res = vgt.plan(scene, target)
        if res.success or res.diagnostics["planner"] == "proof":
            continue
        searched += 1
        assert res.status == "unreachable" and res.diagnostics["planner"] == "structured"
        assert "not a proof" in res.message
        assert 0 < res.diagnostics["n_solves"] <= budget
        if searched <= 3:
            assert not vgt.plan(scene, target, solver="slsqp").success
    assert searched >= 10
