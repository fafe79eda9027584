"""The Riccati interior point (vgt.kernels.riccati) and the lifted QP it writes (ocp_qp).

Oracles: PIQP's dense solver on the same QP written out in full (the random
optimal-control QPs), and on the condensed QP of the structured SQP (the
lifted QPs of real plans); for whole plans, the condensed planner and the
truss oracle.
"""

from __future__ import annotations

import functools

import numpy as np
import piqp
import pytest

import vgt
from vgt.kernels import lifted, riccati, sqp_terms
from vgt.planning.physical import lifted_qp
from vgt.planning.physical import structured_sqp as Q
from vgt.planning.physical.compiled_model import CompiledChainModel
from vgt.scene import Scene

from benchmarks.bench_physical_speed import mixed_cases, sphere_cases
from tests.support.physical_oracle import independent_check


@functools.lru_cache(maxsize=2)
def _long_chain_cases(n: int, count: int):
    """``count`` seeded ``n``-module scenes (built once: their witness search is slow)."""
    return sphere_cases(n, count)


def _random_ocp(rng, horizon: int):
    """A random OCP (per-stage dicts) with indefinite stage Hessians, boxes, rows and soft rows."""
    stages = []
    for k in range(horizon + 1):
        nx, nu = (0 if k == 0 else 3), (2 if k < horizon else 0)
        m = rng.normal(size=(nx + nu, nx + nu))
        h = 0.1 * m @ m.T
        h[:nx, :nx] = 0.0  # no state curvature: the stage Hessian is indefinite
        h[nx:, nx:] += np.eye(nu)
        ng = 2
        st = {"nx": nx, "nu": nu, "H": h, "q": rng.normal(size=nx), "r": rng.normal(size=nu),
              "C": rng.normal(size=(ng, nx)), "D": rng.normal(size=(ng, nu)),
              "lg": -0.3 * np.ones(ng), "ug": np.zeros(ng), "mask": np.zeros(ng),
              "soft": []}  # fmt: skip
        if k < horizon:
            st["A"], st["B"] = rng.normal(size=(3, nx)), rng.normal(size=(3, nu))
        if k == horizon:  # two soft equality rows, as the planner's tip rows
            st["lg"], st["ug"], st["mask"] = (
                np.array([0.2, -0.1]),
                np.array([0.2, -0.1]),
                np.ones(2),
            )
            st["soft"] = [0, 1]
        stages.append(st)
    return stages


def _pack(stages, lo: float, hi: float, slack_cost: float):
    """:func:`riccati.solve_ocp`'s arguments for per-stage dicts (boxes ``lo <= u <= hi``)."""
    n1 = len(stages)
    dims = np.zeros((6, n1), dtype=np.int64)
    for k, st in enumerate(stages):
        dims[:, k] = (st["nx"], st["nu"], 0, st["nu"], len(st["lg"]), len(st["soft"]))
    off = riccati.block_offsets(dims[0], dims[1], dims[2], dims[4], dims[5])
    tot = off[n1]
    dyn, vec_b, cost, lin = (np.zeros(tot[c]) for c in range(4))
    rows, lo_g, hi_g, mask = np.zeros(tot[4]), np.zeros(tot[5]), np.zeros(tot[5]), np.zeros(tot[5])
    soft = np.zeros((3, tot[7]))
    for k, st in enumerate(stages):
        nx = st["nx"]
        if "A" in st:
            ab = np.hstack((st["A"], st["B"]))
            dyn[off[k, 0] : off[k + 1, 0]] = ab.ravel(order="F")
        h = st["H"]
        blocks = (h[:nx, :nx], h[nx:, :nx], h[nx:, nx:])  # Q, S, R
        cost[off[k, 2] : off[k + 1, 2]] = np.concatenate([b.ravel(order="F") for b in blocks])
        lin[off[k, 3] : off[k + 1, 3]] = np.concatenate((st["q"], st["r"]))
        cd = np.hstack((st["C"].ravel(order="F"), st["D"].ravel(order="F")))
        rows[off[k, 4] : off[k + 1, 4]] = cd
        sl = slice(off[k, 5], off[k + 1, 5])
        lo_g[sl], hi_g[sl], mask[sl] = st["lg"], st["ug"], st["mask"]
        for j, i in enumerate(st["soft"]):
            soft[:, off[k, 7] + j] = (i, slack_cost, slack_cost)
    nu_tot = int(dims[1].sum())
    box_u = np.vstack((np.full(nu_tot, lo), np.full(nu_tot, hi)))
    return dims, dyn, vec_b, cost, lin, rows, lo_g, hi_g, mask, box_u, np.zeros((3, 0)), soft


