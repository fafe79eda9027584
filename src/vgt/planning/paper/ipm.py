r"""A primal-dual interior-point method for problem (17) with an O(n) Newton solve.

Used by :func:`vgt.planning.paper.fast.solve_paper_fast` for the cases the closed
form does not settle (an active obstacle). Everything here works in *scaled*
units: lengths divided by ``L0 = rod_max`` so that ``f``, ``g`` and the
multipliers are of order one (the multipliers of problem (17) are
dimensionless, so they are the same in both unit systems).

Structure used (node ``i`` is ``O_i``, rod ``i`` is ``D_i = O_i - O_{i-1}``):

- the Lagrangian Hessian is ``2 (M kron I_3)`` with ``M`` tridiagonal;
- a rod row (``g_1``, ``g_2`` or an ordering row) touches at most three
  consecutive nodes and an obstacle row one node, so ``J^T diag(sigma) J`` is
  block-pentadiagonal with 3x3 blocks.

Hence the condensed Newton matrix ``W + J^T diag(z/s) J + delta I`` is a
symmetric band matrix of half-bandwidth 8 in the ``3n`` node coordinates,
assembled and factored by LAPACK's banded Cholesky (``dpbtrf``) in O(n) by the
compiled kernel (``vgt.kernels.paper.Problem17``, which holds every formula of
(17)). A failed factorisation (the matrix is not positive definite, the
problem being non-convex) raises ``delta`` (inertia correction, as in IPOPT).
The iteration is Mehrotra's predictor-corrector with the fraction-to-the-
boundary rule; the degenerate ordering rows (active with zero multipliers at
the usual optimum) only slow the last iterations, and a final *polish* --
Newton on the equality system of the identified active set, with a
proximal-multiplier regularisation ``rho`` -- removes the ``O(sqrt(mu))``
error they leave.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import kernels  # loads vgt.kernels.paper on first use (the proofs run before it)

__all__ = ["BandedPaperModel", "IPMOutcome", "interior_point"]


class BandedPaperModel:
    """Problem (17) in scaled units: the compiled model's functions, derivatives and Newton solve.

    Every formula is the compiled kernel's (``vgt.kernels.paper.Problem17``, the
    cdef cores the KKT certificate uses too); this class scales the data and
    allocates the outputs.

    Parameters
    ----------
    n : int
        Number of modules.
    weights : ndarray, shape (n,)
        Weights ``k_i`` (dimensionless).
    rod_min, rod_max : float
        Rod bounds (length unit); ``rod_max`` is the scale ``L0``.
    target : ndarray, shape (3,)
        Target (length unit).
    centers : ndarray, shape (nb, 3)
        Sphere centres (length unit).
    radii : ndarray, shape (nb,)
        Sphere radii (length unit).
    scale : float, optional
        The length unit ``L0`` of the model (default ``rod_max``; 1 keeps the caller's unit).
    """

    def __init__(self, n, weights, rod_min, rod_max, target, centers, radii, scale=None):
        self.n = n
        self.L0 = float(rod_max if scale is None else scale)
        L0 = self.L0
        centers = np.ascontiguousarray(np.asarray(centers, float).reshape(-1, 3) / L0)
        self.kernel = kernels.paper.Problem17(
            np.ascontiguousarray(np.asarray(target, float) / L0),
            np.ascontiguousarray(weights, dtype=float),
            rod_min / L0,
            rod_max / L0,
            centers,
            np.ascontiguousarray(np.asarray(radii, float) / L0),
        )
        self.nb = self.kernel.nb
        self.m = self.kernel.m

    # ------------------------------------------------------------ functions
    def objective(self, x):
        """``f = |S - O_n|^2 + sum_i k_i ls_i^2`` at nodes ``x``, shape (n, 3)."""
        return self.kernel.objective(x)

    def constraints(self, x):
        """``g``, shape (m,): the rod rows, then one block of ``n`` rows per sphere."""
        g = np.empty(self.m)
        self.kernel.constraints(x, g)
        return g

    def lagrangian_gradient(self, x, z):
        """``grad f - J^T z``, shape (n, 3); ``z=None``: ``grad f``."""
        out = np.empty((self.n, 3))
        self.kernel.lagrangian_gradient(x, z, out)
        return out

    def jac_dot(self, x, dx):
        """``J dx``, shape (m,), for a step ``dx``, shape (n, 3)."""
        out = np.empty(self.m)
        self.kernel.jac_dot(x, dx, out)
        return out

    def jac_t_dot(self, x, v):
        """``J^T v``, shape (n, 3), for ``v``, shape (m,)."""
        out = np.empty((self.n, 3))
        self.kernel.jac_t_dot(x, v, out)
        return out

    def jacobian(self, x):
        """The dense Jacobian ``dg/dx``, shape (m, 3n)."""
        out = np.empty((self.m, 3 * self.n))
        self.kernel.jacobian(x, out)
        return out

    def hessian_tridiagonal(self, z, objective=True):
        """``(w, d)``: the Lagrangian Hessian is ``2 (M kron I_3)``, ``M`` tridiagonal.

        ``M = e_n e_n^T + A^T diag(w) A - diag(mu)`` with ``w = k - C^T z_rod``
        and ``mu`` the sum of the sphere multipliers of each node: its diagonal
        is ``d``, its off-diagonal ``-w[1:]``. ``z=None``: the Hessian of ``f``;
        ``objective=False``: that of ``-z^T g`` alone. ``z`` shape (m,) gives
        ``w`` and ``d`` shape (n,); ``z`` (k, m) gives (k, n), one row per vector.
        """
        zz = np.zeros(self.m) if z is None else np.asarray(z, dtype=float)
        batch = np.ascontiguousarray(zz.reshape(-1, self.m))
        w = np.empty((len(batch), self.n))
        d = np.empty((len(batch), self.n))
        self.kernel.tridiagonal(batch, objective, w, d)
        return (w[0], d[0]) if zz.ndim == 1 else (w, d)

    # --------------------------------------------------------------- Newton
    def factor(self, x, z, sig, delta):
        """Banded Cholesky factor of ``W(z) + J^T diag(sig) J + delta I``, or None."""
        F = np.empty((3 * self.n, self.kernel.kd + 1))
        return F if self.kernel.newton_factor(x, z, sig, delta, F) else None

    def factor_regularised(self, x, z, sig, delta_last):
        """Factor with the smallest working ``delta`` (inertia correction).

        Returns ``(factor, delta)``; ``factor`` is None if even a large
        ``delta`` fails.
        """
        F = self.factor(x, z, sig, 0.0)
        if F is not None:
            return F, 0.0
        delta = 1e-4 if delta_last == 0.0 else max(1e-8, delta_last / 3.0)
        while delta < 1e8:
            F = self.factor(x, z, sig, delta)
            if F is not None:
                return F, delta
            delta *= 8.0 if delta_last == 0.0 else 4.0
        return None, delta

    def solve(self, F, rhs):
        """Solve with a factor from :meth:`factor`; ``rhs`` shape (n, 3), returns a new array."""
        out = np.array(rhs, dtype=float, order="C")
        self.kernel.newton_solve(F, out)
        return out


@dataclass
class IPMOutcome:
    """What :func:`interior_point` ends with (scaled units)."""

    x: np.ndarray
    z: np.ndarray
    converged: bool
    iterations: int
    polished: bool
    regularised: int


def _direction(model, F, x, s, z, sig, rd, rp, rc):
    """Newton direction ``(dx, ds, dz)`` of the condensed system for the target ``rc``."""
    rhs = -rd - model.jac_t_dot(x, sig * rp - rc / s)
    dx = model.solve(F, rhs)
    dz = -sig * (model.jac_dot(x, dx) + rp) + rc / s
    ds = (rc - s * dz) / z
    return dx, ds, dz


def _step_to_boundary(v, dv, tau):
    neg = dv < 0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, tau * np.min(-v[neg] / dv[neg])))


def interior_point(
    model: BandedPaperModel,
    x0: np.ndarray,
    *,
    tol: float = 1e-10,
    max_iter: int = 80,
    polish: bool = True,
) -> IPMOutcome:
    """Mehrotra predictor-corrector interior-point method from nodes ``x0`` (scaled).

    Parameters
    ----------
    model : BandedPaperModel
        The scaled problem.
    x0 : ndarray, shape (n, 3)
        Start nodes (scaled units); need not be feasible (slacks absorb it).
    tol : float
        Stop when the scaled stationarity, primal residual and average
        complementarity are all below ``tol``.
    max_iter : int
        Largest number of Newton iterations.
    polish : bool
        Finish with active-set Newton steps (see the module docstring).

    Returns
    -------
    IPMOutcome
    """
    x = np.array(x0, dtype=float, order="C")
    m = model.m
    g = model.constraints(x)
    s = np.maximum(g, 1e-2)
    z = np.full(m, 1e-2) / s * 0.1
    delta = 0.0
    n_reg = 0
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        rd = model.lagrangian_gradient(x, z)
        rp = g - s
        mu = float(s @ z) / m
        if max(np.max(np.abs(rd)), np.max(np.abs(rp))) <= tol and mu <= tol:
            converged = True
            it -= 1
            break
        sig = z / s
        F, delta = model.factor_regularised(x, z, sig, delta)
        if F is None:
            break
        if delta > 0:
            n_reg += 1

        # Predictor (affine scaling), then corrector with Mehrotra's centring.
        dx, ds, dz = _direction(model, F, x, s, z, sig, rd, rp, -s * z)
        ap, ad = _step_to_boundary(s, ds, 1.0), _step_to_boundary(z, dz, 1.0)
        mu_aff = float((s + ap * ds) @ (z + ad * dz)) / m
        cen = min(1.0, (mu_aff / mu) ** 3) if mu > 0 else 0.0
        dx, ds, dz = _direction(model, F, x, s, z, sig, rd, rp, cen * mu - s * z - ds * dz)
        tau = min(max(0.99, 1.0 - 10.0 * mu), 1.0 - 1e-9)
        ap, ad = _step_to_boundary(s, ds, tau), _step_to_boundary(z, dz, tau)
        x = x + ap * dx
        s = s + ap * ds
        z = z + ad * dz
        g = model.constraints(x)
    polished = False
    if polish:
        xp, zp = _polish(model, x, z, s)
        if xp is not None:
            x, z, polished = xp, zp, True
    return IPMOutcome(x, z, converged, it, polished, n_reg)


def _polish(model, x, z, s, rho=1e7, steps=3, rounds=4):
    """Active-set Newton steps (proximal multipliers, ``rho``) from an IPM point.

    The active set starts as the rows with a small slack (degenerate rows
    with zero multipliers included: as equalities they are harmless); a row
    the steps violate is added, a row whose multiplier turns negative is
    dropped, for at most ``rounds`` rounds. Returns ``(x, z)`` or
    ``(None, None)``.
    """
    active = (s <= np.maximum(z, 1e-6)) | (s <= 1e-7)
    x0 = x
    for _ in range(rounds):
        x = x0
        sig = np.where(active, rho, 0.0)
        za = np.where(active, z, 0.0)
        for _ in range(steps):
            g = model.constraints(x)
            rd = model.lagrangian_gradient(x, za)
            ga = np.where(active, g, 0.0)
            F = model.factor(x, za, sig, 0.0)
            if F is None:
                return None, None
            dx = model.solve(F, -rd - model.jac_t_dot(x, sig * ga))
            za = za - np.where(active, rho * (model.jac_dot(x, dx) + ga), 0.0)
            x = x + dx
        g = model.constraints(x)
        violated = (g < -1e-13) & ~active
        negative = active & (za < -1e-9)
        if not violated.any() and not negative.any():
            return x, np.maximum(za, 0.0)
        active = (active | violated) & ~negative
    return None, None
