"""The lifted QP (vgt.kernels.lifted) reduces to the condensed one of the structured SQP.

Oracle: the condensed kernels of ``vgt.kernels.sqp_terms`` (themselves tested
against the numpy ChainModel). On the linking rows' null space ``z = T d`` the
lifted Hessian must equal the condensed (unconvexified) Hessian, and the
lifted tip, inequality and convexification rows the condensed rows.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgt.kernels import lifted, sqp_terms
from vgt.planning.physical import structured_sqp as Q

from benchmarks.bench_physical_speed import mixed_cases, sphere_cases


def _dense(rows, nz):
    ptr, cols, vals = rows
    out = np.zeros((len(ptr) - 1, nz))
    for i in range(len(ptr) - 1):
        np.add.at(out[i], cols[ptr[i] : ptr[i + 1]], vals[ptr[i] : ptr[i + 1]])
    return out


def _cases():
    return [c for c in sphere_cases(6, 2)] + [c for c in mixed_cases(4)]


@pytest.mark.parametrize("case", range(6))
@pytest.mark.parametrize("phase", ["exact", "reach"])
def test_lifted_terms_reduce_to_the_condensed_ones(case, phase):
    scene, target, _ = _cases()[case]
    g = scene.module
    start = np.clip(scene.start_actuators, g.actuator_min, g.actuator_max)
    prob = Q.StructuredProblem(scene, target, start, 1e-6 * g.batten, 0.5 * g.batten)
    exact = phase == "exact"
    e = Q.sqp_solve(prob, prob.start, phase, max_iter=3, kkt_tol=1e-7)
    pt = prob.evaluate(e.x, derivatives=False)
    rng = np.random.default_rng(case)
    lam_in = rng.normal(size=len(pt.pairs) + prob.normal_hard)  # any weights: an identity
    lam_eq = rng.normal(size=3) if exact else np.zeros(0)
    problem = (*prob._kernel_problem[:-1], 0)  # no convexification: the raw Hessian
    cache = np.zeros(0) if exact else Q._no_second_cache(prob.n)
    args = (pt.kernel_values, cache, 0.02 * prob.width, prob.model.kernel_model, problem,
            prob.target, lam_eq, pt.pairs, lam_in, False, exact, prob.normal_hard)  # fmt: skip
    lin, hess, rows, _, _, _, _ = sqp_terms.iteration_terms(*args)
    _, coo, diag, (eq, ineq, convex), _, _, _ = lifted.lifted_iteration_terms(*args)
    n = prob.n
    nz = 9 * n
    P = np.zeros((nz, nz))
    np.add.at(P, (coo[0], coo[1]), coo[2])
    a_eq = _dense(eq, nz)
    d_idx = lifted.reduce_index(n)
    s_idx = np.setdiff1d(np.arange(nz), d_idx)
    T = np.zeros((nz, 3 * n))
    T[d_idx, np.arange(3 * n)] = 1.0
    T[s_idx] = -np.linalg.solve(a_eq[: 6 * n][:, s_idx], a_eq[: 6 * n][:, d_idx])
    scale = max(1.0, np.abs(hess).max())
    assert np.abs(T.T @ P @ T - hess).max() <= 1e-12 * scale
    assert np.abs(diag - np.diag(hess)).max() <= 1e-12 * scale
    if exact:
        assert np.abs(a_eq[6 * n :] @ T - lin[3]).max() <= 1e-12
    if len(lin[5]):
        assert np.abs(_dense(ineq, nz) @ T - lin[5]).max() <= 1e-12
    if len(rows):
        assert np.abs(_dense(convex, nz) @ T - rows).max() <= 1e-12
