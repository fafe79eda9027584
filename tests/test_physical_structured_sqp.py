"""Pieces of the structured SQP against independent references.

The elastic QP step, solved by the dual active-set kernel
(``vgt.kernels.dual_qp``) and PIQP called directly, is compared with the
same QP written out here from its docstring and solved through qpsolvers
(DAQP, PIQP); the convexified Hessian with the documented sequence of
candidates, judged by numpy's Cholesky; the blocked-target proof, which
screens obstacles by bounding spheres, with every obstacle measured by the
test oracle's own signed distances.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from vgt.kernels import sqp_terms
from vgt.planning.physical.bounds import target_blocked
from vgt.planning.physical.structured_sqp import ELASTIC_PENALTY, SMALL_QP, _qp
from vgt.scene import PlannerOptions, Scene

from tests.support.physical_oracle import point_sdf, random_rotation
from tests.support.stepwise_sqp import convexify


def _random_qp(rng, nv: int, m_eq: int, m_in: int):
    """A positive definite ``h`` and random rows; scaled actuators ``y`` and a trust radius."""
    a = rng.normal(size=(nv, nv))
    h = a @ a.T / nv + rng.uniform(0.01, 1.0) * np.eye(nv)
    g = rng.normal(scale=rng.choice([0.01, 1.0, 100.0]), size=nv)
    j_eq = rng.normal(size=(m_eq, nv))
    c_eq = rng.normal(scale=0.1, size=m_eq)
    j_in = rng.normal(size=(m_in, nv))
    c_in = rng.normal(scale=0.2, size=m_in)  # some rows violated: the slack is needed
    y = rng.uniform(0.0, 1.0, nv)
    y[rng.uniform(size=nv) < 0.2] = 0.0  # some variables on a bound
    radius = rng.uniform(0.05, 0.6)
    return h, g, j_eq, c_eq, j_in, c_in, y, radius


def _qpsolvers_step(h, g, j_eq, c_eq, j_in, c_in, y, radius, solver=None, whole=False):
    """The elastic QP of ``_qp``'s docstring, built here and solved through qpsolvers.

    ``solver`` defaults to the one ``_qp`` documents for the size; ``whole``:
    the solution with its slacks ``(d, s, p, q)``, not only ``d``.

    Variables ``(d, s, p, q)``: ``J_in d + s >= -c_in``, ``J_eq d + p - q = -c_eq``,
    ``s, p, q >= 0`` at ``ELASTIC_PENALTY`` per unit and unit curvature, ``d``
    in the trust box ``[max(-y, -radius), min(1 - y, radius)]``.
    """
    lo, hi = np.maximum(-y, -radius), np.minimum(1.0 - y, radius)
    nv, m_eq, m_in = len(g), len(c_eq), len(c_in)
    ns = (1 if m_in else 0) + 2 * m_eq
    nt = nv + ns
    P = np.zeros((nt, nt))
    P[:nv, :nv] = h
    P[nv:, nv:] = np.eye(ns)
    q = np.concatenate([g, ELASTIC_PENALTY * np.ones(ns)])
    G = hv = A = b = None
    if m_in:
        G = np.hstack([-j_in, -np.ones((m_in, 1)), np.zeros((m_in, 2 * m_eq))])
        hv = c_in
    if m_eq:
        A = np.hstack([j_eq, np.zeros((m_eq, nt - nv - 2 * m_eq)), np.eye(m_eq), -np.eye(m_eq)])
        b = -c_eq
    lb = np.concatenate([lo, np.zeros(ns)])
    ub = np.concatenate([hi, 1e6 * np.ones(ns)])
    if solver is None:
        solver = "daqp" if nv <= SMALL_QP else "piqp"
    sol = qpsolvers.solve_problem(qpsolvers.Problem(P, q, G, hv, A, b, lb, ub), solver=solver)
    lam_eq = -sol.y if m_eq else np.zeros(0)
    lam_in = sol.z if m_in else np.zeros(0)
    return (sol.x if whole else sol.x[:nv]), lam_eq, lam_in


@pytest.mark.parametrize(
    "nv, m_eq, m_in",
    [(9, 3, 0), (15, 3, 12), (15, 0, 30), (15, 0, 0), (45, 3, 40), (60, 3, 35), (60, 0, 7)],
)
def test_direct_qp_step_is_the_qpsolvers_step(nv, m_eq, m_in):
    rng = np.random.default_rng([nv, m_eq, m_in])
    for _ in range(8):
        args = _random_qp(rng, nv, m_eq, m_in)
        got = _qp(*args)
        ref = _qpsolvers_step(*args)
        assert got is not None
        # two solvers (the kernel, DAQP): both meet the KKT conditions to 1e-10 of the
        # data's scale (the slacks' cost is 1e6), their steps differ by up to 1.5e-10
        for a, b in zip(got, ref, strict=True):
            assert a.shape == b.shape
            np.testing.assert_allclose(
                a, b, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(b).max(initial=0.0))
            )


def test_inequality_multipliers_sum_past_elastic_active_only_with_the_slack_active():
    # what sqp_terms.ELASTIC_ACTIVE relies on, from the QP solved through qpsolvers: the
    # shared slack's optimality makes the inequality multipliers sum to ELASTIC_PENALTY + s
    # where the slack s is positive, and to at most ELASTIC_PENALTY where it is zero
    rng = np.random.default_rng(41)
    seen = {"active": 0, "inactive": 0}
    for _ in range(40):
        nv, m_in = int(rng.integers(6, 19)), int(rng.integers(1, 12))
        h, g, j_eq, c_eq, j_in, c_in, y, radius = _random_qp(rng, nv, 3, m_in)
        c_in = c_in * rng.choice([0.01, 1.0, 10.0])  # from easily met to far out of the box
        x, _, lam_in = _qpsolvers_step(h, g, j_eq, c_eq, j_in, c_in, y, radius, "piqp", True)
        slack, total = x[nv], float(lam_in.sum())
        if slack > 1e-7:
            seen["active"] += 1
            assert total >= sqp_terms.ELASTIC_ACTIVE
            assert total == pytest.approx(ELASTIC_PENALTY + slack, rel=1e-6)
        elif slack < 1e-12:
            seen["inactive"] += 1
            assert total <= ELASTIC_PENALTY * (1 + 1e-6)
    assert min(seen.values()) >= 5  # both cases exercised


def test_qp_row_values_meet_the_violated_rows_the_step_cannot_change():
    rng = np.random.default_rng(8)
    for m in (0, 1, 6, 20):
        j_in = rng.normal(size=(m, 12))
        j_in[rng.uniform(size=m) < 0.4] = 0.0  # rows that do not depend on the step
        j_in[rng.uniform(size=m) < 0.2, 3] = 0.0  # one zero entry is not a zero row
        c_in = rng.normal(size=m)
        c_in[:2] = [0.0, -0.0][: min(2, m)]  # on the bound: not violated
        before = c_in.copy()
        got = sqp_terms.qp_row_values(j_in, c_in)
        unchangeable = (c_in < 0) & np.all(j_in == 0.0, axis=1)
        np.testing.assert_array_equal(got, np.where(unchangeable, 1.0, c_in))
        np.testing.assert_array_equal(c_in, before)  # a copy


@pytest.mark.parametrize("hard", [False, True])
def test_hessian_weights_leave_out_the_rows_of_an_active_slack(hard):
    # below ELASTIC_ACTIVE the pairs weigh -lambda / L and the hard normal row mu_n -
    # lambda n_goal; from it on, neither (the tip rows' weights are the same either way)
    rng = np.random.default_rng(3)
    nv, r, length = 12, 5, 475.0
    pairs = np.column_stack([rng.integers(0, 3, r), rng.permutation(40)[:r]])
    j_in = rng.normal(size=(r + hard, nv))
    g, j_eq = rng.normal(size=nv), rng.normal(size=(3, nv))
    mu_t, mu_n, ng = rng.normal(size=3), rng.normal(size=3), np.array([0.0, 0.6, 0.8])
    lam_eq = rng.normal(size=3)
    for total in (0.5 * sqp_terms.ELASTIC_ACTIVE, sqp_terms.ELASTIC_ACTIVE, ELASTIC_PENALTY):
        lam_in = rng.uniform(0.0, 1.0, r + hard)
        lam_in *= total / lam_in.sum()
        lam_in[-1] += total - lam_in.sum()  # summed exactly to the total
        tip_w, normal_w, weights = sqp_terms.hessian_weights(
            g, j_eq, j_in, mu_t, mu_n, lam_eq, pairs, lam_in, pairs, length, hard, ng
        )
        ref_tip = sqp_terms.hessian_weights(
            g, j_eq, j_in, mu_t, mu_n, lam_eq, pairs, np.zeros(r + hard), pairs, length, hard, ng
        )[0]
        np.testing.assert_array_equal(tip_w, ref_tip)
        if total >= sqp_terms.ELASTIC_ACTIVE:
            np.testing.assert_array_equal(weights, np.zeros(r))
            np.testing.assert_array_equal(normal_w, mu_n)
        else:
            np.testing.assert_allclose(weights, -lam_in[:r] / length, rtol=1e-15)
            want_n = mu_n - lam_in[-1] * ng if hard else mu_n
            np.testing.assert_allclose(normal_w, want_n, rtol=1e-15)


def _candidates(h, rows):
    """The documented sequence: ``h``, then ``h + 10^k scale A^T A`` (k = 0..5)."""
    scale = max(1.0, float(np.abs(np.diag(h)).max()))
    out = [h]
    if len(rows):
        out += [h + (10.0**k) * scale * (rows.T @ rows) for k in range(6)]
    return out, scale


def _factorises(m) -> bool:
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        return False
    return True


def _indefinite(rng, n: int, rows: np.ndarray) -> np.ndarray:
    """A symmetric matrix: random, or positive definite off the rows' span and not along it."""
    a = rng.normal(size=(n, n))
    if len(rows) and rng.uniform() < 0.6:  # Finsler's case: some rho A^T A fixes it
        pd = a @ a.T / n + 0.1 * np.eye(n)
        return pd - 10.0 ** rng.uniform(-1.0, 2.0) * (rows.T @ rows)
    shift = rng.choice([-3.0, -0.3, 0.0, 0.5]) * n
    return 0.5 * (a + a.T) * rng.choice([1e-3, 1.0, 1e3]) + shift * np.eye(n)