def _full_qp_by_piqp(stages, lo: float, hi: float, slack_cost: float):
    """The same OCP written out (``u_0, x_1, u_1, ..., x_N``, then the slacks), solved by PIQP."""
    sizes = [st["nx"] + st["nu"] for st in stages]
    start = np.concatenate(([0], np.cumsum(sizes)))
    nw = int(start[-1])
    soft_rows = [(k, i) for k, st in enumerate(stages) for i in st["soft"]]
    nt = nw + 2 * len(soft_rows)
    P, c = np.zeros((nt, nt)), np.zeros(nt)
    lb, ub = np.full(nt, -np.inf), np.full(nt, np.inf)
    a_rows, b_rows, g_rows, h_rows = [], [], [], []
    for k, st in enumerate(stages):
        nx, nu, s0 = st["nx"], st["nu"], start[k]
        P[s0 : s0 + nx + nu, s0 : s0 + nx + nu] += st["H"]
        c[s0 : s0 + nx], c[s0 + nx : s0 + nx + nu] = st["q"], st["r"]
        lb[s0 + nx : s0 + nx + nu], ub[s0 + nx : s0 + nx + nu] = lo, hi
        if "A" in st:
            row = np.zeros((3, nt))
            row[:, s0 : s0 + nx], row[:, s0 + nx : s0 + nx + nu] = st["A"], st["B"]
            row[:, start[k + 1] : start[k + 1] + 3] = -np.eye(3)
            a_rows.append(row)
            b_rows.append(np.zeros(3))
        for i in range(len(st["lg"])):
            row = np.zeros(nt)
            row[s0 : s0 + nx], row[s0 + nx : s0 + nx + nu] = st["C"][i], st["D"][i]
            if i in st["soft"]:
                j = nw + 2 * soft_rows.index((k, i))
                row[j], row[j + 1] = 1.0, -1.0  # C w + p - q = lg
                a_rows.append(row[None])
                b_rows.append(np.array([st["lg"][i]]))
            else:
                g_rows.append(-row)
                h_rows.append(-st["lg"][i])
    c[nw:], lb[nw:], ub[nw:] = slack_cost, 0.0, 1e6
    A, b = np.vstack(a_rows), np.concatenate(b_rows)
    n_dyn = 3 * (len(stages) - 1)
    P += 100.0 * A[:n_dyn].T @ A[:n_dyn]  # zero on the dynamics: makes P definite (Finsler)
    P[nw:, nw:] += 1e-9 * np.eye(nt - nw)
    solver = piqp.DenseSolver()
    solver.settings.verbose = False
    solver.setup(P, c, A, b, np.array(g_rows), None, np.array(h_rows), lb, ub)
    assert solver.solve() == piqp.PIQP_SOLVED
    return np.asarray(solver.result.x)[:nw], start


@pytest.mark.parametrize("horizon", [1, 3, 6, 10])
@pytest.mark.parametrize("seed", range(4))
def test_random_ocp_matches_the_full_qp(seed, horizon):
    # (longer random horizons are not tested: with random unstable dynamics and no state
    # curvature their reduced Hessian can be indefinite; at horizon 20, seed 1, the two
    # solvers end at different stationary points)
    rng = np.random.default_rng(seed)
    stages = _random_ocp(rng, horizon=horizon)
    args = _pack(stages, -0.5, 0.5, 50.0)
    status, _, res, x, u, _, _ = riccati.solve_ocp(*args, 100, np.full(4, 1e-10))
    # solved, or stopped without progress (measured on these 16: 15 solved in 10-23
    # iterations, one, seed 1 at horizon 10, stopped after 19 with its residuals 9.9e-9 or
    # less; the planner accepts such a solve only within lifted_qp.ACCEPT); the primal answer
    # is the oracle's either way
    assert status in (0, 2), (status, res)
    assert np.all(res <= 1e-8), res
    w_ref, _ = _full_qp_by_piqp(stages, -0.5, 0.5, 50.0)
    ix = np.cumsum([0] + [st["nx"] for st in stages])
    iu = np.cumsum([0] + [st["nu"] for st in stages])
    w = np.concatenate([np.concatenate((x[ix[k] : ix[k + 1]], u[iu[k] : iu[k + 1]]))
                        for k in range(len(stages))])  # fmt: skip
    assert len(w) == len(w_ref)
    assert np.abs(w - w_ref).max() <= 1e-6


