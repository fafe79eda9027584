"""What ``vgt.plan(scene, target)`` runs: proofs, then the structured SQP or SLSQP.

Same problem, statuses, messages and guarantees as
:class:`~vgt.planning.physical.planner.SLSQPPlanner` (the SLSQP planner,
kept as the reference and as ``solver="slsqp"``). The structured solver is
:func:`~vgt.planning.physical.structured_sqp.sqp_solve`: exact tip, normal and
clearance Hessians, O(n) derivatives from the chain's structure
(:mod:`~vgt.planning.physical.compiled_model`), bounding-sphere screening of the
member x obstacle pairs and of the self pairs (the arm against itself,
``self_clearance``), one convex QP per iteration.

Strategy:

1. Proofs first, the message saying which: a target beyond the maximum reach
   (:func:`~vgt.planning.physical.bounds.reach_refusal`); beyond what the
   stroke lets the tip reach, radially or in the target's direction
   (:func:`~vgt.planning.physical.stroke_reach.stroke_reach_refusal`, a
   certified bound built once per design and cached on disk); deeper inside an
   obstacle than the end plate allows
   (:func:`~vgt.planning.physical.bounds.target_blocked`); closer to the base
   than any stroke-limited tip
   (:func:`~vgt.planning.physical.stroke_hole.stroke_hole_refusal`, cached
   like the stroke-limited reach); enclosed by
   obstacles the truss cannot pass
   (:func:`~vgt.planning.physical.enclosure.enclosure_proof`). All
   ``"unreachable"``, the start configuration reported (checked by
   :func:`~vgt.planning.physical.check.check_configuration`), no solve. The
   proofs run before any kernel (``vgt.kernels``) or solver is imported, but
   for the obstacles' distances (``vgt.kernels.distance``) of the last two;
   the check loads the few kernels it needs (a process's one-time loading,
   left out of ``solve_time_s`` as a search's is), and the search below, in
   :mod:`~vgt.planning.physical.structured_search`, is imported after them,
   so a proved answer takes 1-4 ms even in a new process (the enclosure's
   flood fill the most).
2. ``solver="structured"`` (default): the structured SQP at every chain
   length (3 to 5 below); ``"slsqp"``: the SLSQP planner after the proofs.
3. First ``exact`` (secondary objective, tip equality) straight from the
   start configuration, the objective's own centre: most targets need nothing
   else, in about half the iterations of a reach solve followed by an exact
   one, and often at a better local optimum (reach's end is not chosen for the
   secondary objective). Its first trust box scales as ``1/n``; it gives up as
   soon as the box must shrink below :data:`~.structured_search.DIRECT_MIN_RADIUS` (the tip
   equality and a clearance at odds: the chain on the wrong side of an
   obstacle), and stops after :data:`~.structured_search.DIRECT_MAX_ITER` iterations with its best
   feasible iterate. Then, from each start (the rod
   warm start when every obstacle is a sphere,
   the start configuration, mid-stroke, seeded random ones): ``reach``
   (tip to the target, everything else a constraint) until the tip is within
   ``reach_tol``, then ``exact`` (secondary objective, tip equality), a
   Gauss-Newton polish of the tip, and the from-scratch check
   (:func:`~vgt.planning.physical.check.check_configuration`). The first
   configuration that passes it, its exact solve converged, is the plan
   (``"converged"``); one that passes but whose solve did not converge is
   solved once more from where it ended, and if that does not converge
   either the search goes on, that configuration kept as the answer
   (status its termination, e.g. ``"iteration_limit"``, verdict ``"ok"``)
   should no start give a converged plan. Then one more start, the obstacle
   homotopy: reach solves with the obstacles grown from nothing
   (:data:`~.structured_search.HOMOTOPY_SCALES`), each from where the last ended, so the truss is
   pushed around them instead of starting inside one (skipped when the
   obstacle-free solve ends short of the target). Last, when a reach solve
   ended stuck on an obstacle, the chain laid along a free path
   (:func:`~vgt.planning.physical.passage.threaded_start`, option
   ``free_path``, the SLSQP planner's start), which threads a window the
   other starts cross a wall beside.
4. Three feasible reach solves, pressed against neither an obstacle nor the
   arm itself, that end equally far from the target say ``"unreachable"`` (at
   least :data:`~.structured_search.AGREE_FAR` ``reach_tol`` from it: two such,
   or three pressed against an obstacle or not, never the arm); so does a search whose
   budget (:mod:`~vgt.planning.physical.structured_search`) is spent with a
   feasible configuration found and none at the target (a local search, not
   a proof; the message says so).
5. Otherwise (option ``reference``, on by default: no start gave a feasible
   configuration, a feasible reach end at the target failed its exact solve,
   the search took self rows (the arm came near itself), or a checked
   configuration's solve did not converge) the SLSQP planner
   runs with its own strategies, and its answer is returned (checked the same
   way), unless it is not a success and a checked configuration was kept in 3;
   ``diagnostics["planner"]`` says which planner answered and
   ``diagnostics["fallback"]`` whether this was a fallback.
6. With ``[loads] actuator_force_max`` in the scene the structured SQP has
   the force rows ``|f_i| <= actuator_force_max`` with exact gradients
   (:class:`~vgt.planning.physical.structured_sqp.StructuredProblem`,
   :mod:`~vgt.planning.physical.force_rows`), and its answer's check from
   scratch includes the limit; ``diagnostics["force_rows"]`` is True and
   ``diagnostics["force_rows_active"]`` says whether the answer is on the
   limit (its least force margin within ``FORCE_ACTIVE`` of
   ``actuator_force_max``). Its answer is judged against the limit once more
   here, from scratch: one that still overloads an actuator (a structured
   search whose best configuration, not a success, is over the limit) is
   not returned; the SLSQP planner, whose problem has the same rows, solves
   from it first, then from its own starts (whatever ``reference`` says); the
   result's message begins "The structured plan overloads ..." and
   ``diagnostics["force_fallback"]`` is True. That is the last resort: the
   other fallbacks of 5 are the structured search's as without a limit.
"""

