"""Problem (17) in dense numpy, independent of vgt: an oracle for its compiled kernel.

Written from the paper's definition with the difference matrix ``A`` (``D = A O``,
``O`` the nodes stacked as an (n, 3) array): every rod row is ``|e_i^T A O|^2``
and every sphere row ``|e_i^T O - c_b|^2``, so their gradients are ``2 A^T e_i
e_i^T A O`` and ``2 e_i (O_i - c_b)^T`` and their Hessians ``2 (A^T e_i e_i^T A)
kron I_3`` and ``2 (e_i e_i^T) kron I_3``. Dense matrices only: no band, no
stencil, no recursion, so that it shares no arithmetic with the kernel's
O(n) loops.
"""

from __future__ import annotations

import numpy as np


def difference_matrix(n: int) -> np.ndarray:
    """``A`` (n, n) with ``(A O)_i = O_i - O_{i-1}`` (``O_{-1}`` the base)."""
    return np.eye(n) - np.eye(n, k=-1)


def rod_rows(n: int) -> np.ndarray:
    """``C`` (n + 1, n): the rod rows as combinations of the ``ls_i^2`` (constants aside)."""
    C = np.zeros((n + 1, n))
    C[0, n - 1] = -1.0
    C[1, 0] = 1.0
    for i in range(1, n):
        C[1 + i, i] = 1.0
        C[1 + i, i - 1] = -1.0
    return C


class Problem17Oracle:
    """Problem (17) of ``PaperProblem``'s data in dense numpy (the caller's unit).

    Parameters
    ----------
    target : ndarray, shape (3,)
    weights : ndarray, shape (n,)
    rod_min, rod_max : float
    centers : ndarray, shape (nb, 3)
    radii : ndarray, shape (nb,)
    """

    def __init__(self, target, weights, rod_min, rod_max, centers, radii):
        self.S = np.asarray(target, float)
        self.k = np.asarray(weights, float)
        self.n = len(self.k)
        self.rod_min, self.rod_max = float(rod_min), float(rod_max)
        self.c = np.asarray(centers, float).reshape(-1, 3)
        self.R = np.asarray(radii, float)
        self.nb = len(self.R)
        self.m = self.n + 1 + self.n * self.nb
        self.A = difference_matrix(self.n)
        self.C = rod_rows(self.n)

    @classmethod
    def of(cls, problem):
        """The oracle of a ``PaperProblem``."""
        return cls(problem.target, *problem.kernel_arrays)

    def objective(self, O: np.ndarray) -> float:
        r = self.S - O[-1]
        D = self.A @ O
        return float(r @ r + np.sum(self.k * np.sum(D * D, axis=1)))

    def constraints(self, O: np.ndarray) -> np.ndarray:
        D = self.A @ O
        ls2 = np.sum(D * D, axis=1)
        const = np.zeros(self.n + 1)
        const[0], const[1] = self.rod_max**2, -(self.rod_min**2)
        rods = self.C @ ls2 + const
        spheres = [np.sum((O - c) ** 2, axis=1) - r**2 for c, r in zip(self.c, self.R, strict=True)]
        return np.concatenate([rods, *spheres])

    def gradient(self, O: np.ndarray) -> np.ndarray:
        """``grad f``, shape (3n,)."""
        G = 2.0 * self.A.T @ (self.k[:, None] * (self.A @ O))
        G[-1] -= 2.0 * (self.S - O[-1])
        return G.ravel()

    def jacobian(self, O: np.ndarray) -> np.ndarray:
        """``dg/dX``, shape (m, 3n)."""
        D = self.A @ O
        rows = []
        for j in range(self.n + 1):  # d(C_j . ls2) = sum_i C_ji 2 A^T e_i D_i^T
            rows.append((2.0 * self.A.T @ (self.C[j][:, None] * D)).ravel())
        for c in self.c:
            for i in range(self.n):
                row = np.zeros((self.n, 3))
                row[i] = 2.0 * (O[i] - c)
                rows.append(row.ravel())
        return np.array(rows).reshape(self.m, 3 * self.n)

    def lagrangian_gradient(self, O: np.ndarray, lam: np.ndarray) -> np.ndarray:
        return self.gradient(O) - self.jacobian(O).T @ lam

    def objective_hessian(self) -> np.ndarray:
        """Hessian of ``f``, (3n, 3n)."""
        e = np.zeros((self.n, self.n))
        e[-1, -1] = 1.0
        return 2.0 * np.kron(e + self.A.T @ np.diag(self.k) @ self.A, np.eye(3))

    def constraint_hessians(self) -> np.ndarray:
        """Hessians of every ``g_j``, (m, 3n, 3n)."""
        out = [
            2.0 * np.kron(self.A.T @ np.diag(self.C[j]) @ self.A, np.eye(3))
            for j in range(self.n + 1)
        ]
        for _ in range(self.nb):
            for i in range(self.n):
                e = np.zeros((self.n, self.n))
                e[i, i] = 1.0
                out.append(2.0 * np.kron(e, np.eye(3)))
        return np.array(out)

    def lagrangian_hessian(self, lam: np.ndarray) -> np.ndarray:
        return self.objective_hessian() - np.tensordot(lam, self.constraint_hessians(), axes=1)

    def newton_matrix(self, O, lam, sig, delta) -> np.ndarray:
        """The interior point's ``W(lam) + J^T diag(sig) J + delta I``, (3n, 3n)."""
        J = self.jacobian(O)
        return self.lagrangian_hessian(lam) + J.T @ (sig[:, None] * J) + delta * np.eye(3 * self.n)


def band_factor_matrix(F: np.ndarray) -> np.ndarray:
    """``L L^T`` (N, N) of a lower band Cholesky factor in LAPACK's storage, ``F`` (N, kd + 1)."""
    N, w = F.shape
    L = np.zeros((N, N))
    for col in range(N):
        for d in range(w):
            if col + d < N:
                L[col + d, col] = F[col, d]
    return L @ L.T
