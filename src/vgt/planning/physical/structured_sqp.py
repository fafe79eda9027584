r"""An SQP for the physical problem with exact tip and normal Hessians (one solve).

Variables: the scaled actuators ``y = (x - l_min) / w`` in ``[0, 1]^{3n}``;
rows in units of the batten ``L`` (as :class:`~.problem.PhysicalProblem` scales them,
so the multipliers and the KKT residual mean the same). Each iteration:

1. evaluate the chain (:class:`~.compiled_model.CompiledChainModel`): tip,
   normal, the member x obstacle pairs a bounding-sphere screen keeps, and
   (compiled model) the self pairs, members of modules two or more apart
   within ``required_self + slack`` of contact (``vgt.kernels.self_clearance``'s
   screen: none for a straight or gently bent chain), rows
   ``d_ab - 2 rho - required_self >= 0`` after the obstacle rows, keyed
   ``(-1 - a, b)`` (``vgt.kernels.chain_point``);
2. the Hessian of the Lagrangian, exact in the tip and normal terms
   (``"exact"``: ``-lambda_eq . tip''``; ``"reach"``: Gauss-Newton
   ``J^T J`` plus the residual times ``tip''``), the objective's own exact
   Hessian (identity for the motion term, block diagonal for the rod
   term), and the clearance pairs' curvature weighted by the previous QP's
   multipliers (none where that QP's elastic slack was active: those
   multipliers are the slack's cost, ``vgt.kernels.sqp_terms.ELASTIC_ACTIVE``).
   It is made positive definite (:func:`sqp_terms.convexify`: along the
   active rows, then along those and the variables on a bound, then by a
   multiple of the identity) until a Cholesky
   factorisation succeeds;
3. a convex QP (a dual active-set method, ``vgt.kernels.dual_qp``, for
   small problems, PIQP's dense solver otherwise) with the linearised tip equality,
   clearance rows made elastic by one slack variable (so the QP is always
   feasible; a violated row that the step cannot change, its Jacobian row
   zero, is taken as met: :func:`sqp_terms.qp_row_values`), and the stroke
   intersected with a trust box;
4. an l1 merit line search, with a second-order correction of the tip
   (minimum-norm, repeated from the corrected point up to :data:`SOC_STEPS`
   times while each correction halves the violation) before backtracking.

It stops when the KKT residual of the current point with the QP's
multipliers (same measure as :meth:`~.problem.PhysicalProblem.kkt`) is below the
tolerance, or, in ``"reach"``, when the tip is on the goal.

The terms of an iteration (linearisation, merit, KKT residual, the elastic
QP's matrices, the convexification, the chain curvature) are compiled kernels of
``vgt.kernels.sqp_terms``, one call each (their numpy oracle is in the tests,
tests/support/structured_oracle.py).

An iteration is three kernel calls: :func:`sqp_terms.iteration_terms` (the point's rates,
the module second derivatives, the linearisation, the QP Hessian),
:func:`sqp_terms.dense_step` (the QP, its dual active-set solve, KKT
residual, step summary; where that solve fails, or above :data:`SMALL_QP`
variables, :func:`sqp_terms.dense_qp` or PIQP's matrices, the solver's call
and :func:`sqp_terms.step_terms`) and
:func:`sqp_terms.line_search` (trials, second-order correction). Their
reference is the same SQP with the model's passes and the SQP term kernels
called one at a time (tests/support/stepwise_sqp.py, a
:class:`StructuredProblem` whose :meth:`~StructuredProblem.iteration`,
:meth:`~StructuredProblem.qp_step`, :meth:`~StructuredProblem.line_search`,
:meth:`~StructuredProblem.trial` and :meth:`~StructuredProblem.tip_correction`
take that path): both give the same iterates to the last bit.

On chains of :data:`LIFTED_MIN_MODULES` modules or more, the QP is the lifted
one of :mod:`.lifted_qp` instead: the same QP over the actuator steps and the
module frames' motions, solved by an
interior point whose Newton systems a Riccati recursion solves, in time
linear in the chain's length (``vgt.kernels.lifted.lifted_iteration_terms``,
:func:`.lifted_qp.convexified`, :func:`.lifted_qp.solve_elastic`,
``vgt.kernels.riccati``); a QP that it does not solve is solved condensed.
An iteration with self rows is condensed too (a self row couples two distant
stages), and its QP Hessian is convexified by :func:`_clipped_convexify`.

With ``[loads] actuator_force_max`` in the scene (:attr:`StructuredProblem.forced`) the
rows ``1 - s_i f_i / f_max >= 0`` follow the others, ``f = J^T w`` the actuator
forces under the load and ``s_i`` the sign of ``f_i``, for the actuators with
``|f_i| >= FORCE_SCREEN f_max`` (:meth:`StructuredProblem.force_rows`; their
exact gradients by :func:`~.force_rows.force_jacobian_at`, the chain's exact
second derivatives). Their violation, over every actuator, is in the merit
and the KKT residual, and every line-search trial's
(:meth:`StructuredProblem.trial`: the step-by-step line search, not the fused
kernel, whose trials have no forces). Their multipliers are left out of the
Lagrangian's Hessian (the rows' own curvature needs the chain's third
derivatives, which the core does not give): along an active force row the
SQP then converges without the exact Hessian's rate, and it took 6-8
iterations on the benchmark's force-limited plans (benchmarks/bench_statics.py).
A force row couples every module's actuators, so a force-limited problem
takes the dense QP at every chain length.

The self rows' curvature is exact as the obstacle rows' is: both members' end
points through the chain's second derivatives, and the segment distance's own
Hessian (central differences of its exact gradient), weighted by the previous
QP's multipliers (``vgt.kernels.sqp_terms.lagrangian_curvature``).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import piqp
from scipy.linalg import lapack

from ...errors import AssemblyError
from ...kernels import dual_qp, lifted, sqp_terms
from ...kernels.chain_point import SECOND_SIZE
from ...kernels.self_clearance import self_minimum
from ...loads import transpose_forces
from . import lifted_qp
from .chain_model import ChainPoint
from .compiled_model import chain_model
from .force_rows import force_jacobian_at
from .problem import BOUND_ACTIVE_TOL, PAPER_TIE_BREAK, REACH_REGULARISATION, KKTResidual

__all__ = ["SQPResult", "StructuredProblem", "sqp_solve"]

#: Cost per unit of each elastic slack (``vgt.kernels.sqp_terms.ELASTIC_PENALTY``).
ELASTIC_PENALTY = sqp_terms.ELASTIC_PENALTY

#: Trust box on the step, in scaled actuators (largest, and first of an exact solve).
TRUST = 0.6
EXACT_TRUST = 0.05

#: Tip distance (in battens) beyond which the reach phase drops the residual's curvature.
GN_ONLY_BEYOND = 0.1

#: Constraint violation (units of the batten, summed) a step may always reach.
VIOLATION_FLOOR = 1e-4

#: Module second derivatives are reused while no actuator moved more than this (stroke units).
SECOND_REUSE = 0.02

#: Iterations without progress, once some iterate is feasible (:data:`FEASIBLE`), after
#: which a solve stops: neither halving the best feasible iterate's KKT residual nor
#: lowering the least objective of the nearly feasible ones (:data:`NEARLY_FEASIBLE`) by
#: :data:`STALL_PROGRESS` (relative). It then returns the nearly feasible iterate of the
#: least objective (the search polishes its tip and checks it); a solve with no feasible
#: iterate returns its last.
STALL = 6

#: Relative decrease of the best nearly feasible objective that counts as progress.
#: Measured: an exact phase on a curled 18-module target (tests/test_self_rows.py) cut
#: its objective from 2.280 to 2.115 in 6 iterations whose violations were 1e-8 to 3e-5
#: (none feasible to :data:`FEASIBLE`): counting them as stalled, it returned its first
#: point and the search went on to a random start (57 iterations, against 22).
STALL_PROGRESS = 1e-6

#: Largest tip error (units of the batten) of a nearly feasible iterate, whose inequality
#: rows are met to :data:`FEASIBLE`: the search's polish moves its tip onto the target
#: (``structured_search._polish_tip``).
NEARLY_FEASIBLE = 1e-6

#: Largest scaled violation of a feasible iterate.
FEASIBLE = 1e-9

#: Trial step lengths of one line search (1, 1/2, ...) before the trust box shrinks and
#: the QP is solved again: 2 up to :data:`LONG_LINE_SEARCH_ABOVE` variables (a QP there
#: costs less than the chain evaluations that backtracking costs), 4 above (a QP costs
#: more than an evaluation). Measured per plan: n = 5 and 10 1.4x faster with 2 than
#: with 4, n = 40 and 80 1.6x and 1.2x slower.
LINE_SEARCH_TRIALS = (2, 4)

#: Step variables above which a line search tries :data:`LINE_SEARCH_TRIALS`\ ``[1]`` steps.
LONG_LINE_SEARCH_ABOVE = 45

#: Up to this many step variables the QP goes to the dual active-set kernel
#: (``vgt.kernels.dual_qp``; PIQP where it fails), above to PIQP's dense solver.
#: Measured per QP on the QPs of ``sphere_cases`` plans (median, the kernel vs PIQP, both
#: called as ``_solve_elastic`` calls them): 30 variables 0.048 vs 0.16 ms, 60 0.36 vs
#: 0.38 ms (PIQP failing on 7 of 60), 90 0.38 vs 0.71 ms (17 QPs). (quadprog, before:
#: 30 0.10 vs 0.29 ms, 60 0.43 vs 0.70, 90 1.03 vs 1.05, 120 3.6 vs 1.9 ms.)
SMALL_QP = 75

#: Chains of at least this many modules take the lifted QP (:mod:`.lifted_qp`: a Riccati
#: interior point, time linear in ``n``) instead of the dense one (cubic). Measured per
#: plan, same process, lifted vs dense, with HPIPM as the lifted QP's solver before the
#: Riccati interior point (now ``vgt.kernels.riccati``) replaced it (median of 8 scenes,
#: ms per iteration in brackets): 20 modules 20.4 vs 11.7 ms (1.84 vs 1.02), 30: 18.0 vs
#: 15.7 ms (2.18 vs 2.06), 40: 21.6 vs 41.4 ms (2.54 vs 3.63); 80 (4 scenes): 49.6 vs
#: 102 ms (4.8 vs 11.3), 160 (2): 136 vs 497 ms (13.0 vs 36.7). With the Riccati solver
#: (benchmark scenes, 4 / 2 / 2): 40 modules 16.7 vs 18.6 ms (1.19 vs 1.60), 80: 20.0 vs
#: 47.3 ms (2.34 vs 5.55), 160: 42.5 vs 248 ms (4.23 vs 16.1).
LIFTED_MIN_MODULES = 40

#: Up to this many variables the QP Hessian is convexified by the kernel (measured per
#: call, kernel vs LAPACK and numpy: 18 variables 6-17 vs 16-127 us, 60 43-83 vs 38-213 us,
#: 120 267-385 vs 96-526 us).
COMPILED_CONVEXIFY = 60

#: With a force limit, an actuator gets its force row (the side of its force's sign) once
#: ``|f|`` is at least this share of ``actuator_force_max`` (the other side is then at least
#: ``1 + FORCE_SCREEN`` from its bound); every actuator's overload counts in the merit.
FORCE_SCREEN = 0.5


class StructuredProblem:
    """The physical problem of one scene and target, in the SQP's terms.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
    start : array, shape (n, 3)
        Reference configuration of the motion objective (inside the stroke).
    margin : float
        Extra clearance asked of the solver (length unit).
    slack : float
        Pairs farther than ``required + slack`` from contact are not measured (length unit).
    """

    def __init__(self, scene, target, start, margin: float, slack: float) -> None:
        g = scene.module
        self.scene = scene
        self.target = np.asarray(target, dtype=float)
        self.n = scene.n_modules
        self.start = np.asarray(start, dtype=float).ravel()
        self.lower = np.full(3 * self.n, g.actuator_min)
        self.upper = np.full(3 * self.n, g.actuator_max)
        self.width = g.actuator_max - g.actuator_min
        self.length = g.batten
        opts = scene.planner
        self.required = opts.clearance + margin
        self.slack = slack
        self.objective_kind = opts.objective
        self.weights = np.asarray(scene.paper.weights, dtype=float)
        self.normal_goal = None if opts.normal is None else np.asarray(opts.normal, float)
        self.normal_weight = float(opts.normal_weight) if self.normal_goal is not None else 0.0
        self.normal_hard = self.normal_goal is not None and self.normal_weight == 0.0
        self.normal_cos = float(np.cos(np.radians(opts.normal_tolerance_deg)))
        self.kkt_tol = 0.0  # set by each run
        self.model = chain_model(scene)
        #: Whether the QP is the lifted one (:mod:`.lifted_qp`): chains of at least
        #: :data:`LIFTED_MIN_MODULES` modules.
        self.lifted = self.n >= LIFTED_MIN_MODULES
        loads = scene.loads
        #: ``actuator_force_max`` of the scene's ``[loads]``, or None (no force rows).
        self.force_max = None if loads is None else loads.actuator_force_max
        #: Whether the problem has the force rows ``|f_i| <= force_max`` (module docstring).
        self.forced = self.force_max is not None
        self.wrench = np.zeros(6) if loads is None else np.asarray(loads.wrench, dtype=float)
        if self.forced:  # a force row couples every module's actuators: the dense QP
            self.lifted = False
        #: The lifted QP's first slack cost per unit (:func:`lifted_qp.next_start`).
        self.lifted_start = lifted_qp.FIRST_PENALTY
        # the motion term's Hessian, shared (read-only: only ever an operand)
        # the constants of the compiled terms (vgt.kernels.sqp_terms)
        self._k = np.ascontiguousarray(self.weights * np.ones(self.n))
        self._ng = np.zeros(3) if self.normal_goal is None else self.normal_goal.copy()
        self._opts = np.array([self.objective_kind == "paper", self.normal_weight, PAPER_TIE_BREAK])
        self._set_scales()

    def _set_scales(self) -> None:
        """The scalars of the compiled terms, in :func:`sqp_terms.linearisation`'s order.

        Also the constants of :func:`sqp_terms.iteration_terms` (``problem``).
        """
        self._scales = np.array(
            [self.width, self.length, self.required, self.normal_cos, PAPER_TIE_BREAK,
             REACH_REGULARISATION, GN_ONLY_BEYOND]
        )  # fmt: skip
        self._kernel_problem = (self.lower, self.start, self._scales, self._k, self._opts,
                                self._ng, self.width**2, COMPILED_CONVEXIFY)  # fmt: skip
        self.bounds = (self.lower, self.upper, self.width)

    def with_obstacles(self, obstacles) -> StructuredProblem:
        """The same problem with other obstacles (e.g. scaled ones), sharing everything else.

        Its model has self rows if this one's has.
        """
        other = copy.copy(self)
        other.model = chain_model(self.scene, obstacles)
        if self.model.self_rows:
            other.model.enable_self_rows()
        return other

    def to_y(self, x):
        """Scaled variables ``(x - l_min) / w``, shape (3n,)."""
        return (np.ravel(x) - self.lower) / self.width

    def to_x(self, y):
        """Actuator lengths from scaled variables, clipped to the stroke, shape (3n,)."""
        x = self.lower + self.width * np.asarray(y, float)
        return np.minimum(np.maximum(x, self.lower, out=x), self.upper, out=x)

    def evaluate(self, x, derivatives: bool = True) -> ChainPoint:
        """The chain at ``x`` with the pairs within ``required + slack`` measured.

        ``derivatives=False``: values only (``CompiledChainModel.evaluate``), for the merit.
        """
        return self.model.evaluate(x, self.required, self.slack, derivatives)

    # ------------------------------------------------------------------ pieces (scaled)

    def merit_terms(self, pt: ChainPoint, phase: str, goal) -> tuple[float, float]:
        """The objective and the summed row violation at ``pt`` (values only, no Jacobian).

        One kernel call (:func:`sqp_terms.merit_terms`); the l1 merit is ``f + nu violation``.
        """
        return sqp_terms.merit_terms(
            pt.x, self.start, self._scales, pt.chords, self._k, self._opts, pt.tip, pt.normal,
            self._ng, goal, pt.clearance, phase == "exact", self.normal_hard,
        )  # fmt: skip

    def trial(self, y, d, alpha: float, corr, phase: str, goal) -> tuple[ChainPoint, float, float]:
        """A line-search trial at ``to_x(y + alpha d [+ corr])``: point (values only), f, violation.

        As :meth:`evaluate` without derivatives and :meth:`merit_terms`, in one kernel call
        (:meth:`~vgt.planning.physical.compiled_model.CompiledChainModel.evaluate_trial`),
        plus the force rows' violation. ``corr`` (3n,) or empty. Raises AssemblyError
        where the chain does not assemble.
        """
        pt, f, viol = self.model.evaluate_trial(
            y, (d, alpha, corr), self.bounds, self.required, self.slack,
            self.merit_constants(phase, goal),
        )  # fmt: skip
        if self.forced:
            viol += self.force_violation(self.forces(pt))
        return pt, f, viol

    def forces(self, pt: ChainPoint) -> np.ndarray:
        """Actuator forces ``J^T w`` at ``pt`` (force unit), shape (3n,); completes ``pt``.

        :func:`vgt.loads.transpose_forces` of the point's tip Jacobian and angular rates.
        """
        pt = self.model.complete(pt)
        return transpose_forces(np.concatenate([pt.tip_jacobian, pt.omega]), self.wrench)

    def force_violation(self, forces: np.ndarray) -> float:
        """Summed overload ``sum max(|f_i| / force_max - 1, 0)`` (the force rows' l1 violation)."""
        assert self.force_max is not None
        return float(np.maximum(np.abs(forces) / self.force_max - 1.0, 0.0).sum())

    def force_rows(self, pt: ChainPoint) -> tuple[np.ndarray, np.ndarray, float]:
        """The screened force rows at ``pt``: values (r,), Jacobian (r, 3n) in ``y``, violation.

        Row ``1 - s f_i / force_max >= 0`` (``s`` the sign of ``f_i``) for each
        actuator with ``|f_i| >= FORCE_SCREEN force_max``, scaled as
        :meth:`~.problem.PhysicalProblem.inequality` scales them; its gradient
        is ``-s (df_i/dx) w / force_max`` with ``df/dx`` the exact
        :func:`~.force_rows.force_jacobian_at`. The violation is
        :meth:`force_violation` over every actuator.
        """
        assert self.force_max is not None
        pt = self.model.complete(pt)
        share = self.forces(pt) / self.force_max
        viol = float(np.maximum(np.abs(share) - 1.0, 0.0).sum())
        keep = np.flatnonzero(np.abs(share) >= FORCE_SCREEN)
        if not keep.size:
            return np.zeros(0), np.zeros((0, 3 * self.n)), viol
        sign = np.sign(share[keep])
        jac = force_jacobian_at(
            self.scene.module, pt.x.reshape(self.n, 3), pt.angles, pt.parent, pt.nodes,
            pt.tip_jacobian, pt.omega, self.wrench,
        )  # fmt: skip
        rows = jac[keep] * (-sign * (self.width / self.force_max))[:, None]
        return 1.0 - sign * share[keep], rows, viol

    def merit_constants(self, phase: str, goal) -> tuple:
        """The constants of :func:`sqp_terms.merit_terms` after the point's arrays, in its order.

        ``(start, scales, k, opts, normal goal, goal, exact, hard)``, as the
        fused kernels (:func:`sqp_terms.trial_point`, :func:`sqp_terms.line_search`) take them.
        """
        return (self.start, self._scales, self._k, self._opts, self._ng, goal, phase == "exact",
                self.normal_hard)  # fmt: skip

    def tip_correction(self, pt: ChainPoint, goal, hold: bool = False) -> np.ndarray:
        """The minimum-norm scaled step (3n,) that zeroes the linearised tip error at ``pt``.

        ``-lstsq(J_tip w / L, (tip - goal) / L)``, in one kernel call
        (``vgt.kernels.sqp_terms.tip_correction``, which does not complete ``pt``).
        ``hold``: the actuators ``pt`` has on a stroke bound that this step pushes against
        that bound keep their length (step 0) and the others take the least squares on
        their columns (the line search's second-order correction, :func:`_corrected`).
        """
        bounds = (self.lower, self.upper) if hold else None
        return sqp_terms.tip_correction(
            pt.kernel_values, self.model.kernel_model, goal, self.width, self.length, bounds
        )

    # ------------------------------------------------------------------ one iteration

    def iteration(self, pt: ChainPoint, phase: str, goal, cached, lam_eq, last, first: bool):
        """The terms of one iteration before its QP: ``(lin, QP Hessian, lam_eq, cache)``.

        :func:`_iteration`: the point's rates, the module second derivatives
        (``cached``: the cache of the last iteration that took them), the
        linearisation, in the first iteration of an exact phase the
        least-squares tip multipliers (replacing ``lam_eq``), and the QP's
        Hessian (``last``: the previous QP's pairs and inequality multipliers).
        """
        return _iteration(self, pt, phase, goal, cached, lam_eq, last, first)

    def qp_step(self, lin: Linearisation, hess, radius: float):
        """The QP step in the trust box ``radius`` and its KKT terms, or None (:func:`_qp_step`)."""
        return _qp_step(self, lin, hess, radius)

    def line_search(self, pt: ChainPoint, y, d, phase: str, goal, nu: float, phi0: float,
                    slope: float, viol0: float):  # fmt: skip
        """Armijo on the l1 merit along ``d`` from ``y``: ``(point, alpha, merit)`` or None.

        :func:`_line_search` (``phi0``, ``slope``, ``viol0``: the merit, its
        predicted slope and the violation at ``y``; ``nu`` the penalty).
        """
        return _line_search(self, pt, y, d, phase, goal, nu, phi0, slope, viol0)


@dataclass
class Linearisation:
    """The SQP's view of one point (scaled units, ``vgt.kernels.sqp_terms.linearisation``).

    Attributes
    ----------
    f : float
    g : array, shape (3n,)
    c_eq, j_eq : arrays, shapes (3 or 0,), (3 or 0, 3n)
    c_in, j_in : arrays, shapes (r,), (r, 3n)
        Rows ``>= 0`` (measured pairs, then the hard normal row).
    y : array, shape (3n,)
        Scaled actuators.
    violation : float
        Summed violation ``sum |c_eq| + sum max(-c_in, 0)`` of the rows (the l1 merit's penalty).
    h : array, shape (3n, 3n), or None
        Hessian of the objective (no constraint terms).
    mu_t, mu_n : arrays, shape (3,), or None
        Tip and normal weights of the objective's own curvature (see ``objective``).
    """

    f: float
    g: np.ndarray
    c_eq: np.ndarray
    j_eq: np.ndarray
    c_in: np.ndarray
    j_in: np.ndarray
    y: np.ndarray
    violation: float
    h: Any = None
    mu_t: Any = None
    mu_n: Any = None
    #: Force rows at the end of ``c_in`` (:meth:`StructuredProblem.force_rows`).
    n_force: int = 0

    def with_force_rows(self, c: np.ndarray, j: np.ndarray, violation: float) -> None:
        """Append force rows ``c >= 0`` (Jacobian ``j``) and add their violation."""
        self.c_in = np.concatenate([self.c_in, c])
        self.j_in = np.ascontiguousarray(np.vstack([self.j_in, j]))
        self.violation += violation
        self.n_force = len(c)

    def kkt(self, lam_eq, lam_in) -> KKTResidual:
        """KKT residual as :meth:`~.problem.PhysicalProblem.kkt` with these multipliers.

        One kernel call (``vgt.kernels.sqp_terms.kkt_residual``).
        """
        stat, primal, dual, comp, mu = sqp_terms.kkt_residual(
            self.g, self.j_eq, lam_eq, self.j_in, lam_in, self.c_eq, self.c_in, self.y,
            BOUND_ACTIVE_TOL,
        )  # fmt: skip
        return KKTResidual(stat, primal, dual, comp, mu)

    def step(self, d, lam_eq, lam_in) -> tuple[KKTResidual, float, float, float]:
        """:meth:`kkt` with a QP's multipliers and its step's ``(max |d|, max |lambda|, g . d)``.

        One kernel call (``vgt.kernels.sqp_terms.step_terms``).
        """
        stat, primal, dual, comp, mu, size, lam_max, gd = sqp_terms.step_terms(
            self.g, d, self.j_eq, lam_eq, self.j_in, lam_in, self.c_eq, self.c_in, self.y,
            BOUND_ACTIVE_TOL,
        )  # fmt: skip
        return KKTResidual(stat, primal, dual, comp, mu), size, lam_max, gd


@dataclass
class SQPResult:
    """Where one SQP run ended.

    Attributes
    ----------
    x : array, shape (3n,)
    point : ChainPoint
        The evaluation at ``x``.
    lam_eq, lam_in : arrays
        Multipliers of the tip rows and of the measured inequality rows
        (``point.pairs`` order, then the hard normal row), SLSQP's sign convention.
    kkt : KKTResidual or None
    converged : bool
    iterations : int
    message : str
    """

    x: np.ndarray
    point: ChainPoint
    lam_eq: np.ndarray
    lam_in: np.ndarray
    kkt: KKTResidual | None
    converged: bool
    iterations: int
    message: str


def _positive_definite(m: np.ndarray) -> bool:
    """Whether a Cholesky factorisation of ``m`` (its lower triangle) succeeds.

    LAPACK's ``potrf`` called directly, as :func:`numpy.linalg.cholesky`
    calls it, without that function's wrapper and exception costs (the
    factor itself is not needed).
    """
    return int(lapack.dpotrf(m, lower=1, clean=0)[1]) == 0


def _reference_convexify(
    h: np.ndarray, rows: np.ndarray, y: np.ndarray | None = None
) -> np.ndarray:
    """A positive definite QP Hessian from the Lagrangian's ``h``.

    First ``h + rho A^T A`` with ``A`` the tip rows and the active
    inequality rows (``rho`` in 0, 1, 10, ... times the scale): on the
    equality rows this leaves the QP's solution unchanged, and it makes the
    Hessian positive definite when its reduced part is (Finsler's lemma).
    Then, with ``y`` (the scaled point) given, the same with the unit rows of
    the variables on a bound (:func:`sqp_terms.at_bound`) added to ``A``: the
    reduced Hessian on the variables off their bounds is what a step there
    sees. Measured on the 15-module curl of tests/test_self_rows.py (23 of 45
    actuators at a stroke limit): without them ``+ tau I`` (``tau`` about 12)
    damped every step, and the exact phase converged linearly (KKT residual
    times 0.93 per iteration, stalled after 37); with them it converges in 3.
    Only if that fails, ``+ tau I``. The bound rows are taken in an exact phase
    only: a variable on a bound that its step would leave is damped by them,
    and a reach run so damped (tests/test_kernels_sqp_fused.py, seed 14) ended
    on "no acceptable step" with a KKT residual of 1.8e-5 instead of converging.
    """
    scale = max(1.0, float(np.abs(np.diag(h)).max()))
    if _positive_definite(h):
        return h
    cand = h
    ata = rows.T @ rows if len(rows) else np.zeros_like(h)
    if len(rows):
        for k in range(1, 7):
            cand = h + (10.0 ** (k - 1)) * scale * ata
            if _positive_definite(cand):
                return cand
    bound = np.zeros(0) if y is None else sqp_terms.at_bound(np.ascontiguousarray(y, dtype=float))
    if np.any(bound):
        ata = ata + np.diag(bound)
        for k in range(1, 7):
            cand = h + (10.0 ** (k - 1)) * scale * ata
            if _positive_definite(cand):
                return cand
    tau = 1e-8 * scale
    shifted = cand.copy()
    diag = np.einsum("ii->i", shifted)  # a view: the diagonal of ``shifted``
    base_diag = diag.copy()
    for _ in range(20):
        diag[:] = base_diag + tau
        if _positive_definite(shifted):
            return shifted
        tau *= 10.0
    diag[:] = base_diag + tau
    return shifted


def _qp(h, g, j_eq, c_eq, j_in, c_in, y, radius: float):
    """The QP step: ``d`` (3n,), eq multipliers, ineq multipliers (SLSQP sign), or None.

    Elastic (always feasible): the tip rows get slacks ``p, q >= 0``
    (``J_eq d + p - q = -c_eq``) and the inequality rows one shared slack
    ``s >= 0`` (``J_in d + s >= -c_in``), each at :data:`ELASTIC_PENALTY` per
    unit, so the multipliers are at most that. Variables ``(d, s, p, q)``;
    the step stays in the trust box ``max(-y, -radius) <= d <= min(1 - y,
    radius)`` (:func:`sqp_terms.trust_box`). Up to :data:`SMALL_QP` of ``d``
    the dual active-set method solves it (PIQP where it fails), above PIQP
    (dense). None when no solver returns a finite solution.
    """
    nv = len(g)
    solvers = (True, False) if nv <= SMALL_QP else (False,)
    for dense in solvers:
        got = _solve_elastic(dense, h, g, (j_eq, c_eq, j_in, c_in), y, radius)
        if got is not None and np.isfinite(got[0]).all():
            x, lam_eq, lam_in = got
            return x[:nv], lam_eq, lam_in
    return None


def _solve_elastic(dense: bool, h, g, lin_rows, y, radius: float):
    """``(x, lam_eq, lam_in)`` of the elastic QP, or None if it failed.

    By the dual active-set method where ``dense``, else by PIQP.
    """
    j_eq, c_eq, j_in, c_in = lin_rows
    h = np.ascontiguousarray(h)
    if dense:
        dense_qp = sqp_terms.dense_qp(h, g, j_eq, c_eq, j_in, c_in, y, radius, ELASTIC_PENALTY)
        return _dense_step(dense_qp, len(c_eq), len(c_in))
    lo, hi = sqp_terms.trust_box(y, radius)
    qp = sqp_terms.elastic_qp(h, g, j_eq, c_eq, j_in, c_in, lo, hi, ELASTIC_PENALTY, False)
    try:
        return _piqp_step(qp, c_eq, c_in)
    except Exception:  # PIQP's own failure (a setup it refuses)
        return None


def _dense_step(qp, m_eq: int, m_in: int):
    """``(x, lam_eq, lam_in)`` of the elastic QP of :func:`_qp` by the dual active-set method.

    ``qp`` is :func:`sqp_terms.dense_qp`'s ``(G, a, C^T, b)``, ``m_eq`` and
    ``m_in`` the numbers of tip and inequality rows (the rows are the tip
    rows, the clearance rows, then the lower and upper variable bounds).
    None where ``vgt.kernels.dual_qp.solve_qp`` finds no solution.
    """
    G, a, ct, b = qp
    status, x, lagr = dual_qp.solve_qp(G, a, ct, b, m_eq)
    if status != dual_qp.SOLVED:
        return None
    return x, -lagr[:m_eq], lagr[m_eq : m_eq + m_in]


def _piqp_step(qp, c_eq, c_in):
    """``(x, lam_eq, lam_in)`` of the elastic QP of :func:`_qp` by PIQP's dense solver.

    ``qp`` is :func:`sqp_terms.elastic_qp`'s tuple. The same call and
    defaults as qpsolvers' PIQP interface for dense matrices. None unless
    PIQP reports the QP solved (the elastic QP is always feasible: any other
    status is a numerical failure, a failed step).
    """
    P, q, lb, ub, A, G = qp[:6]
    solver = piqp.DenseSolver()
    solver.settings.verbose = False
    solver.setup(P, q, A, -c_eq, G, None, c_in, lb, ub)
    if solver.solve() != piqp.PIQP_SOLVED:
        return None
    res = solver.result
    lam_eq = -np.array(res.y, dtype=float) if len(c_eq) else np.zeros(0)
    lam_in = np.array(res.z_u, dtype=float) if len(c_in) else np.zeros(0)
    return np.array(res.x, dtype=float), lam_eq, lam_in


def sqp_solve(
    prob: StructuredProblem,
    x0: np.ndarray,
    phase: str,
    goal=None,
    max_iter: int = 80,
    kkt_tol: float = 1e-9,
    tip_tol: float = 0.0,
    min_radius: float = 1e-9,
    trust: float | None = None,
) -> SQPResult:
    """Run the SQP of the module docstring from ``x0`` (``phase`` "exact" or "reach").

    ``tip_tol`` (length unit): a reach run stops as soon as its tip is that
    close to ``goal`` with every row met. ``min_radius`` (scaled units): the
    run fails once the trust box must shrink below it to accept a step.
    ``trust``: the first trust box (scaled units; default :data:`TRUST` for
    reach, :data:`EXACT_TRUST` for exact).

    Self rows are taken lazily, as the SLSQP planner takes its own: a problem
    starts without them, and a run whose answer passes closer to itself than
    ``self_clearance`` turns them on for the problem (for every later run of
    it, :meth:`~.compiled_model.CompiledChainModel.enable_self_rows`) and runs
    again from that answer, with the iterations it has left (measured on the
    20 curled benchmark scenes: 4 SLSQP fallbacks, p90 0.5 s; again from ``x0``:
    6 fallbacks, p90 1.7 s, as many as with no self rows). A target whose
    least-motion plan is clear of itself pays for one measurement of the
    answer (``vgt.kernels.self_clearance.self_minimum``).
    """
    r = _sqp_run(prob, x0, phase, goal, max_iter, kkt_tol, tip_tol, min_radius, trust)
    model = prob.model
    if model.self_rows or not model.self_entry or not _passes_through_itself(prob, r.point):
        return r
    model.enable_self_rows()
    left = max(1, max_iter - r.iterations)
    again = _sqp_run(prob, r.x, phase, goal, left, kkt_tol, tip_tol, min_radius, trust)
    again.iterations += r.iterations
    return again


def _without_force_multipliers(lam_in: np.ndarray, n_force: int) -> np.ndarray:
    """A QP's inequality multipliers without its last ``n_force`` (the force rows').

    The Lagrangian's Hessian leaves the force rows' curvature out (it needs
    the chain's third derivatives), and :class:`SQPResult` holds the
    multipliers of the pairs and the normal row. Where the elastic slack was
    active (the multipliers sum to :data:`sqp_terms.ELASTIC_ACTIVE` or more:
    the slack's cost, not the rows') zeros, as the Hessian takes them then.
    """
    if not n_force:
        return lam_in
    if float(np.sum(lam_in)) >= sqp_terms.ELASTIC_ACTIVE:
        return np.zeros(len(lam_in) - n_force)
    return lam_in[: len(lam_in) - n_force]


def _passes_through_itself(prob: StructuredProblem, pt: ChainPoint) -> bool:
    """Whether ``pt``'s members come closer to each other than ``self_clearance``."""
    entry = prob.model.self_entry
    assert entry is not None  # sqp_solve asks only then
    ends, module, _ = entry
    gap = self_minimum(pt.points, ends, module, prob.model.rho)[0]
    return bool(gap < prob.scene.planner.required_self_clearance)


def _sqp_run(prob: StructuredProblem, x0: np.ndarray, phase: str, goal, max_iter: int,
             kkt_tol: float, tip_tol: float, min_radius: float,
             trust: float | None) -> SQPResult:  # fmt: skip
    """:func:`sqp_solve` with the problem's rows as they are."""
    goal = prob.target if goal is None else np.asarray(goal, float)
    prob.kkt_tol = kkt_tol
    x = prob.to_x(prob.to_y(x0))
    pt = prob.evaluate(x, derivatives=False)  # the rates are taken in the iteration's kernel
    n_eq = 3 if phase == "exact" else 0
    lam_eq, lam_in = np.zeros(n_eq), np.zeros(0)
    nu, message, kkt = 1.0, "iteration limit", None
    lam_pairs = np.zeros((0, 2), dtype=np.int64)  # the pairs of lam_in's rows
    radius = trust if trust is not None else TRUST if phase == "reach" else EXACT_TRUST
    best, since = None, 0  # (kkt, point, multipliers) of the best feasible iterate
    kept = None  # (objective, kkt, point, multipliers) of the best nearly feasible iterate
    low = np.inf  # its objective when progress was last counted
    complete = prob.model.complete  # iterates may hold values only: results get their Jacobians
    cached = None  # the module second derivatives of the last pass that took them
    for it in range(max_iter):
        lin, hess, lam_eq, cached = prob.iteration(
            pt, phase, goal, cached, lam_eq, (lam_pairs, lam_in), it == 0
        )
        if prob.forced:
            lin.with_force_rows(*prob.force_rows(pt))
        if phase == "reach" and tip_tol > 0:
            if np.linalg.norm(pt.tip - goal) <= tip_tol and not np.any(lin.c_in < 0):
                lam_in = np.zeros(len(lin.c_in))
                kkt = lin.kkt(lam_eq, lam_in)
                return SQPResult(
                    pt.x, complete(pt), lam_eq, lam_in, kkt, True, it, "tip on the goal"
                )
        step = _trust_step(prob, pt, lin, phase, goal, hess, radius, nu, min_radius)
        if isinstance(step, str):
            message = step
            break
        new, lam_eq, lam_in, nu, radius, kkt, phi = step
        lam_in = _without_force_multipliers(lam_in, lin.n_force)
        lam_pairs = pt.pairs
        if phi is None:
            return SQPResult(pt.x, complete(pt), lam_eq, lam_in, kkt, True, it, "KKT residual met")
        progress = False
        near = kkt.primal <= NEARLY_FEASIBLE and not np.any(lin.c_in < -FEASIBLE)
        if near and (kept is None or lin.f < kept[0]):
            kept = (lin.f, kkt, pt, lam_eq, lam_in)
            if low == np.inf or lin.f < low - STALL_PROGRESS * max(1.0, abs(low)):
                low, progress = lin.f, True
        if kkt.primal <= FEASIBLE and (best is None or kkt.residual < 0.5 * best[0].residual):
            best, progress = (kkt, pt, lam_eq, lam_in), True
        if progress:
            since = 0
        elif best is not None:
            since += 1
            if since >= STALL:
                message = f"stalled: no progress in {STALL} iterations"
                break
        pt = new
    if best is not None and kept is not None:  # the nearly feasible iterate of least objective
        kkt, pt, lam_eq, lam_in = kept[1:]
    lam_in = lam_in if len(lam_in) == len(pt.clearance) + prob.normal_hard else np.zeros(0)
    return SQPResult(pt.x, complete(pt), lam_eq, lam_in, kkt, False, it + 1, message)


def _iteration(prob: StructuredProblem, pt: ChainPoint, phase: str, goal, cached, lam_eq, last,
               first: bool):  # fmt: skip
    """:meth:`StructuredProblem.iteration` in one kernel call (:func:`sqp_terms.iteration_terms`).

    The cache is that kernel's (``vgt.kernels.chain_point.second_views``), or None.
    On chains of :data:`LIFTED_MIN_MODULES` modules or more, without self rows,
    :func:`_lifted_iteration`.
    """
    exact = phase == "exact"
    if exact:
        second = _NO_CACHE if cached is None else cached
    else:
        second = _no_second_cache(prob.n)
    with_self = bool(len(pt.pairs) and pt.pairs[-1, 0] < 0)  # self pairs come last
    # a self row couples two distant stages, which the lifted QP's stage-wise rows do not
    # hold: an iteration with self rows takes the condensed dense QP
    if prob.lifted and not with_self:
        return _lifted_iteration(prob, pt, goal, second, cached, lam_eq, last, first, exact)
    problem = prob._kernel_problem
    if with_self:  # convexified here (_clipped_convexify), not by the kernel
        problem = (*problem[:7], 0)
    got = sqp_terms.iteration_terms(
        pt.kernel_values, second, SECOND_REUSE * prob.width, prob.model.kernel_model,
        problem, goal, lam_eq, last[0], last[1], first, exact, prob.normal_hard,
    )  # fmt: skip
    lin_terms, hess, rows, convexified, lam_eq, second, refreshed = got
    if with_self:
        hess = _clipped_convexify(hess)
    elif not convexified:
        hess = _reference_convexify(hess, rows, lin_terms[6] if exact else None)
    return Linearisation(*lin_terms), hess, lam_eq, second if refreshed else cached


#: Least eigenvalue of an iteration's QP Hessian with self rows, times its largest diagonal
#: entry (at least 1) (:func:`_clipped_convexify`).
SELF_EIGEN_FLOOR = 1e-6


def _clipped_convexify(h: np.ndarray) -> np.ndarray:
    """The QP Hessian of an iteration with self rows: ``h`` with its eigenvalues clipped.

    ``V max(w, SELF_EIGEN_FLOOR s) V^T`` (``s = max(1, max |diag h|)``). The
    self pairs' curvature (``-lambda`` times the segment distance's Hessian
    through both members' chains) makes the reduced Hessian indefinite far
    from a solution; :func:`_reference_convexify`'s augmentation along the
    active rows (tens of near-parallel self rows) then reaches ``10^5 s`` and a
    shift on top, and the QP's steps shrink to a fraction of a millimetre.
    Clipping keeps the positive curvature and drops the negative (a Hessian
    that factorises is kept as it is): measured on six curled benchmark scenes
    (``curled_cases(6)`` of benchmarks/bench_physical_speed.py) and the issue-23
    case, 2 of 7 plans fell back to SLSQP, against 4 of 7 with the augmentation.
    """
    if _positive_definite(h):
        return h
    w, v = np.linalg.eigh(h)
    scale = max(1.0, float(np.abs(np.diag(h)).max()))
    return (v * np.maximum(w, SELF_EIGEN_FLOOR * scale)) @ v.T


def _lifted_iteration(prob: StructuredProblem, pt: ChainPoint, goal, second, cached, lam_eq, last,
                      first: bool, exact: bool):  # fmt: skip
    """:func:`_iteration` with the lifted QP's Hessian (:class:`lifted_qp.LiftedHessian`)."""
    args = (
        pt.kernel_values, second, SECOND_REUSE * prob.width, prob.model.kernel_model,
        prob._kernel_problem, goal, lam_eq, last[0], last[1], first, exact, prob.normal_hard,
    )  # fmt: skip
    lin_terms, coo, diag, rows, lam_eq_new, second, refreshed = lifted.lifted_iteration_terms(*args)

    def dense() -> np.ndarray:
        _, hess, hrows, convexified = sqp_terms.iteration_terms(*args)[:4]
        return (
            hess
            if convexified
            else _reference_convexify(hess, hrows, lin_terms[6] if exact else None)
        )

    hess = lifted_qp.convexified(coo, diag, rows, prob.n, dense)
    return Linearisation(*lin_terms), hess, lam_eq_new, second if refreshed else cached


def _qp_step(prob: StructuredProblem, lin: Linearisation, hess, radius: float):
    """The QP step (:func:`_qp`) and its :meth:`Linearisation.step` terms, or None.

    Returns ``(d, lam_eq, lam_in, kkt, max |d|, max |lambda|, g . d)``. Up
    to :data:`SMALL_QP` variables one kernel call (:func:`sqp_terms.dense_step`:
    the same step to the last bit as :func:`_qp` then :meth:`Linearisation.step`,
    tests/support/stepwise_sqp.py); where its solve fails there, and elsewhere,
    :func:`_qp` then :meth:`Linearisation.step`. A lifted Hessian
    (:class:`lifted_qp.LiftedHessian`, long chains) goes to the Riccati
    interior point; where
    :func:`lifted_qp.solve_elastic` declines the QP, the condensed QP is
    solved instead. Every QP takes the rows' values of
    :func:`sqp_terms.qp_row_values` (a violated row the step cannot change is
    met); the KKT residual their own.
    """
    if isinstance(hess, lifted_qp.LiftedHessian):
        lo, hi = sqp_terms.trust_box(lin.y, radius)
        c_in = sqp_terms.qp_row_values(lin.j_in, lin.c_in)  # rows the step cannot change: met
        got = lifted_qp.solve_elastic(hess, lin.g, lin.c_eq, c_in, lo, hi, ELASTIC_PENALTY,
                                      prob.lifted_start)  # fmt: skip
        if got is not None:
            d, lam_eq, lam_in, _ = got
            prob.lifted_start = lifted_qp.next_start(lam_eq, lam_in)
            return d, lam_eq, lam_in, *lin.step(d, lam_eq, lam_in)
        hess = hess.condensed()
    rows = (lin.j_eq, lin.c_eq, lin.j_in, lin.c_in)
    if len(lin.g) <= SMALL_QP:
        got = sqp_terms.dense_step(
            np.ascontiguousarray(hess),
            lin.g,
            *rows,
            lin.y,
            radius,
            ELASTIC_PENALTY,
            BOUND_ACTIVE_TOL,
        )
        solved, d, lam_eq, lam_in, stat, primal, dual, comp, mu, size, lam_max, gd = got
        if solved:
            return d, lam_eq, lam_in, KKTResidual(stat, primal, dual, comp, mu), size, lam_max, gd
    c_in = sqp_terms.qp_row_values(lin.j_in, lin.c_in)
    step = _qp(hess, lin.g, lin.j_eq, lin.c_eq, lin.j_in, c_in, lin.y, radius)
    if step is None:
        return None
    d, lam_eq, lam_in = step
    return d, lam_eq, lam_in, *lin.step(d, lam_eq, lam_in)


def _trust_step(prob, pt, lin: Linearisation, phase, goal, hess, radius, nu, min_radius):
    """QP step in a trust box, line search; the box shrinks until a step is accepted.

    Returns ``(new point, lam_eq, lam_in, nu, next radius, kkt, merit)``
    (the KKT residual of the current point with the QP's multipliers; merit
    None when that residual already meets the tolerance and the point is
    kept) or a failure message.
    """
    y = lin.y
    viol0 = lin.violation
    while radius >= min_radius:
        step = prob.qp_step(lin, hess, radius)
        if step is None:
            radius *= 0.25
            continue
        d, lam_eq, lam_in, kkt, size, lam_max, gd = step
        if kkt.residual <= prob.kkt_tol:
            return pt, lam_eq, lam_in, nu, radius, kkt, None
        if size <= 1e-14:
            return "step vanished"
        # the current multipliers set the penalty (not the largest ever seen: one bad early
        # estimate would make the merit reject every later step for its second-order error)
        nu = 1e-3 + 1.1 * lam_max
        phi0 = lin.f + nu * viol0
        # the predicted decrease counts the whole violation as removed, even when the
        # elastic QP leaves slack (the exact directional derivative subtracts the
        # linearised violation after the step): stricter, and measured better, with 16-20 %
        # fewer iterations on the mixed and 5-module benchmark scenes and the same successes
        slope = gd - nu * viol0
        found = prob.line_search(pt, y, d, phase, goal, nu, phi0, slope, viol0)
        if found is None:
            radius = 0.25 * min(radius, size)
            continue
        new, alpha, phi = found
        radius = min(TRUST, 2.0 * radius) if alpha == 1.0 else max(alpha * size, 1e-6)
        return new, lam_eq, lam_in, nu, radius, kkt, phi
    return "no acceptable step in the trust box"


#: An empty second-derivative cache of :func:`sqp_terms.iteration_terms`.
_NO_CACHE = np.zeros(0)


@functools.lru_cache(maxsize=8)
def _no_second_cache(n: int) -> np.ndarray:
    """Zero module second derivatives as a cache of :func:`sqp_terms.iteration_terms`.

    The reach phase's (its Hessian is Gauss-Newton-like), shared by every point of a
    chain of ``n`` modules (only ever read).
    """
    return np.zeros(SECOND_SIZE * n)


#: Second-order corrections of the tip of one line search at most (each from the last
#: corrected point, while each at least halves the violation and the violation alone
#: refuses the step): Newton on the tip equality from the full step's trial. With one, an
#: exact solve on a long chain crawls: the full step of a trust box of 0.05 (scaled
#: actuators) on 20 curled modules leaves a tip error of about 0.15 L, one correction
#: 7e-4 L, above :data:`VIOLATION_FLOOR`, so the box halves and doubles forever; two
#: bring it to about 1e-7 L (benchmarks/README.md, the curled section). A correction holds
#: the actuators on a stroke bound that it pushes against that bound (the trial's clip
#: would hold them there anyway), and the others take the least squares on their columns,
#: so that the clipped correction is still a least-squares one: the clip took its share
#: out of a minimum-norm one over every actuator, and near an optimum with many actuators
#: on a bound (the paper's objective near full extension) the solves stalled
#: (benchmarks/README.md, "Near full extension"). Holding every actuator on a bound,
#: pushed out or not, also planned those but sent plan_hashes' rand13 to a failure.
SOC_STEPS = 3

#: ``corr`` of a line-search trial without the second-order correction.
_NO_CORRECTION = np.zeros(0)


def _line_search(prob, pt, y, d, phase, goal, nu, phi0, slope, viol0):
    """Armijo on the l1 merit: ``(accepted point, alpha, merit)`` or None.

    One kernel call
    (:meth:`~vgt.planning.physical.compiled_model.CompiledChainModel.line_search`),
    unless a trial needs the pose solved with continuation or the problem has
    force rows; then, and as its reference, :func:`_stepwise_line_search`.
    """
    if not prob.forced:  # the fused kernel's trials have no forces
        trials = LINE_SEARCH_TRIALS[len(d) > LONG_LINE_SEARCH_ABOVE]
        search = (nu, phi0, slope, viol0, trials, VIOLATION_FLOOR, SOC_STEPS)
        found = prob.model.line_search(
            y, d, search, prob.bounds, prob.required, prob.slack, prob.merit_constants(phase, goal)
        )
        if found is not False:
            return found
    return _stepwise_line_search(prob, pt, y, d, phase, goal, nu, phi0, slope, viol0)


def _stepwise_line_search(prob, pt, y, d, phase, goal, nu, phi0, slope, viol0):
    """Armijo on the l1 merit: full step, second-order tip correction, then halving.

    Trial points are evaluated without derivatives (the merit needs values
    only); the accepted one is completed.
    """
    alpha = 1.0
    for k in range(LINE_SEARCH_TRIALS[len(d) > LONG_LINE_SEARCH_ABOVE]):
        try:
            trial, f, viol = prob.trial(y, d, alpha, _NO_CORRECTION, phase, goal)
        except AssemblyError:
            alpha *= 0.5
            continue
        phi = f + nu * viol
        # a step that multiplies the violation far beyond its linear model is too long,
        # whatever a small penalty says (keeps exact solves on the tip equality)
        grows = viol > max(2.0 * viol0, VIOLATION_FLOOR)
        if not grows and (
            phi <= phi0 + 1e-4 * alpha * min(slope, 0.0)
            or (slope >= 0 and phi < phi0 - 1e-14 * abs(phi0))
        ):
            return prob.model.complete(trial), alpha, phi
        if k == 0 and phase == "exact":  # second-order correction of the tip equality
            found = _corrected(prob, trial, viol, (y, d, phase, goal), (nu, phi0, slope, viol0))
            if found is not None:
                return found
        alpha *= 0.5
    return None


def _corrected(prob, trial, viol, step, merit):
    """The full step's trial corrected onto the tip equality: ``(point, 1.0, merit)`` or None.

    Up to :data:`SOC_STEPS` minimum-norm tip corrections
    (:meth:`StructuredProblem.tip_correction`), each from the last corrected
    point and added to the correction before it, the actuators on a stroke bound that
    it pushes against that bound held (:data:`SOC_STEPS` says why); accepted on the same test
    as any trial (violation at most ``max(2 viol0, VIOLATION_FLOOR)``,
    Armijo on the merit). ``step = (y, d, phase, goal)``, ``merit = (nu,
    phi0, slope, viol0)``.
    """
    y, d, phase, goal = step
    nu, phi0, slope, viol0 = merit
    cap = max(2.0 * viol0, VIOLATION_FLOOR)
    soc, last, corr = trial, viol, None
    for _ in range(SOC_STEPS):
        delta = prob.tip_correction(soc, goal, hold=True)
        corr = delta if corr is None else corr + delta
        try:
            soc, f_s, viol_s = prob.trial(y, d, 1.0, corr, phase, goal)
        except AssemblyError:
            return None
        phi_s = f_s + nu * viol_s
        if viol_s <= cap and phi_s <= phi0 + 1e-4 * min(slope, 0.0):
            return prob.model.complete(soc), 1.0, phi_s
        if not (viol_s > cap and viol_s <= 0.5 * last):
            return None
        last = viol_s
    return None
