r"""The paper's point-to-point planning problem (its eq. 17), built and inspectable.

The chain of ``n`` modules is modelled as ``n`` rods between node positions
``O_0 = 0, O_1, ..., O_n``; the variable is ``X = (O_1, ..., O_n)`` in
:math:`R^{3n}` (node ``i`` occupies ``X[3(i-1):3i]``). With rod vectors
:math:`D_i = O_i - O_{i-1}` and rod lengths :math:`ls_i = |D_i|`:

.. math::

    \min_X \; f(X) = |S_t - O_n|^2 + \sum_i k_i\, ls_i^2

    \text{s.t.}\quad g(X) \ge 0, \qquad g = \begin{cases}
        ls_{\max}^2 - ls_n^2 & \text{(row 0)} \\
        ls_1^2 - ls_{\min}^2 & \text{(row 1)} \\
        ls_{i+1}^2 - ls_i^2,\; i = 1..n-1 & \text{(rows 2..n)} \\
        |O_i - O_b|^2 - l_b^2,\; i = 1..n & \text{(one block of n rows per sphere)}
    \end{cases}

so ``m = n + 1 + n * n_spheres`` constraints (``2n + 1`` for the paper's one
sphere). Every function here is a quadratic in ``X``: the Hessians of ``f``
and of every ``g_j`` are constant, ``2 (M kron I_3)`` for an ``n x n`` matrix
``M`` built from the difference matrix ``A`` (``D = A O``). The Lagrangian is
``L = f - lam^T g``, so its Hessian is

.. math::

    W = 2\,\big(e_n e_n^T + A^T \operatorname{diag}(k - C^T \lambda_{rod}) A
        - \operatorname{diag}(\textstyle\sum_b \lambda_{b})\big) \otimes I_3

with ``C`` the ``(n+1, n)`` matrix of the rod rows' coefficients on ``ls_i^2``.

The problem is not convex (the ``ls_min``, ordering and obstacle constraints
bound non-convex regions): solvers find local optima. With no active obstacle
the global optimum is explicit, see :meth:`PaperProblem.closed_form_optimum`.

Units: lengths in the caller's unit (the paper uses mm); ``f`` and ``g`` are
in that unit squared, so the multipliers and all Hessians are dimensionless.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from ... import kernels
from ..._checks import check_array, check_integer, check_real
from ...errors import InputError, PlanningError
from ...paper_data import PAPER_PARAMETERS, PAPER_WEIGHT
from .closed_form import rod_lengths
from .ipm import BandedPaperModel

__all__ = ["PaperProblem"]


def kkt_parts(st: float, comp: float, dual: float, primal: float) -> dict[str, float]:
    """The dict of :meth:`PaperProblem.kkt_components` from its four parts."""
    return {
        "stationarity": st,
        "complementarity": comp,
        "dual_infeasibility": dual,
        "primal_infeasibility": primal,
    }


def _exact_shape(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = check_array(value, name)
    if arr.shape != shape:
        raise InputError(name, f"array of shape {arr.shape}", f"expected shape {shape}")
    return arr.copy()


def _scalar_or_vector(value: Any, name: str, size: int) -> np.ndarray:
    if type(value) is float and 0.0 <= value < math.inf:  # the common case, without check_array
        return np.full(size, value)
    arr = check_array(value, name)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    elif arr.shape != (size,):
        raise InputError(
            name, f"array of shape {arr.shape}", f"expected a scalar or shape ({size},)"
        )
    if np.any(arr < 0):
        raise InputError(name, float(arr.min()), "every value must be >= 0")
    return arr.copy()


class PaperProblem:
    """Problem (17) of the paper in node-position space, with its derivatives.

    Parameters
    ----------
    target : array_like, shape (3,)
        The target point ``S_t`` for the last node ``O_n`` (length unit, e.g. mm).
    n_modules : int
        Number of modules (rods) ``n >= 1``.
    rod_min, rod_max : float
        Bounds ``0 < ls_min < ls_max`` on the rod lengths (length unit).
    weights : float or array_like, shape (n,)
        Weights ``k_i >= 0`` of the rod-length terms (dimensionless).
    spheres : iterable of (center, radius), optional
        Spherical obstacles, each a centre, shape (3,), and a radius > 0; an
        object with ``center`` and ``radius`` attributes (e.g.
        :class:`vgt.obstacles.Sphere`) is accepted too. Only the nodes are kept
        out of them. Default: none.
    x0 : array_like, shape (3n,) or (n, 3), optional
        Starting point for a solver. Default: the straight chain along ``x``,
        ``O_i = (i (ls_min + ls_max) / 2, 0, 0)``. The paper's example passes
        its own ``X_0 = (800 i, 0, 0)``.
    lambda0 : float or array_like, shape (m,), optional
        Starting multiplier estimates (>= 0, dimensionless). Default 0.

    Raises
    ------
    InputError
        If an argument has a wrong shape, a non-finite value, or is out of
        range (``n < 1``, ``rod_min <= 0``, ``rod_min >= rod_max``, a radius
        <= 0, a negative weight or multiplier).
    """

    target: np.ndarray
    n: int
    rod_min: float
    rod_max: float
    weights: np.ndarray
    sphere_centers: np.ndarray
    sphere_radii: np.ndarray
    x0: np.ndarray
    lambda0: np.ndarray

    def __init__(
        self,
        target: Any,
        n_modules: int,
        rod_min: float,
        rod_max: float,
        weights: Any = PAPER_WEIGHT,
        spheres: Iterable[Any] = (),
        x0: Any = None,
        lambda0: Any = 0.0,
    ) -> None:
        self.target = _exact_shape(target, "target", (3,))
        self.n = check_integer(n_modules, "n_modules", 1)
        self.rod_min = check_real(rod_min, "rod_min", 0.0, strict=True, finite=True)
        self.rod_max = check_real(rod_max, "rod_max", 0.0, strict=True, finite=True)
        if not self.rod_min < self.rod_max:
            raise InputError("rod_max", rod_max, f"must be > rod_min = {self.rod_min}")
        self.weights = _scalar_or_vector(weights, "weights", self.n)

        centers, radii = [], []
        for b, sphere in enumerate(spheres):
            if hasattr(sphere, "center") and hasattr(sphere, "radius"):
                center, radius = sphere.center, sphere.radius
            else:
                try:
                    center, radius = sphere
                except (TypeError, ValueError) as err:
                    raise InputError(f"spheres[{b}]", sphere, "expected (center, radius)") from err
            centers.append(_exact_shape(center, f"spheres[{b}].center", (3,)))
            radii.append(check_real(radius, f"spheres[{b}].radius", 0.0, strict=True, finite=True))
        self.sphere_centers = np.reshape(np.array(centers, dtype=float), (len(centers), 3))
        self.sphere_radii = np.array(radii, dtype=float)

        self.x0, self.lambda0 = self.start(x0, lambda0)

    def retargeted(self, target: np.ndarray) -> PaperProblem:
        """A copy of the problem with another target (shape (3,), already checked finite).

        Everything else (rods, weights, spheres, starts) is shared with this
        problem, which is never modified by the solvers: re-targeting costs a
        shallow copy instead of building and validating the problem again.
        """
        other = object.__new__(type(self))
        other.__dict__.update(self.__dict__)  # copy.copy, without its generic protocol's cost
        other.target = np.array(target, dtype=float)
        other.__dict__.pop("_model", None)  # built again for the new target when needed
        return other

    def start(self, x0: Any = None, lambda0: Any = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Validate a start: ``x0``, shape (3n,) or (n, 3), and ``lambda0``, scalar or (m,).

        ``x0=None`` gives the straight chain ``O_i = (i (ls_min + ls_max) / 2, 0, 0)``.

        Returns
        -------
        x0 : ndarray, shape (3n,)
        lambda0 : ndarray, shape (m,)

        Raises
        ------
        InputError
            On a wrong shape, a non-finite value or a negative multiplier.
        """
        if x0 is None:
            step = 0.5 * (self.rod_min + self.rod_max)
            nodes = np.zeros((self.n, 3))
            nodes[:, 0] = step * np.arange(1, self.n + 1)
            x0 = nodes.ravel()
        else:
            arr = check_array(x0, "x0")
            if arr.shape not in ((3 * self.n,), (self.n, 3)):
                raise InputError(
                    "x0",
                    f"array of shape {arr.shape}",
                    f"expected shape ({3 * self.n},) or ({self.n}, 3)",
                )
            x0 = arr.ravel().copy()
        return x0, _scalar_or_vector(lambda0, "lambda0", self.m)

    # ------------------------------------------------------------------ sizes
    @classmethod
    def paper_example(cls, target: Any, **overrides: Any) -> PaperProblem:
        """Build the paper's Table 1 problem (n = 3, mm) for ``target``, shape (3,).

        Keyword arguments override the constructor's arguments (e.g. ``spheres``).
        """
        params = {**PAPER_PARAMETERS, **overrides}
        return cls(target, **params)

    @functools.cached_property
    def _model(self) -> BandedPaperModel:
        """The functions of (17), written once in the compiled kernel, in the caller's unit."""
        return BandedPaperModel(
            self.n,
            self.weights,
            self.rod_min,
            self.rod_max,
            self.target,
            self.sphere_centers,
            self.sphere_radii,
            scale=1.0,
        )

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, float, float, np.ndarray, np.ndarray]:
        """``(weights, rod_min, rod_max, sphere_centers, sphere_radii)``: the kernels' view."""
        return self.weights, self.rod_min, self.rod_max, self.sphere_centers, self.sphere_radii

    @property
    def n_spheres(self) -> int:
        """Number of spherical obstacles."""
        return len(self.sphere_radii)

    @property
    def m(self) -> int:
        """Number of constraints, ``n + 1 + n * n_spheres``."""
        return self.n + 1 + self.n * self.n_spheres

    @property
    def constraint_names(self) -> list[str]:
        """One label per constraint row, in order (node and rod numbers 1-based)."""
        n = self.n
        names = [f"rod_max[{n}]", "rod_min[1]"]
        names += [f"order[{i},{i + 1}]" for i in range(1, n)]
        names += [f"sphere{b}[node {i}]" for b in range(self.n_spheres) for i in range(1, n + 1)]
        return names

    def nodes(self, X: Any) -> np.ndarray:
        """Node positions ``O_1..O_n``, shape (n, 3), of ``X``, shape (3n,)."""
        X = np.asarray(X, dtype=float)
        if X.shape != (3 * self.n,):
            raise InputError("X", f"array of shape {X.shape}", f"expected shape ({3 * self.n},)")
        return X.reshape(self.n, 3)

    def _nodes_c(self, X: Any) -> np.ndarray:
        """:meth:`nodes` as the kernels take them: C-contiguous float64, shape (n, 3)."""
        return np.ascontiguousarray(self.nodes(X))

    # -------------------------------------------------------------- objective
    def objective(self, X: Any) -> float:
        """Objective ``f(X) = |S_t - O_n|^2 + sum_i k_i ls_i^2`` (length unit squared)."""
        return self._model.objective(self._nodes_c(X))

    def gradient(self, X: Any) -> np.ndarray:
        """Gradient of ``f``, shape (3n,): ``2 k_j D_j - 2 k_{j+1} D_{j+1} (+ 2 (O_n - S_t))``."""
        return self._model.lagrangian_gradient(self._nodes_c(X), None).ravel()

    def hessian(self, X: Any = None) -> np.ndarray:
        """Hessian of ``f``, shape (3n, 3n), constant: ``2 (e_n e_n^T + A^T K A) kron I_3``."""
        return self._hessians(*self._model.hessian_tridiagonal(None))

    def _hessians(self, w: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``2 (M kron I_3)``, shape (..., 3n, 3n), for the tridiagonal ``M`` of ``(w, d)``.

        ``d`` (..., n) its diagonal, ``-w[..., 1:]`` its off-diagonal
        (:meth:`~vgt.planning.paper.ipm.BandedPaperModel.hessian_tridiagonal`).
        """
        n = self.n
        M = np.zeros((*d.shape[:-1], n, n))
        idx = np.arange(n)
        M[..., idx, idx] = d
        M[..., idx[1:], idx[:-1]] = M[..., idx[:-1], idx[1:]] = -w[..., 1:]
        W = M[..., :, None, :, None] * np.eye(3)[:, None, :]
        return 2.0 * W.reshape(*d.shape[:-1], 3 * n, 3 * n)

    # ------------------------------------------------------------ constraints
    def constraints(self, X: Any) -> np.ndarray:
        """Constraint values ``g(X)``, shape (m,), feasible where all are >= 0."""
        return self._model.constraints(self._nodes_c(X))

    def jacobian(self, X: Any) -> np.ndarray:
        """Constraint Jacobian ``H = dg/dX``, shape (m, 3n)."""
        return self._model.jacobian(self._nodes_c(X))

    def constraint_hessians(self, X: Any = None) -> np.ndarray:
        """Hessians of every ``g_j``, shape (m, 3n, 3n), constant in ``X``."""
        return self._hessians(*self._model.hessian_tridiagonal(-np.eye(self.m), objective=False))

    def _check_lam(self, lam: Any) -> np.ndarray:
        lam = np.asarray(lam, dtype=float)
        if lam.shape != (self.m,):
            raise InputError("lam", f"array of shape {lam.shape}", f"expected shape ({self.m},)")
        return lam

    def lagrangian_gradient(self, X: Any, lam: Any) -> np.ndarray:
        """Gradient of ``L = f - lam^T g`` in ``X``, shape (3n,)."""
        lam = np.ascontiguousarray(self._check_lam(lam))
        return self._model.lagrangian_gradient(self._nodes_c(X), lam).ravel()

    def lagrangian_hessian(self, X: Any, lam: Any) -> np.ndarray:
        """Hessian ``W = Hess f - sum_j lam_j Hess g_j``, shape (3n, 3n) (eq. 26).

        All functions are quadratic, so ``W`` depends on ``lam`` only; ``X`` is
        accepted for the usual signature.
        """
        return self._hessians(*self._model.hessian_tridiagonal(self._check_lam(lam)))

    # ----------------------------------------------------------- optimality
    def max_violation(self, X: Any) -> float:
        """Largest constraint violation ``max_j max(0, -g_j(X))`` (length unit squared)."""
        return float(max(0.0, -np.min(self.constraints(X))))

    def kkt_components(self, X: Any, lam: Any) -> dict[str, float]:
        """Return the parts of the KKT residual at ``(X, lam)``, all absolute (unscaled).

        Returns
        -------
        dict
            ``stationarity = ||grad f - H^T lam||_inf`` (length unit),
            ``complementarity = max_j |lam_j g_j|`` (length unit squared),
            ``dual_infeasibility = max(0, -min_j lam_j)``,
            ``primal_infeasibility = max(0, -min_j g_j)`` (length unit squared).
        """
        lam = np.ascontiguousarray(self._check_lam(lam))  # the kernel does not check bounds
        return self.kkt_certificate(np.ascontiguousarray(self.nodes(X)), lam)[0]

    def kkt_certificate(self, x: np.ndarray, lam: np.ndarray) -> tuple[dict[str, float], float]:
        """:meth:`kkt_components` and ``f`` at nodes ``x`` (n, 3) with ``lam`` (m,), unchecked.

        One O(n) pass of the compiled certificate
        (``vgt.kernels.paper.kkt_certificate``, the one place the parts are
        computed); ``x`` and ``lam`` must be C-contiguous float64 of those shapes.
        """
        st, comp, dual, primal, f = kernels.paper.kkt_certificate(
            x, lam, self.target, *self.kernel_arrays
        )
        return kkt_parts(st, comp, dual, primal), f

    def kkt_residual(self, X: Any, lam: Any) -> float:
        """KKT residual: the largest of the four :meth:`kkt_components`.

        Zero exactly at a KKT point of problem (17) with multipliers ``lam``.
        The parts carry different units (see :meth:`kkt_components`); the
        residual is not scaled, so compare it with tolerances in those units.
        """
        return max(self.kkt_components(X, lam).values())

    def least_squares_multipliers(self, X: Any, active_tol: float | None = None) -> np.ndarray:
        """Multipliers ``lam >= 0``, shape (m,), best fitting stationarity at ``X``.

        Solves ``min ||grad f - H_A^T lam_A||_2`` over ``lam_A >= 0`` for the
        constraints with ``|g_j| <= active_tol`` (default ``1e-9 rod_max^2``)
        by non-negative least squares; the others get 0. Use it to check that
        a point that did not come with multipliers is a KKT point.
        """
        from scipy.optimize import nnls

        tol = 1e-9 * self.rod_max**2 if active_tol is None else float(active_tol)
        g = self.constraints(X)
        active = np.abs(g) <= tol
        lam = np.zeros(self.m)
        if np.any(active):
            lam[active], _ = nnls(self.jacobian(X)[active].T, self.gradient(X))
        return lam

    def closed_form_optimum(self) -> np.ndarray:
        r"""Global optimum of problem (17) without the obstacle rows, shape (3n,).

        Every rod points along ``u = S_t/|S_t|``, ``O_i = (ls_1 + ... + ls_i) u``.
        The lengths minimise ``(|S_t| - sum ls)^2 + sum k_i ls_i^2`` subject to
        ``ls_min <= ls_1 <= ... <= ls_n <= ls_max``, solved exactly by
        ``vgt.planning.paper.closed_form.rod_lengths``. For equal weights
        ``ls_i = clip(|S_t| / (n + k), ls_min, ls_max)``.

        It is the global optimum when ``t >= 0``, since then no chain with the
        same lengths gets closer to ``S_t``. Whether it clears the spheres is
        not checked: test ``max_violation`` of the result.

        Raises
        ------
        PlanningError
            If a weight is 0 or ``|S_t| < n ls_min`` (then the chain can fold
            onto the target and the optimum is not unique).
        """
        k, n = self.weights, self.n
        dist = float(np.linalg.norm(self.target))
        if np.any(k <= 0):
            raise PlanningError("closed form needs every weight k_i > 0", problem=self)
        if dist < n * self.rod_min:
            raise PlanningError(
                f"closed form needs |S_t| = {dist:.6g} >= n * rod_min = {n * self.rod_min:.6g}",
                problem=self,
            )
        ls = rod_lengths(dist, k, self.rod_min, self.rod_max)
        u = self.target / dist
        return (np.cumsum(ls)[:, None] * u[None, :]).ravel()

    def __repr__(self) -> str:
        return (
            f"PaperProblem(target={self.target.tolist()}, n_modules={self.n}, "
            f"rod_min={self.rod_min}, rod_max={self.rod_max}, "
            f"n_spheres={self.n_spheres}, m={self.m})"
        )
