"""The real-time servo, judged by the truss oracle and the tests' own distances.

Every command of every stream is judged: the stroke exactly, the velocity and
acceleration limits by first and second differences of consecutive commands
(the arm at rest before the first), the clearance of every member by the
tests' own brute-force segment distances (``physical_oracle``) on the
commanded truss. A subset of commands (evenly spread, and the ones nearest an
obstacle) is rebuilt from member lengths alone by the truss oracle, whose
nodes must agree with the command's and whose own clearance and tip are
judged too.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.chain import chain_fk
from vgt.errors import InputError
from vgt.kernels import servo as kernel
from vgt.motion.clearance import member_segments
from vgt.motion.servo import SERVO_STATUSES, ServoOptions
from vgt.motion.servo_qp import solve_step_qp, solve_step_qp_dual
from vgt.truss import member_table, world_joints

from benchmarks.bench_servo import corner_scene, scene_of
from tests.support.physical_oracle import (
    end_plate_normal,
    point_sdf,
    random_case,
    segment_sdf_bruteforce,
)
from tests.support.self_oracle import self_minimum
from tests.support.truss_oracle import solve_truss_chain

RATE = 500.0


def _scene(obstacles=(), velocity=40.0, acceleration=200.0):
    """The paper's arm (clearance 5, member radius 10) with faster actuators than its default.

    At the default 20 length units per second the arm cannot carry its tip at
    350 per second around the test circle (it falls 100 behind: a limit of
    the actuators, not of the servo); 40 per second can.
    """
    sc = vgt.paper_example()
    planner = replace(sc.planner, clearance=5.0, member_radius=10.0)
    motion = replace(sc.motion, max_velocity=velocity, max_acceleration=acceleration)
    return replace(sc, obstacles=tuple(obstacles), planner=planner, motion=motion)


def _tip0(scene) -> np.ndarray:
    return vgt.fk(scene, scene.start_actuators).tip


def _stream(servo, targets, normals=None) -> list:
    normals = [None] * len(targets) if normals is None else normals
    return [servo.step(p, nv) for p, nv in zip(targets, normals, strict=True)]


def _own_clearance(scene, actuators: np.ndarray, margin: float = 50.0) -> np.ndarray:
    """Least member-surface distance to any obstacle per command (k,), by brute force.

    Members whose own lower bound (the distance of their midpoint less half
    their length: signed distances are 1-Lipschitz) clears the required
    clearance by ``margin`` keep that bound (a value below the truth, never
    below the required clearance); the others are measured.
    """
    if not scene.obstacles:
        return np.full(len(actuators), np.inf)
    segs = member_segments(scene, actuators)  # (k, m, 2, 3)
    k, m = segs.shape[:2]
    flat = segs.reshape(k * m, 2, 3)
    rad = scene.planner.member_radius
    floor = scene.planner.clearance + rad + 1e-3
    mid = flat.mean(axis=1)
    half = 0.5 * np.linalg.norm(flat[:, 1] - flat[:, 0], axis=1)
    least = np.full(k * m, np.inf)
    for ob in scene.obstacles:
        bound = point_sdf(ob, mid) - half
        near = np.flatnonzero(bound < floor + margin)
        d = bound.copy()
        d[near] = segment_sdf_bruteforce(ob, flat[near], floor)
        least = np.minimum(least, d)
    return least.reshape(k, m).min(axis=1) - rad


def _judge(scene, start, cmds, rate=RATE, oracle=12):
    """Stroke, rate limits, clearance of every command; the oracle on a subset."""
    g, lim = scene.module, scene.motion
    act = np.array([c.actuators for c in cmds])
    assert act.min() >= g.actuator_min and act.max() <= g.actuator_max
    lengths = np.concatenate([start[None], start[None], act])  # at rest before the start
    vel = np.diff(lengths, axis=0)
    acc = np.abs(np.diff(vel, axis=0)).reshape(len(cmds), -1).max(axis=1)
    tol = 1e-9
    assert np.abs(vel).max() <= lim.max_velocity / rate + tol
    # only an emergency step (the clearance first) may change a step by more, and says so;
    # none of these streams needs one
    kept = np.array([c.acceleration_kept for c in cmds])
    rounding = 1e-11 * (g.actuator_max - g.actuator_min)
    np.testing.assert_array_equal(kept, acc <= lim.max_acceleration / rate**2 + rounding)
    assert kept.all(), np.flatnonzero(~kept)
    clear = _own_clearance(scene, act)
    assert clear.min() >= scene.planner.clearance - 1e-9, clear.min()
    picks = np.linspace(0, len(cmds) - 1, oracle).round().astype(int)
    if scene.obstacles:
        picks = np.concatenate([picks, np.argsort(clear)[:oracle]])
    for k in np.unique(picks):
        sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act[k])
        np.testing.assert_allclose(cmds[k].nodes, sol.nodes, atol=1e-6)
        np.testing.assert_allclose(cmds[k].tip, sol.nodes[-1], atol=1e-6)
        for ob in scene.obstacles:
            d = segment_sdf_bruteforce(ob, sol.members().segments, np.inf).min()
            assert d - scene.planner.member_radius >= scene.planner.clearance - 1e-9
    return act, clear


def _circle(scene, speed=350.0, radius=250.0, seconds=3.0, ramp=0.5):
    """A circle through the start tip (plane y-z), the speed ramped up smoothly over ``ramp``."""
    t = np.arange(1, int(seconds * RATE) + 1) / RATE
    arc = np.where(
        t < ramp, speed * (t**3 / ramp**2 - t**4 / (2 * ramp**3)), speed * (t - ramp / 2)
    )
    phi = arc / radius
    ring = radius * np.column_stack([np.zeros_like(phi), np.sin(phi), np.cos(phi) - 1])
    return t, _tip0(scene) + ring


def test_streamed_target_at_350_per_second_lags_at_most_5():
    scene = _scene()
    t, targets = _circle(scene)
    speed = np.linalg.norm(np.diff(targets, axis=0), axis=1) * RATE
    assert speed.max() == pytest.approx(350.0, rel=1e-3)
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, targets)
    _judge(scene, scene.start_actuators, cmds)
    tips = np.array([c.tip for c in cmds])
    lag = np.linalg.norm(tips - targets, axis=1)
    assert lag.max() <= 5.0, lag.max()
    assert {c.status for c in cmds} == {"tracking"}
    np.testing.assert_allclose([c.tip_error for c in cmds], lag, atol=1e-9)
    np.testing.assert_allclose([c.t for c in cmds], t, rtol=1e-12)


def test_a_held_target_settles_within_0_1_and_stays():
    scene = _scene(velocity=20.0, acceleration=40.0)  # the paper's default limits
    goal = _tip0(scene) + np.array([-40.0, 150.0, -120.0])
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, [goal] * 2500)
    _judge(scene, scene.start_actuators, cmds)
    status = [c.status for c in cmds]
    first = status.index("settled")
    assert set(status[first:]) == {"settled"}
    g = scene.module
    for k in (first, len(cmds) - 1):
        sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, cmds[k].actuators)
        assert np.linalg.norm(sol.nodes[-1] - goal) <= 0.1
    assert np.linalg.norm(cmds[-1].tip - goal) <= 1e-6  # it goes on converging
    assert np.abs(cmds[-1].step).max() <= 1e-9  # and comes to rest


def test_a_normal_target_is_met_with_the_tip():
    scene = _scene()
    g = scene.module
    tip = _tip0(scene) + np.array([-20.0, 60.0, 40.0])
    tilt = np.radians(8.0)
    normal = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, [tip] * 2000, [normal * 3.0] * 2000)  # any length: normalised
    _judge(scene, scene.start_actuators, cmds)
    sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, cmds[-1].actuators)
    assert np.linalg.norm(sol.nodes[-1] - tip) <= 0.1
    angle = np.degrees(np.arccos(np.clip(end_plate_normal(sol) @ normal, -1, 1)))
    assert angle <= 0.05, angle
    assert cmds[-1].status == "settled"


def test_an_unreachable_target_stops_at_the_stroke_safely():
    sphere = vgt.Sphere(np.array([2000.0, 330.0, 0.0]), 100.0)
    scene = _scene([sphere], velocity=20.0, acceleration=40.0)
    far = _tip0(scene) + np.array([900.0, 0.0, 0.0])  # beyond the fully stretched arm
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, [far] * 2500)
    act, _ = _judge(scene, scene.start_actuators, cmds)
    assert cmds[-1].status in ("blocked", "limit")
    assert cmds[-1].status == "limit"  # every actuator at its short end: the stroke holds it
    np.testing.assert_allclose(act[-1], scene.module.actuator_min, atol=1e-9)
    assert np.abs(cmds[-1].step).max() <= 1e-12


def test_a_target_behind_a_wall_is_blocked_and_the_arm_stays_clear():
    wall = vgt.Box(np.array([2300.0, 360.0, 0.0]), np.array([600.0, 20.0, 600.0]))
    scene = _scene([wall])
    goal = _tip0(scene) + np.array([0.0, 500.0, 0.0])
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, [goal] * 1700)
    _, clear = _judge(scene, scene.start_actuators, cmds)
    assert cmds[-1].status == "blocked"
    assert clear.min() <= scene.planner.clearance + 2.0  # it went up to the wall
    assert np.linalg.norm(cmds[-1].tip - goal) > 200.0
    assert np.abs(cmds[-1].step).max() <= 1e-6  # at rest against it


def test_streaming_past_an_obstacle_keeps_its_clearance():
    scene0 = _scene()
    _, targets = _circle(scene0, seconds=2.0)
    # a sphere just inside the circle's path near a quarter turn: the arm must give way
    quarter = targets[np.argmin(np.abs(targets[:, 1] - targets[:, 1].max()))]
    sphere = vgt.Sphere(quarter + np.array([-60.0, 0.0, -200.0]), 120.0)
    scene = _scene([sphere])
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, targets)
    _, clear = _judge(scene, scene.start_actuators, cmds)
    assert clear.min() <= scene.planner.clearance + 5.0  # the dampers were needed
    assert "blocked" in {c.status for c in cmds}


def _curled_scene(n: int = 16):
    """``n`` paper modules, member radius 5, clearance 2, no obstacle, faster actuators."""
    base = vgt.paper_example()
    return replace(
        base, n_modules=n, obstacles=(),
        paper=replace(base.paper, weights=float(base.paper.weights[0])),
        planner=replace(base.planner, member_radius=5.0, clearance=2.0),
        motion=replace(base.motion, max_velocity=40.0, max_acceleration=200.0),
    )  # fmt: skip


def _curl(scene, bend: float) -> np.ndarray:
    """Every module bent alike: the chain curls back towards its base."""
    g = scene.module
    mid, half = 0.5 * (g.actuator_min + g.actuator_max), 0.5 * (g.actuator_max - g.actuator_min)
    return np.tile([mid + bend * half, mid - bend * half, mid - bend * half], (scene.n_modules, 1))


def _oracle_self_clearance(scene, act: np.ndarray, truss: bool = False) -> float:
    """The least self pair surface distance by the tests' own pair distances.

    The joints are the library's (``truss=False``) or the truss oracle's,
    rebuilt from member lengths alone.
    """
    g, rad = scene.module, scene.planner.member_radius
    if truss:
        members = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members()
        module = np.where([k == "bottom_batten" for k in members.kinds], -1, members.modules)
        points = members.segments.reshape(-1, 3)
        return self_minimum(points, np.arange(len(points)).reshape(-1, 2), module, rad)[0]
    table = member_table(scene.n_modules, g.joint_offset > 0)
    points = world_joints(g, chain_fk(g, act))[0]
    return self_minimum(points, table.ends, table.module, rad)[0]


def test_a_chain_curling_into_its_base_keeps_its_self_clearance():
    """Sixteen modules curled back to their base, the tip pulled through it: every command
    keeps the self-clearance (the tests' pair distances), and the arm is held, blocked."""
    sc = _curled_scene(16)
    start = _curl(sc, 0.8)
    need = sc.planner.required_self_clearance
    assert _oracle_self_clearance(sc, start) > 600.0
    tip0 = vgt.fk(sc, start).tip
    targets = tip0 + np.linspace(0.0, 1.0, 400)[:, None] * (np.zeros(3) - tip0)  # 500 per s
    targets = np.vstack([targets, np.repeat(targets[-1:], 200, axis=0)])
    cmds = _stream(vgt.servo(sc, start=start, rate_hz=RATE), targets)
    _judge(sc, start, cmds, oracle=6)
    own = np.array([_oracle_self_clearance(sc, c.actuators) for c in cmds])
    assert own.min() >= need - 1e-9, own.min()
    for k in np.argsort(own)[:3]:  # the nearest commands, rebuilt from member lengths alone
        assert _oracle_self_clearance(sc, cmds[k].actuators, truss=True) >= need - 1e-9
    assert own.min() < need + 5.0  # the arm came down onto itself: the dampers held it
    assert cmds[-1].status == "blocked" and cmds[-1].tip_error > 1.0


def test_bad_input_raises_input_errors_naming_the_argument():
    scene = _scene()
    for rate in (0.0, -5.0, float("nan")):
        with pytest.raises(InputError, match="rate_hz"):
            vgt.servo(scene, rate_hz=rate)
    with pytest.raises(InputError, match="start"):
        vgt.servo(scene, start=np.full((2, 3), 550.0))
    with pytest.raises(InputError, match="start"):
        vgt.servo(scene, start=np.full((3, 3), 700.0))  # outside the stroke
    with pytest.raises(InputError, match="start"):
        vgt.servo(scene, start=np.full((3, 3), np.nan))
    servo = vgt.servo(scene)
    with pytest.raises(InputError, match="tip"):
        servo.step([1.0, 2.0])
    with pytest.raises(InputError, match="tip"):
        servo.step([1.0, np.inf, 2.0])
    with pytest.raises(InputError, match="normal"):
        servo.step([2400.0, 0.0, 0.0], normal=[0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="gain"):
        ServoOptions(gain=0.0)
    # the paper's own scene: the straight mid-stroke arm crosses its sphere
    with pytest.raises(InputError, match="clear"):
        vgt.servo(vgt.paper_example())


def test_statuses_are_documented():
    assert set(SERVO_STATUSES) == {"tracking", "settled", "blocked", "limit"}


@pytest.mark.parametrize("decel", [1.6e-4, 0.01, 0.37])
def test_braking_step_by_simulation(decel):
    rng = np.random.default_rng(3)
    for room in np.concatenate([[0.0, decel, 3 * decel], rng.uniform(0, 200 * decel, 40)]):
        s = kernel.braking_step(room, decel)

        def covered(s0):  # the step s0, then one tick's deceleration each tick
            steps = s0 - decel * np.arange(int(s0 / decel) + 2)
            return steps[steps > 0].sum()

        assert covered(s) <= room * (1 + 1e-12) + 1e-15
        assert covered(s * (1 + 1e-9) + 1e-15) > room
        assert kernel.braking_distance(s, decel) == pytest.approx(covered(s), rel=1e-9, abs=1e-15)


def test_the_two_qp_solvers_agree_on_servo_like_problems():
    rng = np.random.default_rng(7)
    for m, r in ((9, 0), (18, 6), (30, 20)):
        jac = rng.normal(size=(3, m))
        hess = jac.T @ jac + 1e-3 * np.eye(m)
        grad = jac.T @ rng.normal(size=3)
        rows = rng.normal(size=(r, m))
        lower = np.concatenate([-0.04 * np.ones(m), -np.abs(rng.normal(size=r)) * 0.01])
        upper = np.concatenate([0.04 * np.ones(m), np.full(r, 1e30)])
        ok1, x1, lam1 = solve_step_qp(hess, grad, lower, upper, rows, np.zeros(m + r))
        ok2, x2, lam2 = solve_step_qp_dual(hess, grad, lower, upper, rows, np.zeros(m + r))
        assert ok1 and ok2
        np.testing.assert_allclose(x1, x2, atol=1e-8)
        # KKT of the solution, from the multipliers of the dual active-set kernel
        np.testing.assert_allclose(hess @ x2 - grad, lam2[:m] + rows.T @ lam2[m:], atol=1e-8)
        # DAQP's warm start from those multipliers gives the same point
        ok3, x3, _ = solve_step_qp(hess, grad, lower, upper, rows, lam1)
        assert ok3
        np.testing.assert_allclose(x3, x1, atol=1e-8)


def _share(speed: float, a: float, xi: float) -> float:
    """``rho(S)`` of the dampers, as the module docstring of vgt.motion.servo defines it."""
    knee = a * (1 / xi - 0.5)
    if speed <= knee:
        return xi
    return 1.0 / ((speed + a) / (2 * a) + knee**2 / (2 * a * speed))


@pytest.mark.parametrize(
    ("speed", "step", "j1"),
    [(0.0, 0.0, 50.0), (0.7, 0.08, 80.0), (0.05, 0.08, 80.0), (3.0, 0.04, 40.0)],
)
def test_screen_distance_covers_every_pair_by_brute_force(speed, step, j1):
    a, xi = 8e-4, 0.05
    screen = kernel.screen_distance(speed, step, a, j1, xi)
    big = np.geomspace(1e-6, j1, 4001)  # every |g|_1 up to the bound
    closing = np.minimum(speed, big * step) + a * big
    need = closing / _share(step + a, a, xi)  # at the next QP's step bound, at most step + a
    assert screen >= need.max()
    assert screen <= 1.25 * need.max() * 1.01 + speed + 1e-12  # the grid misses the kink


def test_left_out_rows_hold_for_every_step_within_the_acceleration_bound():
    rng = np.random.default_rng(11)
    m, r = 9, 60
    par = np.zeros(kernel.PAR_SIZE)
    a = 8e-4
    par[kernel.PAR_GAIN], par[kernel.PAR_DAMPING], par[kernel.PAR_XI] = 0.2, 1e-4, 0.05
    par[kernel.PAR_MAX_STEP], par[kernel.PAR_MAX_CHANGE] = 0.08, a
    par[kernel.PAR_ROOM_FULL] = kernel.braking_distance(0.08, a)
    par[kernel.PAR_LO], par[kernel.PAR_HI], par[kernel.PAR_BATTEN] = 493.0, 665.0, 475.0
    jp = rng.normal(size=(3, m))
    rows = rng.normal(size=(r, m)) * 3
    gap = rng.uniform(0.0, 30.0, r)
    loss = rng.uniform(0.0, 0.01, r)
    dl_prev = rng.uniform(-0.08, 0.08, m)
    out = dict(
        hess=np.empty((m, m)), grad=np.empty(m), lower=np.empty(m + r), upper=np.empty(m + r),
        want=np.empty(3), room=np.empty(2 * m), kept_rows=np.empty((r, m)),
        kept=np.empty(r, dtype=np.int64),
    )  # fmt: skip
    z3 = np.zeros(3)
    count = kernel.tick_problem(
        jp, z3, z3 + 1.0, z3, np.zeros((3, m)), z3, z3, False, np.full(m, 580.0), dl_prev,
        rows, gap, loss, par, *out.values(),
    )  # fmt: skip
    assert 0 < count < r
    dropped = np.setdiff1d(np.arange(r), out["kept"][:count])
    # the allowed closing of a row, from its definition (module docstring of vgt.motion.servo)
    rate = _share(min(0.08, np.abs(dl_prev).max() + a), a, 0.05) * gap - loss
    np.testing.assert_allclose(-out["lower"][m : m + count], rate[out["kept"][:count]])
    corners = dl_prev + a * rng.choice([-1.0, 1.0], size=(4000, m))  # steps at the box's corners
    assert np.all(-(corners @ rows[dropped].T) <= rate[dropped] + 1e-12)


def test_ten_modules_streamed_past_a_sphere_stay_clear():
    base = _scene()
    scene0 = replace(base, n_modules=10, paper=replace(base.paper, weights=0.01))
    _, targets = _circle(scene0, seconds=1.6)
    top = targets[np.argmax(targets[:, 1])]
    sphere = vgt.Sphere(top + np.array([-60.0, 0.0, -200.0]), 120.0)
    scene = replace(scene0, obstacles=(sphere,))
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, targets)
    _, clear = _judge(scene, scene.start_actuators, cmds, oracle=6)
    assert clear.min() <= scene.planner.clearance + 5.0  # the dampers were needed


def test_thirty_modules_streamed_past_two_spheres_stay_clear():
    # the long arm's rows lose most to their linearisation (second-order terms of its long
    # levers): without carrying each pair's loss into its next row this stream sinks to 4.95
    scene, targets = scene_of(30)
    servo = vgt.servo(scene, rate_hz=RATE)
    cmds = _stream(servo, targets)
    _, clear = _judge(scene, scene.start_actuators, cmds, oracle=3)
    assert clear.min() <= scene.planner.clearance + 5.0


def test_a_command_is_the_callers_to_keep():
    scene = _scene()
    servo = vgt.servo(scene, rate_hz=RATE)
    goal = _tip0(scene) + np.array([0.0, 50.0, 0.0])
    first = servo.step(goal)
    kept = first.actuators.copy()
    first.actuators[:] = 0.0  # the caller's array: the servo's state is not touched
    first.step[:] = 1.0
    second = servo.step(goal)
    assert np.abs(second.actuators - kept).max() <= scene.motion.max_velocity / RATE + 1e-12
    np.testing.assert_allclose(servo.actuators, second.actuators)


def test_random_scenes_every_command_judged():
    # seeded scenes with 1-5 obstacles of mixed shapes across the arm (physical_oracle's
    # witness scenes); the servo starts at the witness (clear by 2) and is streamed towards the
    # tip of another random configuration, then held there. Seed 4 slides fast between
    # obstacles whose rows turn as it goes (92 emergency steps of 1000 before the dampers'
    # braking share): every command keeps the acceleration limit
    for seed in range(6):
        rng = np.random.default_rng(1000 + seed)
        case = random_case(rng, n_modules=int(rng.integers(3, 7)))
        scene = case.scene
        g = scene.module
        other = rng.uniform(g.actuator_min, g.actuator_max, (scene.n_modules, 3))
        tip_a = vgt.fk(scene, case.witness).tip
        tip_b = vgt.fk(scene, other).tip
        s = np.linspace(0.0, 1.0, 500)[:, None]
        targets = np.vstack([tip_a + s * (tip_b - tip_a), np.repeat(tip_b[None], 500, axis=0)])
        servo = vgt.servo(scene, start=case.witness, rate_hz=RATE)
        cmds = _stream(servo, targets)
        _judge(scene, case.witness, cmds, oracle=4)
        assert cmds[-1].status in SERVO_STATUSES


def test_a_fast_slide_into_a_corner_keeps_the_acceleration_limit():
    """The end plate pressed against a wall and slid at top speed into a second one across
    its way, at the paper's limits (20 per s, 40 per s^2: 250 ticks to stop): the dampers
    brake the whole arm in time, every command's second difference within the acceleration
    limit (the per-row braking curves before needed an emergency step of 20 times it here)."""
    scene, targets = corner_scene()  # benchmarks/bench_servo.py
    cmds = _stream(vgt.servo(scene, rate_hz=RATE), targets)
    _, clear = _judge(scene, scene.start_actuators, cmds, oracle=6)
    vmax = scene.motion.max_velocity / RATE
    fast = np.array([np.abs(c.step).max() >= 0.95 * vmax for c in cmds])
    assert (fast & (clear <= scene.planner.clearance + 1.0)).any()  # at top speed on the wall
    assert clear.min() <= scene.planner.clearance + 0.6  # at the dampers' floor
    assert "blocked" in {c.status for c in cmds}  # the dampers held it back


@pytest.mark.parametrize("xi", [0.05, 0.5])
def test_the_braking_share_is_kept_by_braking_the_whole_arm(xi):
    """A row met at the dampers' share of its gap is met again on the next tick by the whole
    arm braking at the acceleration limit (every actuator scaled by 1 - a / s), by simulation
    of one row to rest from a braking tick's step on which the row binds."""
    a, m = 1.6e-4, 6
    rng = np.random.default_rng(5)
    par = np.zeros(kernel.PAR_SIZE)
    par[kernel.PAR_GAIN], par[kernel.PAR_DAMPING], par[kernel.PAR_XI] = 0.2, 1e-4, xi
    par[kernel.PAR_MAX_STEP], par[kernel.PAR_MAX_CHANGE] = 0.04, a
    par[kernel.PAR_ROOM_FULL] = kernel.braking_distance(0.04, a)
    par[kernel.PAR_LO], par[kernel.PAR_HI], par[kernel.PAR_BATTEN] = 0.0, 1e9, 475.0
    z3 = np.zeros(3)

    def rate(step, g, gap, pace):  # the row's allowed closing, from the kernel
        out = [np.empty((m, m)), np.empty(m), np.empty(m + 1), np.empty(m + 1), np.empty(3),
               np.empty(2 * m), np.empty((1, m)), np.empty(1, dtype=np.int64)]  # fmt: skip
        count = kernel.tick_problem(
            np.eye(3, m), z3, z3, z3, np.zeros((3, m)), z3, z3, False, np.full(m, 5e8), step,
            g[None], np.array([gap]), np.zeros(1), par, *out, False, pace,
        )  # fmt: skip
        return -out[2][m] if count else np.inf, out[2][:m], out[3][:m]

    for _ in range(20):
        prev = rng.uniform(-1.0, 1.0, m) * rng.uniform(0.05, 1.0) * 0.04
        g = rng.normal(size=m)
        g *= -np.sign(g @ prev)  # the row closes under the last step
        step = prev * (1.0 - a / np.abs(prev).max())  # a braking tick's step
        # the gap at which the row binds on it (the share at that tick's step bound)
        gap = -(g @ step) / kernel.braking_share(np.abs(step).max(), a, xi)
        allowed, _, _ = rate(prev, g, gap, -1)
        assert -(g @ step) == pytest.approx(allowed, rel=1e-9)
        while np.abs(step).max() > 0:
            gap -= -(g @ step)  # the row's own first-order world
            s = np.abs(step).max()
            brake = step * max(0.0, 1.0 - a / s)
            allowed, lo, hi = rate(step, g, gap, -1)
            assert np.all(brake >= lo - 1e-15) and np.all(brake <= hi + 1e-15)
            assert -(g @ brake) <= allowed * (1 + 1e-9) + 1e-15
            step = brake
        assert gap >= -1e-12


def test_step_from_is_a_differential_ik_step_with_the_scene_pairs():
    """``Servo.step_from`` (tracking's step): with a screen that reaches the sphere its margin
    is the oracle's clearance over the required one, without the sphere none; from rest the
    step lands on a target 3 away (the truss oracle's tip), within the velocity bound, and a
    second step from there gets closer still."""
    from tests.support.motion_scenes import detour_scene

    near = detour_scene()
    free = replace(near, obstacles=())
    q = near.start_actuators
    g = free.module
    target = vgt.fk(free, q).tip + np.array([3.0, 0.0, 0.0])
    steps = []
    for sc in (near, free):
        servo = vgt.servo(sc, start=q, rate_hz=1.0)
        steps.append(servo.step_from(q, target, None, 5.0 * g.batten))
    a, b = steps
    rad = near.planner.member_radius
    segs = solve_truss_chain(g.batten, g.longeron, g.joint_offset, q).members().segments
    oracle = float(segment_sdf_bruteforce(near.obstacles[0], segs, 1e9).min()) - rad
    assert a.margin == pytest.approx(oracle - near.planner.clearance, abs=1e-6)
    assert b.margin == np.inf
    assert np.abs(b.dq).max() <= free.motion.max_velocity + 1e-9
    tip1 = solve_truss_chain(g.batten, g.longeron, g.joint_offset, q + b.dq).nodes[-1]
    assert np.linalg.norm(tip1 - target) < 0.05
    again = servo.step_from(q + b.dq, target, None, 0.15 * g.batten)
    tip2 = solve_truss_chain(g.batten, g.longeron, g.joint_offset, q + b.dq + again.dq).nodes[-1]
    assert np.linalg.norm(tip2 - target) < 0.1 * np.linalg.norm(tip1 - target)
