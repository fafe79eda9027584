"""The planning contracts of issue 9, each test failing on the code before its fix.

- the default planner's starts are distinct (no duplicate mid-stroke start);
- the physical check names the module that did not close;
- a target beyond the arm's proved maximum reach is refused at once;
- the paper method rejects unknown options with InputError;
- plan_paper_batch takes the scene first;
- PlanResult carries the solver's termination and the physical verdict apart.
"""

import time
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt import module as mod
from vgt.chain import chain_fk
from vgt.errors import AssemblyError, InputError
from vgt.planning import (
    TERMINATIONS,
    VERDICTS,
    DefaultOptions,
    plan_paper_batch,
    solve_paper_fast,
)
from vgt.planning.api import paper_problem
from vgt.planning.physical import check as physical_check
from vgt.planning.physical.bounds import max_reach
from vgt.planning.physical.check import check_configuration
from vgt.planning.physical.planner import SLSQPPlanner


@pytest.fixture(scope="module")
def scene():
    return vgt.paper_example()


def _slsqp_planner(scene, target):
    return SLSQPPlanner(scene, target, DefaultOptions(solver="slsqp").slsqp)


def test_starts_are_distinct_without_a_scene_start(scene):
    # A target out of reach behind the base (which the proofs refuse at once, so the SLSQP
    # planner is run past them): every start is tried, none twice.
    opts = DefaultOptions(solver="slsqp", warm_start=False, homotopy_steps=0).slsqp
    res = SLSQPPlanner(scene, (-600.0, 0.0, 300.0), opts).plan()
    assert not res.success
    starts = [a for a in res.diagnostics["attempts"] if a.startswith("reach from")]
    assert "reach from start" in starts
    assert "reach from mid-stroke" not in starts  # the scene's start is mid-stroke
    planner = _slsqp_planner(scene, (2300.0, 0.0, 0.0))
    from vgt.planning.physical.planner import distinct_starts

    xs = [x for _, x in distinct_starts(planner.problem, planner.opts, planner.rng)]
    gaps = [np.abs(a - b).max() for i, a in enumerate(xs) for b in xs[i + 1 :]]
    assert min(gaps) > 1.0


def test_mid_stroke_start_kept_when_the_scene_start_differs(scene):
    g = scene.module
    start = np.full((3, 3), g.actuator_min + 0.2 * (g.actuator_max - g.actuator_min))
    other = replace(scene, planner=replace(scene.planner, start=start))
    planner = _slsqp_planner(other, (2300.0, 0.0, 0.0))
    from vgt.planning.physical.planner import distinct_starts

    names = [name for name, _ in distinct_starts(planner.problem, planner.opts, planner.rng)]
    assert names[:2] == ["start", "mid-stroke"]


def test_physical_check_names_the_module_that_did_not_close(scene, monkeypatch):
    real = mod.forward

    def forward(geom, lengths, *args, **kwargs):
        pose = real(geom, lengths, *args, **kwargs)
        res = np.array(pose.residual, dtype=float, copy=True)
        if res.ndim and res.shape[-1] == 3:
            res[..., 1] = 1e-3  # module 2 does not close
        return replace(pose, residual=res)

    monkeypatch.setattr(mod, "forward", forward)
    # the check's kernel closes every module (residual ~1e-15): a tolerance it cannot meet
    monkeypatch.setattr(physical_check, "RESIDUAL_TOL", -1.0)
    with pytest.raises(AssemblyError) as err:
        check_configuration(scene, (2300.0, 0, 0), scene.start_actuators)
    assert err.value.module == 1 and "module 2" in str(err.value)


def _fk_distances(scene, lengths):
    pose = chain_fk(scene.module, lengths)
    return np.linalg.norm(pose.tip, axis=-1)


def test_max_reach_bounds_sampled_forward_kinematics(scene):
    g = scene.module
    bound = max_reach(scene)
    assert bound == pytest.approx(3 * (2 * 475.0 + 82.0))
    rng = np.random.default_rng(9)
    inside = rng.uniform(g.actuator_min, g.actuator_max, (4000, 3, 3))
    # and well outside the stroke, wherever the module still assembles
    wide = rng.uniform(0.55 * g.actuator_min, 1.35 * g.actuator_max, (4000, 3, 3))
    ok = np.all(2 * wide.max(axis=-1) < 0.9 * wide.sum(axis=-1), axis=-1)
    for lengths in (inside, wide[ok]):
        reach = []
        for chunk in np.array_split(lengths, 20):
            try:
                reach.append(_fk_distances(scene, chunk))
            except AssemblyError:
                reach.append(np.array([_one(scene, c) for c in chunk]))
        d = np.concatenate(reach)
        d = d[np.isfinite(d)]
        assert d.size > 1000 and d.max() <= bound


def _one(scene, lengths):
    try:
        return float(np.linalg.norm(chain_fk(scene.module, lengths).tip))
    except AssemblyError:
        return np.nan


def test_target_beyond_maximum_reach_is_refused_at_once(scene):
    t0 = time.perf_counter()
    res = vgt.plan(scene, (9000.0, 0.0, 0.0))
    elapsed = time.perf_counter() - t0
    assert res.status == "unreachable" and not res.success
    assert res.diagnostics["n_solves"] == 0
    assert "3096" in res.message and "maximum reach" in res.message
    assert "proved" in res.message and "local search" not in res.message
    assert res.termination == "not_solved" and res.verdict == "unreachable"
    assert elapsed < 5.0  # no search ran (a generous bound on a loaded machine)
    # just inside the proved stroke-limited reach (2550) a search runs (the proofs do not
    # refuse everything)
    near = vgt.plan(scene, (2540.0, 0.0, 0.0), solver="slsqp", n_starts=2, homotopy_steps=0)
    assert near.diagnostics["n_solves"] > 0