@pytest.mark.parametrize("n_rows", [0, 3, 8])
def test_convexify_returns_the_first_candidate_that_factorises(n_rows):
    rng = np.random.default_rng(n_rows)
    n = 15
    firsts = set()
    for _ in range(60):
        rows = rng.normal(size=(n_rows, n)) * 10.0 ** rng.uniform(-3.0, 0.0)
        h = _indefinite(rng, n, rows)
        out = convexify(h, rows)
        assert _factorises(out)
        cands, scale = _candidates(h, rows)
        ok = [k for k, c in enumerate(cands) if _factorises(c)]
        firsts.add(ok[0] if ok else None)
        if ok:  # no identity shift: the first candidate that factorises (to rounding)
            want = cands[ok[0]]
            np.testing.assert_allclose(out, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
            continue
        # otherwise the last candidate plus tau I, tau = 1e-8 scale 10^j, the first that works
        diff = out - cands[-1]
        tau = float(np.mean(np.diag(diff)))
        size = max(1.0, tau, float(np.abs(cands[-1]).max()))
        np.testing.assert_allclose(diff, tau * np.eye(n), atol=1e-13 * size)
        j = round(np.log10(tau / (1e-8 * scale)))
        assert np.isclose(tau, 1e-8 * scale * 10.0**j)
        if j > 0:
            assert not _factorises(cands[-1] + 0.1 * tau * np.eye(n))
    # every branch taken: h itself, (with rows) several rho, and the identity shift
    assert {0, None} <= firsts and (not n_rows or len(firsts) >= 4)


def _blocked_by_every_obstacle(scene, target):
    """Index of the first obstacle deeper at ``target`` than the end plate allows, or None."""
    reach = scene.module.batten / np.sqrt(3.0)
    need = scene.planner.clearance + scene.planner.member_radius
    for k, ob in enumerate(scene.obstacles):
        if float(point_sdf(ob, target)) < need - reach:
            return k
    return None


def _big_obstacle_scene(rng):
    """Three to six large random obstacles (several battens across) and random clearances."""
    import vgt

    base = vgt.paper_example().module
    obstacles = []
    for _ in range(int(rng.integers(3, 7))):
        centre = rng.normal(scale=800.0, size=3)
        size = rng.uniform(150.0, 700.0)
        kind = rng.choice(["sphere", "capsule", "box"])
        if kind == "sphere":
            obstacles.append(vgt.Sphere(centre, size))
        elif kind == "capsule":
            axis = rng.normal(size=3) * size / np.sqrt(3.0)
            obstacles.append(vgt.Capsule(centre - axis, centre + axis, size))
        else:
            obstacles.append(vgt.Box(centre, size * rng.uniform(0.4, 1.0, 3), random_rotation(rng)))
    planner = PlannerOptions(
        clearance=float(rng.uniform(0.0, 30.0)), member_radius=float(rng.uniform(0.0, 15.0))
    )
    return Scene(base, 5, planner=planner, obstacles=tuple(obstacles))


def test_blocked_target_screen_agrees_with_every_obstacle_measured():
    # the numpy distances of the obstacles the bounding-sphere screen keeps, against every
    # obstacle measured by the oracle's own signed distance
    rng = np.random.default_rng(11)
    counts = {"blocked": 0, "free": 0}
    for _ in range(30):
        scene = _big_obstacle_scene(rng)
        for ob in scene.obstacles:
            centre = ob.center if hasattr(ob, "center") else 0.5 * (ob.a + ob.b)
            for spread in (0.0, 100.0, 300.0, 1000.0):
                target = centre + rng.normal(scale=spread, size=3)
                want = _blocked_by_every_obstacle(scene, target)
                got = target_blocked(scene, target)
                if want is not None:  # refused (the end-plate proof may name another obstacle)
                    assert got is not None
                    assert f"inside obstacle {want} " in got or "end plate" in got
                else:  # only the end-plate proof (tests/test_plate_proofs.py) may add a refusal
                    assert got is None or "end plate" in got
                counts["free" if want is None else "blocked"] += 1
    assert min(counts.values()) > 50  # both answers exercised


def test_qp_step_falls_back_to_piqp_when_the_dual_method_fails(monkeypatch):
    from vgt.kernels import dual_qp

    def refuse(G, a, ct, b, meq):
        return dual_qp.INFEASIBLE, np.zeros(len(a)), np.zeros(len(b))

    rng = np.random.default_rng(5)
    for nv, m_eq, m_in in [(15, 3, 12), (30, 0, 9), (SMALL_QP, 3, 4)]:
        args = _random_qp(rng, nv, m_eq, m_in)
        with monkeypatch.context() as m:
            m.setattr(dual_qp, "solve_qp", refuse)
            got = _qp(*args)
        assert got is not None
        ref = _qpsolvers_step(*args, solver="piqp")
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(
                a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max(initial=0.0))
            )


