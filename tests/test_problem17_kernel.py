"""Problem (17)'s one run-time copy (vgt.kernels.paper.Problem17) against references.

References: the dense numpy model of tests/support/problem17_oracle.py (written from
the definition with the difference matrix, no stencils) and central differences of
the kernel's own values; numpy's eigvalsh and solve for the Newton matrix's factor.
Random, seeded problems with n = 1..9 and 0..2 spheres, in mm and in the interior
point's scaled units; tolerances relative to the terms' size, not bits.
"""

import numpy as np
import pytest

from vgt.kernels.paper import Problem17
from vgt.planning import PaperProblem
from vgt.planning.paper.ipm import BandedPaperModel

from tests.support.numerics import central_diff
from tests.support.problem17_oracle import Problem17Oracle, band_factor_matrix


def random_case(seed):
    rng = np.random.default_rng(seed)
    n, nb = int(rng.integers(1, 10)), int(rng.integers(0, 3))
    spheres = [(rng.uniform(-2000, 2000, 3), rng.uniform(50, 400)) for _ in range(nb)]
    p = PaperProblem(
        rng.uniform(-3000, 3000, 3), n, 740.0, 850.0, rng.uniform(0.0, 0.1, n), spheres
    )
    x = rng.uniform(-2000, 2000, (n, 3))
    lam = rng.uniform(0.0, 0.5, p.m)
    return rng, p, x, lam


def kernel_of(p, scale=1.0):
    w, lo, hi, c, r = p.kernel_arrays
    return Problem17(p.target / scale, w, lo / scale, hi / scale, c / scale, r / scale)


