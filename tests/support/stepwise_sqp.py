"""The structured SQP step by step: the reference of its fused kernels, for the tests.

:class:`StepwiseProblem` is a :class:`~vgt.planning.physical.structured_sqp.StructuredProblem`
whose :func:`~vgt.planning.physical.structured_sqp.sqp_solve` takes the step-by-step
path: the model's passes (``evaluate``, ``complete``, and the second
derivatives and curvature of :class:`SteppedChainModel`) and the SQP term
kernels (``linearisation``, ``convexify``, ``merit_terms``, ...) called one at a
time from Python, where the
planner calls ``vgt.kernels.sqp_terms.iteration_terms``, ``dense_step``,
``line_search``, ``trial_point`` and ``tip_correction``. On the compiled model
both give the same iterates to the last bit (tests/test_kernels_sqp_fused.py);
on the tests' numpy model (``numpy_model=True``,
tests/support/chain_model_oracle.py) they agree to its tolerances. Not a
run-time path.

:class:`SteppedChainModel` is the compiled chain model with the terms that the
fused iteration (``vgt.kernels.sqp_terms.iteration_terms``) takes inside its
kernel, each as one kernel call of its own: the module second derivatives, the
weighted tip and normal Hessian, the clearance pairs' curvature, and their sum,
the chain's part of the Lagrangian's Hessian. The tests compare them with the
numpy oracle (tests/support/chain_model_oracle.py) and with finite differences.
"""

from __future__ import annotations

import functools

import numpy as np

from vgt.kernels import sqp_terms
from vgt.kernels.chain_point import point_second
from vgt.kernels.chain_terms import tip_normal_terms, weighted_hessian
from vgt.kernels.clearance import clearance_world
from vgt.planning.physical import structured_sqp as sqp
from vgt.planning.physical.chain_model import ChainPoint
from vgt.planning.physical.compiled_model import CompiledChainModel
from vgt.planning.physical.structured_sqp import (
    COMPILED_CONVEXIFY,
    SECOND_REUSE,
    Linearisation,
    StructuredProblem,
)

from tests.support.chain_model_oracle import ChainModel


