"""The structured planner's chain model on compiled kernels.

:class:`CompiledChainModel` evaluates a scene's chain at a configuration (values,
then the Jacobians), runs a line search's trials and the tip polish, each in one
call of the compiled kernels of :mod:`vgt.kernels`; the second derivatives and the
curvature terms are taken inside the structured SQP's fused iteration
(``vgt.kernels.sqp_terms.iteration_terms``). Its numpy oracle is in the tests
(tests/support/chain_model_oracle.py, whose docstring derives the formulas); they
compare the two on random configurations, the curvature terms one kernel call
each (tests/support/stepwise_sqp.py). A configuration whose modules do not
converge by Newton from the previous angles has its pose solved by
:func:`~vgt.chain.chain_fk` (the same compiled kinematics, with continuation, or
the :class:`~vgt.errors.AssemblyError` naming the module).

A point of this model carries its arrays also as the kernels' values tuple
(``ChainPoint.kernel_values``, ``vgt.kernels.chain_point``), and the model
its constants as the model tuple (:attr:`CompiledChainModel.kernel_model`): the
structured SQP's fused kernels take those, and
:meth:`CompiledChainModel.evaluate_trial` and :meth:`CompiledChainModel.line_search`
run a line search's trials in one call.

:func:`chain_model` builds it; a scene with an obstacle that has no compiled
distance gets an :class:`~vgt.errors.InputError` naming it.
"""

from __future__ import annotations

import functools

import numpy as np

from ...chain import chain_fk
from ...distance import obstacle_code, pack_obstacles
from ...errors import InputError
from ...kernels.chain_point import point_rates, point_values, pose_values
from ...kernels.chain_terms import point_jacobians
from ...kernels.polish import POLISH_NEWTON_FAILED
from ...kernels.polish import polish_tip as kernel_polish_tip
from ...kernels.sqp_terms import (
    SEARCH_FAILED,
    SEARCH_FALLBACK,
    merit_terms,
    trial_point,
)
from ...kernels.sqp_terms import line_search as kernel_line_search
from ...scene import Scene
from ...truss import member_table, world_joints
from .chain_model import ChainPoint, chain_structure, obstacle_bounding_spheres

__all__ = ["CompiledChainModel", "chain_model"]


def chain_model(scene: Scene, obstacles=None) -> CompiledChainModel:
    """The structured planner's chain model of ``scene`` (its obstacles, or ``obstacles``).

    Raises
    ------
    InputError
        Naming the first obstacle without a compiled distance (a shape class
        with its own ``point_kernel``/``segment_kernel``): the structured
        planner runs on the compiled kernels only (``solver="slsqp"`` measures
        such a shape through its own kernels).
    """
    obs = tuple(scene.obstacles if obstacles is None else obstacles)
    packed = pack_obstacles(obs)
    if packed is None:
        j = next(j for j, ob in enumerate(obs) if obstacle_code(ob) is None)
        raise InputError(
            f"scene.obstacles[{j}]",
            type(obs[j]).__name__,
            "the structured planner has compiled distances for Sphere, Capsule and Box "
            "only (a subclass with its own kernels has none); use solver='slsqp'",
        )
    return CompiledChainModel(scene, obs, packed)


