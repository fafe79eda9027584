"""The SLSQP planner: ``vgt.plan(scene, target, solver="slsqp")``, physically valid plans.

The problem (:class:`~vgt.planning.physical.problem.PhysicalProblem`) is posed
in actuator space, so every iterate is an assembled truss and the stroke is a
pair of simple bounds; the tip equality, the clearance of every member to
every obstacle, the optional hard end-plate normal goal and, with ``[loads]
actuator_force_max``, the force limit of every actuator are constraints,
solved by scipy's SLSQP with analytic Jacobians (:mod:`vgt.jacobians`).

Strategy (each step only if the previous ones found no verified plan):

- Seeds first, when given (``SLSQPPlanner(..., seeds=...)``): ``exact`` from
  each, e.g. from the structured plan that overloads an actuator
  (:func:`~vgt.planning.physical.structured.solve_default`).

- First, :func:`reach_refusal`: a target farther from the base than the
  proved maximum reach (:func:`~.bounds.max_reach`) is refused at once, no solve run.
- Then ``target_blocked``: a target where the end plate meets an obstacle
  in every orientation is proved unreachable; then only ``reach`` solves
  look for the closest tip.

0. Rod warm start (every obstacle a sphere, option ``warm_start``): the
   paper's rod problem (17) for the scene's stroke, spheres grown by the
   clearance and member radius, solved by the structured solver
   (:func:`~vgt.planning.paper.fast.solve_paper_fast`, about 1 ms) and mapped by the
   explicit chain ik into the stroke. If its tip is on the target, ``exact``
   from it (at most :data:`HOMOTOPY_MAX_ITER` iterations); else ``reach`` then
   ``exact`` from it. Measured on the paper's ten targets it halves the
   median time per plan.
1. ``reach`` then ``exact`` from the start configuration: first minimise
   ``|tip - S_t|^2`` subject to everything but the tip, which is feasible
   from anywhere in the stroke; if that reaches the target, minimise the
   secondary objective subject to ``tip = S_t`` and the rest from there.
2. A homotopy on the obstacles' size from the start: a ``reach`` solve with
   no obstacles (a target out of reach even without them ends it at once),
   then ``exact`` solves with the obstacles grown in steps.
3. ``reach`` then ``exact`` from the other starts (mid-stroke, unless that is
   the start itself, then seeded random configurations in the stroke), until
   three feasible reach solves that are not pressed against an obstacle agree
   the target is out of reach: three distinct starts.
4. ``reach`` then ``exact`` from the chain laid along a free path
   (``vgt.planning.physical.passage.threaded_start``, option
   ``free_path``): the cheapest path of free grid cells from the base to the
   target, kept to the middle of the passages, the modules laid along it. A
   member crossing a thin wall has the same clearance wherever it crosses,
   so no solver started across a wall finds the hole; this start threads it.
5. A homotopy on the target: ``reach`` solves for goals moved in steps from
   the start tip to ``S_t``, each from the previous answer (a goal out of reach
   ends it), then ``exact`` on ``S_t``.

After each solve a few Gauss-Newton steps on the tip (minimum-norm in the
scaled actuators, within the stroke) push its error to rounding level, and the
configuration is re-checked from scratch
(:func:`~vgt.planning.physical.check.check_configuration`). Only a configuration
that passes every check to 1e-6 is reported ``"converged"``. Otherwise: if no
start got the tip within ``reach_tol`` of the target the closest reachable
point is returned with status ``"unreachable"``; else the attempt with the
smallest violation is returned with ``"infeasible"``, ``"stroke_violation"``
or ``"iteration_limit"``, the message naming the failed constraint and by how
much.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import module as mod
from ..._checks import check_array
from ...chain import chain_ik
from ...errors import AssemblyError, InputError, PlanningError, VGTError
from ...geometry import ModuleGeometry
from ...scene import Scene
from ..paper.problem import PaperProblem
from ..result import VERDICTS
from .bounds import reach_refusal, target_blocked
from .check import PhysicalCheck, check_configuration
from .passage import threaded_start
from .problem import KKTResidual, PhysicalProblem
from .result import PhysicalPlanResult, result_from_check
from .solve import single_blas_thread, slsqp_solve

__all__ = ["PhysicalPlanResult", "SLSQPPlanner"]

#: SLSQP iterations allowed to each intermediate step of a homotopy (small steps
#: converge in a few tens; a step that does not is abandoned early).
HOMOTOPY_MAX_ITER = 60

#: A failed exact attempt whose worst violation is below this (times the batten
#: length) is reported with its own status rather than as "unreachable".
NEAR_MISS = 1e-3

#: Rod weight of the warm start's problem (17): small, so that its tip lands on
#: the target when the rod model can reach it.
WARM_WEIGHT = 1e-4

#: A warm start whose tip is within this (times the batten) of the target is
#: solved ``exact`` directly; otherwise a reach solve starts from it.
WARM_TIP_GAP = 1e-3

#: Interior-point iterations of the rod warm start's local solve (one start, the chain bent
#: around the violated spheres on one side): a start needs no certificate, and the full
#: solve's several starts cost up to 0.27 s at n = 20-40 for the few targets that need it
#: (25 iterations: at most 25 ms, measured on the 3-sphere benchmark scenes).
WARM_IPM_ITER = 25


@dataclass
class _Attempt:
    """One solve: where it ended and what the check says."""

    strategy: str
    x: np.ndarray
    check: PhysicalCheck | None
    solver_status: int
    solver_message: str
    iterations: int
    objective: float
    phase: str = "exact"
    multipliers: np.ndarray | None = None
    kkt: KKTResidual | None = None
    screen_rounds: int = 0
    self_rows: int = 0

    @property
    def ok(self) -> bool:
        return self.check is not None and not self.check.violations

    @property
    def checked(self) -> PhysicalCheck:
        """The check of an attempt known to have been evaluated."""
        if self.check is None:
            raise PlanningError(f"the {self.strategy} attempt was never evaluated")
        return self.check

    @property
    def violation(self) -> float:
        if self.check is None:
            return np.inf
        return max((v for _, v in self.check.violations), default=0.0)


@functools.lru_cache(maxsize=64)
def _rod_limits(g: ModuleGeometry) -> tuple[float, float]:
    """Rod length range ``(lo, hi)`` of the straight module at the stroke's ends (length unit).

    A function of the (immutable, hashable) geometry only, so it is computed
    once per geometry, not once per plan.
    """
    rod_lo = float(mod.forward(g, np.full(3, g.actuator_max)).top[0])
    rod_hi = float(mod.forward(g, np.full(3, g.actuator_min)).top[0])
    return rod_lo, rod_hi


def rod_warm_start(scene: Scene, target: np.ndarray) -> np.ndarray | None:
    """Actuators of the rod model's optimum, or None (a non-sphere obstacle, no ik).

    The paper's problem (17) for the scene's stroke (rod limits of the
    straight module at the stroke's ends), spheres grown by the required
    clearance plus the member radius, and a tiny rod weight
    :data:`WARM_WEIGHT` so its tip lands on the target when it can, is solved
    by :func:`~vgt.planning.paper.fast.solve_paper_fast`; its nodes go through the
    explicit chain ik and are clipped into the stroke. Only the nodes are
    kept clear there, so the result is a start, not a plan.
    """
    from ..paper.fast import solve_paper_fast  # imported when a plan first needs it

    spheres = [s for ob in scene.obstacles if (s := ob.as_sphere()) is not None]
    if len(spheres) < len(scene.obstacles):
        return None
    g = scene.module
    grow = scene.planner.clearance + scene.planner.member_radius
    rod_lo, rod_hi = _rod_limits(g)
    try:
        rods = PaperProblem(
            target,
            scene.n_modules,
            rod_lo,
            rod_hi,
            weights=WARM_WEIGHT,
            spheres=[(s.center, s.radius + grow) for s in spheres],
        )
        res = solve_paper_fast(rods, max_iter=WARM_IPM_ITER, sides=1)
        act = chain_ik(g, res.nodes)
    except (VGTError, np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(act)):
        return None
    return np.clip(act, g.actuator_min, g.actuator_max).ravel()


def _agree_unreachable(reaches: list[_Attempt], reach_tol: float, count: int = 3) -> bool:
    """True when ``count`` feasible reach solves ended equally far (> ``reach_tol``) away.

    Only solves whose end has every member clear of the obstacles by more than
    ``reach_tol`` count: an answer pressed against an obstacle may be a local
    optimum that a way around it beats.
    """
    dist = sorted(
        r.check.tip_error
        for r in reaches
        if r.check is not None
        and not r.check.violations
        and not (r.check.min_clearance <= r.check.required_clearance + reach_tol)
    )
    if len(dist) < count or dist[0] <= reach_tol:
        return False
    return dist[count - 1] - dist[0] <= max(reach_tol, 1e-6 * dist[0])


def _termination(best: _Attempt) -> str:
    """``PlanResult.termination`` of the SLSQP run behind ``best``."""
    if best.strategy == "maximum-reach bound":
        return "not_solved"
    return {0: "converged", 9: "iteration_limit"}.get(best.solver_status, "solver_failure")


def checked_message(chk: PhysicalCheck, unconverged: str | None) -> str:
    """The message of a configuration that passed the check, its solve converged or not.

    ``unconverged``: the solver's message when its stopping test was not met
    (the status is then the termination, e.g. ``"iteration_limit"``).
    """
    facts = (
        f"tip within {chk.tip_error:.2g} of the target; every member at least "
        f"{chk.min_clearance:.6g} from the obstacles (required {chk.required_clearance:g}); "
        f"stroke margin {chk.stroke_margin:.6g}"
        + ("" if chk.force_margin is None else f"; force margin {chk.force_margin:.6g}")
        + "."
    )
    if unconverged is None:
        return facts[0].upper() + facts[1:]
    return (
        f"The solver stopped before its stopping test ({unconverged}): the configuration "
        f"passes every check ({facts[:-1]}) but is not certified optimal."
    )


def held_by_itself(chk: PhysicalCheck, length: float) -> str:
    """A sentence naming the self pair of a closest tip pressed against the arm itself, or ''.

    Pressed: within ``NEAR_MISS * length`` of the required self-clearance.
    """
    gap = chk.min_self_clearance - chk.required_self_clearance
    if chk.self_pair is None or not gap <= NEAR_MISS * length:
        return ""
    a, b = chk.self_pair
    return (
        f" There the arm is pressed against itself: {a} to {b} at self-clearance "
        f"{chk.min_self_clearance:.6g} (required {chk.required_self_clearance:g})."
    )


def check_verdict(status: str, chk: PhysicalCheck | None) -> str:
    """``PlanResult.verdict``: what the from-scratch check says about the reported point."""
    if status == "converged":
        return "ok"
    if status in VERDICTS:
        return status
    names = [name for name, _ in chk.violations] if chk is not None else []
    if any(name.startswith("stroke") for name in names):
        return "stroke_violation"
    if any(name.startswith("force") for name in names):
        return "force_violation"
    if names and all(name == "tip" for name in names):
        return "unreachable"
    return "infeasible"


def distinct_starts(problem: Any, opts, rng):
    """The starts of strategies 1 and 3: the start, mid-stroke (unless the same), random.

    ``problem``: a :class:`PhysicalProblem` or the structured search's
    ``StructuredProblem`` (its ``start``, ``lower``, ``upper``, ``width``, ``n``),
    whose starts these are too.
    """
    n3 = 3 * problem.n
    start = problem.start.ravel()
    yield "start", start
    mid = 0.5 * (problem.lower + problem.upper)
    if not np.allclose(mid, start, rtol=0.0, atol=1e-9 * problem.width):
        yield "mid-stroke", mid
    for _ in range(max(0, opts["n_starts"] - 2)):
        yield "random", problem.lower + problem.width * rng.uniform(0.05, 0.95, n3)


class SLSQPPlanner:
    """The SLSQP planner for one scene and target, one method per strategy.

    What ``vgt.plan(scene, target, solver="slsqp")`` runs after the proofs
    (and ``solver="structured"`` as its last resort).

    Build it and call :meth:`plan`; the strategies of the module docstring are
    :meth:`rod_warm_start`, :meth:`from_start`, :meth:`grow_obstacles`,
    :meth:`other_starts`, :meth:`free_path_start` and :meth:`target_homotopy`,
    tried in that order until one gives a configuration that passes the from-scratch check.

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
        Requested tip position, world frame (scene length unit).
    opts : dict
        The options, validated and with their defaults:
        :attr:`vgt.planning.DefaultOptions.slsqp`.
    seeds : tuple of (str, array of shape (n, 3))
        Configurations to solve ``exact`` from before every other strategy
        (e.g. the structured plan that overloads an actuator), each named.

    Raises
    ------
    InputError
        On a bad target or start.
    """

    def __init__(
        self,
        scene: Scene,
        target,
        opts: dict[str, Any],
        seeds: tuple[tuple[str, np.ndarray], ...] = (),
    ):
        self.t0 = time.perf_counter()
        self.seeds = tuple((name, np.asarray(x, dtype=float).ravel()) for name, x in seeds)
        self.opts = opts
        target = check_array(target, "target", (3,))
        if target.shape != (3,):
            raise InputError("target", f"array of shape {target.shape}", "expected shape (3,)")
        self.scene, self.target = scene, target
        geom = scene.module
        start = self.opts["start"]
        if start is not None:
            start = check_array(start, "start", (3,))
            if start.shape != (scene.n_modules, 3):
                raise InputError("start", f"array of shape {start.shape}", "expected shape (n, 3)")
        opts = self.opts
        margin = 1e-6 * geom.batten if opts["margin"] is None else float(opts["margin"])
        self.reach_tol = (
            1e-4 * geom.batten if opts["reach_tol"] is None else float(opts["reach_tol"])
        )
        self.problem = PhysicalProblem(scene, target, start=start, margin=margin)
        self.problem.start = np.clip(self.problem.start, geom.actuator_min, geom.actuator_max)
        self.rng = np.random.default_rng(opts["seed"])
        self.attempts: list[_Attempt] = []
        self.reaches: list[_Attempt] = []
        self.step_opts = {**opts, "max_iter": min(opts["max_iter"], HOMOTOPY_MAX_ITER)}

    # ---------------------------------------------------------------- driver
    def plan(self) -> PhysicalPlanResult:
        """Run the strategies in order; return the first verified plan or the best failure."""
        with single_blas_thread():
            refusal = reach_refusal(self.scene, self.target)
            if refusal is not None:
                return self.refuse(refusal)
            proof = target_blocked(self.scene, self.target)
            if proof is not None:
                return self.closest_to_blocked(proof)
            starts = distinct_starts(self.problem, self.opts, self.rng)
            for strategy in (
                self.from_seeds,
                self.rod_warm_start,
                lambda: self.from_start(starts),
                self.grow_obstacles,
                lambda: self.other_starts(starts),
                self.free_path_start,
                self.target_homotopy,
            ):
                found = strategy()
                if found is not None:
                    return self.finish(found, "converged", "")
            return self.failure()

    def out_of_time(self) -> bool:
        """True once the ``time_limit`` option has passed: no new strategy starts."""
        return time.perf_counter() - self.t0 > self.opts["time_limit"]

    def unreachable_agreed(self) -> bool:
        """True when three feasible reach solves agree the target is out of reach."""
        return _agree_unreachable(self.reaches, self.reach_tol)

    # ------------------------------------------------------------ one solve
    def attempt(self, x0, phase, strategy, opts=None, goal=None) -> _Attempt:
        """One solve from ``x0`` (``phase`` ``"reach"`` or ``"exact"``), checked from scratch.

        ``goal`` replaces the target during the solve (target homotopy).
        """
        opts = self.opts if opts is None else opts
        problem, scene = self.problem, self.scene
        target = self.target if goal is None else goal
        try:
            x, res, kkt = slsqp_solve(problem, x0, phase, opts, goal)
        except AssemblyError as err:  # a stroke whose box holds unassemblable lengths
            return _Attempt(
                strategy, np.asarray(x0, float).ravel(), None, -1, str(err), 0, np.nan, phase
            )
        try:
            chk = check_configuration(scene, target, x, check_tip=(phase == "exact"))
        except AssemblyError as err:
            chk = None
            msg = str(err)
        else:
            msg = str(res.message)
        f = problem.secondary(x)[0] if phase == "exact" else float(res.fun)
        mult = np.asarray(getattr(res, "multipliers", np.zeros(0)), dtype=float)
        rounds = int(getattr(res, "screen_rounds", 0))
        return _Attempt(
            strategy, x, chk, int(res.status), msg, int(res.nit), f, phase, mult, kkt, rounds,
            int(getattr(res, "self_rows", 0)),
        )  # fmt: skip

    def reach_then_exact(self, name: str, x0) -> _Attempt | None:
        """``reach`` from ``x0``; if it gets to the target, ``exact`` from there."""
        r = self.attempt(x0, "reach", f"reach from {name}")
        self.reaches.append(r)
        if r.check is not None and not r.check.violations and r.check.tip_error <= self.reach_tol:
            a = self.attempt(r.x, "exact", f"exact after reach from {name}")
            self.attempts.append(a)
            if a.ok:
                return a
        return None

    # ------------------------------------------------------------ strategies
    def from_seeds(self) -> _Attempt | None:
        """Strategy 0': ``exact`` from each given seed configuration (option ``seeds``)."""
        for name, x0 in self.seeds:
            a = self.attempt(np.clip(x0, self.problem.lower, self.problem.upper), "exact",
                             f"exact from {name}")  # fmt: skip
            self.attempts.append(a)
            if a.ok:
                return a
        return None

    def rod_warm_start(self) -> _Attempt | None:
        """Strategy 0: the paper's rod problem, solved by the structured solver, mapped by ik."""
        if not self.opts["warm_start"]:
            return None
        x0 = rod_warm_start(self.scene, self.target)
        if x0 is None:
            return None
        tip_gap = float(np.linalg.norm(self.problem.evaluate(x0).tip - self.target))
        if tip_gap > WARM_TIP_GAP * self.problem.length:
            return self.reach_then_exact("rod warm start", x0)
        a = self.attempt(x0, "exact", "exact from rod warm start", self.step_opts)
        self.attempts.append(a)
        return a if a.ok else None

    def from_start(self, starts) -> _Attempt | None:
        """Strategy 1: ``reach`` then ``exact`` from the first start."""
        name, x0 = next(starts)
        return self.reach_then_exact(name, x0)

    def grow_obstacles(self) -> _Attempt | None:
        """Strategy 2: homotopy on the obstacles' size, from the start.

        The first solve has no obstacles (a ``reach`` solve: a target out of
        reach even without them ends it at once); each next one is ``exact``
        from the previous answer with every obstacle scaled about its centre,
        so the truss is pushed around them the way their gradients point.
        """
        problem, target = self.problem, self.target
        if not (self.opts["homotopy_steps"] and self.scene.obstacles) or self.out_of_time():
            return None
        full = problem.obstacles
        steps = self.opts["homotopy_steps"]
        x = problem.start.ravel()
        try:
            for k, s in enumerate(np.linspace(0.0, 1.0, steps + 1)[:-1]):
                problem.set_obstacles(tuple(ob.scaled(s) for ob in full) if s > 0 else ())
                try:
                    x_new, _, _ = slsqp_solve(problem, x, "exact" if k else "reach", self.step_opts)
                except AssemblyError:
                    return None
                ev = problem.evaluate(x_new)
                if float(np.linalg.norm(ev.tip - target)) > 1e-3 * problem.length:
                    return None
                x = x_new
        finally:
            problem.set_obstacles(full)
        a = self.attempt(x, "exact", f"obstacle homotopy ({steps} steps)")
        self.attempts.append(a)
        return a if a.ok else None

    def other_starts(self, starts) -> _Attempt | None:
        """Strategy 3: ``reach`` then ``exact`` from the other starts, until three agree."""
        for name, x0 in starts:
            if self.out_of_time() or self.unreachable_agreed():
                break
            if (a := self.reach_then_exact(name, x0)) is not None:
                return a
        return None

    def free_path_start(self) -> _Attempt | None:
        """Strategy 4: ``reach`` then ``exact`` from the chain laid along a free path.

        ``vgt.planning.physical.passage.threaded_start``: the cheapest
        path of free grid cells from the base to the target, the chain laid
        along it, so that a start threads a passage (a window, a slit) the
        other starts cross a wall beside.
        """
        if not (self.opts["free_path"] and self.scene.obstacles) or self.out_of_time():
            return None
        if self.unreachable_agreed():
            return None
        x0 = threaded_start(self.scene, self.target)
        if x0 is None:
            return None
        return self.reach_then_exact("free path", x0.ravel())

    def target_homotopy(self) -> _Attempt | None:
        """Strategy 5: ``reach`` solves for goals moved in steps from the start tip to ``S_t``."""
        steps, problem = self.opts["homotopy_steps"], self.problem
        if not steps or self.out_of_time() or self.unreachable_agreed():
            return None
        tip0 = problem.evaluate(problem.start.ravel()).tip
        x = problem.start.ravel()
        for k, s in enumerate(np.linspace(0.0, 1.0, steps + 1)[1:], start=1):
            goal = tip0 + s * (self.target - tip0)
            a = self.attempt(x, "reach", f"target homotopy {k}/{steps}", self.step_opts, goal)
            if a.check is None or a.check.violations or a.check.tip_error > self.reach_tol:
                return None  # this step's goal is out of reach from the previous one
            x = a.x
        a = self.attempt(x, "exact", "exact after target homotopy")
        self.attempts.append(a)
        return a if a.ok else None

    # --------------------------------------------------------------- verdicts
    def refuse(self, reason: str) -> PhysicalPlanResult:
        """Refuse a target beyond ``max_reach``: the start configuration, ``"unreachable"``."""
        x = self.problem.start.ravel()
        try:
            chk = check_configuration(self.scene, self.target, x, check_tip=False)
        except AssemblyError as err:
            chk, msg = None, str(err)
        else:
            msg = "not solved: the target is beyond the maximum reach"
        best = _Attempt("maximum-reach bound", x, chk, 0, msg, 0, np.nan, "reach")
        return self.finish(best, "unreachable", f"The target is not reachable: {reason}")

    def closest_to_blocked(self, proof: str) -> PhysicalPlanResult:
        """A target proved blocked by ``target_blocked``: only look for the closest tip."""
        for name, x0 in distinct_starts(self.problem, self.opts, self.rng):
            self.reaches.append(self.attempt(x0, "reach", f"reach from {name}"))
        ok = [r for r in self.reaches if r.check is not None and not r.check.violations]
        if not ok:
            return self.failure()
        best = min(ok, key=lambda r: r.checked.tip_error)
        done = best.checked
        tip = ", ".join(f"{v:.6g}" for v in done.tip)
        return self.finish(
            best,
            "unreachable",
            f"The target is not reachable: {proof} The closest reachable tip found "
            f"({tip}) is {done.tip_error:.6g} from it (best of {len(self.reaches)} starts).",
        )

    def failure(self) -> PhysicalPlanResult:
        """Pick the most informative failed attempt and say why it failed.

        An exact attempt that ends within ``NEAR_MISS`` (times the batten) of
        meeting every constraint is reported with its own status; otherwise, if
        some reach solve ended feasible, the closest one is reported
        ``"unreachable"`` with its remaining distance.
        """
        problem, attempts, reaches, finish = self.problem, self.attempts, self.reaches, self.finish
        evaluated = [a for a in attempts if a.check is not None]
        near = min(evaluated, key=lambda a: a.violation, default=None)
        feasible_reach = [r for r in reaches if r.check is not None and not r.check.violations]
        closest = min(feasible_reach, key=lambda r: r.checked.tip_error, default=None)
        limits = "" if problem.force_max is None else " and the actuator force limit"
        if closest is not None and (near is None or near.violation > NEAR_MISS * problem.length):
            tip = ", ".join(f"{v:.6g}" for v in closest.checked.tip)
            extra = ""
            if near is not None:
                what = "; ".join(
                    f"{name} violated by {v:.3g}" for name, v in near.checked.violations
                )
                extra = f" The best configuration on the target ({near.strategy}) has {what}."
            extra = held_by_itself(closest.checked, problem.length) + extra
            return finish(
                closest,
                "unreachable",
                f"The target is not reachable within the stroke and clearance{limits}: "
                f"the closest reachable tip found ({tip}) is "
                f"{closest.checked.tip_error:.6g} from it (best of {len(reaches)} starts; "
                f"a local search, not a proof).{extra}",
            )
        if near is None:  # no exact attempt: the reach solves themselves were infeasible
            near = min(
                (r for r in reaches if r.check is not None), key=lambda r: r.violation, default=None
            )
        if near is None:
            best = (attempts + reaches)[0]
            return finish(
                best, "infeasible", f"No configuration could be evaluated: {best.solver_message}"
            )
        what = "; ".join(f"{name} violated by {v:.3g}" for name, v in near.checked.violations)
        if near.solver_status == 9:
            status = "iteration_limit"
        elif any(name.startswith("stroke") for name, _ in near.checked.violations):
            status = "stroke_violation"
        elif any(name.startswith("force") for name, _ in near.checked.violations):
            status = "force_violation"
        elif all(name == "tip" for name, _ in near.checked.violations):
            status = "unreachable"
        else:
            status = "infeasible"
        return finish(
            near,
            status,
            f"No configuration met every constraint ({len(attempts) + len(reaches)} solves); "
            f"the best ({near.strategy}) has {what}.",
        )

    def finish(self, best: _Attempt, status: str, message: str) -> PhysicalPlanResult:
        """The result for the attempt ``best`` with ``status`` and ``message``."""
        scene, target, problem = self.scene, self.target, self.problem
        attempts, reaches, t0 = self.attempts, self.reaches, self.t0
        chk = best.check
        x = best.x.reshape(scene.n_modules, 3)
        if status == "converged":
            unconverged = None if best.solver_status == 0 else best.solver_message
            message = checked_message(best.checked, unconverged)
        diagnostics = {
            "strategy": best.strategy,
            "solver_status": best.solver_status,
            "solver_message": best.solver_message,
            "attempts": [a.strategy for a in attempts + reaches],
            "n_solves": len(attempts) + len(reaches),
            "evaluations": problem.n_evaluations,
            "n_constraints": problem.n_inequalities + 3,
            "phase": best.phase,
            "screen_rounds": sum(a.screen_rounds for a in attempts + reaches),
            "self_rows": best.self_rows,
            "kkt": None if best.kkt is None else best.kkt.as_dict(),
        }
        kkt_residual = np.nan if best.kkt is None else best.kkt.residual
        facts: dict[str, Any] = {
            "termination": _termination(best),
            "verdict": check_verdict(status, chk),
        }
        common = {
            "actuators": x,
            "iterations": sum(a.iterations for a in attempts + reaches),
            "solve_time": time.perf_counter() - t0,
            "diagnostics": diagnostics,
            **facts,
        }
        if chk is None:
            return result_from_check(target, message, None, scene.n_modules, **common)
        return result_from_check(
            target,
            message,
            chk,
            scene.n_modules,
            max_violation=max(chk.max_violation, best.violation),
            objective=float(best.objective),
            multipliers=best.multipliers,
            kkt_residual=kkt_residual,
            **common,
        )