class SteppedChainModel(CompiledChainModel):
    """The compiled chain model with its curvature terms one kernel call each (module docstring)."""

    def local_second(self, pt: ChainPoint) -> tuple[np.ndarray, np.ndarray]:
        """``d^2 Ot_i / dl_a dl_b`` and ``d omega^loc_b / dl_a`` of every module (local frames).

        Exact (differentiated analytically); the joints' own (``d2g``, ``d2h``)
        are kept on ``pt``. The tests' numpy oracle takes central differences of
        the analytic module Jacobian: they agree to its error (about 1e-10 relative).

        Returns
        -------
        d2top, domega : array, shape (n, a, 3, b)
        """
        d2top, domega, pt.d2g, pt.d2h = point_second(self.geom.packed, pt.x, pt.angles)
        return d2top, domega

    def weighted_hessian(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second=None, extra=None
    ) -> np.ndarray:
        """Hessian w.r.t. ``x`` of ``mu_tip . tip + mu_normal . n_t + sum mu_r . p_r``, (3n, 3n).

        ``second``: :meth:`local_second` (taken now if None); ``extra`` is None
        or ``(jacobians (R, 3, 3n), points (R, 3), levels (R,), mu (R, 3))`` for
        joints ``p_r`` carried by the modules below their level (their own
        module's part is :meth:`clearance_terms`' world part). One kernel call
        (``vgt.kernels.chain_terms.weighted_hessian``).
        """
        n = self.n
        with_tip, with_normal = bool(np.any(mu_tip)), bool(np.any(mu_normal))
        m_extra = 0 if extra is None else len(extra[1])
        count = with_tip + with_normal + m_extra
        if not count:
            return np.zeros((3 * n, 3 * n))
        jacs, pts, is_dir, levels, mus, t = tip_normal_terms(
            count, n, pt.tip, pt.tip_jacobian, np.asarray(mu_tip, float),
            pt.normal, pt.normal_jacobian, np.asarray(mu_normal, float),
        )  # fmt: skip
        if extra is not None:
            jacs[t:], pts[t:], levels[t:], mus[t:] = extra
        d2top, domega = self.local_second(pt) if second is None else second
        return weighted_hessian(
            pt.omega, pt.nodes, pt.parent, d2top, domega, jacs, pts, is_dir, levels, mus
        )

    def clearance_terms(self, pt: ChainPoint, weights: np.ndarray):
        """Curvature of ``sum_e w_e d_e`` over the measured obstacle pairs, as Hessian parts.

        Returns ``(extra, world)``: ``extra`` the chain terms of
        :meth:`weighted_hessian` (both end points of each pair with ``w_e``
        times their distance gradient; None without weights), ``world`` (3n, 3n)
        the distances' own curvature and the joints' own modules' second
        derivatives (``vgt.kernels.clearance.clearance_world``). The self pairs'
        curvature (weights on rows whose first entry is negative) is only in
        :meth:`lagrangian_curvature`.
        """
        n3 = 3 * self.n
        scale = float(np.abs(weights).max(initial=0.0))
        sel = np.flatnonzero(np.abs(weights) > 1e-9 * scale) if scale > 0 else np.zeros(0, int)
        sel = sel[pt.pairs[sel, 0] >= 0]
        if not sel.size:
            return None, np.zeros((n3, n3))
        if pt.d2g is None:
            self.local_second(pt)
        e = pt.pairs[sel, 1]
        ia = np.ascontiguousarray(self.member_index[e, 0])
        ib = np.ascontiguousarray(self.member_index[e, 1])
        ga = np.ascontiguousarray(pt.pair_ga[sel])
        gb = np.ascontiguousarray(pt.pair_gb[sel])
        w = np.ascontiguousarray(weights[sel], dtype=float)
        kinds, params = self.packed_obstacles
        world, jab = clearance_world(
            pt.points, ia, ib, np.ascontiguousarray(pt.pairs[sel, 0]), ga, gb, w, kinds, params,
            1e-4 * self.geom.batten, pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh,
            pt.d2g, pt.d2h, self.level, self.local,
        )  # fmt: skip
        idx = np.concatenate([ia, ib])
        mus = np.concatenate([w[:, None] * ga, w[:, None] * gb])
        return (jab, pt.points[idx], self.level[idx], mus), world

    def lagrangian_curvature(
        self, pt: ChainPoint, mu_tip: np.ndarray, mu_normal: np.ndarray, second, weights
    ) -> np.ndarray:
        """Hessian (3n, 3n) w.r.t. ``x`` of ``mu_tip . tip + mu_normal . n_t + sum_e w_e d_e``.

        ``weights`` (r,) over the measured pairs, self pairs included; one kernel
        call (``vgt.kernels.sqp_terms.lagrangian_curvature``): :meth:`weighted_hessian`
        with the terms of :meth:`clearance_terms`, plus the self pairs'.
        """
        return sqp_terms.lagrangian_curvature(
            np.asarray(mu_tip, float), np.asarray(mu_normal, float),
            np.ascontiguousarray(weights, dtype=float), *self.curvature_arrays(pt, second),
        )  # fmt: skip

    def curvature_arrays(self, pt: ChainPoint, second) -> tuple:
        """The arguments of ``vgt.kernels.sqp_terms.lagrangian_curvature`` after its weights.

        ``second`` is ``(d2top, domega)`` of :meth:`local_second` (whose ``d2g``,
        ``d2h`` the point holds, or are taken now).
        """
        if pt.d2g is None:
            self.local_second(pt)
        kinds, params = self.packed_obstacles
        return (
            pt.pairs, self.member_index, pt.points, pt.pair_ga, pt.pair_gb, kinds, params,
            1e-4 * self.geom.batten, pt.tip, pt.tip_jacobian, pt.normal, pt.normal_jacobian,
            pt.omega, pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh, pt.d2g, pt.d2h,
            self.level, self.local, second[0], second[1],
            None if self.kernel_model[10] is None else self.kernel_model[10][0],
        )  # fmt: skip


