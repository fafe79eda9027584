r"""Plan many targets of the paper's problem (17) in one call.

:func:`plan_paper_batch` solves problem (17) for ``k`` targets that share
everything else (``n``, rod bounds, weights, spheres). The closed-form path
of :func:`~vgt.planning.paper.fast.solve_paper_fast` is evaluated for all targets
at once in numpy -- nodes, explicit multipliers and the full KKT
certificate, shape ``(k, ...)`` -- and only the targets it does not certify
(an obstacle in the way, ``|S_t| < n rod_min``) go through the per-target
solver. Each target's answer is the one :func:`solve_paper_fast` gives.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._checks import check_array
from ...errors import InputError
from ..result import FEASIBILITY_TOL
from .closed_form import equal_weight_chains
from .fast import solve_paper_fast
from .problem import PaperProblem

__all__ = ["BatchResult", "plan_paper_batch"]


@dataclass
class BatchResult:
    """Plans of ``k`` targets; row ``i`` is what :func:`solve_paper_fast` returns for target ``i``.

    Attributes
    ----------
    targets : ndarray, shape (k, 3)
        The targets ``S_t`` (length unit).
    status : ndarray of str, shape (k,)
        A :data:`~vgt.planning.STATUS_MESSAGES` key per target.
    nodes : ndarray, shape (k, n, 3)
        Node positions ``O_1..O_n`` (length unit).
    tip : ndarray, shape (k, 3)
        The last node ``O_n`` (length unit).
    objective : ndarray, shape (k,)
        Objective values (length unit squared).
    kkt_residual : ndarray, shape (k,)
        :meth:`PaperProblem.kkt_residual` at each plan.
    max_violation : ndarray, shape (k,)
        Largest constraint violation (length unit squared).
    multipliers : ndarray, shape (k, m)
        Multipliers of ``g >= 0`` (dimensionless).
    closed_form : ndarray of bool, shape (k,)
        True where the vectorised closed form was certified.
    solve_time : float
        Wall-clock time of the whole call (s).
    """

    targets: np.ndarray
    status: np.ndarray
    nodes: np.ndarray
    tip: np.ndarray
    objective: np.ndarray
    kkt_residual: np.ndarray
    max_violation: np.ndarray
    multipliers: np.ndarray
    closed_form: np.ndarray
    solve_time: float = 0.0

    @property
    def success(self) -> np.ndarray:
        """Bool array, shape (k,): converged and ``max_violation <= FEASIBILITY_TOL``."""
        return (self.status == "converged") & (self.max_violation <= FEASIBILITY_TOL)

    def __len__(self) -> int:
        return len(self.status)


def _batch_closed_form(targets, n, rod_min, rod_max, k0, centers, radii, kkt_tol):
    """Vectorised closed form for equal weights ``k0``: nodes, multipliers, certificate.

    Returns ``(ok, x, lam, parts)`` with ``ok`` shape (k,), ``x`` (k, n, 3),
    ``lam`` (k, m) and ``parts`` a dict of (k,) arrays like
    :meth:`PaperProblem.kkt_components`.
    """
    K = len(targets)
    nb = len(radii)
    m = n + 1 + n * nb
    applies, x, lam = equal_weight_chains(targets, n, rod_min, rod_max, k0, m)
    # Certificate, exactly as PaperProblem.kkt_components defines it.
    D = x.copy()
    D[:, 1:] -= x[:, :-1]
    ls2 = np.einsum("kij,kij->ki", D, D)
    g = np.empty((K, m))
    g[:, 0] = rod_max**2 - ls2[:, -1]
    g[:, 1] = ls2[:, 0] - rod_min**2
    g[:, 2 : n + 1] = np.diff(ls2, axis=1)
    nu = np.concatenate((lam[:, 1:2], lam[:, 2 : n + 1], lam[:, 0:1]), axis=1)
    G = (2.0 * (k0 + np.diff(nu, axis=1)))[:, :, None] * D
    st = G
    st[:, :-1] -= G[:, 1:]
    r = targets - x[:, -1]
    st[:, -1] -= 2.0 * r
    if nb:
        E = x[:, None, :, :] - centers[None, :, None, :]
        g[:, n + 1 :] = (np.einsum("kbij,kbij->kbi", E, E) - radii[None, :, None] ** 2).reshape(
            K, -1
        )
    parts = {
        "stationarity": np.abs(st).max(axis=(1, 2)),
        "complementarity": np.abs(lam * g).max(axis=1),
        "dual_infeasibility": np.maximum(0.0, -lam.min(axis=1)),
        "primal_infeasibility": np.maximum(0.0, -g.min(axis=1)),
    }
    ok = (
        applies
        & (parts["stationarity"] <= kkt_tol * rod_max)
        & (parts["complementarity"] <= kkt_tol * rod_max**2)
        & (parts["dual_infeasibility"] <= kkt_tol)
        & (parts["primal_infeasibility"] <= FEASIBILITY_TOL)
    )
    objective = np.einsum("ij,ij->i", r, r) + k0 * ls2.sum(axis=1)
    return ok, x, lam, parts, objective


def plan_paper_batch(
    targets: Any,
    n_modules: int = 3,
    rod_min: float = 740.0,
    rod_max: float = 850.0,
    weights: Any = 0.01,
    spheres: Iterable[Any] = (),
    *,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> BatchResult:
    """Solve problem (17) for many targets that share the other data.

    Parameters
    ----------
    targets : array_like, shape (k, 3)
        Targets ``S_t`` (length unit, e.g. mm).
    n_modules : int
        Number of modules ``n``.
    rod_min, rod_max : float
        Rod-length bounds (length unit). Defaults: the paper's 740 and 850.
    weights : float or array_like, shape (n,)
        Weights ``k_i`` (dimensionless). Default: the paper's 0.01.
    spheres : iterable of (center, radius), optional
        Spherical obstacles, as for :class:`PaperProblem`.
    progress : callable, optional
        Called as ``progress(done, total)`` after the vectorised pass and
        after every target solved on its own (e.g. to drive a progress bar).
    **options
        Passed to :func:`solve_paper_fast` (e.g. ``kkt_tol``, ``max_iter``,
        ``sides``); unknown names raise ``TypeError`` there.

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        On bad targets or problem data (checked once, by :class:`PaperProblem`).
    """
    t0 = time.perf_counter()
    targets = check_array(targets, "targets")
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise InputError("targets", f"array of shape {targets.shape}", "expected shape (k, 3)")
    K = len(targets)
    spheres = list(spheres)
    template = PaperProblem(
        targets[0] if K else np.ones(3), n_modules, rod_min, rod_max, weights, spheres
    )
    n, m = template.n, template.m
    kkt_tol = float(options.get("kkt_tol", 1e-9))
    status = np.full(K, "converged", dtype=object)
    x = np.zeros((K, n, 3))
    lam = np.zeros((K, m))
    objective = np.zeros(K)
    kkt = np.zeros(K)
    viol = np.zeros(K)
    done = np.zeros(K, dtype=bool)
    k = template.weights
    if K and k[0] > 0 and np.all(k == k[0]) and options.get("use_closed_form", True):
        ok, xc, lc, parts, fc = _batch_closed_form(
            targets,
            n,
            template.rod_min,
            template.rod_max,
            float(k[0]),
            template.sphere_centers,
            template.sphere_radii,
            kkt_tol,
        )
        x[ok], lam[ok], objective[ok] = xc[ok], lc[ok], fc[ok]
        kkt[ok] = np.maximum.reduce([parts[p][ok] for p in parts])
        viol[ok] = parts["primal_infeasibility"][ok]
        done = ok
    n_done = int(done.sum())
    if progress is not None:
        progress(n_done, K)
    for i in np.flatnonzero(~done):
        prob = PaperProblem(targets[i], n, template.rod_min, template.rod_max, k, spheres)
        res = solve_paper_fast(prob, **options)
        status[i] = res.status
        x[i] = res.nodes
        lam[i] = res.multipliers
        objective[i] = res.objective
        kkt[i] = res.kkt_residual
        viol[i] = res.max_violation
        n_done += 1
        if progress is not None:
            progress(n_done, K)
    return BatchResult(
        targets=targets,
        status=status.astype(str),
        nodes=x,
        tip=x[:, -1].copy() if K else np.zeros((0, 3)),
        objective=objective,
        kkt_residual=kkt,
        max_violation=viol,
        multipliers=lam,
        closed_form=done,
        solve_time=time.perf_counter() - t0,
    )