from __future__ import annotations

import time

import numpy as np

from ..._checks import check_array
from ...errors import AssemblyError, InputError
from ...scene import Scene
from ...truss import member_table
from ..options import DefaultOptions
from .bounds import reach_refusal, target_blocked
from .enclosure import enclosure_proof
from .result import PhysicalPlanResult, result_from_check
from .stroke_hole import stroke_hole_refusal
from .stroke_reach import stroke_reach_refusal

__all__ = ["solve_default"]

#: Solver message of a result proved without a solve.
NOT_SOLVED = "not solved: the target is proved unreachable"


def solve_default(scene: Scene, target, options: DefaultOptions) -> PhysicalPlanResult:
    """Plan a physically valid configuration whose tip reaches ``target``.

    What ``vgt.plan(scene, target, method="default")`` runs.

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
        Requested tip position, world frame (scene length unit).
    options : DefaultOptions
        Validated options; ``solver`` picks the structured SQP or the SLSQP
        planner after the proofs.

    Returns
    -------
    PhysicalPlanResult
        ``actuators`` (n, 3), ``nodes`` (n, 3), ``tip`` (3,), the per-member,
        per-obstacle and per-actuator margins, ``min_clearance``,
        ``stroke_margin``; ``success`` only when the configuration passed the
        from-scratch check. ``diagnostics`` holds the strategy that worked,
        the attempts, the solver's message, ``"planner"`` (``"proof"``,
        ``"structured"`` or ``"slsqp"``) and, for SLSQP, ``"fallback"`` (True when the
        structured search had found nothing).
    """
    t0 = time.perf_counter()
    opts = options.structured
    target = check_array(target, "target", (3,))
    if target.shape != (3,):
        raise InputError("target", f"array of shape {target.shape}", "expected shape (3,)")
    g = scene.module
    start = scene.start_actuators if opts["start"] is None else opts["start"]
    start = check_array(start, "start", (3,))
    if start.shape != (scene.n_modules, 3):
        raise InputError("start", f"array of shape {start.shape}", "expected shape (n, 3)")
    start = np.clip(start, g.actuator_min, g.actuator_max)
    proof = _named_proof(scene, target)
    if proof is not None:
        return _proved(scene, target, start, proof, t0)
    res, kept = None, None
    overload: tuple[np.ndarray, str] | None = None
    if options.solver != "slsqp":
        # imported only when a plan searches (after the proofs: they load no kernel); a
        # process's one-time loading of the search and its kernels is not solve time
        loading = time.perf_counter()
        from .solve import _blas_libraries, single_blas_thread
        from .structured_search import search

        _load_kernels()
        _blas_libraries()  # found once per process (threadpoolctl)
        t0 += time.perf_counter() - loading
        with single_blas_thread():
            res, kept = search(scene, target, start, opts, t0)
        if _force_limited(scene):
            res, overload = _judge_forces(scene, target, res)
            kept = _judge_forces(scene, target, kept)[0]
            for got in (res, kept):
                if got is not None:
                    _force_diagnostics(scene, got, fallback=False)
    if res is None:
        loading = time.perf_counter()
        from .planner import SLSQPPlanner

        _load_kernels()
        t0 += time.perf_counter() - loading
        rest = dict(options.slsqp)
        rest["time_limit"] = max(0.0, opts["time_limit"] - (time.perf_counter() - t0))
        seeds = () if overload is None else (("the overloaded structured plan", overload[0]),)
        res = SLSQPPlanner(scene, target, rest, seeds=seeds).plan()
        res.diagnostics["planner"] = "slsqp"
        res.diagnostics["fallback"] = options.solver != "slsqp"
        res.diagnostics["force_fallback"] = overload is not None
        if _force_limited(scene):
            _force_diagnostics(scene, res, fallback=overload is not None)
        if overload is not None:
            res.message = (
                f"The structured plan overloads {overload[1]}, so the SLSQP planner with "
                f"the force-limit rows answered: {res.message}"
            )
        res.solve_time = time.perf_counter() - t0
        if not res.success and kept is not None:
            res = kept
            res.solve_time = time.perf_counter() - t0
    return res


