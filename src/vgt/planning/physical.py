"""The default planner: physically valid final configurations (``vgt.plan(..., "default")``).

The problem (:class:`~vgt.planning.physical_problem.PhysicalProblem`) is posed
in actuator space, so every iterate is an assembled truss and the stroke is a
pair of simple bounds; the tip equality, the clearance of every member to
every obstacle and the optional hard end-plate normal goal are constraints,
solved by scipy's SLSQP with analytic Jacobians (:mod:`vgt.jacobians`).

Strategy (each step only if the previous ones found no verified plan):

- First, :func:`target_blocked`: a target deeper inside an obstacle than the
  end plate's circumradius (less clearance and member radius) is proved
  unreachable; then only ``reach`` solves look for the closest tip.

0. Rod warm start (every obstacle a sphere, option ``warm_start``): the
   paper's rod problem (17) for the scene's stroke, spheres grown by the
   clearance and member radius, solved by the structured solver
   (:func:`~vgt.planning.fast.solve_paper_fast`, about 1 ms) and mapped by the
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
3. ``reach`` then ``exact`` from the other starts (mid-stroke, seeded random
   configurations in the stroke), until three feasible reach solves that are
   not pressed against an obstacle agree the target is out of reach.
4. A homotopy on the target: ``reach`` solves for goals moved in steps from
   the start tip to ``S_t``, each from the previous answer (a goal out of reach
   ends it), then ``exact`` on ``S_t``.

After each solve a few Gauss-Newton steps on the tip (minimum-norm in the
scaled actuators, within the stroke) push its error to rounding level, and the
configuration is re-checked from scratch
(:func:`~vgt.planning.physical_check.check_configuration`). Only a configuration
that passes every check to 1e-6 is reported ``"converged"``. Otherwise: if no
start got the tip within ``reach_tol`` of the target the closest reachable
point is returned with status ``"unreachable"``; else the attempt with the
smallest violation is returned with ``"infeasible"``, ``"stroke_violation"``
or ``"iteration_limit"``, the message naming the failed constraint and by how
much.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize

from .. import module as mod
from .._checks import check_array
from ..chain import chain_ik
from ..errors import AssemblyError, InputError, VGTError
from ..scene import Scene
from .fast import solve_paper_fast
from .paper_problem import PaperProblem
from .physical_check import PhysicalCheck, check_configuration
from .physical_problem import KKTResidual, PhysicalProblem
from .result import PlanResult

__all__ = ["DEFAULT_OPTIONS", "PhysicalPlanResult", "plan_default"]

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

#: Re-solves allowed when a screened-out member x obstacle pair ends violated,
#: before the solve is repeated with every pair.
SCREEN_ROUNDS = 3

#: Options of :func:`plan_default` and their defaults.
DEFAULT_OPTIONS: dict[str, Any] = {
    "max_iter": 200,
    "n_starts": 6,
    "seed": 0,
    "homotopy_steps": 5,
    "margin": None,
    "ftol": 1e-10,
    "reach_tol": None,
    "start": None,
    "time_limit": 30.0,
    "screen": float("inf"),
    "warm_start": True,
}


@dataclass(repr=False)
class PhysicalPlanResult(PlanResult):
    """A :class:`PlanResult` with the physical facts of the default planner.

    Attributes
    ----------
    tip_error : float
        ``|tip - target|`` (length unit), from forward kinematics of ``actuators``.
    min_clearance : float
        Smallest ``distance - member_radius`` over every member and obstacle
        (``inf`` without obstacles).
    stroke_margin : float
        Smallest ``min(l - actuator_min, actuator_max - l)`` over the actuators.
    obstacle_clearance : ndarray, shape (k,)
        Per obstacle, its smallest clearance to any member.
    member_clearance : ndarray, shape (m,)
        Per member (order of :func:`vgt.truss.truss_members`), its smallest
        clearance to any obstacle.
    member_labels : list of str, length m
    actuator_margin : ndarray, shape (n, 3)
        Per actuator, its margin to the stroke (negative outside).
    normal_error_deg : float
        Angle between the end-plate normal and its goal, degrees (NaN without one).

    Notes
    -----
    ``kkt_residual`` is :meth:`PhysicalProblem.kkt` of the reported
    configuration for the solve that produced it (``diagnostics["phase"]``:
    ``"exact"`` for a plan on the target, ``"reach"`` for the closest
    reachable point), in the problem's scaled units, with SLSQP's multipliers
    (``multipliers``: the three tip rows, then one per member x obstacle pair,
    then the hard normal row) and the bound multipliers recovered from the
    sign of the reduced gradient; ``diagnostics["kkt"]`` has its parts. It
    certifies a local optimum of the secondary objective to that residual,
    not a global one.
    """

    tip_error: float = float("nan")
    min_clearance: float = float("inf")
    stroke_margin: float = float("nan")
    obstacle_clearance: np.ndarray | None = None
    member_clearance: np.ndarray | None = None
    member_labels: list[str] = field(default_factory=list)
    actuator_margin: np.ndarray | None = None
    normal_error_deg: float = float("nan")

    def to_json_dict(self) -> dict[str, Any]:
        """JSON-ready dict: :meth:`PlanResult.to_json_dict` plus the physical facts.

        Adds ``min_clearance`` (None without obstacles), ``stroke_margin``,
        ``tip_error``, ``obstacle_clearance``, ``actuator_margin`` and
        ``normal_error_deg`` (None without a goal).
        """
        out = super().to_json_dict()
        out["min_clearance"] = (
            float(self.min_clearance) if np.isfinite(self.min_clearance) else None
        )
        out["stroke_margin"] = float(self.stroke_margin)
        out["tip_error"] = float(self.tip_error)
        out["obstacle_clearance"] = (
            None if self.obstacle_clearance is None else self.obstacle_clearance.tolist()
        )
        out["actuator_margin"] = (
            None if self.actuator_margin is None else self.actuator_margin.tolist()
        )
        out["normal_error_deg"] = (
            float(self.normal_error_deg) if np.isfinite(self.normal_error_deg) else None
        )
        return out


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

    @property
    def ok(self) -> bool:
        return self.check is not None and not self.check.violations

    @property
    def violation(self) -> float:
        if self.check is None:
            return np.inf
        return max((v for _, v in self.check.violations), default=0.0)


def _check_options(options: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise InputError(
            unknown[0], options[unknown[0]], f"unknown option (known: {', '.join(DEFAULT_OPTIONS)})"
        )
    opts = {**DEFAULT_OPTIONS, **options}
    for key in ("max_iter", "n_starts", "homotopy_steps"):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
            raise InputError(key, v, "expected an integer >= 0")
    if opts["max_iter"] < 1:
        raise InputError("max_iter", opts["max_iter"], "must be >= 1")
    if not isinstance(opts["warm_start"], bool):
        raise InputError("warm_start", opts["warm_start"], "expected True or False")
    screen = opts["screen"]
    if isinstance(screen, bool) or not isinstance(screen, int | float) or not screen >= 0:
        raise InputError("screen", screen, "expected a number >= 0 (inf: no screening)")
    return opts


def _slsqp_once(problem: PhysicalProblem, x0, phase: str, opts):
    """One scipy SLSQP run on the rows the problem currently sees."""
    cons = []
    if problem.n_inequalities:
        cons.append({"type": "ineq", "fun": problem.inequality, "jac": problem.inequality_jac})
    if phase == "exact":
        cons.append(
            {"type": "eq", "fun": problem.tip_constraint, "jac": problem.tip_constraint_jac}
        )
    return minimize(
        problem.solver_objective(phase),
        np.clip(problem.to_y(x0), 0.0, 1.0),
        jac=True,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * (3 * problem.n),
        constraints=cons,
        options={"maxiter": opts["max_iter"], "ftol": opts["ftol"]},
    )


def _slsqp(problem: PhysicalProblem, x0, phase: str, opts, target=None):
    """SLSQP from ``x0`` with an active-set screen of the clearance rows.

    ``phase`` is ``"exact"`` or ``"reach"``. Only the member x obstacle pairs
    closer to contact at ``x0`` than ``screen * L + |tip(x0) - S_t|`` (a bound
    on how far the solve moves the truss, plus a margin) are given to SLSQP;
    at the end every pair is re-evaluated and, if a screened-out pair is
    violated, it joins the set (with every pair now within the screen
    distance) and the solve resumes from there, at most
    :data:`SCREEN_ROUNDS` times before the screen is dropped.

    Returns
    -------
    x : array, shape (3n,)
        End point (tip-polished for ``"exact"``).
    res : OptimizeResult
        scipy's result of the last run (``nit`` summed over the runs);
        ``multipliers`` scattered to one per pair (:meth:`PhysicalProblem.full_multipliers`).
    kkt : KKTResidual or None
        Of the end point for the whole problem (every pair).
    """
    saved = problem.target
    if target is not None:
        problem.target = np.asarray(target, dtype=float)
    try:
        x = np.asarray(x0, dtype=float).ravel()
        distance = np.inf
        if np.isfinite(opts["screen"]) and problem.obstacles:
            move = float(np.linalg.norm(problem.evaluate(x).tip - problem.target))
            distance = opts["screen"] * problem.length + move
            problem.screen(x, distance)
        nit, rounds = 0, 0
        while True:
            res = _slsqp_once(problem, x, phase, opts)
            nit += int(res.nit)
            x = problem.to_x(res.x)
            if problem.pairs is None:
                break
            viol, short = problem.screened_out_violation(x)
            if viol == 0.0:
                break
            rounds += 1
            if rounds >= SCREEN_ROUNDS:
                problem.screen(x, np.inf)
            else:
                keep = problem.pairs | short
                problem.screen(x, distance)
                problem.pairs |= keep
        if phase == "exact":
            x = _polish_tip(problem, x)
        res.nit = nit
        res.screen_rounds = rounds
        mult = np.asarray(getattr(res, "multipliers", np.zeros(0)), dtype=float)
        n_eq = 3 if phase == "exact" else 0
        kkt = None
        if mult.size == n_eq + problem.n_inequalities:
            kkt = problem.kkt(x, mult[:n_eq], mult[n_eq:], phase)
            res.multipliers = np.concatenate([mult[:n_eq], problem.full_multipliers(mult[n_eq:])])
        return x, res, kkt
    finally:
        problem.target = saved
        if problem.pairs is not None:
            problem.screen(x0, np.inf)


def _polish_tip(problem: PhysicalProblem, x: np.ndarray, iters: int = 6) -> np.ndarray:
    """Gauss-Newton on ``tip(x) = S_t``: minimum-norm steps in scaled actuators, in the stroke."""
    tol = 1e-11 * problem.length
    for _ in range(iters):
        ev = problem.evaluate(x)
        r = problem.target - ev.tip
        if float(np.linalg.norm(r)) <= tol:
            break
        free = ~(
            ((x <= problem.lower) & (ev.tip_jacobian.T @ r < 0))
            | ((x >= problem.upper) & (ev.tip_jacobian.T @ r > 0))
        )
        jac = ev.tip_jacobian[:, free] * problem.width
        dy = np.linalg.lstsq(jac, r, rcond=None)[0]
        step = np.zeros_like(x)
        step[free] = problem.width * dy
        if float(np.abs(step).max()) > 0.05 * problem.width:  # far from the target: not a polish
            break
        x = np.clip(x + step, problem.lower, problem.upper)
    return x


def _attempt(problem, scene, target, x0, phase, opts, strategy, target_override=None):
    try:
        x, res, kkt = _slsqp(problem, x0, phase, opts, target_override)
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
        strategy, x, chk, int(res.status), msg, int(res.nit), f, phase, mult, kkt, rounds
    )


def _starts(problem: PhysicalProblem, opts, rng):
    n3 = 3 * problem.n
    yield "start", problem.start.ravel()
    yield "mid-stroke", 0.5 * (problem.lower + problem.upper)
    for _ in range(max(0, opts["n_starts"] - 2)):
        yield "random", problem.lower + problem.width * rng.uniform(0.05, 0.95, n3)


def plan_default(scene: Scene, target, **options) -> PhysicalPlanResult:
    """Plan a physically valid configuration whose tip reaches ``target``.

    Parameters
    ----------
    scene : Scene
        The arm, its stroke, obstacles and ``[planner]`` options (clearance,
        member radius, start, normal goal, objective).
    target : array_like, shape (3,)
        Requested tip position, world frame (scene length unit).
    **options
        ``max_iter`` (200, SLSQP iterations per solve), ``n_starts`` (6:
        the start, mid-stroke, then seeded random ones), ``seed`` (0),
        ``homotopy_steps`` (5; 0 disables the target homotopy), ``margin``
        (extra clearance asked of the solver, length unit; default
        ``1e-6 * batten``), ``ftol`` (1e-10, SLSQP), ``reach_tol`` (tip
        distance below which a reach solve counts as reaching, default
        ``1e-4 * batten``), ``start`` (actuators (n, 3), overrides the
        scene's), ``time_limit`` (30 s: no new strategy starts after it),
        ``screen`` (``inf``: SLSQP sees every member x obstacle pair; a
        number ``s`` gives it only the pairs closer to contact than ``s *
        batten`` plus the tip's distance to its goal, re-checking every pair
        after the solve -- see :func:`_slsqp`; it saves little at these
        sizes, so it is off by default), ``warm_start`` (True: first try the
        rod-model warm start when every obstacle is a sphere).
        Unknown options raise :class:`~vgt.errors.InputError`.

    Returns
    -------
    PhysicalPlanResult
        ``actuators`` (n, 3), ``nodes`` (n, 3), ``tip`` (3,), the per-member,
        per-obstacle and per-actuator margins, ``min_clearance``,
        ``stroke_margin``; ``success`` only when the configuration passed the
        from-scratch check. ``diagnostics`` holds the strategy that worked, the
        attempts, the evaluations and the solver's message.
    """
    t0 = time.perf_counter()
    opts = _check_options(options)
    target = check_array(target, "target", (3,))
    if target.shape != (3,):
        raise InputError("target", f"array of shape {target.shape}", "expected shape (3,)")
    geom = scene.module
    start = opts["start"]
    if start is not None:
        start = check_array(start, "start", (3,))
        if start.shape != (scene.n_modules, 3):
            raise InputError("start", f"array of shape {start.shape}", "expected shape (n, 3)")
    margin = 1e-6 * geom.batten if opts["margin"] is None else float(opts["margin"])
    reach_tol = 1e-4 * geom.batten if opts["reach_tol"] is None else float(opts["reach_tol"])
    problem = PhysicalProblem(scene, target, start=start, margin=margin)
    problem.start = np.clip(problem.start, geom.actuator_min, geom.actuator_max)
    rng = np.random.default_rng(opts["seed"])
    attempts: list[_Attempt] = []
    reaches: list[_Attempt] = []

    def finish(best: _Attempt, status: str | None, message: str) -> PhysicalPlanResult:
        return _result(scene, target, problem, best, status, message, attempts, reaches, t0)

    with _single_blas_thread():
        return _run(scene, target, problem, opts, rng, reach_tol, attempts, reaches, finish, t0)


def _run(scene, target, problem, opts, rng, reach_tol, attempts, reaches, finish, t0):
    """The strategies of the module docstring, in order, until one passes the check."""

    def out_of_time() -> bool:
        return time.perf_counter() - t0 > opts["time_limit"]

    proof = target_blocked(scene, target)
    if proof is not None:  # no configuration can put the end plate there: only find the closest
        for name, x0 in _starts(problem, opts, rng):
            reaches.append(
                _attempt(problem, scene, target, x0, "reach", opts, f"reach from {name}")
            )
        ok = [r for r in reaches if r.check is not None and not r.check.violations]
        if ok:
            best = min(ok, key=lambda r: r.check.tip_error)
            tip = ", ".join(f"{v:.6g}" for v in best.check.tip)
            return finish(
                best,
                "unreachable",
                f"The target is not reachable: {proof} The closest reachable tip found "
                f"({tip}) is {best.check.tip_error:.6g} from it (best of {len(reaches)} starts).",
            )
        return _failure(scene, target, problem, attempts, reaches, finish)

    def reach_then_exact(name, x0) -> _Attempt | None:
        r = _attempt(problem, scene, target, x0, "reach", opts, f"reach from {name}")
        reaches.append(r)
        if r.check is not None and not r.check.violations and r.check.tip_error <= reach_tol:
            a = _attempt(
                problem, scene, target, r.x, "exact", opts, f"exact after reach from {name}"
            )
            attempts.append(a)
            if a.ok:
                return a
        return None

    # 0. the paper's rod problem, solved by the structured solver, mapped by the chain ik
    if opts["warm_start"] and (x0 := _rod_warm_start(scene, target)) is not None:
        tip_gap = float(np.linalg.norm(problem.evaluate(x0).tip - target))
        if tip_gap <= WARM_TIP_GAP * problem.length:
            step_opts = {**opts, "max_iter": min(opts["max_iter"], HOMOTOPY_MAX_ITER)}
            a = _attempt(
                problem, scene, target, x0, "exact", step_opts, "exact from rod warm start"
            )
            attempts.append(a)
            if a.ok:
                return finish(a, "converged", "")
        elif (a := reach_then_exact("rod warm start", x0)) is not None:
            return finish(a, "converged", "")
    starts = _starts(problem, opts, rng)
    # 1. reach, then exact, from the start
    name, x0 = next(starts)
    if (a := reach_then_exact(name, x0)) is not None:
        return finish(a, "converged", "")
    # 2. obstacles grown from nothing, from the start
    if opts["homotopy_steps"] and scene.obstacles and not out_of_time():
        a = _grow_obstacles(problem, scene, target, problem.start.ravel(), opts)
        if a is not None:
            attempts.append(a)
            if a.ok:
                return finish(a, "converged", "")
    # 3. reach, then exact, from the other starts
    for name, x0 in starts:
        if out_of_time() or _agree_unreachable(reaches, reach_tol):
            break
        if (a := reach_then_exact(name, x0)) is not None:
            return finish(a, "converged", "")
    # 4. homotopy on the target, from the start tip (unless the starts agree)
    steps = opts["homotopy_steps"]
    step_opts = {**opts, "max_iter": min(opts["max_iter"], HOMOTOPY_MAX_ITER)}
    if steps and not out_of_time() and not _agree_unreachable(reaches, reach_tol):
        tip0 = problem.evaluate(problem.start.ravel()).tip
        x = problem.start.ravel()
        for k, s in enumerate(np.linspace(0.0, 1.0, steps + 1)[1:], start=1):
            goal = tip0 + s * (target - tip0)
            a = _attempt(
                problem, scene, goal, x, "reach", step_opts, f"target homotopy {k}/{steps}", goal
            )
            if a.check is None or a.check.violations or a.check.tip_error > reach_tol:
                break  # this step's goal is out of reach from the previous one
            x = a.x
        else:
            a = _attempt(problem, scene, target, x, "exact", opts, "exact after target homotopy")
            attempts.append(a)
            if a.ok:
                return finish(a, "converged", "")
    return _failure(scene, target, problem, attempts, reaches, finish)


def _rod_warm_start(scene: Scene, target: np.ndarray) -> np.ndarray | None:
    """Actuators of the rod model's optimum, or None (a non-sphere obstacle, no ik).

    The paper's problem (17) for the scene's stroke (rod limits of the
    straight module at the stroke's ends), spheres grown by the required
    clearance plus the member radius, and a tiny rod weight
    :data:`WARM_WEIGHT` so its tip lands on the target when it can, is solved
    by :func:`~vgt.planning.fast.solve_paper_fast`; its nodes go through the
    explicit chain ik and are clipped into the stroke. Only the nodes are
    kept clear there, so the result is a start, not a plan.
    """
    if any(ob.as_sphere() is None for ob in scene.obstacles):
        return None
    g = scene.module
    grow = scene.planner.clearance + scene.planner.member_radius
    rod_lo = float(mod.forward(g, np.full(3, g.actuator_max)).top[0])
    rod_hi = float(mod.forward(g, np.full(3, g.actuator_min)).top[0])
    try:
        rods = PaperProblem(
            target,
            scene.n_modules,
            rod_lo,
            rod_hi,
            weights=WARM_WEIGHT,
            spheres=[(ob.center, ob.radius + grow) for ob in scene.obstacles],
        )
        res = solve_paper_fast(rods)
        act = chain_ik(g, res.nodes)
    except (VGTError, np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(act)):
        return None
    return np.clip(act, g.actuator_min, g.actuator_max).ravel()


def _grow_obstacles(problem, scene, target, x0, opts) -> _Attempt | None:
    """Homotopy on the obstacles' size: exact solves with every obstacle grown in steps.

    The first solve has no obstacles; each next one starts from the previous
    answer, with the obstacles scaled about their centres, so the truss is
    pushed around them the way their gradients point.
    """
    full = problem.obstacles
    steps = opts["homotopy_steps"]
    step_opts = {**opts, "max_iter": min(opts["max_iter"], HOMOTOPY_MAX_ITER)}
    x = np.asarray(x0, dtype=float)
    try:
        for k, s in enumerate(np.linspace(0.0, 1.0, steps + 1)):
            problem.obstacles = tuple(ob.scaled(s) for ob in full) if s > 0 else ()
            problem._cache = None
            last = k == steps
            if last:
                break
            try:  # without obstacles a reach solve says fast whether the target is reachable
                x_new, _, _ = _slsqp(problem, x, "exact" if k else "reach", step_opts)
            except AssemblyError:
                return None
            ev = problem.evaluate(x_new)
            if float(np.linalg.norm(ev.tip - target)) > 1e-3 * problem.length:
                return None
            x = x_new
    finally:
        problem.obstacles = full
        problem._cache = None
    return _attempt(problem, scene, target, x, "exact", opts, f"obstacle homotopy ({steps} steps)")


@contextlib.contextmanager
def _single_blas_thread():
    """Limit BLAS to one thread (if threadpoolctl is installed).

    The solve is a long chain of tiny dense operations; a multithreaded BLAS
    only adds synchronisation to each (10x slower on a busy 2-core machine).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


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


def target_blocked(scene: Scene, target: np.ndarray) -> str | None:
    """Why no configuration can have its tip at ``target``, or None if none is proved.

    The tip is the centre of the end plate, whose battens lie within the
    circumradius ``l0 / sqrt(3)`` of it. Signed distances are 1-Lipschitz, so if
    an obstacle's signed distance at the target is below
    ``clearance + member_radius - l0 / sqrt(3)``, every point of every end-plate
    batten is closer than the required clearance: the goal is infeasible.
    """
    from ..distance import point_distance

    reach = scene.module.batten / np.sqrt(3.0)
    need = scene.planner.clearance + scene.planner.member_radius
    for k, ob in enumerate(scene.obstacles):
        depth = float(point_distance(ob, target)[0])
        if depth < need - reach:
            return (
                f"it lies {-depth:.6g} inside obstacle {k} ({ob.kind}), deeper than the end "
                f"plate's circumradius {reach:.6g} less the clearance and member radius "
                f"{need:g}, so an end-plate batten would be inside it (proved, not searched)."
            )
    return None


def _failure(scene, target, problem, attempts, reaches, finish) -> PhysicalPlanResult:
    """Pick the most informative failed attempt and say why it failed.

    An exact attempt that ends within :data:`NEAR_MISS` (times the batten) of
    meeting every constraint is reported with its own status; otherwise, if
    some reach solve ended feasible, the closest one is reported
    ``"unreachable"`` with its remaining distance.
    """
    evaluated = [a for a in attempts if a.check is not None]
    near = min(evaluated, key=lambda a: a.violation, default=None)
    feasible_reach = [r for r in reaches if r.check is not None and not r.check.violations]
    closest = min(feasible_reach, key=lambda r: r.check.tip_error, default=None)
    if closest is not None and (near is None or near.violation > NEAR_MISS * problem.length):
        tip = ", ".join(f"{v:.6g}" for v in closest.check.tip)
        extra = ""
        if near is not None:
            what = "; ".join(f"{name} violated by {v:.3g}" for name, v in near.check.violations)
            extra = f" The best configuration on the target ({near.strategy}) has {what}."
        return finish(
            closest,
            "unreachable",
            f"The target is not reachable within the stroke and clearance: the closest "
            f"reachable tip found ({tip}) is {closest.check.tip_error:.6g} from it "
            f"(best of {len(reaches)} starts; a local search, not a proof).{extra}",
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
    what = "; ".join(f"{name} violated by {v:.3g}" for name, v in near.check.violations)
    if near.solver_status == 9:
        status = "iteration_limit"
    elif any(name.startswith("stroke") for name, _ in near.check.violations):
        status = "stroke_violation"
    elif all(name == "tip" for name, _ in near.check.violations):
        status = "unreachable"
    else:
        status = "infeasible"
    return finish(
        near,
        status,
        f"No configuration met every constraint ({len(attempts) + len(reaches)} solves); "
        f"the best ({near.strategy}) has {what}.",
    )


def _result(scene, target, problem, best, status, message, attempts, reaches, t0):
    chk = best.check
    x = best.x.reshape(scene.n_modules, 3)
    if status == "converged":
        message = (
            f"Tip within {chk.tip_error:.2g} of the target; every member at least "
            f"{chk.min_clearance:.6g} from the obstacles (required {chk.required_clearance:g}); "
            f"stroke margin {chk.stroke_margin:.6g}."
        )
        if best.solver_status != 0:
            message += f" The secondary objective is not certified optimal ({best.solver_message})."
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
        "kkt": None if best.kkt is None else best.kkt.as_dict(),
    }
    kkt_residual = np.nan if best.kkt is None else best.kkt.residual
    if chk is None:
        nodes = np.full((scene.n_modules, 3), np.nan)
        return PhysicalPlanResult(
            status,
            nodes.ravel(),
            target,
            "default",
            message,
            actuators=x,
            iterations=sum(a.iterations for a in attempts + reaches),
            solve_time=time.perf_counter() - t0,
            diagnostics=diagnostics,
            max_violation=np.inf,
        )
    return PhysicalPlanResult(
        status,
        chk.nodes.ravel(),
        target,
        "default",
        message,
        nodes=chk.nodes,
        tip=chk.tip,
        objective=float(best.objective),
        multipliers=best.multipliers,
        kkt_residual=kkt_residual,
        max_violation=max(chk.max_violation, best.violation),
        iterations=sum(a.iterations for a in attempts + reaches),
        solve_time=time.perf_counter() - t0,
        diagnostics=diagnostics,
        actuators=x,
        tip_error=chk.tip_error,
        min_clearance=chk.min_clearance,
        stroke_margin=chk.stroke_margin,
        obstacle_clearance=chk.obstacle_clearance,
        member_clearance=chk.member_clearance,
        member_labels=chk.member_labels,
        actuator_margin=chk.actuator_margin,
        normal_error_deg=chk.normal_error_deg,
    )