def _lifted_qp_of(case: int, phase: str, radius: float):
    """A convexified lifted QP of a real plan in a trust box of ``radius``, and it condensed."""
    hess, h_cond, rows, y = _lifted_terms(case, phase)
    lo, hi = sqp_terms.trust_box(y, radius)
    return hess, h_cond, rows, lo, hi


@functools.lru_cache(maxsize=16)
def _raw_terms(case: int, phase: str):
    """The lifted QP's raw terms (``lifted_iteration_terms``) at a point of a real plan, ``n``."""
    scene, target, _ = ([*sphere_cases(6, 2), *mixed_cases(4)])[case]
    g = scene.module
    start = np.clip(scene.start_actuators, g.actuator_min, g.actuator_max)
    prob = Q.StructuredProblem(scene, target, start, 1e-6 * g.batten, 0.5 * g.batten)
    e = Q.sqp_solve(prob, prob.start, phase, max_iter=3, kkt_tol=1e-7)
    pt = prob.evaluate(e.x, derivatives=False)
    exact = phase == "exact"
    cache = np.zeros(0) if exact else Q._no_second_cache(prob.n)
    lam_in = np.zeros(len(pt.pairs) + prob.normal_hard)
    args = (pt.kernel_values, cache, 0.02 * prob.width, prob.model.kernel_model,
            prob._kernel_problem, prob.target, np.zeros(3 if exact else 0), pt.pairs, lam_in,
            True, exact, prob.normal_hard)  # fmt: skip
    return lifted.lifted_iteration_terms(*args), prob.n


