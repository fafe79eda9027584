"""The servo's self-pair screen per sub-chain, judged by the truss oracle.

``vgt.kernels.self_clearance.pair_reach`` bounds ``sum_c w_c |g_c|`` for the
distance row ``g`` of every self pair from the modules between the pair's two
members; ``screened_rows`` measures a pair only where its distance is within
a floor plus that bound. Judged here: the bound against the distances of the
truss oracle (member lengths alone) and the tests' own segment distances
(``tests/support/self_oracle``), by central differences per actuator and by
finite motions within the rate limits; the measured set, distances and rows
against the same; and a curled 20-module servo run with the screen against
one that measures every self pair (``Servo._screen_self_pairs``).
"""

from __future__ import annotations

import numpy as np
import pytest

import vgt
from vgt.kernels import self_clearance as sk
from vgt.motion.servo import Servo
from vgt.planning.physical.compiled_model import chain_model
from vgt.truss import member_table

from tests.support.self_oracle import self_pair_distances
from tests.support.truss_oracle import solve_truss_chain
from tests.test_servo import _curl, _curled_scene, _oracle_self_clearance

RATE = 500.0


def _configurations(scene, rng, count: int):
    """Random actuators within the stroke, then a curl (its far modules near its base)."""
    g = scene.module
    out = [rng.uniform(g.actuator_min, g.actuator_max, (scene.n_modules, 3)) for _ in range(count)]
    curl = _curl(scene, 0.8)
    out.append(np.clip(curl + rng.uniform(-5.0, 5.0, curl.shape), g.actuator_min, g.actuator_max))
    return out