def close(a, b, rel=1e-12):
    """Equal to ``rel`` of the larger array's size (sums cancel: scale by the terms)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    scale = max(1.0, float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))
    err = float(np.max(np.abs(a - b), initial=0.0))
    assert err <= rel * scale, (err, scale)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("scale", [1.0, 850.0])
def test_values_and_first_derivatives_equal_the_dense_oracle(seed, scale):
    rng, p, x, lam = random_case(seed)
    K = kernel_of(p, scale)
    o = Problem17Oracle(
        p.target / scale, p.weights, p.rod_min / scale, p.rod_max / scale,
        p.sphere_centers / scale, p.sphere_radii / scale,
    )  # fmt: skip
    xs = x / scale
    n, m = p.n, p.m
    assert (K.n, K.nb, K.m) == (n, p.n_spheres, m)
    assert K.objective(xs) == pytest.approx(o.objective(xs), rel=1e-12)
    g = np.empty(m)
    K.constraints(xs, g)
    close(g, o.constraints(xs))
    out = np.empty((n, 3))
    K.lagrangian_gradient(xs, None, out)
    close(out.ravel(), o.gradient(xs))
    K.lagrangian_gradient(xs, lam, out)
    close(out.ravel(), o.lagrangian_gradient(xs, lam))
    J = np.empty((m, 3 * n))
    K.jacobian(xs, J)
    close(J, o.jacobian(xs))
    dx, v = rng.normal(size=(n, 3)), rng.normal(size=m)
    jd = np.empty(m)
    K.jac_dot(xs, dx, jd)
    close(jd, o.jacobian(xs) @ dx.ravel())
    K.jac_t_dot(xs, v, out)
    close(out.ravel(), o.jacobian(xs).T @ v)


@pytest.mark.parametrize("seed", range(12))
def test_hessians_equal_the_dense_oracle(seed):
    _, p, x, lam = random_case(seed)
    o = Problem17Oracle.of(p)
    close(p.hessian(), o.objective_hessian())
    close(p.constraint_hessians(), o.constraint_hessians())
    close(p.lagrangian_hessian(x.ravel(), lam), o.lagrangian_hessian(lam))
    K = kernel_of(p)
    w, d = np.empty((2, p.n)), np.empty((2, p.n))
    K.tridiagonal(np.array([lam, 2.0 * lam]), True, w, d)  # a batch of two vectors
    for q, z in enumerate((lam, 2.0 * lam)):
        Md = np.diag(d[q]) - np.diag(w[q, 1:], 1) - np.diag(w[q, 1:], -1)
        close(2.0 * np.kron(Md, np.eye(3)), o.lagrangian_hessian(z))


@pytest.mark.parametrize("seed", range(6))
def test_kernel_derivatives_match_central_differences_of_its_values(seed):
    rng, p, x, lam = random_case(seed)
    K = kernel_of(p, 850.0)
    n, m = p.n, p.m
    xs = x / 850.0

    def g_of(X):
        g = np.empty(m)
        K.constraints(np.ascontiguousarray(X.reshape(n, 3)), g)
        return g

    def lag_of(X, z=lam):
        out = np.empty((n, 3))
        K.lagrangian_gradient(np.ascontiguousarray(X.reshape(n, 3)), z, out)
        return out.ravel()

    X = xs.ravel()
    h = 1e-5
    J = np.empty((m, 3 * n))
    K.jacobian(xs, J)
    close(J, central_diff(g_of, X, h), rel=1e-7)
    grad = np.empty((n, 3))
    K.lagrangian_gradient(xs, None, grad)
    close(grad.ravel(), central_diff(lambda y: K.objective(y.reshape(n, 3)), X, h), rel=1e-7)
    W = central_diff(lag_of, X, h)  # the Lagrangian's Hessian
    sig = rng.uniform(0.0, 3.0, m)
    F = np.empty((3 * n, K.kd + 1))
    if K.newton_factor(xs, lam, sig, 5.0, F):
        close(band_factor_matrix(F), W + J.T @ (sig[:, None] * J) + 5.0 * np.eye(3 * n), 1e-7)


@pytest.mark.parametrize("seed", range(20))
def test_newton_factor_is_the_cholesky_of_the_newton_matrix_or_refuses(seed):
    rng, p, x, lam = random_case(seed)
    scale = 850.0
    K = kernel_of(p, scale)
    o = Problem17Oracle(
        p.target / scale, p.weights, p.rod_min / scale, p.rod_max / scale,
        p.sphere_centers / scale, p.sphere_radii / scale,
    )  # fmt: skip
    xs = x / scale
    # negative or large multipliers: often indefinite; small ones: positive definite
    z = rng.uniform(-1.0, 2.0, p.m) if seed % 2 else 0.01 * lam
    sig = rng.uniform(0.0, 3.0, p.m)
    delta = [0.0, 1e-3, 1.0][seed % 3]
    A = o.newton_matrix(xs, z, sig, delta)
    F = np.empty((3 * p.n, K.kd + 1))
    ok = K.newton_factor(xs, z, sig, delta, F)
    ev = np.linalg.eigvalsh(A)
    if ev[0] > 1e-9 * max(1.0, ev[-1]):
        assert ok
    if ev[0] < -1e-9 * max(1.0, ev[-1]):
        assert not ok
    if ok:
        close(band_factor_matrix(F), A, 1e-11)
        rhs = rng.normal(size=(p.n, 3))
        sol = rhs.copy()
        K.newton_solve(F, sol)
        close(A @ sol.ravel(), rhs.ravel(), 1e-9 * np.linalg.cond(A))


def test_the_interior_points_model_is_the_kernel_in_scaled_units():
    _, p, x, lam = random_case(3)
    model = BandedPaperModel(
        p.n, p.weights, p.rod_min, p.rod_max, p.target, p.sphere_centers, p.sphere_radii
    )
    o = Problem17Oracle.of(p)
    L0 = p.rod_max
    xs = x / L0
    close(model.constraints(xs) * L0**2, o.constraints(x), 1e-12)
    close(model.lagrangian_gradient(xs, lam).ravel() * L0, o.lagrangian_gradient(x, lam))
    close(model.jacobian(xs) * L0, o.jacobian(x))


def test_kernel_refuses_mismatched_shapes():
    _, p, x, lam = random_case(4)
    K = kernel_of(p)
    n, m = p.n, p.m
    with pytest.raises(ValueError, match="x"):
        K.constraints(np.zeros((n + 1, 3)), np.empty(m))
    with pytest.raises(ValueError, match="g"):
        K.constraints(x, np.empty(m + 1))
    with pytest.raises(ValueError, match="lam"):
        K.lagrangian_gradient(x, np.zeros(m + 1), np.empty((n, 3)))
    with pytest.raises(ValueError, match="out"):
        K.jacobian(x, np.empty((m, 3 * n + 1)))
    with pytest.raises(ValueError, match="F"):
        K.newton_factor(x, lam, lam, 0.0, np.empty((3 * n, K.kd)))
    with pytest.raises(ValueError, match="radii"):
        Problem17(p.target, p.weights, 740.0, 850.0, np.zeros((2, 3)), np.ones(1))