def test_qp_step_is_none_when_piqp_does_not_report_solved(monkeypatch):
    import piqp

    class CappedSolver(piqp.DenseSolver):
        """PIQP allowed one interior-point iteration: it stops with MAX_ITER_REACHED."""

        def solve(self):
            self.settings.max_iter = 1
            return super().solve()

    rng = np.random.default_rng(6)
    args = _random_qp(rng, SMALL_QP + 5, 3, 20)
    assert _qp(*args) is not None
    monkeypatch.setattr(piqp, "DenseSolver", CappedSolver)
    assert _qp(*args) is None


@pytest.mark.parametrize("n_bound", [1, 4, 9])
def test_convexify_keeps_the_step_off_the_bounds(n_bound):
    """Curvature negative only along variables on a bound: no identity shift, the same step.

    ``h`` is definite on the null space of the tip rows and the bound variables'
    unit rows, not on the tip rows' alone. The equality QP with the bound
    variables held (``A d = -c``, ``d_B = 0``) has the same solution with the
    convexified Hessian as with ``h`` itself, solved here on ``h`` by a null-space
    basis (scipy) - the step an identity shift would damp.
    """
    from scipy.linalg import null_space

    rng = np.random.default_rng(n_bound)
    n = 15
    for _ in range(20):
        rows = rng.normal(size=(3, n))
        y = rng.uniform(0.1, 0.9, size=n)
        bound = rng.choice(n, size=n_bound, replace=False)
        y[bound] = rng.choice([0.0, 1.0], size=n_bound)
        e = np.zeros((n_bound, n))
        e[np.arange(n_bound), bound] = 1.0
        held = np.vstack([rows, e])
        z = null_space(held)
        a = rng.normal(size=(n, n))
        h = a @ a.T / n + 0.1 * np.eye(n) - 50.0 * (e.T @ e)  # negative along the bounds
        assert np.linalg.eigvalsh(z.T @ h @ z).min() > 0
        assert np.linalg.eigvalsh(null_space(rows).T @ h @ null_space(rows)).min() < 0
        out = convexify(h, rows, y)
        assert _factorises(out)
        g, c = rng.normal(size=n), np.concatenate([rng.normal(size=3), np.zeros(n_bound)])
        # the held QP's solution on h: d = d0 + Z w, d0 the least-norm particular solution
        d0 = np.linalg.lstsq(held, -c, rcond=None)[0]
        w = np.linalg.solve(z.T @ h @ z, -z.T @ (g + h @ d0))
        want = d0 + z @ w
        kkt = np.block([[out, held.T], [held, np.zeros((len(held), len(held)))]])
        got = np.linalg.solve(kkt, np.concatenate([-g, -c]))[:n]
        np.testing.assert_allclose(got, want, atol=1e-8 * max(1.0, np.abs(want).max()))
        # without the bound information the Hessian takes an identity shift (another step)
        shifted = convexify(h, rows)
        kkt[:n, :n] = shifted
        other = np.linalg.solve(kkt, np.concatenate([-g, -c]))[:n]
        assert np.abs(other - want).max() > 1e-6 * max(1.0, np.abs(want).max())
