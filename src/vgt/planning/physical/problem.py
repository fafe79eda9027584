r"""The physically valid planning problem, in actuator space, built and inspectable.

Decision variable: the ``3n`` actuator lengths ``x`` (module 1 first). Every
``x`` in the stroke box ``[actuator_min, actuator_max]^{3n}`` is an assembled
truss (forward kinematics on the assembly branch), so the stroke is a pair of
simple bounds and reachability of each module is never a constraint. With
``tip(x)`` the tip ``O_n``, ``n_t(x)`` the end-plate normal (``R_n n0``) and
``d_{b,e}(x)`` the signed distance of member ``e`` (a segment) to obstacle
``b``, the problem is

.. math::

    \min_x\; f(x) \quad\text{s.t.}\quad tip(x) = S_t,\quad
    d_{b,e}(x) - \rho \ge c,\quad n_t(x) \cdot n^* \ge \cos\alpha,\quad
    |f_i(x)| \le f_{\max},\quad l_{\min} \le x \le l_{\max}

and, for the self pairs ``(a, b)`` (members of modules two or more apart,
:mod:`vgt.kernels.self_clearance`), ``d_{ab}(x) - 2 rho \ge c_s``, with ``rho`` the
member radius, ``c`` the clearance, ``c_s`` the self-clearance, ``n^*`` the optional
normal goal and ``alpha`` its tolerance; ``f(x) = J^T w`` are the actuator
forces under the scene's ``[loads]`` (rows only with ``actuator_force_max``,
two per actuator, ``(f_max -+ f_i) / f_max >= 0``, their exact gradients by
:func:`~vgt.planning.physical.force_rows.force_jacobian`). The secondary objective ``f`` is the
least actuator motion ``1/2 sum ((x - x_0)/w)^2`` (``w`` the stroke width) or
the paper's ``sum_i k_i |O_i - O_{i-1}|^2 / L^2`` (plus :data:`PAPER_TIE_BREAK`
times the motion term), plus ``normal_weight (1 -
n_t . n^*)`` for a weighted normal goal. The *reach* problem replaces the tip
equality by the objective ``1/2 |tip(x) - S_t|^2 / L^2`` (plus a small
multiple of ``f`` to pick one optimum): its optimum is the closest reachable
point.

Scaling. The solver sees ``y = (x - l_min) / w`` in ``[0, 1]`` and every
length constraint divided by ``L`` (the batten length), so all rows are of
order one. Evaluations are cached by ``x``: a solver that asks for the value
and the Jacobian at one point pays one forward kinematics and one distance
evaluation. Face angles of the last evaluation warm-start the next one.

The base battens never move; they are left out of the member x obstacle rows the
solver sees (they are still checked by the planner's verification), not out of the
self rows (module 2 and beyond can meet them).

Self rows. Only the self pairs within :data:`SELF_SLACK` times ``L`` of
``c_s`` at a solve's start are rows (:meth:`PhysicalProblem.screen_self`): a
straight or gently bent chain has none. They are measured by the kernel's
screen (one call, pairs within ``c_s + 2 SELF_SLACK L``); a row's pair that
has moved beyond that reads ``c_s + 2 SELF_SLACK L`` with a zero gradient
(``min(d, reach)``: continuous, and the bound is inactive). Its gradient is the
exact one of the segment distance (envelope theorem, the kernel's ``s, t, u``)
through the end points' Jacobians. A pair the solve brings below ``c_s`` that is
not a row joins the rows and the solve resumes (:func:`.solve.slsqp_solve`).

KKT residual. :meth:`PhysicalProblem.kkt` measures a point and multipliers
against the first-order conditions of the problem *as the solver sees it*
(variables ``y``, rows divided by ``L``), with the Lagrangian
``f(y) - lambda_eq^T c_eq(y) - lambda_in^T c_in(y) - mu_lo^T y + mu_up^T (y - 1)``
(SLSQP's sign convention, ``c_in >= 0``, ``lambda_in >= 0``). SLSQP does not
return the multipliers of the bounds; they are recovered from the sign of the
reduced gradient ``r = grad f - J_eq^T lambda_eq - J_in^T lambda_in`` at the
variables on a bound (``y_i <= BOUND_ACTIVE_TOL`` or ``y_i >= 1 -
BOUND_ACTIVE_TOL``): ``mu_lo_i = max(r_i, 0)`` at a lower bound, ``mu_up_i =
max(-r_i, 0)`` at an upper one, zero elsewhere. The residual is the largest of
the stationarity ``|r - mu_lo + mu_up|_inf`` (objective units per unit of
``y``), the primal violation (rows in units of ``L``), the dual violation
``max(0, -lambda_in)`` and the complementarity ``max |lambda_in c_in|``,
``max mu_lo y``, ``max mu_up (1 - y)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...chain import ChainPose, chain_fk, chain_jacobian
from ...distance import distances
from ...jacobians import cross_rows, joint_points, member_point_index, truss_point_jacobians
from ...kernels import self_clearance as _self
from ...loads import transpose_forces
from ...scene import Scene
from ...truss import member_table
from .force_rows import force_jacobian

__all__ = [
    "BOUND_ACTIVE_TOL",
    "PAPER_TIE_BREAK",
    "SELF_SLACK",
    "Evaluation",
    "KKTResidual",
    "PhysicalProblem",
]

#: Weight of the motion term added to the paper's objective: its minimisers are not
#: isolated (rod lengths do not see how a module bends), which stalls SLSQP; this
#: small term picks the one nearest the start.
PAPER_TIE_BREAK = 1e-3

#: Distance (in scaled units ``y``) below which a variable counts as on its bound
#: for the KKT residual. The solver clips its iterates into the box, so a variable
#: pressed against its bound sits on it exactly.
BOUND_ACTIVE_TOL = 1e-9

#: Weight of the secondary objective in the reach problem (picks one of its optima).
REACH_REGULARISATION = 1e-6

#: Self pairs closer to contact than this (times the batten) at a solve's start are
#: its self rows (the structured planner's default ``screen_slack``); a pair the
#: solve brings closer joins them and the solve resumes (:func:`.solve.slsqp_solve`).
SELF_SLACK = 0.5


@dataclass(frozen=True)
class KKTResidual:
    """First-order optimality of a point of the scaled problem (module docstring).

    Attributes
    ----------
    stationarity : float
        ``|grad_y L|_inf`` with the bound multipliers recovered from the sign
        of the reduced gradient at active bounds.
    primal : float
        Largest violation of the tip equality and the inequality rows (units of ``L``).
    dual : float
        Largest ``max(0, -lambda_in)``.
    complementarity : float
        Largest ``|lambda_in c_in|``, ``mu_lo y`` or ``mu_up (1 - y)``.
    bound_multipliers : array, shape (3n,)
        ``mu_lo - mu_up``: positive at an active lower bound, negative at an
        active upper one.
    """

    stationarity: float
    primal: float
    dual: float
    complementarity: float
    bound_multipliers: np.ndarray

    @property
    def residual(self) -> float:
        """The largest of the four measures."""
        return max(self.stationarity, self.primal, self.dual, self.complementarity)

    def as_dict(self) -> dict[str, float]:
        """The four measures and their maximum, as plain floats."""
        return {
            "stationarity": self.stationarity,
            "primal": self.primal,
            "dual": self.dual,
            "complementarity": self.complementarity,
            "residual": self.residual,
        }


@dataclass
class Evaluation:
    """Everything the solver needs at one configuration ``x`` (length units).

    Attributes
    ----------
    x : array, shape (3n,)
    tip : array, shape (3,)
    tip_jacobian : array, shape (3, 3n)
    normal : array, shape (3,)
        End-plate normal ``R_n n0``.
    normal_jacobian : array, shape (3, 3n)
    clearance : array, shape (r,)
        ``d_{b,e} - member_radius`` of the ``r`` screened-in pairs (every
        obstacle x moving member pair, obstacle-major, unless
        ``PhysicalProblem.pairs`` screens some out).
    clearance_jacobian : array, shape (r, 3n)
    tops : array, shape (n, 3)
        Rod vectors ``O_i - O_{i-1}`` in world frame.
    top_jacobian : array, shape (n, 3, 3n) or None
        None where nothing needs it (no obstacles and not the paper's objective).
    angles : array, shape (n, 3)
    forces : array, shape (3n,) or None
        Actuator forces ``J^T w`` under the scene's load (with a force limit only).
    force_jacobian : array, shape (3n, 3n) or None
        Their derivatives w.r.t. ``x`` (force per length), computed when the
        solver first asks for the rows' Jacobian at this point
        (:meth:`PhysicalProblem.inequality_jac`).
    pose : ChainPose or None
        The forward kinematics, kept for the force Jacobian.
    chain_jacobian : array, shape (6, 3n) or None
        The tip's twist per unit actuator rate, likewise.
    self_clearance : array, shape (s,)
        Surface distances ``d_ab - 2 rho`` of the self rows
        (``PhysicalProblem.self_rows``), capped at ``PhysicalProblem.self_reach``.
    self_jacobian : array, shape (s, 3n)
    """

    x: np.ndarray
    tip: np.ndarray
    tip_jacobian: np.ndarray
    normal: np.ndarray
    normal_jacobian: np.ndarray
    clearance: np.ndarray
    clearance_jacobian: np.ndarray
    tops: np.ndarray
    top_jacobian: np.ndarray | None
    angles: np.ndarray
    forces: np.ndarray | None = None
    force_jacobian: np.ndarray | None = None
    pose: ChainPose | None = None
    chain_jacobian: np.ndarray | None = None
    self_clearance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    self_jacobian: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


@dataclass
class PhysicalProblem:
    """The default planner's problem for one scene and target.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
        Requested tip position ``S_t`` (world frame, scene length unit).
    start : array, shape (n, 3), optional
        Reference configuration of the "motion" objective; default
        ``scene.start_actuators``.
    margin : float
        Extra clearance the solver is asked for (length unit), so that a
        solution meeting its constraints to the solver's tolerance still meets
        ``clearance`` exactly.
    """

    scene: Scene
    target: np.ndarray
    # None (the default) is filled by __post_init__ with the scene's start
    start: np.ndarray = None  # type: ignore[assignment]
    margin: float = 0.0
    n_evaluations: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        sc = self.scene
        g = sc.module
        self.target = np.asarray(self.target, dtype=float)
        self.start = sc.start_actuators if self.start is None else np.asarray(self.start, float)
        self.n = sc.n_modules
        self.lower = np.full(3 * self.n, g.actuator_min)
        self.upper = np.full(3 * self.n, g.actuator_max)
        self.width = g.actuator_max - g.actuator_min
        self.length = g.batten
        opts = sc.planner
        self.required = opts.clearance + self.margin
        self.objective_kind = opts.objective
        self.weights = np.asarray(sc.paper.weights, dtype=float)
        self.normal_goal = None if opts.normal is None else np.asarray(opts.normal, float)
        self.normal_weight = float(opts.normal_weight) if self.normal_goal is not None else 0.0
        self.normal_hard = self.normal_goal is not None and self.normal_weight == 0.0
        self.normal_cos = float(np.cos(np.radians(opts.normal_tolerance_deg)))
        loads = sc.loads
        self.force_max = None if loads is None else loads.actuator_force_max
        self.wrench = np.zeros(6) if loads is None else loads.wrench
        self.n_force_rows = 0 if self.force_max is None else 6 * self.n
        with_offset = g.joint_offset > 0
        table = member_table(self.n, with_offset)
        index = member_point_index(self.n, with_offset)
        self.member_index = index[table.module >= 0]
        self.required_self = opts.required_self_clearance + self.margin
        #: Every member's end points and module (base battens ``-1``), for the self pairs.
        self.self_ends = np.ascontiguousarray(index, dtype=np.int64)
        self.self_module = np.ascontiguousarray(table.module, dtype=np.int64)
        #: The self pairs ``a < b`` the solver sees, sorted (:meth:`screen_self`).
        self.self_rows = np.zeros((0, 2), dtype=np.int64)
        #: Surface distance beyond which a self row reads as this constant (length unit).
        self.self_reach = self.required_self + 2.0 * SELF_SLACK * g.batten
        self.obstacles = tuple(sc.obstacles)
        self.pairs: np.ndarray | None = None
        self._cache: Evaluation | None = None
        self._angles: np.ndarray | None = None

    # ------------------------------------------------------------------ scaling

    def set_obstacles(self, obstacles) -> None:
        """Replace the obstacles the problem sees (e.g. scaled copies in a homotopy).

        Drops the cached evaluation, which was computed for the old ones.

        Parameters
        ----------
        obstacles : sequence of obstacles
        """
        self.obstacles = tuple(obstacles)
        self._cache = None

    def to_y(self, x: np.ndarray) -> np.ndarray:
        """Scaled variables ``(x - l_min) / w``, shape (3n,)."""
        return (np.ravel(x) - self.lower) / self.width

    def to_x(self, y: np.ndarray) -> np.ndarray:
        """Actuator lengths from scaled variables, clipped to the stroke, shape (3n,)."""
        return np.clip(self.lower + self.width * np.asarray(y, dtype=float), self.lower, self.upper)

    # ------------------------------------------------------------------ evaluation

    def evaluate(self, x: np.ndarray) -> Evaluation:
        """Evaluate kinematics, distances and all Jacobians at ``x`` (cached)."""
        x = np.asarray(x, dtype=float).ravel()
        if self._cache is not None and np.array_equal(self._cache.x, x):
            return self._cache
        self.n_evaluations += 1
        geom = self.scene.module
        act = x.reshape(self.n, 3)
        pose = chain_fk(geom, act, initial=self._angles)
        nodes = pose.nodes
        normal = pose.rotations[-1][:, 0]
        tops = nodes - np.concatenate([np.zeros((1, 3)), nodes[:-1]])
        tp, top_jac = None, None
        joints = bool(self.obstacles) or len(self.self_rows) > 0  # pairs need the joints
        if joints or self.objective_kind == "paper":
            tp = truss_point_jacobians(geom, act, pose, joints=joints)
            tip_jac, om = tp.node_jacobian[-1], tp.omega[-1]  # (3, 3n) each
            prev_jac = np.concatenate([np.zeros((1, 3, 3 * self.n)), tp.node_jacobian[:-1]])
            top_jac = tp.node_jacobian - prev_jac
        else:  # no joint and no rod is asked for: the tip's twist alone
            twist = chain_jacobian(geom, act, pose)
            tip_jac, om = twist[:3], twist[3:]
        normal_jac = cross_rows(om, normal[:, None])
        ia, ib = self.member_index[:, 0], self.member_index[:, 1]
        rho = self.scene.planner.member_radius
        if not self.obstacles:
            clear = np.zeros(0)
            cjac = np.zeros((0, 3 * self.n))
        elif self.pairs is None:
            assert tp is not None
            d, ga, gb = distances(self.obstacles, tp.points[ia], tp.points[ib])
            clear = (d - rho).ravel()
            cjac = (
                np.einsum("kec,ecx->kex", ga, tp.jacobian[ia])
                + np.einsum("kec,ecx->kex", gb, tp.jacobian[ib])
            ).reshape(-1, 3 * self.n)
        else:
            assert tp is not None
            parts, jparts = [], []
            for b, ob in enumerate(self.obstacles):
                sel = np.flatnonzero(self.pairs[b])
                if not sel.size:
                    continue
                d, ga, gb = distances((ob,), tp.points[ia[sel]], tp.points[ib[sel]])
                parts.append(d[0] - rho)
                jparts.append(
                    np.einsum("ec,ecx->ex", ga[0], tp.jacobian[ia[sel]])
                    + np.einsum("ec,ecx->ex", gb[0], tp.jacobian[ib[sel]])
                )
            clear = np.concatenate(parts) if parts else np.zeros(0)
            cjac = np.concatenate(jparts) if jparts else np.zeros((0, 3 * self.n))
        if len(self.self_rows):
            assert tp is not None
            s_clear, s_jac = self._self_terms(tp.points, tp.jacobian)
        else:
            s_clear, s_jac = np.zeros(0), np.zeros((0, 3 * self.n))
        forces = jac = None
        if self.force_max is not None:
            jac = np.concatenate([tip_jac, om])
            forces = transpose_forces(jac, self.wrench)
        ev = Evaluation(
            x.copy(),
            nodes[-1].copy(),
            tip_jac,
            normal,
            normal_jac,
            clear,
            cjac,
            tops,
            top_jac,
            pose.angles,
            forces,
            None,
            pose if jac is not None else None,
            jac,
            s_clear,
            s_jac,
        )
        self._cache = ev
        self._angles = pose.angles
        return ev

    def _self_terms(self, points: np.ndarray, jacobian: np.ndarray):
        """Values (s,) and Jacobian (s, 3n) of the self rows at joints ``points`` (P, 3)."""
        r, n3 = len(self.self_rows), 3 * self.n
        value, jac = np.full(r, self.self_reach), np.zeros((r, n3))
        if not r:
            return value, jac
        pairs, d, st, u = _self.self_pairs(
            np.ascontiguousarray(points), self.self_ends, self.self_module,
            self.scene.planner.member_radius, self.self_reach,
        )  # fmt: skip
        if not len(pairs):
            return value, jac
        m = len(self.self_module)
        keys = self.self_rows[:, 0] * m + self.self_rows[:, 1]
        found = pairs[:, 0] * m + pairs[:, 1]
        pos = np.minimum(np.searchsorted(keys, found), r - 1)
        hit = keys[pos] == found
        k, pos = np.flatnonzero(hit), pos[hit]
        value[pos] = d[k]
        s, t, uk = st[k, 0, None], st[k, 1, None], u[k]
        ea, eb = self.self_ends[pairs[k, 0]], self.self_ends[pairs[k, 1]]
        jac[pos] = (
            np.einsum("rc,rcx->rx", (1.0 - s) * uk, jacobian[ea[:, 0]])
            + np.einsum("rc,rcx->rx", s * uk, jacobian[ea[:, 1]])
            - np.einsum("rc,rcx->rx", (1.0 - t) * uk, jacobian[eb[:, 0]])
            - np.einsum("rc,rcx->rx", t * uk, jacobian[eb[:, 1]])
        )
        return value, jac

    # ------------------------------------------------------------------ objectives (of y)

    def secondary(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Secondary objective ``f`` and its gradient w.r.t. ``x`` (dimensionless)."""
        ev = self.evaluate(x)
        dx = (ev.x - self.start.ravel()) / self.width
        f = 0.5 * float(dx @ dx)
        grad = dx / self.width
        if self.objective_kind == "paper":
            k = self.weights[:, None]
            f_p = float(np.sum(k * ev.tops**2)) / self.length**2
            assert ev.top_jacobian is not None  # evaluated with the paper's objective
            g_p = 2.0 * np.einsum("ic,icx->x", k * ev.tops, ev.top_jacobian) / self.length**2
            f, grad = f_p + PAPER_TIE_BREAK * f, g_p + PAPER_TIE_BREAK * grad
        if self.normal_weight > 0:
            f += self.normal_weight * (1.0 - float(ev.normal @ self.normal_goal))
            grad = grad - self.normal_weight * (self.normal_goal @ ev.normal_jacobian)
        return f, grad

    def reach(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """``1/2 |tip - S_t|^2 / L^2`` and its gradient w.r.t. ``x``."""
        ev = self.evaluate(x)
        r = (ev.tip - self.target) / self.length
        return 0.5 * float(r @ r), (r @ ev.tip_jacobian) / self.length

    def scaled(self, which: str, regularisation: float = 0.0):
        """Objective of ``y`` for the solver: ``"secondary"`` or ``"reach"``."""

        def fun(y):
            x = self.to_x(y)
            if which == "reach":
                f, g = self.reach(x)
                if regularisation:
                    f2, g2 = self.secondary(x)
                    f, g = f + regularisation * f2, g + regularisation * g2
            else:
                f, g = self.secondary(x)
            return f, g * self.width

        return fun

    def solver_objective(self, phase: str):
        """Objective of ``y`` the solver minimises in ``phase`` (``"exact"`` or ``"reach"``)."""
        if phase == "exact":
            return self.scaled("secondary")
        if phase == "reach":
            return self.scaled("reach", regularisation=REACH_REGULARISATION)
        raise ValueError(f"unknown phase {phase!r}")

    # ------------------------------------------------------------------ constraints (of y)

    def tip_constraint(self, y) -> np.ndarray:
        """``(tip - S_t) / L``, shape (3,)."""
        return (self.evaluate(self.to_x(y)).tip - self.target) / self.length

    def tip_constraint_jac(self, y) -> np.ndarray:
        """Jacobian of :meth:`tip_constraint` w.r.t. ``y``, shape (3, 3n)."""
        return self.evaluate(self.to_x(y)).tip_jacobian * (self.width / self.length)

    def inequality(self, y) -> np.ndarray:
        """Clearance rows ``(d - rho - c - margin) / L``, the self rows, the normal, the forces.

        All ``>= 0``; the self rows are ``(d_ab - 2 rho - c_s - margin) / L``; the
        force rows are ``(f_max - f) / f_max`` then ``(f_max + f) / f_max`` (3n each).
        """
        ev = self.evaluate(self.to_x(y))
        rows = [
            (ev.clearance - self.required) / self.length,
            (ev.self_clearance - self.required_self) / self.length,
        ]
        if self.normal_hard:
            rows.append(np.array([ev.normal @ self.normal_goal - self.normal_cos]))
        if self.force_max is not None and ev.forces is not None:
            share = ev.forces / self.force_max
            rows += [1.0 - share, 1.0 + share]
        return np.concatenate(rows)

    def inequality_jac(self, y) -> np.ndarray:
        """Jacobian of :meth:`inequality` w.r.t. ``y``, shape (rows, 3n)."""
        ev = self.evaluate(self.to_x(y))
        rows = [
            ev.clearance_jacobian * (self.width / self.length),
            ev.self_jacobian.reshape(-1, 3 * self.n) * (self.width / self.length),
        ]
        if self.normal_hard:
            rows.append((self.normal_goal @ ev.normal_jacobian)[None, :] * self.width)
        if self.force_max is not None and ev.chain_jacobian is not None and ev.pose is not None:
            if ev.force_jacobian is None:
                jac = ev.chain_jacobian
                ev.force_jacobian = force_jacobian(
                    self.scene.module, ev.x.reshape(self.n, 3), ev.pose, jac[:3], jac[3:],
                    self.wrench,
                )  # fmt: skip
            share = ev.force_jacobian * (self.width / self.force_max)
            rows += [-share, share]
        return np.concatenate(rows, axis=0)

    @property
    def n_inequalities(self) -> int:
        """Number of inequality rows the solver sees (screened-in pairs, self, normal, forces)."""
        n_pairs = (
            len(self.obstacles) * len(self.member_index)
            if self.pairs is None
            else int(np.count_nonzero(self.pairs))
        )
        return n_pairs + len(self.self_rows) + int(self.normal_hard) + self.n_force_rows

    # ------------------------------------------------------------------ screening

    def all_clearances(self, x: np.ndarray) -> np.ndarray:
        """``d_{b,e} - member_radius`` of every obstacle x moving member pair, shape (k, m_free).

        Values only (no Jacobian, nothing cached); the forward kinematics is
        warm-started from the last evaluation.
        """
        x = np.asarray(x, dtype=float).ravel()
        if not self.obstacles:
            return np.zeros((0, len(self.member_index)))
        pose = chain_fk(self.scene.module, x.reshape(self.n, 3), initial=self._angles)
        pts = joint_points(self.scene.module, pose)
        ia, ib = self.member_index[:, 0], self.member_index[:, 1]
        d, _, _ = distances(self.obstacles, pts[ia], pts[ib])
        return d - self.scene.planner.member_radius

    def screen(self, x: np.ndarray, distance: float) -> int:
        """Keep the pairs within ``distance`` of contact at ``x`` in ``pairs``; return their count.

        A pair is kept when ``clearance - required < distance`` (length unit).
        ``distance = inf`` keeps every pair (``pairs = None``).
        """
        self._cache = None
        if not np.isfinite(distance) or not self.obstacles:
            self.pairs = None
        else:
            self.pairs = self.all_clearances(x) - self.required < distance
        return self.n_inequalities - len(self.self_rows) - int(self.normal_hard) - self.n_force_rows

    def _self_within(self, x: np.ndarray, within: float) -> np.ndarray:
        """The self pairs ``a < b`` within surface distance ``within`` at ``x``, shape (r, 2)."""
        x = np.asarray(x, dtype=float).ravel()
        pose = chain_fk(self.scene.module, x.reshape(self.n, 3), initial=self._angles)
        pts = np.ascontiguousarray(joint_points(self.scene.module, pose))
        rho = self.scene.planner.member_radius
        return _self.self_pairs(pts, self.self_ends, self.self_module, rho, within)[0]

    def screen_self(self, x: np.ndarray | None, extra: np.ndarray | None = None) -> int:
        """Set the self rows: the pairs within ``c_s + SELF_SLACK L`` at ``x``, plus ``extra``.

        ``x = None`` clears them. Returns their count.
        """
        self._cache = None
        if x is None:
            self.self_rows = np.zeros((0, 2), dtype=np.int64)
            return 0
        near = self._self_within(x, self.required_self + SELF_SLACK * self.length)
        rows = near if extra is None else np.concatenate([near, extra.reshape(-1, 2)])
        self.self_rows = np.unique(rows.astype(np.int64), axis=0).reshape(-1, 2)
        return len(self.self_rows)

    def self_short(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Largest violation (length unit) of the self pairs that are not rows, and those pairs.

        Returns
        -------
        violation : float
            ``max(0, c_s + margin - d_ab + 2 rho)`` over the pairs below it (0 if none).
        pairs : array of int64, shape (r, 2)
            The self pairs closer than ``c_s + margin`` that are not rows.
        """
        x = np.asarray(x, dtype=float).ravel()
        pose = chain_fk(self.scene.module, x.reshape(self.n, 3), initial=self._angles)
        pts = np.ascontiguousarray(joint_points(self.scene.module, pose))
        rho = self.scene.planner.member_radius
        pairs, d, _, _ = _self.self_pairs(
            pts, self.self_ends, self.self_module, rho, self.required_self
        )
        if not len(pairs):
            return 0.0, pairs
        m = len(self.self_module)
        listed = np.isin(
            pairs[:, 0] * m + pairs[:, 1], self.self_rows[:, 0] * m + self.self_rows[:, 1]
        )
        short = ~listed & (d < self.required_self)
        if not short.any():
            return 0.0, pairs[:0]
        return float((self.required_self - d[short]).max()), pairs[short]

    def screened_out_violation(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Largest violation (length unit) of the pairs screened out, and the violated ones.

        Returns
        -------
        violation : float
            ``max(0, required - clearance)`` over the pairs the solver did not
            see (0 when none are screened out).
        violated : array of bool, shape (k, m_free)
            The screened-out pairs with ``clearance < required``.
        """
        if self.pairs is None or not self.obstacles:
            return 0.0, np.zeros((len(self.obstacles), len(self.member_index)), bool)
        c = self.all_clearances(x)
        short = (c < self.required) & ~self.pairs
        if not short.any():
            return 0.0, short
        return float((self.required - c[short]).max()), short

    def full_multipliers(self, ineq_multipliers: np.ndarray) -> np.ndarray:
        """Scatter multipliers of the rows the solver saw into one per pair (then the rest).

        Returns
        -------
        array, shape (k * m_free + self rows + normal + force rows,)
            Zero for the screened-out pairs; the self rows', the normal's and
            the force rows' multipliers follow as the solver saw them.
        """
        lam = np.asarray(ineq_multipliers, dtype=float)
        if self.pairs is None:
            return lam.copy()
        rest = len(self.self_rows) + int(self.normal_hard) + self.n_force_rows
        out = np.zeros(self.pairs.size + rest)
        n_seen = int(np.count_nonzero(self.pairs))
        out[: self.pairs.size][self.pairs.ravel()] = lam[:n_seen]
        out[self.pairs.size :] = lam[n_seen : n_seen + rest]
        return out

    # ------------------------------------------------------------------ optimality

    def kkt(
        self,
        x: np.ndarray,
        eq_multipliers: np.ndarray | None,
        ineq_multipliers: np.ndarray | None,
        phase: str = "exact",
    ) -> KKTResidual:
        """KKT residual of the scaled problem at ``x`` with the given multipliers.

        Parameters
        ----------
        x : array, shape (3n,)
            Actuator lengths (length unit); measured at ``y = to_y(x)``.
        eq_multipliers : array, shape (3,) or None
            Multipliers of the tip rows (``phase="exact"``; ignored for ``"reach"``).
        ineq_multipliers : array, shape (n_inequalities,) or None
            Multipliers of the inequality rows the solver sees; None means all
            zero. Pairs screened out (:meth:`screen`) have zero multipliers
            and enter through their primal violation only.
        phase : str
            ``"exact"`` (secondary objective, tip equality) or ``"reach"``
            (reach objective, no equality).

        Returns
        -------
        KKTResidual
        """
        y = np.clip(self.to_y(x), 0.0, 1.0)
        grad = self.solver_objective(phase)(y)[1]
        r = grad.copy()
        primal = 0.0
        if phase == "exact":
            lam_eq = np.zeros(3) if eq_multipliers is None else np.asarray(eq_multipliers, float)
            r -= self.tip_constraint_jac(y).T @ lam_eq
            primal = float(np.abs(self.tip_constraint(y)).max())
        m = self.n_inequalities
        lam = np.zeros(m) if ineq_multipliers is None else np.asarray(ineq_multipliers, float)
        dual = comp = 0.0
        if m:
            c = self.inequality(y)
            r -= self.inequality_jac(y).T @ lam
            primal = max(primal, float(np.maximum(-c, 0.0).max()))
            dual = float(np.maximum(-lam, 0.0).max())
            comp = float(np.abs(lam * c).max())
        if self.pairs is not None:  # the pairs the solver did not see have zero multipliers
            primal = max(primal, self.screened_out_violation(self.to_x(y))[0] / self.length)
        primal = max(primal, self.self_short(self.to_x(y))[0] / self.length)
        at_lo, at_hi = y <= BOUND_ACTIVE_TOL, y >= 1.0 - BOUND_ACTIVE_TOL
        mu = np.where(at_lo, np.maximum(r, 0.0), 0.0) - np.where(at_hi, np.maximum(-r, 0.0), 0.0)
        stat = float(np.abs(r - mu).max())
        comp = max(comp, float(np.max(np.maximum(mu, 0.0) * y + np.maximum(-mu, 0.0) * (1 - y))))
        return KKTResidual(stat, primal, dual, comp, mu)