def _dense(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix of LAPACK's upper banded storage ``ab``."""
    nz, u = ab.shape[1], ab.shape[0] - 1
    out = np.zeros((nz, nz))
    for j in range(nz):
        for r in range(u + 1):
            if j + r - u >= 0:
                out[j + r - u, j] = out[j, j + r - u] = ab[r, j]
    return out


def _reduction(eq, n: int) -> np.ndarray:
    """``T`` (9n, 3n): the lifted variables on the linking rows' null space from ``d``."""
    ptr, cols, vals = eq
    nz = 9 * n
    a_eq = np.zeros((len(ptr) - 1, nz))
    for i in range(len(ptr) - 1):
        np.add.at(a_eq[i], cols[ptr[i] : ptr[i + 1]], vals[ptr[i] : ptr[i + 1]])
    d_idx = lifted.reduce_index(n)
    s_idx = np.setdiff1d(np.arange(nz), d_idx)
    T = np.zeros((nz, 3 * n))
    T[d_idx, np.arange(3 * n)] = 1.0
    T[s_idx] = -np.linalg.solve(a_eq[: 6 * n][:, s_idx], a_eq[: 6 * n][:, d_idx])
    return T


@functools.lru_cache(maxsize=16)
def _lifted_terms(case: int, phase: str):
    """The lifted QP's terms at a point of a real plan, the condensed Hessian (``z = T d``)."""
    (lin, coo, diag, rows, _, _, _), n = _raw_terms(case, phase)
    hess = lifted_qp.convexified(coo, diag, rows, n, lambda: np.zeros(0))
    T = _reduction(hess.eq, n)
    h_cond = T.T @ _dense(hess.ab) @ T
    g_vec, j_eq, c_eq, j_in, c_in = lin[1], lin[3], lin[2], lin[5], lin[4]  # lin: f, g, c_eq, ...
    return hess, 0.5 * (h_cond + h_cond.T), (g_vec, j_eq, c_eq, j_in, c_in), lin[6]


@pytest.mark.parametrize("case", range(6))
@pytest.mark.parametrize("phase", ["exact", "reach"])
def test_convexification_takes_the_first_candidate_definite_on_the_linking_rows(case, phase):
    # oracle: each candidate written out dense and reduced to the linking rows' null space
    # (z = T d), its definiteness by eigenvalues; the candidates' order is the condensed
    # convexification's (structured_sqp._reference_convexify)
    (_, coo, diag, rows, _, _, _), n = _raw_terms(case, phase)
    hess = lifted_qp.convexified(coo, diag, rows, n, lambda: np.zeros(0))
    eq, _, convex = rows
    nz, scale = 9 * n, max(1.0, float(np.abs(diag).max()))
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    plain = _dense(lifted.banded_matrix(nz, coo, convex, 0.0, 0.0, eq, 0, 0.0))
    gram = _dense(lifted.banded_matrix(nz, none, convex, 1.0, 0.0, eq, 0, 0.0))
    shift_d = np.zeros(nz)
    shift_d[lifted.reduce_index(n)] = 1.0
    T = _reduction(eq, n)
    shifts = lifted_qp.candidates(scale, len(convex[0]) > 1)

    def definite(i: int) -> bool:
        f, tau = shifts[i]
        m = T.T @ (plain + f * gram + tau * np.diag(shift_d)) @ T
        return bool(np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 0.0)

    # (measured on these 12: the smallest eigenvalue of the chosen one 4e-10 to 0.8 of the
    # scale, of the one before -1e-4 to -6)
    expected = next((i for i in range(len(shifts)) if definite(i)), len(shifts) - 1)
    assert hess.shift == shifts[expected]
    f, tau = hess.shift
    assert np.allclose(_dense(hess.ab), plain + f * gram + tau * np.diag(shift_d))


@pytest.mark.parametrize("count", [1, 2, 5, 28])
def test_first_true_finds_the_first_of_a_monotone_test(count):
    for first in range(count + 1):  # first == count: no i passes
        calls: list[int] = []

        def test(i: int, first: int = first, calls: list[int] = calls) -> bool:
            calls.append(i)
            return i >= first

        assert lifted_qp.first_true(test, count) == min(first, count - 1)
        assert len(calls) <= 3 + int(np.ceil(np.log2(count)))


@pytest.mark.parametrize("radius", [1.0, 0.02])
@pytest.mark.parametrize("case", range(6))
@pytest.mark.parametrize("phase", ["exact", "reach"])
def test_lifted_qp_by_riccati_solves_the_condensed_qp(case, phase, radius, monkeypatch):
    hess, h_cond, (g, j_eq, c_eq, j_in, c_in), lo, hi = _lifted_qp_of(case, phase, radius)
    qp = sqp_terms.elastic_qp(h_cond, g, j_eq, c_eq, j_in, c_in, lo, hi, Q.ELASTIC_PENALTY, False)
    ref = Q._piqp_step(qp, c_eq, c_in)
    assert ref is not None
    d_ref = ref[0][: 3 * hess.n]

    def elastic_objective(step):
        """The elastic QP's objective at its best slacks for ``step`` (their cost included)."""
        tip = np.abs(j_eq @ step + c_eq).sum() if len(c_eq) else 0.0
        gap = max(0.0, float(-(c_in + j_in @ step).min())) if len(c_in) else 0.0
        return 0.5 * step @ h_cond @ step + g @ step + Q.ELASTIC_PENALTY * (tip + gap)

    scale = max(1.0, abs(elastic_objective(d_ref)))
    # solve_elastic's first attempt alone (the objective per unit of the slacks' cost), then
    # all of them in order, as the planner calls it (the second, the objective as it is,
    # alone declines 4 of these 24, all of the exact phase, and solves the other 20 within
    # 8.7e-7 of the objective)
    for attempts in [(lifted_qp.ATTEMPTS[0],), lifted_qp.ATTEMPTS]:
        monkeypatch.setattr(lifted_qp, "ATTEMPTS", attempts)
        got = lifted_qp.solve_elastic(hess, g, c_eq, c_in, lo, hi, Q.ELASTIC_PENALTY, 1e2)
        # (the planner would solve a declined QP condensed; none of these 24 is declined)
        assert got is not None, attempts
        d = got[0]
        # a convex QP: a feasible step whose objective is no worse than the reference's is
        # optimal (comparing steps would fail where the Hessian is nearly singular and both
        # are optimal); both interior point solvers stop at their tolerances, so "no worse" is
        # up to 1e-5 of the objective (or of 1 below it), plus the cost of 1e-8 of slack
        # (scaled units: 5e-6 mm on a 475 mm batten), which the interior point's tolerances
        # per unit of the slacks' cost allow. Measured, the worst of the 24: 1.8e-5 of the
        # objective (exact phase, case 3, box 1.0, at the slacks' full cost), the next 1.2e-5
        assert np.all(d >= lo - 1e-9) and np.all(d <= hi + 1e-9)
        allowed = 1e-5 * scale + 1e-8 * Q.ELASTIC_PENALTY
        assert elastic_objective(d) <= elastic_objective(d_ref) + allowed, attempts


def test_row_order_maps_back_to_the_qp_rows():
    hess, _, (g, _, c_eq, _, c_in), lo, hi = _lifted_qp_of(3, "exact", 1.0)
    args, row_of = riccati.ocp_qp(hess.ab, hess.eq, hess.ineq, hess.n, g, c_eq, c_in, lo, hi,
                                  1e2, 1e2)  # fmt: skip
    assert sorted(row_of.tolist()) == sorted(
        [*range(len(c_in)), *(-1 - j for j in range(len(c_eq)))]
    )
    assert args[0][4].sum() == len(c_in) + len(c_eq)  # every row is some stage's general row


@pytest.mark.slow
@pytest.mark.parametrize(("n", "count", "case"), [(40, 2, 1), (80, 4, 0), (80, 4, 3)])
def test_long_chain_plans_by_riccati_match_the_condensed_planner(n, count, case, monkeypatch):
    # 40 modules: the shortest chains that take the lifted QP (measured with HPIPM as its
    # solver: case 0 ends at the direct solve's cap of 20 iterations both ways, feasible but
    # not converged: KKT residuals 0.19 and 214, objectives 0.8 % apart; case 3, planned
    # through the reach solves, agrees too, 154 and 151 iterations, but its scenes take 13 s
    # more to build)
    scene, target, _ = _long_chain_cases(n, count)[case]
    assert scene.n_modules >= Q.LIFTED_MIN_MODULES
    lifted_res = vgt.plan(scene, target)
    monkeypatch.setattr(Q, "LIFTED_MIN_MODULES", 10**9)
    dense_res = vgt.plan(scene, target)
    assert lifted_res.success and dense_res.success
    assert independent_check(scene, target, lifted_res.actuators).passes(scene)
    assert abs(lifted_res.objective - dense_res.objective) <= 1e-3 * max(1.0, dense_res.objective)


@pytest.mark.parametrize("n", [39, 40])
def test_chains_from_lifted_min_modules_take_the_lifted_qp(n):
    paper = vgt.paper_example()
    scene = Scene(paper.module, n)
    g = scene.module
    start = np.clip(scene.start_actuators, g.actuator_min, g.actuator_max)
    prob = Q.StructuredProblem(scene, np.zeros(3), start, 1e-6 * g.batten, 0.5 * g.batten)
    assert isinstance(prob.model, CompiledChainModel)  # no optional package decides the path
    assert prob.lifted == (n >= Q.LIFTED_MIN_MODULES)


def test_an_indefinite_reduced_hessian_is_reported_not_solved():
    # R of the first stage negative definite: no minimiser; the first factorisation fails
    stages = _random_ocp(np.random.default_rng(0), horizon=3)
    stages[0]["H"][:2, :2] = -10.0 * np.eye(2)  # stage 0 has no state: H is its R
    status, it, _, _, _, _, _ = riccati.solve_ocp(*_pack(stages, -0.5, 0.5, 50.0), 100,
                                                  np.full(4, 1e-10))  # fmt: skip
    assert (status, it) == (3, 0)