class _Oracle:
    """Every self pair's distance (segment axes) at any actuators, by the truss oracle.

    The oracle lists the members in its own order: each library member (``member_table``)
    is matched to the oracle member with the same two joints at the scene's start.
    """

    def __init__(self, scene):
        self.g = g = scene.module
        table = member_table(scene.n_modules, g.joint_offset > 0)
        self.module = np.asarray(table.module)
        pt = chain_model(scene).evaluate(scene.start_actuators.ravel(), 0.0, 0.0)
        lib = pt.points[np.asarray(table.ends)]  # (m, 2, 3)
        segs = self._segments(scene.start_actuators)
        assert len(segs) == len(lib)
        same = np.minimum(
            np.abs(lib[:, None] - segs[None]).max(axis=(2, 3)),
            np.abs(lib[:, None] - segs[None, :, ::-1]).max(axis=(2, 3)),
        )
        self.order = same.argmin(axis=1)
        assert same[np.arange(len(lib)), self.order].max() < 1e-6
        assert len(np.unique(self.order)) == len(lib)
        self.ends = np.arange(2 * len(self.module)).reshape(-1, 2)

    def _segments(self, act: np.ndarray) -> np.ndarray:
        g = self.g
        return solve_truss_chain(g.batten, g.longeron, g.joint_offset, act).members().segments

    def distances(self, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pairs (library member indices) and their axis distances."""
        segs = self._segments(act)[self.order]
        return self_pair_distances(segs.reshape(-1, 3), self.ends, self.module)

    def gradient(self, act: np.ndarray, eps: float = 1e-2) -> np.ndarray:
        """Central differences of every pair's distance, (pairs, 3n)."""
        x = act.ravel()
        cols = []
        for c in range(x.size):
            up, dn = x.copy(), x.copy()
            up[c] += eps
            dn[c] -= eps
            d_up = self.distances(up.reshape(act.shape))[1]
            cols.append((d_up - self.distances(dn.reshape(act.shape))[1]) / (2 * eps))
        return np.column_stack(cols)


def _point(scene, act):
    model = chain_model(scene)
    pt = model.evaluate(act.ravel(), 0.0, 0.0, derivatives=True)
    table = member_table(scene.n_modules, scene.module.joint_offset > 0)
    ends = np.ascontiguousarray(table.ends, dtype=np.int64)
    module = np.ascontiguousarray(table.module, dtype=np.int64)
    frames = (pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh, model.level, model.local)
    return pt, ends, module, frames


def _weights(rng, n: int):
    """Random weights, then each module's alone (the modules outside a pair's span count 0)."""
    out = [rng.uniform(0.0, 1.0, 3 * n), rng.exponential(1.0, 3 * n)]
    for k in range(n):
        w = np.zeros(3 * n)
        w[3 * k : 3 * k + 3] = rng.uniform(0.5, 1.0, 3)
        out.append(w)
    return out


@pytest.mark.parametrize("n", [5, 7])
def test_the_reach_bounds_every_pair_rate_of_the_truss_oracle(n):
    """``sum_c w_c |dd/dl_c|`` (central differences of the oracle's distances) never exceeds
    ``W(i, j)``, for random weights and for one module's weights alone (then 0 wherever the
    module is below both members or above both)."""
    scene = _curled_scene(n)
    rng = np.random.default_rng(40 + n)
    oracle = _Oracle(scene)
    worst = 0.0
    for act in _configurations(scene, rng, 2):
        pt, ends, module, frames = _point(scene, act)
        pairs, dist = oracle.distances(act)
        # the library's joints give the oracle's distances, member for member
        lib = self_pair_distances(pt.points, ends, module)
        np.testing.assert_array_equal(lib[0], pairs)
        np.testing.assert_allclose(lib[1], dist, atol=1e-6)
        grad = oracle.gradient(act)
        gi, gj = module[pairs[:, 0]] + 1, module[pairs[:, 1]] + 1
        for w in _weights(rng, n):
            reach = sk.pair_reach(pt.points, ends, module, w, *frames)
            assert reach.shape == (n + 1, n + 1)
            np.testing.assert_array_equal(reach, reach.T)
            bound = reach[gi, gj]
            rate = np.abs(grad) @ w
            assert np.all(rate <= bound * (1 + 1e-6) + 1e-5), (rate - bound).max()
            worst = max(worst, float((rate / np.maximum(bound, 1e-300))[bound > 0].max()))
            if np.count_nonzero(w) == 3:  # one module k: 0 unless i <= k <= j
                k = np.flatnonzero(w)[0] // 3
                outside = (k < module[pairs[:, 0]]) | (k > module[pairs[:, 1]])
                assert np.all(bound[outside] == 0.0)
                assert np.abs(rate[outside]).max() < 1e-5
    assert worst > 0.05  # the bound is not vacuous: some pair comes within 20x of it


def test_a_motion_within_the_rate_limits_changes_no_pair_by_more_than_the_reach():
    """Steps at the servo's rate limit (one tick and ten ticks of ``vmax / rate``, random
    signs and the all-one-sign corners): the oracle's change of every pair's distance is
    within ``W`` of the step's per-actuator size (up to its second-order terms)."""
    scene = _curled_scene(7)
    n = scene.n_modules
    rng = np.random.default_rng(3)
    oracle = _Oracle(scene)
    g, lim = scene.module, scene.motion
    for act in _configurations(scene, rng, 2):
        pt, ends, module, frames = _point(scene, act)
        pairs, dist = oracle.distances(act)
        gi, gj = module[pairs[:, 0]] + 1, module[pairs[:, 1]] + 1
        for ticks in (1, 10):
            size = ticks * lim.max_velocity / RATE
            reach = sk.pair_reach(pt.points, ends, module, np.full(3 * n, size), *frames)[gi, gj]
            for k in range(8):
                sign = rng.choice([-1.0, 1.0], 3 * n) if k > 1 else np.full(3 * n, 1 - 2.0 * k)
                step = sign * size * (rng.uniform(0.5, 1.0, 3 * n) if k > 4 else 1.0)
                moved = np.clip(act.ravel() + step, g.actuator_min, g.actuator_max)
                change = np.abs(oracle.distances(moved.reshape(n, 3))[1] - dist)
                # second order: the levers turn by at most size / (batten / 2) per unit lever
                slack = 1e-6 + 10.0 * (n * size) ** 2 / g.batten
                assert np.all(change <= reach + slack), (change - reach).max()


def test_the_screened_pairs_are_the_oracle_pairs_within_the_reach_with_their_rates():
    """``screened_rows``: exactly the oracle's pairs within ``floor + W(i, j)`` (weights 0:
    within ``floor``), their surface distances, and rows that are the central differences
    of the oracle's distances."""
    scene = _curled_scene(7)
    n, rad = scene.n_modules, 5.0
    rng = np.random.default_rng(11)
    oracle = _Oracle(scene)
    for act in _configurations(scene, rng, 1):
        pt, ends, module, frames = _point(scene, act)
        pairs, dist = oracle.distances(act)
        surface = dist - 2 * rad
        grad = oracle.gradient(act)
        gi, gj = module[pairs[:, 0]] + 1, module[pairs[:, 1]] + 1
        cases = ((np.zeros(3 * n), np.quantile(surface, 0.05)),
                 (rng.uniform(0.0, 5.0, 3 * n), surface.min() + 1.0))  # fmt: skip
        for w, floor in cases:
            reach = sk.pair_reach(pt.points, ends, module, w, *frames)[gi, gj]
            got, gd, rows = sk.screened_rows(pt.points, ends, module, rad, floor, w, *frames)
            margin = surface - (floor + reach)  # the library's joints agree to 1e-9
            inside, outside = margin < -1e-6, margin > 1e-6
            assert 0 < inside.sum() < 0.5 * len(pairs)
            key = pairs[:, 0] * 10**6 + pairs[:, 1]
            at = np.searchsorted(key, got[:, 0] * 10**6 + got[:, 1])  # oracle pairs are sorted
            np.testing.assert_array_equal(pairs[at], got)
            assert len(np.unique(at)) == len(at)
            assert not outside[at].any()
            assert np.isin(np.flatnonzero(inside), at).all()
            np.testing.assert_allclose(gd, surface[at], atol=1e-6)
            # rows: the oracle's rates (these configurations have no tied closest points)
            fd = grad[at]
            lever = np.abs(fd).sum(axis=1).max()
            near = np.abs(rows - fd).max(axis=1)
            assert near.max() < 1e-6 * lever, near.max() / lever


def test_bad_weights_are_refused():
    scene = _curled_scene(3)
    act = scene.start_actuators
    pt, ends, module, frames = _point(scene, act)
    with pytest.raises(ValueError, match="weights"):
        sk.pair_reach(pt.points, ends, module, np.zeros(5), *frames)
    with pytest.raises(ValueError, match="weights"):
        sk.screened_rows(pt.points, ends, module, 5.0, 1.0, np.full(9, -1.0), *frames)


def _run(scene, start, targets, screen: bool):
    """The commands of a stream, and how many self pairs each tick measured."""
    servo = Servo(scene, start=start, rate_hz=RATE)
    servo._screen_self_pairs = screen
    counts, cmds = [], []
    for p in targets:
        if screen or not counts:
            counts.append(len(servo._self_rows(servo._pt)[1]))  # what this tick measures
        cmds.append(servo.step(p))
    return cmds, np.array(counts)


def test_a_curled_20_module_servo_screened_gives_the_commands_of_every_pair_measured():
    """Twenty modules curled back to their base, the tip pulled through it: with the screen
    the commands are bit for bit those of a servo that measures every self pair, every
    command keeps the self-clearance (the tests' own distances; the nearest rebuilt by the
    truss oracle) and the dampers held the arm; the screened run measured a few pairs where
    the other measured all of them."""
    sc = _curled_scene(20)
    start = _curl(sc, 0.70)
    need = sc.planner.required_self_clearance
    assert 50.0 < _oracle_self_clearance(sc, start) < 200.0
    tip0 = vgt.fk(sc, start).tip
    targets = tip0 + np.linspace(0.0, 1.0, 120)[:, None] * np.array([300.0, 0.0, 0.0])
    screened, few = _run(sc, start, targets, True)
    every, all_pairs = _run(sc, start, targets, False)
    act = np.array([c.actuators for c in screened])
    np.testing.assert_array_equal(act, np.array([c.actuators for c in every]))
    assert [c.status for c in screened] == [c.status for c in every]
    assert all(c.acceleration_kept for c in screened)
    lo, hi = sc.module.stroke
    assert act.min() >= lo and act.max() <= hi
    own = np.array([_oracle_self_clearance(sc, a) for a in act])
    assert own.min() >= need - 1e-9, own.min()
    for k in np.argsort(own)[:2]:
        assert _oracle_self_clearance(sc, act[k], truss=True) >= need - 1e-9
    assert own.min() < need + 5.0  # the arm came down onto itself: the dampers held it
    assert few.max() > 0  # the screen measured the pairs near contact
    assert few.max() < 0.01 * all_pairs[0]


def test_a_row_beyond_the_screen_weights_never_binds():
    """Rows whose gap is at least ``sum_c w_c |g_c|`` (``servo.screen_weights``) are left out
    by ``tick_problem`` at every pace, and every step of the emergency's box (the speed cap,
    its corners sampled) keeps them; a row at the floor is kept."""
    from vgt.kernels import servo as kernel

    rng = np.random.default_rng(5)
    m, r, a, cap = 12, 80, 8e-4, 0.08
    par = np.zeros(kernel.PAR_SIZE)
    par[kernel.PAR_GAIN], par[kernel.PAR_DAMPING], par[kernel.PAR_XI] = 0.2, 1e-4, 0.05
    par[kernel.PAR_MAX_STEP], par[kernel.PAR_MAX_CHANGE] = cap, a
    par[kernel.PAR_ROOM_FULL] = kernel.braking_distance(cap, a)
    par[kernel.PAR_LO], par[kernel.PAR_HI], par[kernel.PAR_BATTEN] = 493.0, 665.0, 475.0
    z3 = np.zeros(3)
    for scale in (0.0, 0.01, 1.0):  # at rest, slow, up to full speed
        dl_prev = rng.uniform(-cap, cap, m) * scale
        w = np.empty(m)
        kernel.screen_weights(dl_prev, par, w)
        rows = rng.normal(size=(r, m)) * rng.uniform(0.1, 5.0, (r, 1))
        gap = (np.abs(rows) @ w) * rng.uniform(1.0, 3.0, r)  # at or beyond the screen
        gap[:5] = 0.0  # ... but these at the floor
        for pace in (1, 0, -1):
            out = [np.empty((m, m)), np.empty(m), np.empty(m + r), np.empty(m + r), np.empty(3),
                   np.empty(2 * m), np.empty((r, m)), np.empty(r, dtype=np.int64)]  # fmt: skip
            count = kernel.tick_problem(
                np.ones((3, m)), z3, z3 + 1.0, z3, np.zeros((3, m)), z3, z3, False,
                np.full(m, 580.0), dl_prev, rows, gap, np.zeros(r), par, *out, False, pace,
            )  # fmt: skip
            assert set(out[7][:count].tolist()) <= set(range(5))
            if pace == 1:
                assert count > 0
        share = kernel.braking_share(min(cap, np.abs(dl_prev).max() + a), a, 0.05)
        box = cap * rng.choice([-1.0, 1.0], size=(4000, m))
        assert np.all(-(box @ rows[5:].T) <= share * gap[5:] + 1e-12)


@pytest.mark.parametrize("m", [60, 90])
def test_the_qp_on_the_warm_starts_bounds_is_the_whole_qps_minimiser(m):
    """``solve_step_qp`` from a warm start with many bounds active (its free-variable solve,
    checked by the KKT signs): the minimiser of the Goldfarb-Idnani kernel on the whole
    problem, with multipliers that satisfy the KKT conditions, from the exact active set, a
    perturbed one (signs flipped, bounds dropped and added) and a wrong one."""
    from vgt.motion import servo_qp

    rng = np.random.default_rng(m)
    took = 0
    for _ in range(12):
        r = int(rng.integers(0, 8))
        jac = rng.normal(size=(6, m))
        hess = jac.T @ jac + 1e-4 * np.eye(m)
        grad = jac.T @ rng.normal(size=6) * 5.0
        centre = rng.uniform(-0.04, 0.04, m)
        rows = rng.normal(size=(r, m))
        # rows the box's centre meets by a little (they may bind)
        lower = np.concatenate([centre - 8e-4, rows @ centre - np.abs(rng.normal(size=r)) * 2e-3])
        upper = np.concatenate([centre + 8e-4, np.full(r, 1e30)])
        ok0, x0, _ = servo_qp.solve_step_qp_dual(hess, grad, lower, upper, rows, np.zeros(m + r))
        assert ok0
        exact = np.where(
            np.isclose(x0, upper[:m]), 1.0, np.where(np.isclose(x0, lower[:m]), -1.0, 0)
        )
        flipped = exact.copy()
        pick = rng.choice(m, 6, replace=False)
        flipped[pick[:3]] *= -1.0
        flipped[pick[3:]] = rng.choice([-1.0, 0.0, 1.0], 3)
        for start in (exact, flipped, -exact):
            duals = np.concatenate([start, np.zeros(r)])
            took += servo_qp._on_guessed_bounds(hess, grad, lower, upper, rows, duals) is not None
            ok, x, lam = servo_qp.solve_step_qp(hess, grad, lower, upper, rows, duals)
            assert ok
            np.testing.assert_allclose(x, x0, atol=1e-9)
            assert np.all(x >= lower[:m] - 1e-9) and np.all(x <= upper[:m] + 1e-9)  # DAQP tol
            assert np.all(rows @ x >= lower[m:] - 1e-9)
            # KKT: stationarity, and each multiplier's sign on its bound
            np.testing.assert_allclose(hess @ x - grad + lam[:m] + rows.T @ lam[m:], 0, atol=1e-8)
            assert np.all(lam[:m][x < upper[:m] - 1e-9] <= 1e-9)
            assert np.all(lam[:m][x > lower[:m] + 1e-9] >= -1e-9)
            assert np.all(lam[m:] <= 1e-9)
    assert took >= 12  # the free-variable solve answered the exact starts at least