def _load_kernels(names: tuple[str, ...] | None = None) -> None:
    """Load the compiled kernels ``names`` now (all by default; a no-op once loaded).

    Each loads on first use: loading them up front keeps a process's one-time
    import cost (about 0.3 s for all, with scipy.linalg) out of the first plan's
    ``solve_time_s``.
    """
    from ... import kernels

    for name in kernels.MODULES if names is None else names:
        getattr(kernels, name)


def _force_limited(scene: Scene) -> bool:
    return scene.loads is not None and scene.loads.actuator_force_max is not None


#: A force-limited answer is on its limit (``diagnostics["force_rows_active"]``) when its
#: least force margin is at most this share of ``actuator_force_max``.
FORCE_ACTIVE = 1e-6


def _force_diagnostics(scene: Scene, res: PhysicalPlanResult, fallback: bool) -> None:
    """``force_rows``, ``force_rows_active`` and ``force_fallback`` of a force-limited answer."""
    assert scene.loads is not None and scene.loads.actuator_force_max is not None
    limit = scene.loads.actuator_force_max
    margin = res.force_margin
    res.diagnostics["force_rows"] = True
    res.diagnostics["force_rows_active"] = margin is not None and margin <= FORCE_ACTIVE * limit
    res.diagnostics["force_fallback"] = fallback


def _judge_forces(
    scene: Scene, target: np.ndarray, res: PhysicalPlanResult | None
) -> tuple[PhysicalPlanResult | None, tuple[np.ndarray, str] | None]:
    """A structured answer judged against the force limit, from scratch.

    Returns ``(res, None)`` with the forces filled in when no actuator is
    overloaded, ``(None, (actuators, which))`` when one is (``which`` names
    the worst actuator and its force).
    """
    from .check import check_configuration

    if res is None or res.actuators is None or not np.all(np.isfinite(res.actuators)):
        return res, None
    chk = check_configuration(scene, target, res.actuators, check_tip=False)
    over = [name for name, _ in chk.violations if name.startswith("force")]
    res.actuator_forces, res.force_margin = chk.actuator_forces, chk.force_margin
    if not over or chk.actuator_forces is None or scene.loads is None:
        return res, None
    worst = float(np.abs(chk.actuator_forces).max())
    limit = scene.loads.actuator_force_max
    return None, (res.actuators, f"{over[0][len('force of ') :]} (|f| = {worst:.6g} > {limit:.6g})")


#: The proofs of step 1, in the order they are tried: ``(name, proof)``; the name is
#: ``diagnostics["proof"]`` of a result it answered (and a map's ``proof`` column).
PROOFS = (
    ("max_reach", reach_refusal),
    ("stroke_reach", stroke_reach_refusal),
    ("end_plate", target_blocked),
    ("stroke_hole", stroke_hole_refusal),
    ("enclosure", enclosure_proof),
)


def _proof(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is unreachable, proved without a search (step 1), or None.

    No kernel (``vgt.kernels``) and no solver is imported before a proof answers, except
    the obstacles' distances (``vgt.kernels.distance``) for ``end_plate`` and ``enclosure``.
    """
    got = _named_proof(scene, target)
    return None if got is None else got[1]


def _named_proof(scene: Scene, target: np.ndarray) -> tuple[str, str] | None:
    """``(name, why)`` of the first proof of :data:`PROOFS` that answers, or None."""
    for name, proof in PROOFS:
        why = proof(scene, target)
        if why is not None:
            return name, why
    return None


def _proved(
    scene: Scene, target: np.ndarray, start: np.ndarray, proof: tuple[str, str], t0: float
) -> PhysicalPlanResult:
    """The start configuration, ``"unreachable"`` by ``proof`` (its name and why), no solve run.

    Checked from scratch
    (:func:`~vgt.planning.physical.check.check_configuration`), tip not counted.
    """
    loading = time.perf_counter()  # the check's one-time loading (as a search's, not solve time)
    from .check import KERNELS, check_configuration

    _load_kernels(KERNELS)
    t0 += time.perf_counter() - loading
    try:
        chk = check_configuration(scene, target, start, check_tip=False)
    except AssemblyError as err:
        chk, solver_message = None, f"{NOT_SOLVED}; the start does not assemble: {err}"
    else:
        solver_message = NOT_SOLVED
    n_members = len(member_table(scene.n_modules, scene.module.joint_offset > 0).label)
    diagnostics = {
        "planner": "proof",
        "proof": proof[0],
        "fallback": False,
        "strategy": "proof",
        "solver_status": 0,
        "solver_message": solver_message,
        "attempts": [],
        "n_solves": 0,
        "evaluations": 0,
        "n_constraints": len(scene.obstacles) * n_members + 3,
        "phase": "reach",
        "screen_rounds": 0,
        "kkt": None,
    }
    return result_from_check(
        target,
        f"The target is not reachable: {proof[1]}",
        chk,
        scene.n_modules,
        actuators=start,
        iterations=0,
        diagnostics=diagnostics,
        termination="not_solved",
        verdict="unreachable",
        solve_time=time.perf_counter() - t0,
    )