class StepwiseProblem(StructuredProblem):
    """A structured problem whose SQP runs step by step (module docstring).

    Parameters
    ----------
    *args
        As :class:`~vgt.planning.physical.structured_sqp.StructuredProblem`.
    numpy_model : bool
        Evaluate the chain with the tests' numpy :class:`ChainModel` instead of
        the compiled one (:class:`SteppedChainModel`).
    """

    def __init__(self, *args, numpy_model: bool = False) -> None:
        super().__init__(*args)
        self.model = ChainModel(self.scene) if numpy_model else SteppedChainModel(self.scene)
        self.lifted = False  # the step-by-step path condenses every QP

    def with_obstacles(self, obstacles) -> StepwiseProblem:
        """As the planner's, on a :class:`SteppedChainModel` of those obstacles."""
        other = super().with_obstacles(obstacles)
        other.model = SteppedChainModel(self.scene, obstacles)
        if self.model.self_rows:
            other.model.enable_self_rows()
        return other

    def linearise(self, pt: ChainPoint, phase: str, goal, second=None) -> Linearisation:
        """Objective, its gradient, the rows and their Jacobians at ``pt`` (scaled).

        With ``second`` (module second derivatives, or zeros) the objective's
        Hessian and the tip and normal weights of the Lagrangian's Hessian too.
        One kernel call (``vgt.kernels.sqp_terms.linearisation``, the first part
        of ``iteration_terms``; its numpy oracle is tests/support/structured_oracle.py).
        """
        hessian = second is not None
        d2top = second[0] if hessian else np.zeros((self.n, 3, 3, 3))
        got = sqp_terms.linearisation(
            pt.x, self.lower, self.start, self._scales, pt.chords, pt.chord_jacobian, d2top,
            self._k, self._opts, pt.tip, pt.tip_jacobian, pt.normal, pt.normal_jacobian,
            self._ng, goal, pt.clearance, pt.clearance_jacobian, hessian, phase == "exact",
            self.normal_hard,
        )  # fmt: skip
        f, g, h, c_eq, j_eq, c_in, j_in, y, mu_t, mu_n, viol = got
        hess = h if hessian else None
        return Linearisation(f, g, c_eq, j_eq, c_in, j_in, y, viol, hess, mu_t, mu_n)

    def merit(self, pt: ChainPoint, phase: str, goal, nu: float) -> tuple[float, float]:
        """l1 merit ``f + nu * violation`` and the violation (``merit_terms``)."""
        f, viol = self.merit_terms(pt, phase, goal)
        return f + nu * viol, viol

    def iteration(self, pt: ChainPoint, phase: str, goal, cached, lam_eq, last, first: bool):
        """``_iteration`` term by term: second derivatives, linearisation, Hessian."""
        pt = self.model.complete(pt)  # in place: the iterate gets its Jacobians
        second, cached = module_second(self, pt, phase, cached)
        lin = self.linearise(pt, phase, goal, second)
        if first and phase == "exact":  # first-order estimate of the tip multipliers
            lam_eq = sqp_terms.min_norm_lstsq(lin.j_eq.T, lin.g)
        hess = lagrangian_hessian(self, pt, lin, second, lam_eq, last, phase == "exact")
        return lin, hess, lam_eq, cached

    def qp_step(self, lin: Linearisation, hess, radius: float):
        """``_qp_step`` without ``dense_step``: ``_qp`` then :meth:`Linearisation.step`."""
        c_in = sqp_terms.qp_row_values(lin.j_in, lin.c_in)
        step = sqp._qp(hess, lin.g, lin.j_eq, lin.c_eq, lin.j_in, c_in, lin.y, radius)
        if step is None:
            return None
        d, lam_eq, lam_in = step
        return d, lam_eq, lam_in, *lin.step(d, lam_eq, lam_in)

    def line_search(self, pt, y, d, phase, goal, nu, phi0, slope, viol0):
        """``_stepwise_line_search`` (its trials by :meth:`trial`)."""
        return sqp._stepwise_line_search(self, pt, y, d, phase, goal, nu, phi0, slope, viol0)

    def trial(self, y, d, alpha: float, corr, phase: str, goal):
        """The trial point by ``evaluate`` (values only), then ``merit_terms``."""
        step = y + alpha * d
        pt = self.evaluate(self.to_x(step + corr if len(corr) else step), derivatives=False)
        f, viol = self.merit_terms(pt, phase, goal)
        if self.forced:
            viol += self.force_violation(self.forces(pt))
        return pt, f, viol

    def tip_correction(self, pt: ChainPoint, goal, hold: bool = False) -> np.ndarray:
        """``-lstsq(J_tip w / L, (tip - goal) / L)`` from the completed point's tip Jacobian.

        ``hold``: the actuators on a stroke bound that this step pushes against it are
        held (0) and the others take the least squares on their columns, as the
        planner's (:meth:`StructuredProblem.tip_correction`).
        """
        jac = self.model.complete(pt).tip_jacobian * (self.width / self.length)
        rhs = (pt.tip - goal) / self.length
        full = -sqp_terms.min_norm_lstsq(jac, rhs)
        if not hold:
            return full
        pushed = ((pt.x <= self.lower) & (full < 0.0)) | ((pt.x >= self.upper) & (full > 0.0))
        out = np.zeros(len(pt.x))
        if not pushed.any():
            return full
        if not pushed.all():
            free = ~pushed
            out[free] = -sqp_terms.min_norm_lstsq(np.ascontiguousarray(jac[:, free]), rhs)
        return out


