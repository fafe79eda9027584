r"""Plan many targets of the paper's problem (17) in one call.

:func:`plan_paper_batch` (a scene's problem) and :func:`solve_paper_batch` (a
:class:`PaperProblem`'s data) solve problem (17) for ``k`` targets that share
everything else (``n``, rod bounds, weights, spheres). The closed-form path
of :func:`~vgt.planning.paper.fast.solve_paper_fast` is evaluated for all targets
in one compiled call (``vgt.kernels.paper.batch_closed_form_certificate``) --
nodes, explicit multipliers and the full KKT certificate, shape ``(k, ...)``
-- and only the targets it does not certify
(an obstacle in the way, ``|S_t| < n rod_min``) go through the per-target
solver. Each target's answer is the one :func:`solve_paper_fast` gives.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._checks import check_array
from ...errors import InputError
from ...kernels.paper import batch_closed_form_certificate
from ...scene import Scene
from .._options import check_keyword_options
from ..result import FEASIBILITY_TOL
from .fast import solve_paper_fast
from .problem import PaperProblem

__all__ = ["BatchResult", "plan_paper_batch", "solve_paper_batch"]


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


def plan_paper_batch(
    scene: Scene,
    targets: Any,
    *,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> BatchResult:
    """Solve problem (17) of ``scene`` for many targets ``(k, 3)``: :func:`solve_paper_batch`.

    The problem's data are the scene's rod model (``scene.paper``), number of
    modules and spheres; ``targets``, ``progress`` and ``options`` are as for
    :func:`solve_paper_batch`. Raises :class:`~vgt.errors.InputError` as it
    does, and for a scene with a capsule or box (the paper's model knows
    spheres only).
    """
    from .scene_problem import paper_problem

    t0 = time.perf_counter()
    targets = _check_targets(targets)
    # the scene's problem has the default start already (built without overrides)
    template = paper_problem(scene, targets[0] if len(targets) else np.ones(3))
    return _solve_checked(template, targets, progress, options, t0, default_start=True)


def _check_targets(targets: Any) -> np.ndarray:
    targets = check_array(targets, "targets")
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise InputError("targets", f"array of shape {targets.shape}", "expected shape (k, 3)")
    return targets


def solve_paper_batch(
    problem: PaperProblem,
    targets: Any,
    *,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> BatchResult:
    """Solve ``problem`` (its data, not its target) for each of many targets.

    Parameters
    ----------
    problem : PaperProblem
        The shared data: ``n``, rod bounds, weights, spheres; its own target
        and start are not used.
    targets : array_like, shape (k, 3)
        Targets ``S_t`` (length unit, e.g. mm).
    progress : callable, optional
        Called as ``progress(done, total)`` after the vectorised pass and
        after every target solved on its own (e.g. to drive a progress bar).
    **options
        Passed to :func:`solve_paper_fast` (e.g. ``kkt_tol``, ``max_iter``,
        ``sides``).

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        On bad targets or an unknown option.
    """
    t0 = time.perf_counter()
    return _solve_checked(problem, _check_targets(targets), progress, options, t0, False)


def _solve_checked(
    problem: PaperProblem,
    targets: np.ndarray,
    progress: Callable[[int, int], None] | None,
    options: dict[str, Any],
    t0: float,
    default_start: bool,
) -> BatchResult:
    """:func:`solve_paper_batch` for ``targets`` already checked, shape (k, 3).

    ``default_start`` says that ``problem`` has the default start already.
    """
    check_keyword_options(solve_paper_fast, options, "the batch solver")
    K, n, m = len(targets), problem.n, problem.m
    out = _BatchArrays.empty(K, n, m)
    if K and options.get("use_closed_form", True):
        _kernel_closed_form(problem, targets, float(options.get("kkt_tol", 1e-9)), out)
    n_done = int(np.count_nonzero(out.done))
    if progress is not None:
        progress(n_done, K)
    if n_done < K:
        # the shared data is validated once: each target gets a re-targeted copy
        # with the default start (the solver never writes the problem)
        template = problem
        if not default_start:
            template = problem.retargeted(problem.target)
            template.x0, template.lambda0 = template.start()
        for i in np.flatnonzero(~out.done):
            out.store(int(i), solve_paper_fast(template.retargeted(targets[i]), **options))
            n_done += 1
            if progress is not None:
                progress(n_done, K)
    return BatchResult(
        targets=targets,
        status=out.statuses(),
        nodes=out.x,
        tip=out.x[:, -1].copy() if K else np.zeros((0, 3)),
        objective=out.objective,
        kkt_residual=out.kkt,
        max_violation=out.viol,
        multipliers=out.lam,
        closed_form=out.done,
        solve_time=time.perf_counter() - t0,
    )


def _kernel_closed_form(
    problem: PaperProblem, targets: np.ndarray, kkt_tol: float, out: _BatchArrays
) -> None:
    """Fill ``out`` where the closed form is certified, in one kernel call.

    ``vgt.kernels.paper.batch_closed_form_certificate`` runs, target by
    target, the closed form and certificate of :func:`solve_paper_fast`, so
    these rows are exactly what it returns. Rows not certified are solved afterwards.
    """
    batch_closed_form_certificate(
        np.ascontiguousarray(targets),
        *problem.kernel_arrays,
        kkt_tol,
        FEASIBILITY_TOL,
        out.x,
        out.lam,
        out.objective,
        out.kkt,
        out.viol,
        out.done.view(np.uint8),
    )


@dataclass
class _BatchArrays:
    """The per-target arrays a batch fills."""

    status: np.ndarray | None
    x: np.ndarray
    lam: np.ndarray
    objective: np.ndarray
    kkt: np.ndarray
    viol: np.ndarray
    done: np.ndarray

    def statuses(self) -> np.ndarray:
        """The status of every target, a str array, shape (k,).

        Without a store every target is a certified closed form: ``"converged"``,
        made without the object array (its ``astype(str)`` costs 0.1 us a target).
        """
        if self.status is None and len(self.done):
            return np.full(len(self.done), "converged")  # dtype <U9, as astype(str) gives
        status = np.full(0, "", dtype=object) if self.status is None else self.status
        return status.astype(str)

    @classmethod
    def empty(cls, K: int, n: int, m: int) -> _BatchArrays:
        return cls(
            None,  # made by the first store (most batches are all closed form)
            np.zeros((K, n, 3)),
            np.zeros((K, m)),
            np.zeros(K),
            np.zeros(K),
            np.zeros(K),
            np.zeros(K, dtype=bool),
        )

    def store(self, i: int, res: Any) -> None:
        if self.status is None:
            self.status = np.full(len(self.done), "converged", dtype=object)
        self.status[i] = res.status
        self.x[i] = res.nodes
        self.lam[i] = res.multipliers
        self.objective[i] = res.objective
        self.kkt[i] = res.kkt_residual
        self.viol[i] = res.max_violation