class CompiledChainModel:
    """O(n) evaluation of a scene's chain on the kernels of :mod:`vgt.kernels` (module docstring).

    Parameters
    ----------
    scene : Scene
    obstacles : sequence, optional
        Obstacles to measure (default the scene's).
    packed : tuple, optional
        :func:`~vgt.distance.pack_obstacles` of the obstacles, if known.

    Raises
    ------
    ValueError
        If an obstacle has no compiled distance (:func:`chain_model` names it).
    """

    def __init__(self, scene: Scene, obstacles=None, packed=None) -> None:
        self.scene = scene
        self.geom = scene.module
        self.n = scene.n_modules
        self.rho = scene.planner.member_radius
        self.obstacles = tuple(scene.obstacles if obstacles is None else obstacles)
        packed = pack_obstacles(self.obstacles) if packed is None else packed
        if packed is None:
            raise ValueError("an obstacle of this scene has no compiled distance")
        #: The obstacles as :func:`~vgt.distance.pack_obstacles` packs them.
        self.packed_obstacles: tuple[np.ndarray, np.ndarray] = packed
        self._kinds, self._params = packed
        centre, radius = obstacle_bounding_spheres(self.obstacles)
        self.ob_centre = np.ascontiguousarray(centre, dtype=float)
        self.ob_radius = np.ascontiguousarray(radius, dtype=float)
        # int64, contiguous, shared by every model of this length (never written)
        structure = chain_structure(self.n, bool(self.geom.joint_offset > 0))
        self.member_index, self.member_module, self.level, self.local = structure
        self.n_members = len(self.member_index)
        #: Chain evaluations so far (every trial of a fused line search counts).
        self.n_evaluations = 0
        self._angles: np.ndarray | None = None  # the last point's: Newton's next start
        self._p = self.geom.packed
        #: The model tuple's self entry (:func:`self_terms`), in :attr:`kernel_model` once
        #: :meth:`enable_self_rows` is called (None: a chain without self pairs).
        self.self_entry = self_terms(scene)
        #: Whether the points of this model have self pairs (:meth:`enable_self_rows`).
        self.self_rows = False
        #: The model tuple of the kernels (:mod:`vgt.kernels.chain_point`).
        self.kernel_model: tuple = (
            self._p, self.member_index, self.member_module, self._kinds, self._params,
            self.ob_centre, self.ob_radius, self.level, self.local, 1e-4 * self.geom.batten,
            None,
        )  # fmt: skip
        # shared read-only zeros: the Jacobians of a values-only point
        n3 = 3 * self.n
        self._zero_rows = _read_only(np.zeros((max(3, len(self._kinds) * self.n_members), n3)))
        self._zero_blocks = _read_only(np.zeros((self.n, 3, 3)))

    def enable_self_rows(self) -> None:
        """Measure the self pairs at every later evaluation (``vgt.kernels.chain_point``).

        They follow the obstacle pairs of each point, as rows of their own
        requirement (:func:`self_terms`). Nothing changes for a single module.
        """
        if self.self_entry is not None:
            self.kernel_model = (*self.kernel_model[:10], self.self_entry)
            self.self_rows = True

    # ------------------------------------------------------------------ evaluation

    def evaluate(
        self, x: np.ndarray, required: float, slack: float, derivatives: bool = True
    ) -> ChainPoint:
        """Everything at ``x``; pairs within ``required + slack`` of contact are measured.

        One kernel call (two with ``derivatives``). With ``derivatives=False``
        only the values (tip, normal, chords, the measured pairs and their
        clearances) are computed and every Jacobian is zero until
        :meth:`complete` fills them in (a line search's trial points need only
        the merit).

        Raises
        ------
        AssemblyError
            If the actuators cannot be assembled.
        """
        self.n_evaluations += 1
        x = np.array(x, dtype=float).ravel()
        within = required + self.rho + slack
        theta0, symmetric = self._newton_start(x)
        ok, _, values = point_values(x, theta0, symmetric, self.kernel_model, within, self.rho)
        pt = self._values_point(ok, values, within)
        return self.complete(pt) if derivatives else pt

    def evaluate_trial(
        self, y: np.ndarray, step: tuple, bounds: tuple, required: float, slack: float,
        merit: tuple,
    ) -> tuple[ChainPoint, float, float]:  # fmt: skip
        """A line-search trial: its values-only point, objective and violation, in one kernel call.

        ``vgt.kernels.sqp_terms.trial_point`` at ``y + alpha d [+ corr]``
        (``step = (d, alpha, corr)``) mapped by ``bounds = (lower, upper,
        width)``, with the merit constants ``merit`` of that kernel; ``required``
        and ``slack`` as :meth:`evaluate`. The reference is
        ``StructuredProblem.trial`` on the numpy model (:meth:`evaluate`, then
        the merit). Raises AssemblyError where the chain does not assemble.
        """
        self.n_evaluations += 1
        within = required + self.rho + slack
        theta0, symmetric = self._newton_start(y)
        d, alpha, corr = step
        ok, _, values, f, viol = trial_point(
            y, d, alpha, corr, bounds, theta0, symmetric, self.kernel_model, within, self.rho, merit
        )
        pt = self._values_point(ok, values, within)
        if ok:
            return pt, f, viol
        return pt, *_merit(pt, merit)

    def line_search(
        self, y: np.ndarray, d: np.ndarray, search: tuple, bounds: tuple, required: float,
        slack: float, merit: tuple,
    ) -> tuple[ChainPoint, float, float] | bool | None:  # fmt: skip
        """The SQP's line search in one kernel call (``vgt.kernels.sqp_terms.line_search``).

        ``search``, ``bounds`` and ``merit`` as that kernel takes them,
        ``required`` and ``slack`` as :meth:`evaluate`. Returns the accepted
        ``(point, alpha, merit)`` (a values-only point, as :meth:`evaluate`
        without derivatives), None if no trial was accepted, or False when a
        trial's Newton failed: the caller then runs the search step by step
        (:func:`~vgt.chain.chain_fk` decides that trial).
        """
        within = required + self.rho + slack
        theta0, symmetric = self._newton_start(y)
        outcome, alpha, phi, values, theta, count = kernel_line_search(
            y, d, search, bounds, theta0, symmetric, self.kernel_model, within, self.rho, merit
        )
        if outcome == SEARCH_FALLBACK:
            return False
        self.n_evaluations += count
        self._angles = theta
        if outcome == SEARCH_FAILED:
            return None
        return self._values_point(True, values, within), alpha, phi

    def polish_tip(
        self, pt: ChainPoint, target: np.ndarray, bounds: tuple, tol: float, iters: int
    ) -> tuple[np.ndarray, int, bool]:
        """Gauss-Newton on ``tip(x) = target`` from ``pt`` in one kernel call.

        ``vgt.kernels.polish.polish_tip`` with ``bounds = (lower, upper,
        width, length)``; the evaluations are counted and their angles kept as
        :meth:`evaluate` keeps them. Returns ``(x, steps taken, newton failed)``:
        where the kernel's Newton failed at ``x`` the caller goes on from there
        (:meth:`evaluate` then solves the pose with continuation).
        """
        theta0, symmetric = self._newton_start(pt.x)
        outcome, x, steps, evaluations, theta = kernel_polish_tip(
            pt.kernel_values, self.kernel_model, target, bounds, tol, iters, theta0, symmetric,
            self.rho,
        )  # fmt: skip
        self.n_evaluations += evaluations
        if evaluations:
            self._angles = theta
        return x, steps, outcome == POLISH_NEWTON_FAILED

    def _newton_start(self, like: np.ndarray) -> tuple[np.ndarray, bool]:
        """Newton's start angles (the last point's) and whether to start symmetric instead."""
        if self._angles is None:  # any (n, 3) array: the kernel ignores it
            return like.reshape(self.n, 3), True
        return self._angles, False

    def _values_point(self, ok: bool, values: tuple, within: float) -> ChainPoint:
        """The values-only point of a values tuple (``vgt.kernels.chain_point``).

        Where the kernel's Newton failed (not ``ok``), :func:`~vgt.chain.chain_fk`
        decides (continuation, or the :class:`~vgt.errors.AssemblyError`).
        """
        if not ok:
            return self._continued_values_point(values[0], within)
        x, theta, nodes, parent, points, chords, tip, normal, pairs, clearance, ga, gb = values
        self._angles = theta
        z3, zb = self._zero_rows[:3], self._zero_blocks
        return ChainPoint(
            x, nodes, tip, z3, normal, z3, z3, pairs, clearance, self._zero_rows[: len(pairs)],
            chords, zb, theta, parent, zb, None, points, ga, gb, complete=False,
            kernel_values=values,
        )  # fmt: skip

    def _continued_values_point(self, x: np.ndarray, within: float) -> ChainPoint:
        """:meth:`_values_point`, the pose by :func:`~vgt.chain.chain_fk` (raises AssemblyError).

        ``chain_fk`` runs the same compiled kinematics with continuation from
        the last angles, where the values kernel's plain Newton missed the
        assembly branch.
        """
        g, n = self.geom, self.n
        pose = chain_fk(g, x.reshape(n, 3), initial=self._angles)
        points, parent = world_joints(g, pose)
        c = np.ascontiguousarray
        values = pose_values(
            x, c(pose.angles), c(pose.nodes), c(pose.rotations), c(parent), c(points),
            self.kernel_model, within, self.rho,
        )  # fmt: skip
        pt = self._values_point(True, values, within)
        pt.pose = pose
        return pt

    def complete(self, pt: ChainPoint) -> ChainPoint:
        """Fill in the Jacobians of a values-only point, in one kernel call (:func:`point_rates`).

        A no-op if they are already there.
        """
        if pt.complete:
            return pt
        (pt.chord_jacobian, pt.local_omega, pt.dg, pt.dh, pt.w_pos, pt.w_rot, pt.tip_jacobian,
         pt.omega, pt.normal_jacobian, pt.clearance_jacobian) = point_rates(
            pt.kernel_values, self.kernel_model
        )  # fmt: skip
        pt.complete = True
        return pt

    def point_jacobians(self, pt: ChainPoint, idx: np.ndarray) -> np.ndarray:
        """Full Jacobians (r, 3, 3n) of the joints ``idx`` (r,) at ``pt`` (a completed point)."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        return point_jacobians(
            pt.points, idx, pt.nodes, pt.parent, pt.w_pos, pt.w_rot, pt.dg, pt.dh,
            self.level, self.local,
        )  # fmt: skip


def self_terms(scene: Scene) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The model tuple's self entry: every member's joints (m, 2), its module (m,), the shift.

    Members and modules as :func:`~vgt.truss.member_table` lists them (base battens
    ``-1``); the shift is ``required_self_clearance - clearance`` (length unit), by
    which a self pair's value sits below its surface distance, so that its row
    ``value - required`` reads ``d_ab - 2 rho - required_self`` (the margin in both).
    None for a single module (no members two modules apart).
    """
    n = scene.n_modules
    if n < 2:
        return None
    ends, module = _every_member(n, bool(scene.module.joint_offset > 0))
    opts = scene.planner
    return ends, module, float(opts.required_self_clearance - opts.clearance)


@functools.lru_cache(maxsize=64)
def _every_member(n: int, with_offset: bool) -> tuple[np.ndarray, np.ndarray]:
    """Every member's joints (m, 2) and module (m,), int64, shared (never written)."""
    table = member_table(n, with_offset)
    c = np.ascontiguousarray
    return c(table.ends, dtype=np.int64), c(table.module, dtype=np.int64)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _merit(pt: ChainPoint, merit: tuple) -> tuple[float, float]:
    """``(f, violation)`` of a point by ``vgt.kernels.sqp_terms.merit_terms`` (``merit``)."""
    start, scales, k, opts, ng, goal, exact, hard = merit
    return merit_terms(pt.x, start, scales, pt.chords, k, opts, pt.tip, pt.normal, ng, goal,
                       pt.clearance, exact, hard)  # fmt: skip