def module_second(prob: StructuredProblem, pt: ChainPoint, phase: str, cached):
    """Module second derivatives at ``pt`` and the updated cache ``(x, second, d2g, d2h)``.

    ``reach``: zeros (its Hessian is Gauss-Newton-like). ``exact``: the model's
    ``local_second``, reused while no actuator moved more than ``SECOND_REUSE``.
    """
    if phase != "exact":
        return no_second(pt, prob.n), cached
    if cached is None or np.abs(pt.x - cached[0]).max() > SECOND_REUSE * prob.width:
        second = prob.model.local_second(pt)
        return second, (pt.x.copy(), second, pt.d2g, pt.d2h)
    pt.d2g, pt.d2h = cached[2], cached[3]
    return cached[1], cached


def lagrangian_hessian(
    prob, pt: ChainPoint, lin: Linearisation, second, lam_eq, last, bounds: bool = True
):
    """The QP's Hessian (3n, 3n) at ``pt``: Lagrangian, made positive definite.

    ``last`` is ``(pairs (p, 2), inequality multipliers)`` of the previous QP,
    whose clearance multipliers weight the pairs' curvature; ``bounds``: the
    convexification takes the variables on a bound (an exact phase). Term by term
    (the model's curvature, then the SQP's kernels): the reference of
    ``sqp_terms.qp_hessian``.
    """
    lam_pairs, lam_in = last
    mu_t, mu_n = lin.mu_t, lin.mu_n
    if len(lam_eq):
        # a QP multiplier far above the least-squares estimate at this point comes
        # from a long step through a near-singular tip Jacobian: its curvature term
        # would feed back into larger multipliers, so the estimate is used instead
        # (never below 10: the estimate is only needed above)
        lam_h = lam_eq
        top = float(np.abs(lam_eq).max())
        if top > 10.0:
            lam_ls = sqp_terms.min_norm_lstsq(lin.j_eq.T, lin.g)
            if top > 10.0 * max(1.0, float(np.abs(lam_ls).max())):
                lam_h = lam_ls
        mu_t = mu_t - lam_h / prob.length
    # an active slack's multipliers are its cost, not the rows' (sqp_terms.ELASTIC_ACTIVE)
    elastic = float(np.sum(lam_in)) >= sqp_terms.ELASTIC_ACTIVE
    if prob.normal_hard and len(lam_in) == len(lin.c_in) and len(lin.c_in) and not elastic:
        mu_n = mu_n - lam_in[-1] * prob.normal_goal
    weights = sqp_terms.pair_weights(lam_pairs, lam_in, pt.pairs) / prob.length
    if elastic:
        weights = np.zeros(len(pt.pairs))
    hc = prob.model.lagrangian_curvature(pt, mu_t, mu_n, second, weights) * prob.width**2
    with_normal = bool(prob.normal_hard and len(lam_in) and lam_in[-1] > 0)
    rows = sqp_terms.active_rows(lin.j_eq, lin.j_in, weights, with_normal)
    return convexify(lin.h + hc, rows, lin.y if bounds else None)


def convexify(h: np.ndarray, rows: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
    """``structured_sqp._reference_convexify``, by the kernel up to ``COMPILED_CONVEXIFY``.

    The kernel (``sqp_terms.convexify``) up to that many variables, as the
    fused iteration convexifies; above, the numpy reference.
    """
    if len(h) > COMPILED_CONVEXIFY:
        return sqp._reference_convexify(h, rows, y)
    return sqp_terms.convexify(
        np.ascontiguousarray(h, dtype=float),
        np.ascontiguousarray(rows, dtype=float),
        None if y is None else sqp_terms.at_bound(np.ascontiguousarray(y, dtype=float)),
    )


def no_second(pt: ChainPoint, n: int):
    """Zero module-local second derivatives: the reach phase's Gauss-Newton-like Hessian.

    The zeros are shared by every point of a chain of ``n`` modules (only ever read).
    """
    joint, z = _zeros_of(n)
    pt.d2g = pt.d2h = joint
    return z, z


@functools.lru_cache(maxsize=8)
def _zeros_of(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Zero joint (n, 3, 3, 3, 3) and module (n, 3, 3, 3) second derivatives."""
    return np.zeros((n, 3, 3, 3, 3)), np.zeros((n, 3, 3, 3))