@pytest.mark.parametrize("solver", ["sqp", "fast"])
def test_paper_method_rejects_unknown_options(scene, solver):
    with pytest.raises(InputError, match="bogus"):
        vgt.plan(scene, (2300.0, 0, 0), method="paper", solver=solver, bogus=1)


def test_batch_takes_the_scene_first(scene):
    targets = np.array([[2300.0, -150, -150], [2400.0, 0, 0], [2200.0, 400.0, 400.0]])
    b = plan_paper_batch(scene, targets)
    for i, t in enumerate(targets):
        r = solve_paper_fast(paper_problem(scene, t))
        assert b.status[i] == r.status
        np.testing.assert_allclose(b.nodes[i], r.nodes, atol=1e-9)
    with pytest.raises(InputError, match="bogus"):
        plan_paper_batch(scene, targets, bogus=1)
    boxed = replace(scene, obstacles=(vgt.Box(np.zeros(3), np.ones(3)),))
    with pytest.raises(InputError):
        plan_paper_batch(boxed, targets)


def test_termination_and_verdict_are_separate_fields(scene):
    paper = vgt.plan(scene, (2300.0, -150.0, -150.0), method="paper")
    assert paper.status == "stroke_violation" and not paper.success
    assert paper.termination == "converged" and paper.verdict == "stroke_violation"
    ok = vgt.plan(scene, (2350.0, -126.0, -126.0), method="paper")
    assert ok.success and ok.termination == "converged" and ok.verdict == "ok"
    phys = vgt.plan(scene, (2350.0, -126.0, -126.0))
    assert phys.success and phys.termination in TERMINATIONS and phys.verdict == "ok"
    out = phys.to_json_dict()
    assert out["verdict"] == "ok" and out["termination"] == phys.termination
    assert {"status", "success", "message", "tip"} <= set(out)
    bare = vgt.planning.solve_paper_sqp(paper_problem(scene, (2300.0, 0, 0)))
    assert bare.verdict is None and bare.termination == "converged"
    assert set(VERDICTS) <= set(vgt.planning.STATUS_MESSAGES) | {"ok"}
    assert set(TERMINATIONS) <= set(vgt.planning.STATUS_MESSAGES)


def test_converged_means_solver_converged_and_answer_checked_in_both_methods(scene):
    # the paper method: an iterate stopped by the iteration limit is not judged
    s = vgt.Scene(scene.module, 3, obstacles=(vgt.Sphere([1600.0, 30.0, 0.0], 150.0),))
    cut = vgt.plan(s, (2300, 100, -50), method="paper", max_iter=1)
    assert cut.termination == "iteration_limit" and cut.verdict is None
    assert cut.status == "iteration_limit" and not cut.success
    # the default method: a configuration that passes every check, from exact solves
    # that cannot meet their KKT test (kkt_tol 0, no SLSQP fallback), is not "converged"
    target = (2433.0, -85.0, 100.0)
    res = vgt.plan(scene, target, kkt_tol=0.0, reference=False)
    assert res.verdict == "ok" and res.termination != "converged"
    assert res.status == res.termination and not res.success
    assert "not certified optimal" in res.message
    assert check_configuration(scene, np.asarray(target), res.actuators).violations == []
    full = vgt.plan(scene, target)
    assert full.success and full.termination == "converged" and full.verdict == "ok"
    # with the fallback, SLSQP's converged plan is the answer
    assert vgt.plan(scene, target, kkt_tol=0.0).diagnostics["planner"] == "slsqp"


def test_importing_planning_loads_no_solver_stack():
    import subprocess
    import sys

    code = (
        "import sys, vgt.planning as p; "
        "heavy = [m for m in ('scipy.optimize', 'qpsolvers', 'vgt.planning.paper.sqp') "
        "if m in sys.modules]; print(heavy); p.PaperProblem"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_pooled_contact_takes_its_sphere_by_index():
    from vgt.planning import PaperProblem

    from tests.support.paper_kernel_oracle import single_contact_points

    c = (1500.0, -100.0, 0.0)
    # Only the larger sphere (index 1) holds node 2 of the straight optimum; the
    # ordering row between the rods binds there (pooled rods).
    p = PaperProblem((2400.0, 0, 0), 3, 740, 850, 0.01, spheres=[(c, 100.0), (c, 200.0)])
    cands = single_contact_points(p)
    assert cands
    for X, lam in cands:
        assert np.all(lam[4:7] == 0.0)  # sphere 0's rows
        assert lam[7 + 1] > 0  # sphere 1, node 2
        assert p.kkt_residual(X, lam) < 1e-6 * 850
    res = solve_paper_fast(p)
    assert res.success and res.diagnostics["path"] == "single_contact"


def test_paper_problem_template_is_retargeted_not_shared():
    """The per-scene template gives the same problem as building it afresh, per target."""
    from vgt.planning.paper.scene_problem import build_paper_problem, paper_problem

    scene = vgt.paper_example()
    a = paper_problem(scene, (2433.0, -85.0, 100.0))
    b = paper_problem(scene, (2000.0, 300.0, -50.0))
    fresh = build_paper_problem(scene, np.array([2000.0, 300.0, -50.0]))
    np.testing.assert_array_equal(a.target, [2433.0, -85.0, 100.0])  # a is not overwritten
    np.testing.assert_array_equal(b.target, fresh.target)
    x = fresh.x0 + 1.0
    assert b.objective(x) == fresh.objective(x)
    np.testing.assert_array_equal(b.constraints(x), fresh.constraints(x))
    other = vgt.Scene(scene.module, 4)  # another scene never sees this one's template
    assert paper_problem(other, (2433.0, -85.0, 100.0)).n == 4
