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
factored by LAPACK's banded Cholesky (:func:`scipy.linalg.cholesky_banded`)
in O(n). A failed factorisation (the matrix is not positive definite, the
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

__all__ = ["BandedPaperModel", "IPMOutcome", "interior_point"]


class BandedPaperModel:
    """Problem (17) in scaled units with O(n) function, derivative and Newton routines.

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
    """

    def __init__(self, n, weights, rod_min, rod_max, target, centers, radii, scale=None):
        self.n = n
        self.L0 = float(rod_max if scale is None else scale)
        self.k = np.asarray(weights, float)
        self.lmin2 = (rod_min / self.L0) ** 2
        self.lmax2 = (rod_max / self.L0) ** 2  # 1.0 exactly in the IPM's units
        self.S = np.asarray(target, float) / self.L0
        self.centers = np.asarray(centers, float).reshape(-1, 3) / self.L0
        self.r2 = (np.asarray(radii, float) / self.L0) ** 2
        self.nb = len(self.r2)
        self.m = n + 1 + n * self.nb
        self._bw = 0  # the band's layout, set up by the first factor (_band_index)

    # ------------------------------------------------------------ structure
    def _band_index(self):
        """Flat indices of the lower band storage (9, 3n) for the block arrays."""
        n, N = self.n, 3 * self.n
        a, b = (m.ravel() for m in np.meshgrid(np.arange(3), np.arange(3), indexing="ij"))
        low = a >= b
        self._sel0 = np.flatnonzero(low)
        p = np.arange(n)[:, None]
        r0, c0 = 3 * p + a[low], 3 * p + b[low]
        parts = [(r0 - c0) * N + c0]
        if n > 1:
            p1 = np.arange(1, n)[:, None]
            r1, c1 = 3 * p1 + a, 3 * (p1 - 1) + b
            parts.append((r1 - c1) * N + c1)
        if n > 2:
            p2 = np.arange(2, n)[:, None]
            r2, c2 = 3 * p2 + a, 3 * (p2 - 2) + b
            parts.append((r2 - c2) * N + c2)
        self._flat = np.concatenate([q.ravel() for q in parts])
        self._bw = 8 if n > 2 else (5 if n > 1 else 2)

    # ------------------------------------------------------------ functions
    @staticmethod
    def rods(x):
        """Rod vectors ``D``, shape (n, 3), of nodes ``x``, shape (n, 3)."""
        D = x.copy()
        D[1:] -= x[:-1]
        return D

    def values(self, x):
        """Return ``(f, g, D, E)`` at nodes ``x``, shape (n, 3) (scaled units)."""
        D, ls2, E = self.terms(x)
        return self.objective(x, ls2), self.constraints(ls2, E), D, E

    def terms(self, x):
        """Rods ``D`` (n, 3), their squared lengths ``ls2`` (n,), ``E = O_i - c_b`` (nb, n, 3)."""
        D = self.rods(x)
        return D, np.einsum("ij,ij->i", D, D), x[None, :, :] - self.centers[:, None, :]

    def objective(self, x, ls2):
        """``f = |S - O_n|^2 + sum_i k_i ls_i^2`` from nodes ``x`` and ``ls2``."""
        res = self.S - x[-1]
        return float(res @ res + self.k @ ls2)

    def constraints(self, ls2, E):
        """``g``, shape (m,): the rod rows, then one block of ``n`` rows per sphere."""
        g = np.empty(self.m)
        n = self.n
        g[0] = self.lmax2 - ls2[-1]
        g[1] = ls2[0] - self.lmin2
        g[2 : n + 1] = ls2[1:] - ls2[:-1]
        if self.nb:
            g[n + 1 :] = (np.einsum("bij,bij->bi", E, E) - self.r2[:, None]).ravel()
        return g

    def rod_coefficients(self, z):
        """``c = C^T z_rod``, shape (n, ...): the multipliers' weight on each ``ls_i^2``.

        ``z`` has shape (m,) or (m, k) (k multiplier vectors, one per column).
        """
        n = self.n
        c = np.zeros((n, *np.shape(z)[1:]))
        c[-1] -= z[0]
        c[0] += z[1]
        zo = z[2 : n + 1]
        c[1:] += zo
        c[:-1] -= zo
        return c

    def lagrangian_gradient(self, x, z, D, E):
        """``grad f - J^T z``, shape (n, 3); ``z=None``: ``grad f``."""
        n = self.n
        w = self.k if z is None else self.k - self.rod_coefficients(z)
        G = 2.0 * w[:, None] * D
        out = G.copy()
        out[:-1] -= G[1:]
        out[-1] += 2.0 * (x[-1] - self.S)
        if self.nb and z is not None:
            zb = z[n + 1 :].reshape(self.nb, n)
            out -= 2.0 * np.einsum("bi,bij->ij", zb, E)
        return out

    def jac_dot(self, D, E, dx):
        """``J dx``, shape (m,), for a step ``dx``, shape (n, 3)."""
        n = self.n
        dD = self.rods(dx)
        dl = 2.0 * np.einsum("ij,ij->i", D, dD)
        out = np.empty(self.m)
        out[0] = -dl[-1]
        out[1] = dl[0]
        out[2 : n + 1] = dl[1:] - dl[:-1]
        if self.nb:
            out[n + 1 :] = 2.0 * np.einsum("bij,ij->bi", E, dx).ravel()
        return out

    def jac_t_dot(self, D, E, v):
        """``J^T v``, shape (n, 3), for ``v``, shape (m,); (n, 3, k) for ``v`` (m, k)."""
        n = self.n
        c = self.rod_coefficients(v)
        if v.ndim == 1:
            G = 2.0 * c[:, None] * D
        else:
            G = 2.0 * c[:, None, :] * D[:, :, None]
        out = G.copy()
        out[:-1] -= G[1:]
        if self.nb:
            vb = v[n + 1 :].reshape(self.nb, n, *v.shape[1:])
            out += 2.0 * np.einsum("bi,bij->ij" if v.ndim == 1 else "bik,bij->ijk", vb, E)
        return out

    def jacobian(self, D, E):
        """The dense Jacobian ``dg/dx``, shape (m, 3n): :meth:`jac_t_dot` of every row."""
        return self.jac_t_dot(D, E, np.eye(self.m)).reshape(3 * self.n, self.m).T

    def hessian_tridiagonal(self, z, objective=True):
        """``(w, d)``: the Lagrangian Hessian is ``2 (M kron I_3)``, ``M`` tridiagonal.

        ``M = e_n e_n^T + A^T diag(w) A - diag(mu)`` with ``w = k - C^T z_rod``
        and ``mu`` the sum of the sphere multipliers of each node: its diagonal
        is ``d`` (n,), its off-diagonal ``-w[1:]``. ``z=None``: the Hessian of
        ``f``; ``objective=False``: that of ``-z^T g`` alone (``w = -C^T z_rod``,
        no ``e_n e_n^T``). ``z`` (m, k) gives ``w`` and ``d`` (n, k), one per column.
        """
        if z is None:
            w = self.k
        else:
            c = self.rod_coefficients(z)
            w = self.k - c if objective else -c
        d = w.copy()
        d[:-1] += w[1:]
        if objective:
            d[-1] += 1.0
        if self.nb and z is not None:
            d -= z[self.n + 1 :].reshape(self.nb, self.n, *np.shape(z)[1:]).sum(axis=0)
        return w, d

    # --------------------------------------------------------------- Newton
    def factor(self, z, D, E, sig, delta):
        """Banded Cholesky factor of ``W(z) + J^T diag(sig) J + delta I``, or None."""
        if not self._bw:
            self._band_index()
        n = self.n
        # Rod rows as three-node stencils on padded nodes 0..n+1 (0 = origin, n+1 = none).
        Hd = np.zeros((n + 2, 3, 3))
        H1 = np.zeros((n + 2, 3, 3))  # block (p, p-1)
        H2 = np.zeros((n + 2, 3, 3))  # block (p, p-2)
        if n > 1:
            so = sig[2 : n + 1, None, None]
            v0, v2 = 2.0 * D[:-1], 2.0 * D[1:]  # nodes i-1 and i+1 of ordering row i
            v1 = -(v0 + v2)
            o00 = np.einsum("ia,ib->iab", v0, v0)
            o11 = np.einsum("ia,ib->iab", v1, v1)
            o22 = np.einsum("ia,ib->iab", v2, v2)
            Hd[0 : n - 1] += so * o00
            Hd[1:n] += so * o11
            Hd[2 : n + 1] += so * o22
            H1[1:n] += so * np.einsum("ia,ib->iab", v1, v0)
            H1[2 : n + 1] += so * np.einsum("ia,ib->iab", v2, v1)
            H2[2 : n + 1] += so * np.einsum("ia,ib->iab", v2, v0)
        dn, d1 = 2.0 * D[-1], 2.0 * D[0]
        onn = np.outer(dn, dn)
        Hd[n] += sig[0] * onn
        Hd[n - 1] += sig[0] * onn
        H1[n] -= sig[0] * onn
        Hd[1] += sig[1] * np.outer(d1, d1)
        Hd = Hd[1 : n + 1]
        H1 = H1[2 : n + 1]
        H2 = H2[3 : n + 1]
        # Lagrangian Hessian 2 (M kron I3), M = e_n e_n^T + A^T diag(w) A - diag(mu).
        w, mdiag = self.hessian_tridiagonal(z)
        if self.nb:
            sb = sig[n + 1 :].reshape(self.nb, n)
            Hd += 4.0 * np.einsum("bi,bia,bic->iac", sb, E, E)
        mdiag = 2.0 * mdiag + delta
        idx = np.arange(3)
        Hd[:, idx, idx] += mdiag[:, None]
        if n > 1:
            H1[:, idx, idx] -= 2.0 * w[1:, None]
        vals = [Hd.reshape(n, 9)[:, self._sel0].ravel()]
        if n > 1:
            vals.append(H1.reshape(-1))
        if n > 2:
            vals.append(H2.reshape(-1))
        from scipy.linalg import LinAlgError, cholesky_banded  # the interior point's only

        ab = np.zeros((9, 3 * n))
        ab.flat[self._flat] = np.concatenate(vals)
        try:
            return cholesky_banded(ab[: self._bw + 1], lower=True, check_finite=False)
        except LinAlgError:
            return None

    def factor_regularised(self, z, D, E, sig, delta_last):
        """Factor with the smallest working ``delta`` (inertia correction).

        Returns ``(factor, delta)``; ``factor`` is None if even a large
        ``delta`` fails.
        """
        F = self.factor(z, D, E, sig, 0.0)
        if F is not None:
            return F, 0.0
        delta = 1e-4 if delta_last == 0.0 else max(1e-8, delta_last / 3.0)
        while delta < 1e8:
            F = self.factor(z, D, E, sig, delta)
            if F is not None:
                return F, delta
            delta *= 8.0 if delta_last == 0.0 else 4.0
        return None, delta

    def solve(self, F, rhs):
        """Solve with a factor from :meth:`factor`; ``rhs`` shape (n, 3)."""
        from scipy.linalg import cho_solve_banded

        return cho_solve_banded((F, True), rhs.ravel(), check_finite=False).reshape(self.n, 3)


@dataclass
class IPMOutcome:
    """What :func:`interior_point` ends with (scaled units)."""

    x: np.ndarray
    z: np.ndarray
    converged: bool
    iterations: int
    polished: bool
    regularised: int


def _direction(model, F, D, E, s, z, sig, rd, rp, rc):
    """Newton direction ``(dx, ds, dz)`` of the condensed system for the target ``rc``."""
    rhs = -rd - model.jac_t_dot(D, E, sig * rp - rc / s)
    dx = model.solve(F, rhs)
    dz = -sig * (model.jac_dot(D, E, dx) + rp) + rc / s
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
    x = x0.copy()
    m = model.m
    _, g, D, E = model.values(x)
    s = np.maximum(g, 1e-2)
    z = np.full(m, 1e-2) / s * 0.1
    delta = 0.0
    n_reg = 0
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        rd = model.lagrangian_gradient(x, z, D, E)
        rp = g - s
        mu = float(s @ z) / m
        if max(np.max(np.abs(rd)), np.max(np.abs(rp))) <= tol and mu <= tol:
            converged = True
            it -= 1
            break
        sig = z / s
        F, delta = model.factor_regularised(z, D, E, sig, delta)
        if F is None:
            break
        if delta > 0:
            n_reg += 1

        # Predictor (affine scaling), then corrector with Mehrotra's centring.
        dx, ds, dz = _direction(model, F, D, E, s, z, sig, rd, rp, -s * z)
        ap, ad = _step_to_boundary(s, ds, 1.0), _step_to_boundary(z, dz, 1.0)
        mu_aff = float((s + ap * ds) @ (z + ad * dz)) / m
        cen = min(1.0, (mu_aff / mu) ** 3) if mu > 0 else 0.0
        dx, ds, dz = _direction(model, F, D, E, s, z, sig, rd, rp, cen * mu - s * z - ds * dz)
        tau = min(max(0.99, 1.0 - 10.0 * mu), 1.0 - 1e-9)
        ap, ad = _step_to_boundary(s, ds, tau), _step_to_boundary(z, dz, tau)
        x = x + ap * dx
        s = s + ap * ds
        z = z + ad * dz
        _, g, D, E = model.values(x)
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
            _, g, D, E = model.values(x)
            rd = model.lagrangian_gradient(x, za, D, E)
            ga = np.where(active, g, 0.0)
            F = model.factor(za, D, E, sig, 0.0)
            if F is None:
                return None, None
            dx = model.solve(F, -rd - model.jac_t_dot(D, E, sig * ga))
            za = za - np.where(active, rho * (model.jac_dot(D, E, dx) + ga), 0.0)
            x = x + dx
        _, g, _, _ = model.values(x)
        violated = (g < -1e-13) & ~active
        negative = active & (za < -1e-9)
        if not violated.any() and not negative.any():
            return x, np.maximum(za, 0.0)
        active = (active | violated) & ~negative
    return None, None
