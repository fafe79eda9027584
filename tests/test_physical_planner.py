"""The default planner: Jacobians, statuses, the paper's ten targets, and the gap it closes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import vgt
from vgt.chain import chain_ik
from vgt.errors import InputError
from vgt.jacobians import member_point_index, truss_point_jacobians
from vgt.planning.paper.data import PAPER_TARGETS as PAPER_TARGET_ARRAY
from vgt.planning.physical.problem import BOUND_ACTIVE_TOL, PhysicalProblem
from vgt.scene import PaperModel, PlannerOptions, Scene
from vgt.truss import truss_members

from tests.support.numerics import central_diff
from tests.support.physical_oracle import independent_check, segment_sdf_bruteforce
from tests.support.truss_oracle import solve_truss_chain

PAPER_TARGETS = [tuple(t) for t in PAPER_TARGET_ARRAY]


def plan_slsqp(scene, target, **options):
    """The SLSQP planner: ``vgt.plan(..., solver="slsqp")``."""
    return vgt.plan(scene, target, solver="slsqp", **options)


def _random_actuators(geom, rng, n):
    return rng.uniform(geom.actuator_min, geom.actuator_max, (n, 3))


def _fd(fun, x, h=1e-5):
    return central_diff(fun, x, h)


# ----------------------------------------------------------------------------- Jacobians


@pytest.mark.parametrize("n", [1, 3, 6])
def test_joint_jacobians_match_finite_differences(geom, rng, n):
    act = _random_actuators(geom, rng, n)
    tp = truss_point_jacobians(geom, act)
    fd = _fd(lambda x: truss_point_jacobians(geom, x.reshape(n, 3)).points, act.ravel())
    scale = np.abs(tp.jacobian).max()
    assert np.abs(fd - tp.jacobian).max() <= 1e-7 * scale
    fd_nodes = _fd(lambda x: vgt.chain.chain_fk(geom, x.reshape(n, 3)).nodes, act.ravel())
    assert np.abs(fd_nodes - tp.node_jacobian).max() <= 1e-7 * scale


def test_joint_points_are_the_member_end_points(geom, rng):
    act = _random_actuators(geom, rng, 4)
    tp = truss_point_jacobians(geom, act)
    segs = truss_members(geom, act).segments
    assert np.array_equal(tp.points[member_point_index(4, True)], segs)


def _mixed_scene(n=4, **planner):
    base = vgt.paper_example().module
    obstacles = (
        vgt.Sphere([900.0, 250.0, 300.0], 150.0),
        vgt.Capsule([1500.0, -400.0, 100.0], [1600.0, 400.0, -200.0], 90.0),
        vgt.Box([2200.0, 300.0, -300.0], [100.0, 150.0, 80.0], _rotation_about_z(0.4)),
    )
    return Scene(
        base,
        n,
        paper=PaperModel(weights=np.float64(0.01)),
        planner=PlannerOptions(**planner),
        obstacles=obstacles,
    )


def _rotation_about_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("objective", ["motion", "paper"])
def test_problem_gradients_match_finite_differences(rng, objective):
    scene = _mixed_scene(
        clearance=5.0,
        member_radius=3.0,
        normal=np.array([0.9, 0.3, 0.1]) / np.linalg.norm([0.9, 0.3, 0.1]),
        normal_weight=0.5,
        objective=objective,
    )
    prob = PhysicalProblem(scene, np.array([2500.0, 100.0, 0.0]))
    y = rng.uniform(0.1, 0.9, 12)
    for fun in (prob.scaled("secondary"), prob.scaled("reach", 1e-3)):
        g = fun(y)[1]
        fd = _fd(lambda v, fun=fun: fun(v)[0], y, h=1e-6)
        assert np.abs(fd - g).max() <= 1e-6 * max(1.0, np.abs(g).max())
    jac = prob.inequality_jac(y)
    fd = _fd(prob.inequality, y, h=1e-6)
    assert np.abs(fd - jac).max() <= 1e-5 * np.abs(jac).max()
    assert np.abs(_fd(prob.tip_constraint, y, h=1e-6) - prob.tip_constraint_jac(y)).max() < 1e-6


# ----------------------------------------------------------------------------- KKT residual


def _kkt_by_finite_differences(problem, x, multipliers):
    """KKT residual of the scaled exact problem with every derivative by central differences."""
    y = np.clip(problem.to_y(x), 0.0, 1.0)
    fun = problem.solver_objective("exact")
    grad = _fd(lambda v: fun(v)[0], y, h=1e-6)
    jeq = _fd(problem.tip_constraint, y, h=1e-6)
    jin = _fd(problem.inequality, y, h=1e-6)
    lam_eq, lam_in = multipliers[:3], multipliers[3:]
    r = grad - jeq.T @ lam_eq - jin.T @ lam_in
    lo, hi = y <= BOUND_ACTIVE_TOL, y >= 1.0 - BOUND_ACTIVE_TOL
    r = np.where(lo, np.minimum(r, 0.0), r)
    r = np.where(hi, np.maximum(r, 0.0), r)
    c = problem.inequality(y)
    return max(
        float(np.abs(r).max()),
        float(np.abs(problem.tip_constraint(y)).max()),
        float(np.maximum(-c, 0.0).max()),
        float(np.maximum(-lam_in, 0.0).max()),
        float(np.abs(lam_in * c).max()),
    )


def _problem_of(scene, target):
    g = scene.module
    prob = PhysicalProblem(scene, np.asarray(target, float), margin=1e-6 * g.batten)
    prob.start = np.clip(prob.start, g.actuator_min, g.actuator_max)
    return prob


@pytest.mark.parametrize("target", [(2300.0, -150.0, -150.0), (2433.0, -85.0, 100.0)])
def test_kkt_residual_matches_a_finite_difference_recomputation(scene, target):
    # (2300, -150, -150) ends with an actuator on its bound and a member on the sphere,
    # (2433, -85, 100) with a member on the sphere only: both multiplier kinds are used
    res = plan_slsqp(scene, target)
    assert res.success
    assert res.diagnostics["phase"] == "exact"
    lam = res.multipliers
    assert lam.shape == (3 + res.diagnostics["n_constraints"] - 3,)
    assert np.max(lam[3:]) > 0.1  # a clearance row is active with a real multiplier
    assert 0.0 < res.kkt_residual <= 1e-5
    prob = _problem_of(scene, target)
    fd = _kkt_by_finite_differences(prob, res.actuators.ravel(), lam)
    assert fd <= 1e-5
    assert abs(fd - res.kkt_residual) <= 1e-6  # finite-difference error of the gradients
    kkt = prob.kkt(res.actuators.ravel(), lam[:3], lam[3:])
    assert kkt.residual == pytest.approx(res.kkt_residual, rel=1e-4)  # FK rounding
    if target[1] == -150.0:
        assert np.any(kkt.bound_multipliers != 0.0)


def test_kkt_residual_detects_a_point_that_is_not_optimal(scene):
    target = (2433.0, -85.0, 100.0)
    res = plan_slsqp(scene, target)
    prob = _problem_of(scene, target)
    x, lam = res.actuators.ravel(), res.multipliers
    assert prob.kkt(x, lam[:3], lam[3:]).residual <= 1e-5
    # wrong-signed multipliers break stationarity and dual feasibility
    flipped = prob.kkt(x, -lam[:3], -lam[3:])
    assert flipped.stationarity > 1e-2 and flipped.dual > 0.1
    # a feasible move along the tip's null space, away from the optimum
    jac = prob.evaluate(x).tip_jacobian
    step = np.linalg.svd(jac)[2][-1]
    moved = prob.kkt(x + 2.0 * step, lam[:3], lam[3:])
    assert moved.stationarity > 1e-3


def test_mixed_obstacles_plan_passes_the_independent_check():
    scene = _mixed_scene(clearance=20.0, member_radius=10.0)
    witness = np.array([[640, 530, 530], [630, 530, 540], [640, 520, 530], [540, 570, 570.0]])
    target = vgt.fk(scene, witness).tip
    assert independent_check(scene, target, witness).passes(scene)  # a way exists
    res = vgt.plan(scene, target)
    assert res.success, res.message
    chk = independent_check(scene, target, res.actuators)
    assert chk.passes(scene), chk
    assert res.tip_error <= 1e-6 and res.min_clearance >= 20.0 - 1e-6
    assert res.obstacle_clearance.shape == (3,)
    assert res.member_clearance.shape == (21 * 4 + 3,)
    assert len(res.member_labels) == 21 * 4 + 3
    assert res.actuator_margin.shape == (4, 3)
    assert res.stroke_margin == pytest.approx(res.actuator_margin.min())
    assert res.min_clearance == pytest.approx(res.obstacle_clearance.min())


def test_unreachable_target_reports_the_remaining_distance(scene):
    # vgt.plan proves it beyond the stroke-limited reach before any search; the SLSQP
    # planner's own search, run directly, reports how far its closest tip is
    proved = plan_slsqp(scene, (3000.0, 0.0, 0.0))
    assert proved.status == "unreachable" and "stroke-limited reach" in proved.message
    from vgt.planning import DefaultOptions
    from vgt.planning.physical.planner import SLSQPPlanner

    res = SLSQPPlanner(
        scene, np.array([3000.0, 0.0, 0.0]), DefaultOptions(solver="slsqp").slsqp
    ).plan()
    assert res.status == "unreachable" and not res.success
    # the longest straight chain is 3 * 850 = 2550 long, so at least 450 remain
    assert res.tip_error >= 450.0 - 1e-6
    assert f"{res.tip_error:.6g}" in res.message
    assert np.linalg.norm(res.tip - (3000.0, 0.0, 0.0)) == pytest.approx(res.tip_error)
    assert res.stroke_margin >= 0.0 and res.min_clearance >= 0.0


def test_blocked_base_is_infeasible_and_says_which_member(scene):
    blocked = dataclasses.replace(scene, obstacles=(vgt.Sphere([0.0, 0.0, 0.0], 200.0),))
    res = plan_slsqp(blocked, (2433.0, -85.0, 100.0), n_starts=2, homotopy_steps=1)
    assert res.status == "infeasible" and not res.success
    assert "obstacle 0" in res.message and "violated by" in res.message


def test_success_needs_the_from_scratch_check(scene):
    # a negative margin lets the solver stop 5 inside the required clearance;
    # the final check must catch it, whatever the solver says
    target = (2350.0, -126.0, -126.0)
    res = plan_slsqp(scene, target, margin=-5.0, n_starts=2, homotopy_steps=0)
    assert not res.success
    assert res.status == "infeasible"
    assert "clearance" in res.message
    assert res.min_clearance < -1.0


def test_unknown_option_is_rejected(scene):
    with pytest.raises(InputError, match="tolerance"):
        plan_slsqp(scene, (2433.0, -85.0, 100.0), tolerance=1e-3)


@pytest.mark.parametrize("name", ["plan_default", "plan_physical"])
def test_old_names_warn_and_plan_as_slsqp(scene, name):
    target = (2433.0, -85.0, 100.0)
    with pytest.warns(DeprecationWarning, match=name):
        old = getattr(vgt.planning, name)(scene, target, warm_start=False)
    new = plan_slsqp(scene, target, warm_start=False)
    assert old.diagnostics["planner"] == "slsqp" and old.success
    np.testing.assert_allclose(old.actuators, new.actuators, atol=1e-9)
    assert old.diagnostics["strategy"] == new.diagnostics["strategy"]


def test_json_has_clearance_and_stroke_margin(scene):
    res = vgt.plan(scene, (2433.0, -85.0, 100.0))
    out = json.loads(json.dumps(res.to_json_dict()))
    assert out["success"] is True
    assert out["min_clearance"] == pytest.approx(res.min_clearance)
    assert out["stroke_margin"] == pytest.approx(res.stroke_margin)
    assert np.array(out["actuators"]).shape == (3, 3)


# ----------------------------------------------------------------------------- goals


def _goal_scene(rng, **planner):
    scene = _mixed_scene(**planner)
    act = rng.uniform(520.0, 640.0, (4, 3))
    pose = vgt.fk(scene, act)
    return scene, pose.tip, pose.rotations[-1][:, 0]


def test_hard_normal_goal_is_met(rng):
    scene, target, _ = _goal_scene(rng)
    goal = np.array([0.8, 0.5, -0.33])
    goal /= np.linalg.norm(goal)
    free = vgt.plan(scene, target)
    hard = dataclasses.replace(
        scene,
        planner=dataclasses.replace(scene.planner, normal=goal, normal_tolerance_deg=10.0),
    )
    res = vgt.plan(hard, target)
    assert res.success, res.message
    sol = solve_truss_chain(475.0, 475.0, 82.0, res.actuators)
    angle = np.degrees(np.arccos(np.clip(sol.rotations[-1][:, 0] @ goal, -1, 1)))
    assert angle <= 10.0 + 1e-6
    assert free.success and free.normal_error_deg is not None
    assert angle < np.degrees(np.arccos(free.nodes[-1] @ goal / np.linalg.norm(free.nodes[-1])))


def test_weighted_normal_goal_turns_the_end_plate(rng):
    scene, target, _ = _goal_scene(rng)
    goal = np.array([0.8, 0.5, -0.33])
    goal /= np.linalg.norm(goal)
    angles = []
    for weight in (1e-6, 10.0):
        sc = dataclasses.replace(
            scene, planner=dataclasses.replace(scene.planner, normal=goal, normal_weight=weight)
        )
        res = vgt.plan(sc, target)
        assert res.success, res.message
        angles.append(res.normal_error_deg)
    assert angles[1] < angles[0] - 1.0


def test_paper_objective_gives_shorter_rods(rng):
    scene, target, _ = _goal_scene(rng)
    rods = {}
    for objective in ("motion", "paper"):
        sc = dataclasses.replace(
            scene, planner=dataclasses.replace(scene.planner, objective=objective)
        )
        res = vgt.plan(sc, target)
        assert res.success, res.message
        prev = np.vstack([np.zeros(3), res.nodes[:-1]])
        rods[objective] = float(np.sum(np.linalg.norm(res.nodes - prev, axis=1) ** 2))
    assert rods["paper"] < rods["motion"]


# ----------------------------------------------------------------------------- the paper's ten


def _oracle_clearance(scene, actuators):
    """Smallest member-to-sphere clearance of the oracle truss, or None if it cannot be built."""
    g = scene.module
    sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, actuators)
    segs = sol.members().segments
    return min(float(segment_sdf_bruteforce(ob, segs).min()) for ob in scene.obstacles)


@pytest.mark.parametrize("target", PAPER_TARGETS)
def test_paper_targets_default_plans_are_physical(scene, target):
    res = vgt.plan(scene, target)
    assert res.status in ("converged", "unreachable"), res.message
    if res.success:
        chk = independent_check(scene, target, res.actuators)
        assert chk.passes(scene), chk
    elif res.diagnostics["planner"] == "proof":  # (2560, 0, 0): beyond the stroke's 2550.01
        assert "stroke-limited reach" in res.message and res.tip_error > 1e-6
    else:
        assert res.tip_error > 1e-6 and f"{res.tip_error:.6g}" in res.message
        assert res.min_clearance >= -1e-6 and res.stroke_margin >= -1e-6


def test_paper_targets_success_count(scene):
    ok = [vgt.plan(scene, t).success for t in PAPER_TARGETS]
    # targets 7 (2560, 0, 0) and 8 (2240, 20, -20) need the straight arm, which
    # crosses the sphere: beyond the paper's own model, they are out of reach
    assert ok == [True] * 6 + [False, False] + [True] * 2


def test_paper_model_crosses_the_obstacle_ours_does_not(scene):
    """The case that shows the difference (target 2 of the paper's Table 2)."""
    target = (2350.0, -126.0, -126.0)
    paper = vgt.plan(scene, target, method="paper")
    # the paper's plan is a success in its own model: nodes clear, rods within limits
    assert paper.success
    nodes_clear = np.linalg.norm(paper.nodes - scene.obstacles[0].center, axis=1) - 300.0
    assert nodes_clear.min() > 0.0
    # but its truss (actuators from the explicit chain ik) goes through the sphere
    act = chain_ik(scene.module, paper.nodes)
    assert _oracle_clearance(scene, act) < -10.0
    ours = vgt.plan(scene, target)
    assert ours.success
    assert np.linalg.norm(ours.tip - target) <= 1e-6
    assert independent_check(scene, target, ours.actuators).passes(scene)


def test_paper_model_leaves_the_stroke_ours_does_not(scene):
    target = (2300.0, -150.0, -150.0)  # target 1
    paper = vgt.plan(scene, target, method="paper")
    assert paper.status == "stroke_violation"
    act = chain_ik(scene.module, paper.nodes)
    g = scene.module
    assert act.min() < g.actuator_min - 1.0 or act.max() > g.actuator_max + 1.0
    ours = vgt.plan(scene, target)
    assert ours.success and ours.stroke_margin >= 0.0
    assert independent_check(scene, target, ours.actuators).passes(scene)


# ----------------------------------------------------------------------------- speed-ups


def test_rod_warm_start_plans_the_paper_target_and_passes_the_oracle(scene):
    target = (2433.0, -85.0, 100.0)
    res = plan_slsqp(scene, target)
    assert res.success and res.diagnostics["strategy"] == "exact from rod warm start"
    assert independent_check(scene, target, res.actuators).passes(scene)
    cold = plan_slsqp(scene, target, warm_start=False)
    assert cold.success and "warm" not in cold.diagnostics["strategy"]
    # both are local optima of the same problem; the warm one is no worse here
    assert res.objective <= cold.objective * (1 + 1e-6)


def test_rod_warm_start_is_skipped_for_non_sphere_obstacles():
    scene = _mixed_scene(clearance=20.0, member_radius=10.0)
    witness = np.array([[640, 530, 530], [630, 530, 540], [640, 520, 530], [540, 570, 570.0]])
    res = plan_slsqp(scene, vgt.fk(scene, witness).tip)
    assert res.success
    assert not any("warm" in a for a in res.diagnostics["attempts"])


def test_screened_solve_re_adds_violated_pairs_and_passes_the_oracle(scene):
    # screen=0: the exact solve after the reach (tip on the target) sees only
    # the pairs already closer than the required clearance; the reach ended
    # pressed against the sphere with a margin, so it sees none, the solve
    # pushes a member into the sphere, and the from-scratch re-check of every
    # pair must catch that and add it back
    target = (2350.0, -126.0, -126.0)
    res = plan_slsqp(scene, target, screen=0.0, warm_start=False)
    assert res.success, res.message
    assert res.diagnostics["screen_rounds"] >= 1
    assert independent_check(scene, target, res.actuators).passes(scene)
    assert res.kkt_residual <= 1e-5
    assert res.multipliers.shape == (3 + 21 * 3,)
    full = plan_slsqp(scene, target, warm_start=False)
    assert res.objective == pytest.approx(full.objective, rel=1e-6)


def test_screen_option_is_validated(scene):
    with pytest.raises(InputError, match="screen"):
        plan_slsqp(scene, (2433.0, -85.0, 100.0), screen=-1.0)
    with pytest.raises(InputError, match="warm_start"):
        plan_slsqp(scene, (2433.0, -85.0, 100.0), warm_start=1)


def test_screening_keeps_every_pair_within_the_distance(rng):
    scene = _mixed_scene(clearance=5.0, member_radius=3.0)
    prob = PhysicalProblem(scene, np.array([2500.0, 100.0, 0.0]))
    x = rng.uniform(scene.module.actuator_min, scene.module.actuator_max, 12)
    full = prob.all_clearances(x)
    kept = prob.screen(x, 200.0)
    assert kept == int(np.count_nonzero(full - prob.required < 200.0)) < full.size
    y = prob.to_y(x)
    rows = prob.inequality(y)
    assert np.allclose(rows, ((full - prob.required) / prob.length)[prob.pairs])
    jac = prob.inequality_jac(y)
    assert jac.shape == (kept, 12)
    fd = _fd(prob.inequality, y, h=1e-6)
    assert np.abs(fd - jac).max() <= 1e-5 * np.abs(jac).max()
    prob.screen(x, np.inf)
    assert prob.pairs is None and prob.n_inequalities == full.size


def test_target_deep_inside_an_obstacle_is_proved_unreachable(scene):
    from vgt.planning.physical.bounds import target_blocked

    # sphere of radius 300: its centre is 300 deep, more than the end plate's circumradius 274
    res = vgt.plan(scene, (400.0, 400.0, 400.0))
    assert res.status == "unreachable" and not res.success
    assert "proved" in res.message
    assert res.tip_error > 1000.0
    # 100 deep: every end plate centred there still meets the sphere (a batten passes within
    # sqrt(200^2 + 137^2) = 242 < 300 of its centre; tests/test_plate_proofs.py checks this
    # claim by brute force); 10 deep: the plate normal to the radius clears it
    assert target_blocked(scene, np.array([400.0, 400.0, 600.0])) is not None
    assert target_blocked(scene, np.array([400.0, 400.0, 690.0])) is None


def test_single_blas_thread_limits_blas_and_restores_it():
    import threadpoolctl  # a core dependency: never skipped

    from vgt.planning.physical.solve import single_blas_thread

    def counts():
        info = threadpoolctl.threadpool_info()
        return [i["num_threads"] for i in info if i["user_api"] == "blas"]

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = counts()
        assert before and all(c == 2 for c in before)
        with single_blas_thread():
            assert all(c == 1 for c in counts())
        assert counts() == before
        with pytest.raises(KeyError), single_blas_thread():
            raise KeyError("inside")
        assert counts() == before
