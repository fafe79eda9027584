"""The structured planner's search (compiled): its starts, solves, checks and results.

What :func:`~vgt.planning.physical.structured.solve_default` runs after its
proofs found nothing (steps 3 to 5 of that module's strategy), imported on
first use there: a target proved unreachable never needs it.

The search has one budget, in solves: the exact solve from the start, then
from each start (the rod warm start, the start, mid-stroke unless it is the
start, ``n_starts - 2`` seeded random ones), from the obstacle homotopy and, when a reach solve
ended stuck on an obstacle (:func:`_free_path_wanted`), from the chain laid along a free path
(:func:`~vgt.planning.physical.passage.threaded_start`, option
``free_path``, the SLSQP planner's start of the same name) a reach solve
and, when it reaches, an exact one (a non-converged one continued once): at
most ``2 + 3 (n_starts + 3)`` solves of at most ``max_iter`` SQP iterations
each (the default options: 23 solves of 40 iterations), and no new start
after ``time_limit``. When it is spent with a feasible configuration found
and none at the target, the answer is ``"unreachable"``, the closest feasible
tip, "a local search, not a proof"; it usually comes sooner, when feasible
reach ends agree on their distance to the target (:func:`_agree_unreachable`):
three pressed against neither an obstacle nor the arm itself (within
``reach_tol`` of the clearance or of ``self_clearance``) or, at least
:data:`AGREE_FAR` ``reach_tol`` from it, two such or three pressed against an
obstacle or not; an end pressed against the arm itself never counts. The SLSQP
planner (option ``reference``) answers only when no start gave a feasible
configuration, a feasible reach end came within ``reach_tol`` of the target but
its exact solve failed, the search took self rows (:func:`_took_self_rows`), or
one passed the check without its solve converging.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import AssemblyError
from ...kernels.polish import POLISH_STEP_LIMIT
from ...loads import FORCE_TOL
from ...scene import Scene
from .check import CHECK_TOL, PhysicalCheck, check_configuration
from .passage import threaded_start
from .planner import (
    check_verdict,
    checked_message,
    distinct_starts,
    held_by_itself,
    rod_warm_start,
)
from .result import PhysicalPlanResult, result_from_check
from .structured_sqp import EXACT_TRUST, SQPResult, StructuredProblem, sqp_solve

__all__ = ["search"]

#: Obstacle sizes (fractions of the scene's) of the homotopy start's reach solves.
HOMOTOPY_SCALES = (0.0, 0.25, 0.5, 0.75)

#: Smallest trust box (scaled units) of the exact solve from the start: a
#: smaller one means the tip equality and the clearances are locally at odds
#: (the chain on the wrong side of an obstacle), which the reach solves resolve.
DIRECT_MIN_RADIUS = 1e-4

#: Iterations of the exact solve from the start (at most ``max_iter``). Where
#: it needs more it creeps along the tip equality (a near-singular tip
#: Jacobian); a best feasible iterate that passes the check is solved on
#: from there (:func:`_verified`).
DIRECT_MAX_ITER = 20

#: Tip error (battens) at which the tip polish after an exact solve stops.
POLISH_TOL = 1e-11

#: Reach ends at least this many ``reach_tol`` from the target agree on a refusal
#: sooner (:func:`_agree_unreachable`): two not pressed against an obstacle, or three
#: pressed or not, that end equally far (to 1e-6 relative). On every measured box
#: the later starts reached nothing these refused (benchmarks/README.md, "Cheaper
#: searched refusals").
AGREE_FAR = 100.0


def search(
    scene: Scene, target: np.ndarray, start: np.ndarray, opts: dict[str, Any], t0: float
) -> tuple[PhysicalPlanResult | None, PhysicalPlanResult | None]:
    """The structured SQP from each start: ``(plan, kept)``.

    ``plan`` is None where the SLSQP planner is to answer (option
    ``reference``); ``kept`` is then the checked configuration whose solve did
    not converge (:func:`_unconverged`), or None, the answer should SLSQP not
    succeed either.

    Parameters
    ----------
    scene : Scene
    target : array, shape (3,)
    start : array, shape (n, 3)
        The start configuration, inside the stroke.
    opts : dict
        :attr:`vgt.planning.DefaultOptions.structured`, checked.
    t0 : float
        ``time.perf_counter()`` when the plan began (``solve_time``, ``time_limit``).
    """
    g = scene.module
    margin = 1e-6 * g.batten if opts["margin"] is None else float(opts["margin"])
    reach_tol = 1e-4 * g.batten if opts["reach_tol"] is None else float(opts["reach_tol"])
    prob = StructuredProblem(scene, target, start, margin, opts["screen_slack"] * g.batten)
    run = _Run(scene, target, prob, opts, reach_tol, t0)
    res = _run(run)
    kept = (
        None if res is not None or run.unconverged is None else _unconverged(run, run.unconverged)
    )
    return res, kept


def _unconverged(run: _Run, kept: tuple[SQPResult, PhysicalCheck, str, str]) -> PhysicalPlanResult:
    """The kept configuration that passed the check but whose solve did not converge.

    Not ``"converged"``: its status is its termination (e.g. ``"iteration_limit"``),
    its verdict ``"ok"``, its message says it is not certified optimal.
    """
    e, chk, name, after = kept
    return _result(run, e, chk, "converged", "", "exact", name, after)


class _Run:
    """Book-keeping of one plan: attempts, reach ends, timing."""

    def __init__(self, scene, target, prob, opts, reach_tol, t0) -> None:
        self.scene, self.target, self.prob, self.opts = scene, target, prob, opts
        self.reach_tol, self.t0 = reach_tol, t0
        self.reaches: list[tuple[str, SQPResult, _ReachEnd]] = []
        self.attempts: list[str] = []
        self.iterations = 0
        #: Whether the structured search ran (after the proofs): SLSQP then answers as a fallback.
        self.searched = False
        #: The first checked configuration whose exact solve did not converge, as
        #: ``(solve, check, start name, after)``: the answer if no solve converges.
        self.unconverged: tuple[SQPResult, PhysicalCheck, str, str] | None = None

    def reach(self, name: str, x0, max_iter: int | None = None):
        """A reach solve from ``x0``; ``(result, summary)`` or None (unassemblable)."""
        iters = self.opts["max_iter"] if max_iter is None else max_iter
        try:
            r = sqp_solve(self.prob, x0, "reach", max_iter=iters, tip_tol=self.reach_tol)
        except AssemblyError:
            return None
        self.iterations += r.iterations
        self.attempts.append(f"reach from {name}")
        chk = _reach_summary(self.prob, r, self.target)
        self.reaches.append((name, r, chk))
        return r, chk

    def exact(self, name: str, x0, after: str = "reach") -> tuple[SQPResult, PhysicalCheck] | None:
        """Exact solve from ``x0``, tip polish, from-scratch check; None if unassemblable.

        ``after``: what ran before from start ``name`` (:func:`_exact_label`).
        """
        iters, direct = self.opts["max_iter"], {}
        if not after:  # the solve from the start: shorter, gives up sooner, box by n
            iters = min(iters, DIRECT_MAX_ITER)
            direct = {"min_radius": DIRECT_MIN_RADIUS, "trust": _direct_trust(self.prob.n)}
        try:
            e = sqp_solve(
                self.prob, x0, "exact", max_iter=iters, kkt_tol=self.opts["kkt_tol"], **direct
            )
            x = _polish_tip(self.prob, e.x, at=e.point)
            packed = self.prob.model.packed_obstacles
            chk = check_configuration(self.scene, self.target, x, packed=packed)
            if self.prob.forced and _overloads(chk):
                # the tip polish has no force rows: where it pushed an actuator over its
                # limit, the exact solve's own answer is checked instead
                x = e.x
                chk = check_configuration(self.scene, self.target, x, packed=packed)
        except AssemblyError:
            return None
        self.iterations += e.iterations
        self.attempts.append(_exact_label(name, after))
        e.x = x
        return e, chk


def _overloads(chk: PhysicalCheck) -> bool:
    """Whether the check found an actuator over its force limit."""
    return any(name.startswith("force of ") for name, _ in chk.violations)


@dataclass
class _ReachEnd:
    """Where a reach solve ended, from its own evaluation.

    The pairs it did not measure are farther than the screen distance, so
    clear. Attributes as the :class:`PhysicalCheck` fields of the same names.
    """

    tip: np.ndarray
    tip_error: float
    min_clearance: float
    required_clearance: float
    violations: list
    #: Least surface distance of the measured self pairs (``+inf`` without any), and
    #: ``self_clearance`` (0: none required); the obstacle pairs alone are in ``min_clearance``.
    min_self_clearance: float = np.inf
    required_self_clearance: float = 0.0

    def pressed(self, tol: float) -> bool:
        """Whether the end is pressed against an obstacle (within ``tol`` of the clearance)."""
        return self.min_clearance <= self.required_clearance + tol

    def held_by_itself(self, tol: float) -> bool:
        """Whether the end is pressed against the arm itself (within ``tol``)."""
        return self.min_self_clearance <= self.required_self_clearance + tol


def _reach_summary(prob: StructuredProblem, r: SQPResult, target) -> _ReachEnd:
    """The reach end's tip, its clearances (obstacle and self pairs apart) and violations.

    A self pair's row value sits ``required_self_clearance - clearance`` below
    its surface distance (``vgt.kernels.chain_point``): added back here.
    """
    pt = r.point
    opts = prob.scene.planner
    own = pt.pairs[:, 0] < 0 if len(pt.pairs) else np.zeros(0, dtype=bool)
    obstacle, selves = pt.clearance[~own], pt.clearance[own]
    clear = float(obstacle.min()) if obstacle.size else np.inf
    need_self = float(opts.required_self_clearance)
    shift = need_self - float(opts.clearance)
    own_clear = float(selves.min()) + shift if selves.size else np.inf
    violations = []
    if clear < opts.clearance - CHECK_TOL:
        violations.append(("clearance", opts.clearance - clear))
    if own_clear < need_self - CHECK_TOL:
        violations.append(("self-clearance", need_self - own_clear))
    cos = float(pt.normal @ prob.normal_goal) if prob.normal_hard else 1.0
    if cos < prob.normal_cos - CHECK_TOL:
        violations.append(("end-plate normal", prob.normal_cos - cos))
    if prob.force_max is not None:  # an overloaded reach end is not a feasible one
        over = float(np.abs(prob.forces(pt)).max()) - prob.force_max
        if over > FORCE_TOL * prob.force_max:
            violations.append(("actuator force", over))
    err = float(np.linalg.norm(pt.tip - target))
    return _ReachEnd(pt.tip, err, clear, float(opts.clearance), violations, own_clear, need_self)


def _starts(prob: StructuredProblem, scene, target, opts):
    """The rod warm start, then the SLSQP planner's starts (:func:`.planner.distinct_starts`).

    The start, mid-stroke unless it is the start (its reach solve would repeat
    the start's, and count twice towards three agreeing ends), seeded random ones.
    """
    if opts["warm_start"] and (x0 := rod_warm_start(scene, target)) is not None:
        yield "rod warm start", x0
    yield from distinct_starts(prob, opts, np.random.default_rng(opts["seed"]))


def _run(run: _Run) -> PhysicalPlanResult | None:
    """The starts of the structured module's strategy; None hands over to SLSQP."""
    scene, target, prob, opts, t0 = run.scene, run.target, run.prob, run.opts, run.t0
    run.searched = True
    got = _verified(run, run.exact("start", prob.start, after=""), "start", "")
    if got is not None:
        return got
    for name, x0 in _starts(prob, scene, target, opts):
        if time.perf_counter() - t0 > opts["time_limit"]:
            break
        got = _attempt(run, name, x0)
        if got is not None:
            return got
    if scene.obstacles and time.perf_counter() - t0 <= opts["time_limit"]:
        got = _attempt(run, "obstacle homotopy", _homotopy_start(run))
        if got is not None:
            return got
    if _free_path_wanted(run):
        x0 = threaded_start(scene, target)
        got = _attempt(run, "free path", None if x0 is None else x0.ravel())
        if got is not None:
            return got
    if opts["reference"] and (
        run.unconverged is not None
        or not _feasible_reach(run)
        or _reached(run)
        or _took_self_rows(run)
    ):
        return None  # SLSQP's answer if it succeeds, else run.unconverged's (search)
    if run.unconverged is not None:
        return _unconverged(run, run.unconverged)
    if run.reaches:
        return _unreachable(run, searched=True)
    raise AssemblyError(0, prob.start, "no start could be evaluated")


def _free_path_wanted(run: _Run) -> bool:
    """Whether the free-path start is tried: a reach solve ended stuck on an obstacle.

    A start that crosses a wall beside a hole stays stuck in the wall (the
    clearance has no gradient towards the hole), and one pressed against a
    flat face is held there (the tip's pull along the face points at the
    target's foot, not at the hole): some reach end inside an obstacle, or
    pressed against one when an obstacle is not a sphere. The chain laid along
    a free path threads the hole. Against a sphere the clearance's gradient
    slides the chain around its surface, and reach ends clear of every
    obstacle were stopped by the stroke, which no start changes: the free
    path (a grid search of 50 ms and more) is skipped there.
    """
    if not (run.opts["free_path"] and run.scene.obstacles):
        return False
    if time.perf_counter() - run.t0 > run.opts["time_limit"]:
        return False
    flat = len(run.scene.spheres) < len(run.scene.obstacles)
    tol = run.reach_tol
    return any(
        any(name == "clearance" for name, _ in chk.violations) or (flat and chk.pressed(tol))
        for _, _, chk in run.reaches
    )


def _reached(run: _Run) -> bool:
    """Whether some feasible reach end came within ``reach_tol`` of the target.

    Its exact solve then failed the check: the target is all but reached, and the
    SLSQP planner may finish it.
    """
    return any(not chk.violations and chk.tip_error <= run.reach_tol for _, _, chk in run.reaches)


def _took_self_rows(run: _Run) -> bool:
    """Whether the search took self rows (the arm came near itself).

    Where the bounded search ends without a plan and without agreeing ends, the
    SLSQP planner (the self rows' reference) answers then: a reach end that came
    near the arm may have stalled short of a contact it slides along (measured:
    the 16-module target of tests/test_self_rows.py with ``self_clearance`` 400,
    reach ends 728 from the target, unpressed, where SLSQP's closest tip is 342).
    Ends pressed against the arm are left out of the agreement itself
    (:func:`_agree_unreachable`).
    """
    return bool(run.prob.model.self_rows)


def _feasible_reach(run: _Run) -> bool:
    """Whether some reach solve ended at a configuration meeting every constraint.

    Then the search's budget (module docstring) is spent and its answer
    stands: the closest feasible tip, ``"unreachable"`` (not a proof).
    """
    return any(not chk.violations for _, _, chk in run.reaches)


def _attempt(run: _Run, name: str, x0) -> PhysicalPlanResult | None:
    """``reach`` from ``x0``, then ``exact``: the plan, a verdict of unreachable, or None."""
    if x0 is None:
        return None
    got = run.reach(name, x0)
    if got is None:
        return None
    r, chk = got
    if chk is None or chk.violations or chk.tip_error > run.reach_tol:
        agree = _agree_unreachable(run.reaches, run.reach_tol)
        return _unreachable(run) if agree else None
    return _verified(run, run.exact(name, r.x), name, "reach")


def _verified(run: _Run, done, name: str, after: str) -> PhysicalPlanResult | None:
    """The plan of an exact solve ``done`` that converged and passed the check, or None.

    A checked configuration whose solve did not converge is solved once more
    from where it ended (``max_iter`` iterations, the exact solve's usual trust
    box); if that does not converge either, the first such configuration is
    kept as the answer for when no other start gives a converged plan.
    """
    if done is None or done[1].violations:
        return None
    if not done[0].converged:
        more = run.exact(name, done[0].x, after="exact")
        if more is not None and not more[1].violations:
            done, after = more, "exact"
    e, chk = done
    if e.converged:
        return _result(run, e, chk, "converged", "", "exact", name, after)
    if run.unconverged is None:
        run.unconverged = (e, chk, name, after)
    return None


def _homotopy_start(run: _Run) -> np.ndarray | None:
    """The obstacles grown from nothing (:data:`HOMOTOPY_SCALES`), a reach solve at each size.

    Each solve starts where the smaller obstacles' solve ended, so the truss
    is pushed around them as they grow instead of starting inside one, where
    a clearance has no useful gradient. Returns the last end point (a start
    for the full problem), or None if a configuration could not be assembled
    or the first solve, without obstacles, ends short of the target (then
    the obstacles are not what stops the search, as in the SLSQP planner's
    obstacle homotopy).
    """
    prob, x = run.prob, run.prob.start
    for scale in HOMOTOPY_SCALES:
        obs = tuple(ob.scaled(scale) for ob in run.scene.obstacles) if scale > 0 else ()
        try:
            r = sqp_solve(
                prob.with_obstacles(obs), x, "reach",
                max_iter=run.opts["max_iter"], tip_tol=run.reach_tol,
            )  # fmt: skip
        except AssemblyError:
            return None
        run.iterations += r.iterations
        if scale == 0.0 and float(np.linalg.norm(r.point.tip - run.target)) > run.reach_tol:
            return None
        x = r.x
    return x


def _direct_trust(n: int) -> float:
    """First trust box (scaled actuators) of the exact solve from the start, for ``n`` modules.

    The tip moves about ``n`` times as far as one module for the same box, so
    the box shrinks as ``1/n``: 0.2 up to 5 modules, 0.05 from 20 on (the
    exact solve's box after a reach solve). Measured on the benchmark's
    scenes: from 7 to 6 median iterations on 3-6 modules with mixed
    obstacles, from 16 to 6 on 5 modules with 3 spheres; a box of 0.2 at 20
    modules took twice the iterations of 0.05.
    """
    return min(max(1.0 / n, EXACT_TRUST), 0.2)


def _exact_label(name: str, after: str) -> str:
    """The attempt's and strategy's name of an exact solve from start ``name``.

    ``after``: ``""`` (straight from the start), ``"reach"`` (from a reach
    solve's end) or ``"exact"`` (continued from an exact solve that did not
    converge).
    """
    if after == "exact":
        return f"exact continued from {name}"
    return f"exact after reach from {name}" if after else f"exact from {name}"


def _polish_tip(prob: StructuredProblem, x: np.ndarray, iters: int = 6, at=None) -> np.ndarray:
    """Gauss-Newton on ``tip(x) = S_t``: minimum-norm steps in scaled actuators, in the stroke.

    ``at``: the solver's evaluation at ``x`` (a :class:`~.chain_model.ChainPoint`), used for
    the first step instead of evaluating ``x`` again. One kernel call
    (:meth:`~vgt.planning.physical.compiled_model.CompiledChainModel.polish_tip`),
    which hands over to :func:`_reference_polish_tip` where its Newton fails;
    :func:`_reference_polish_tip` is also its reference (and the path of a point
    of the tests' numpy model, which has no kernel values).
    """
    if at is None or at.kernel_values is None:
        return _reference_polish_tip(prob, x, iters, at)
    bounds = (prob.lower, prob.upper, prob.width, prob.length)
    tol = POLISH_TOL * prob.length
    x, steps, failed = prob.model.polish_tip(at, prob.target, bounds, tol, iters)
    return _reference_polish_tip(prob, x, iters - steps) if failed else x


def _reference_polish_tip(
    prob: StructuredProblem, x: np.ndarray, iters: int = 6, at=None
) -> np.ndarray:
    """:func:`_polish_tip` step by step (numpy, and the kernels one at a time).

    The later points are evaluated without derivatives (a step takes the tip
    Jacobian itself).
    """
    tol = POLISH_TOL * prob.length
    pt = at
    for _ in range(iters):
        if pt is None:
            pt = prob.model.evaluate(x, -np.inf, -np.inf, derivatives=False)
        r = prob.target - pt.tip
        if float(np.linalg.norm(r)) <= tol:
            break
        step = prob.width * _tip_step(prob, pt, x, r)
        if float(np.abs(step).max()) > POLISH_STEP_LIMIT * prob.width:
            break
        x = np.clip(x + step, prob.lower, prob.upper)
        pt = None
    return x


def _tip_step(prob: StructuredProblem, pt, x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The minimum-norm scaled step (3n,) on the tip error ``r = S_t - tip``, in the stroke.

    Actuators at a bound that the step would push out are held. With none
    at a bound: :meth:`StructuredProblem.tip_correction` (one kernel call on
    the compiled model, the same least squares).
    """
    if bool(np.all((x > prob.lower) & (x < prob.upper))):
        return prob.tip_correction(pt, prob.target)
    jt = prob.model.complete(pt).tip_jacobian
    g = jt.T @ r
    free = ~(((x <= prob.lower) & (g < 0)) | ((x >= prob.upper) & (g > 0)))
    dy = np.zeros_like(x)
    dy[free] = np.linalg.lstsq(jt[:, free] * prob.width, r, rcond=None)[0]
    return dy


def _agree_unreachable(reaches, reach_tol: float, count: int = 3) -> bool:
    """Feasible reach ends equally far away, pressed against neither an obstacle nor the arm.

    Pressed: within ``reach_tol`` of the clearance or of the self-clearance
    (:meth:`_ReachEnd.pressed`, :meth:`_ReachEnd.held_by_itself`). Ends pressed
    against the arm itself never count. When the closest such end is
    :data:`AGREE_FAR` ``reach_tol`` or farther from the target, two ends not
    pressed against an obstacle suffice, and so do ``count`` ends pressed
    against an obstacle or not.
    """
    feasible = [
        c
        for _, _, c in reaches
        if c is not None and not c.violations and not c.held_by_itself(reach_tol)
    ]
    free = sorted(c.tip_error for c in feasible if not c.pressed(reach_tol))
    every = sorted(c.tip_error for c in feasible)
    if not every or every[0] <= reach_tol:
        return False
    far = every[0] >= AGREE_FAR * reach_tol
    return _equal_ends(free, min(count, 2) if far else count, reach_tol) or (
        far and _equal_ends(every, count, reach_tol)
    )


def _equal_ends(dist: list[float], count: int, reach_tol: float) -> bool:
    """Whether the ``count`` smallest of the sorted distances ``dist`` agree (1e-6 relative)."""
    if len(dist) < count:
        return False
    return dist[count - 1] - dist[0] <= max(reach_tol, 1e-6 * dist[0])


def _closest(run: _Run):
    ok = [(name, r, c) for name, r, c in run.reaches if c is not None and not c.violations]
    return min(ok, key=lambda t: t[2].tip_error, default=None)


def _unreachable(run: _Run, searched: bool = False) -> PhysicalPlanResult:
    name, r, chk = _closest(run) or run.reaches[-1]
    tip = ", ".join(f"{v:.6g}" for v in chk.tip) if chk is not None else "none"
    err = chk.tip_error if chk is not None else float("nan")
    limits = "" if run.prob.force_max is None else " and the actuator force limit"
    msg = (
        f"The target is not reachable within the stroke and clearance{limits}: the closest "
        f"reachable tip found ({tip}) is {err:.6g} from it (best of {len(run.reaches)} "
        "starts; a local search, not a proof)."
    )
    status = "unreachable" if chk is not None and not chk.violations else "infeasible"
    if status == "infeasible" and chk is not None:
        what = "; ".join(f"{n} violated by {v:.3g}" for n, v in chk.violations)
        msg = f"No configuration met every constraint; the best ({name}) has {what}."
    return _result(run, r, chk, status, msg, "reach", name)


def _multipliers(run: _Run, r: SQPResult, phase: str) -> np.ndarray:
    """Tip rows, then one per obstacle x moving member pair (zero if unmeasured), then normal."""
    prob = run.prob
    k, m = len(run.scene.obstacles), prob.model.n_members
    out = np.zeros((3 if phase == "exact" else 0) + k * m + int(prob.normal_hard))
    n_eq = 3 if phase == "exact" else 0
    if n_eq and r.lam_eq.size == 3:
        out[:3] = r.lam_eq
    pairs = r.point.pairs
    if r.lam_in.size == len(pairs) + int(prob.normal_hard) and len(pairs):
        obs = pairs[:, 0] >= 0  # the self pairs' rows (first entry < 0) have no slot here
        out[n_eq + pairs[obs, 0] * m + pairs[obs, 1]] = r.lam_in[: len(pairs)][obs]
    if prob.normal_hard and r.lam_in.size:
        out[-1] = r.lam_in[-1]
    return out


def _termination(r: SQPResult) -> str:
    """``PlanResult.termination`` of the structured SQP run behind a result."""
    if r.converged:
        return "converged"
    if r.message == "iteration limit":
        return "iteration_limit"
    return "solver_failure"


def _result(
    run: _Run, r: SQPResult, chk, status, message, phase, name, after: str = "reach"
) -> PhysicalPlanResult:
    scene, prob = run.scene, run.prob
    if isinstance(chk, _ReachEnd):  # report the from-scratch check, not the solver's view
        try:
            packed = prob.model.packed_obstacles
            chk = check_configuration(scene, run.target, r.x, check_tip=False, packed=packed)
        except AssemblyError:
            chk = None
    if status == "converged":
        message = checked_message(chk, None if r.converged else r.message)
    elif status == "unreachable" and chk is not None:
        message += held_by_itself(chk, prob.length)
    strategy = f"reach from {name}" if phase == "reach" else _exact_label(name, after)
    diagnostics = {
        "planner": "structured",
        "strategy": strategy,
        "solver_status": 0 if r.converged else 1,
        "solver_message": r.message,
        "attempts": list(run.attempts),
        "n_solves": len(run.attempts),
        "evaluations": prob.model.n_evaluations,
        "n_constraints": len(run.scene.obstacles) * prob.model.n_members + 3,
        "phase": phase,
        "screen_rounds": 0,
        "kkt": None if r.kkt is None else r.kkt.as_dict(),
        "self_rows": int(np.sum(r.point.pairs[:, 0] < 0)),  # at the answer (first entry < 0)
    }
    x = r.x.reshape(scene.n_modules, 3)
    fields: dict[str, Any] = {
        "actuators": x,
        "iterations": run.iterations,
        "diagnostics": diagnostics,
        "multipliers": _multipliers(run, r, phase),
        "kkt_residual": np.nan if r.kkt is None else r.kkt.residual,
        "objective": float(prob.merit_terms(r.point, phase, run.target)[0]),
        "termination": _termination(r),
        "verdict": check_verdict(status, chk),
    }
    fields["solve_time"] = time.perf_counter() - run.t0
    return result_from_check(run.target, message, chk, scene.n_modules, **fields)
