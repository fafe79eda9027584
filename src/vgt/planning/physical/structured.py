"""What ``vgt.plan(scene, target)`` runs: proofs, then the structured SQP or SLSQP.

Same problem, statuses, messages and guarantees as
:func:`~vgt.planning.physical.planner.plan_physical` (today's SLSQP planner,
kept as the reference and as ``solver="slsqp"``). The structured solver is
:func:`~vgt.planning.physical.structured_sqp.sqp_solve`: exact tip, normal and
clearance Hessians, O(n) derivatives from the chain's structure
(:mod:`~vgt.planning.physical.chain_model`), bounding-sphere screening of the
member x obstacle pairs, one convex QP per iteration.

Strategy:

1. Proofs first, the message saying which: a target beyond the maximum reach
   (:func:`~vgt.planning.physical.bounds.reach_refusal`); deeper inside an
   obstacle than the end plate allows
   (:func:`~vgt.planning.physical.bounds.target_blocked`); enclosed by
   obstacles the truss cannot pass
   (:func:`~vgt.planning.physical.enclosure.enclosure_proof`). All
   ``"unreachable"``, the start configuration reported (checked by the numpy
   :func:`~vgt.planning.physical.check.check_reference`), no solve. The proofs
   and that check are numpy only: the search below, in
   :mod:`~vgt.planning.physical.structured_search`, is imported after them,
   so a proved answer takes about a millisecond even in a new process, where
   loading the compiled kernels (numba) alone takes 0.2-0.5 s.
2. ``solver="auto"`` (default) and ``"structured"``: the structured SQP at
   every chain length (3 to 5 below); ``"slsqp"``: today's SLSQP planner after
   the proofs.
3. First ``exact`` (secondary objective, tip equality) straight from the
   start configuration, the objective's own centre: most targets need nothing
   else, in about half the iterations of a reach solve followed by an exact
   one, and often at a better local optimum (reach's end is not chosen for the
   secondary objective). Its first trust box scales as ``1/n``; it gives up as
   soon as the box must shrink below :data:`DIRECT_MIN_RADIUS` (the tip
   equality and a clearance at odds: the chain on the wrong side of an
   obstacle), and stops after :data:`DIRECT_MAX_ITER` iterations with its best
   feasible iterate. Then, from each start (the rod
   warm start when every obstacle is a sphere,
   the start configuration, mid-stroke, seeded random ones): ``reach``
   (tip to the target, everything else a constraint) until the tip is within
   ``reach_tol``, then ``exact`` (secondary objective, tip equality), a
   Gauss-Newton polish of the tip, and the from-scratch check
   (:func:`~vgt.planning.physical.check.check_configuration`). The first
   configuration that passes it is the plan. Then one more start, the obstacle
   homotopy: reach solves with the obstacles grown from nothing
   (:data:`HOMOTOPY_SCALES`), each from where the last ended, so the truss is
   pushed around them instead of starting inside one.
4. Three feasible reach solves, not pressed against an obstacle, that end
   equally far from the target say ``"unreachable"`` (a local search, not a
   proof; the message says so).
5. Otherwise (option ``reference``, on by default) the SLSQP planner runs with
   its own strategies, and its answer is returned (checked the same way);
   ``diagnostics["planner"]`` says which planner answered and
   ``diagnostics["fallback"]`` whether this was a fallback.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..._checks import check_array
from ...errors import AssemblyError, InputError
from ...scene import Scene
from ...truss import member_table
from .bounds import reach_refusal, target_blocked
from .check import check_reference
from .enclosure import enclosure_proof
from .planner import DEFAULT_OPTIONS, plan_physical
from .result import PhysicalPlanResult, result_from_check
from .solve import single_blas_thread

__all__ = ["SOLVERS", "STRUCTURED_OPTIONS", "plan_structured"]

#: Options of :func:`plan_structured` and their defaults.
STRUCTURED_OPTIONS: dict[str, Any] = {
    "max_iter": 40,
    "n_starts": 4,
    "seed": 0,
    "margin": None,
    "reach_tol": None,
    "start": None,
    "time_limit": 30.0,
    "warm_start": True,
    "kkt_tol": 1e-7,
    "screen_slack": 0.5,
    "reference": True,
    "solver": "auto",
}


SOLVERS = ("auto", "structured", "slsqp")

#: Solver message of a result proved without a solve.
NOT_SOLVED = "not solved: the target is proved unreachable"


def _check_options(options: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(k for k in options if k not in STRUCTURED_OPTIONS and k not in DEFAULT_OPTIONS)
    if unknown:
        slsqp = [k for k in DEFAULT_OPTIONS if k not in STRUCTURED_OPTIONS]
        known = list(STRUCTURED_OPTIONS) + slsqp
        raise InputError(
            unknown[0], options[unknown[0]], f"unknown option (known: {', '.join(known)})"
        )
    slsqp_only = sorted(set(options) - set(STRUCTURED_OPTIONS))
    if slsqp_only and options.get("solver") == "structured":
        raise InputError(
            slsqp_only[0], options[slsqp_only[0]], 'is an option of solver "slsqp" only'
        )
    opts = {**STRUCTURED_OPTIONS, **{k: v for k, v in options.items() if k in STRUCTURED_OPTIONS}}
    opts["slsqp"] = {k: options[k] for k in options if k in DEFAULT_OPTIONS}
    if slsqp_only:
        opts["solver"] = "slsqp"
    for key in ("max_iter", "n_starts"):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise InputError(key, v, "expected an integer >= 1")
    for key in ("warm_start", "reference"):
        if not isinstance(opts[key], bool):
            raise InputError(key, opts[key], "expected True or False")
    if opts["solver"] not in SOLVERS:
        raise InputError("solver", opts["solver"], f"expected one of {', '.join(SOLVERS)}")
    for key in ("kkt_tol", "screen_slack", "time_limit"):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
            raise InputError(key, v, "expected a number >= 0")
    return opts


def plan_structured(scene: Scene, target, **options) -> PhysicalPlanResult:
    """Plan a physically valid configuration whose tip reaches ``target``.

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
        Requested tip position, world frame (scene length unit).
    **options
        ``max_iter`` (40 SQP iterations per solve), ``n_starts`` (4),
        ``seed`` (0), ``margin`` (extra clearance asked of the solver,
        default ``1e-6 * batten``), ``reach_tol`` (default ``1e-4 *
        batten``), ``start`` (actuators (n, 3)), ``time_limit`` (30 s),
        ``warm_start`` (True: rod warm start for sphere scenes), ``kkt_tol``
        (1e-7, scaled units), ``screen_slack`` (0.5: pairs farther than
        ``required + screen_slack * batten`` from contact are not measured by
        the solver; the final check measures all), ``reference`` (True: fall
        back to the SLSQP planner when this one finds no plan and no proof),
        ``solver`` (``"auto"`` or ``"structured"``: the structured SQP;
        ``"slsqp"``: the SLSQP planner after the proofs).

    Returns
    -------
    PhysicalPlanResult
        As :func:`~vgt.planning.physical.plan_default`; ``diagnostics`` adds
        ``"planner"`` (``"proof"``, ``"structured"`` or ``"slsqp"``) and, for
        a proof and SLSQP, ``"fallback"`` (True when the structured search had
        found nothing).
    """
    t0 = time.perf_counter()
    opts = _check_options(options)
    target = check_array(target, "target", (3,))
    if target.shape != (3,):
        raise InputError("target", f"array of shape {target.shape}", "expected shape (3,)")
    g = scene.module
    start = scene.start_actuators if opts["start"] is None else opts["start"]
    start = check_array(start, "start", (3,))
    if start.shape != (scene.n_modules, 3):
        raise InputError("start", f"array of shape {start.shape}", "expected shape (n, 3)")
    start = np.clip(start, g.actuator_min, g.actuator_max)
    proof = _proof(scene, target)
    if proof is not None:
        return _proved(scene, target, start, proof, t0)
    res = None
    if opts["solver"] != "slsqp":
        from .structured_search import search  # the compiled model: numba loads here

        with single_blas_thread():
            res = search(scene, target, start, opts, t0)
    if res is None:
        rest = dict(opts["slsqp"])
        rest["time_limit"] = max(0.0, opts["time_limit"] - (time.perf_counter() - t0))
        res = plan_physical(scene, target, **rest)
        res.diagnostics["planner"] = "slsqp"
        res.diagnostics["fallback"] = opts["solver"] != "slsqp"
        res.solve_time = time.perf_counter() - t0
    return res


def _proof(scene: Scene, target: np.ndarray) -> str | None:
    """Why ``target`` is unreachable, proved without a search (step 1), or None.

    Numpy only: no compiled code is loaded before a proof answers.
    """
    return (
        reach_refusal(scene, target)
        or target_blocked(scene, target)
        or enclosure_proof(scene, target)
    )


def _proved(
    scene: Scene, target: np.ndarray, start: np.ndarray, proof: str, t0: float
) -> PhysicalPlanResult:
    """The start configuration, ``"unreachable"`` by ``proof``, no solve run.

    Checked from scratch by the numpy check
    (:func:`~vgt.planning.physical.check.check_reference`), tip not counted.
    """
    try:
        chk = check_reference(scene, target, start, check_tip=False)
    except AssemblyError as err:
        chk, solver_message = None, f"{NOT_SOLVED}; the start does not assemble: {err}"
    else:
        solver_message = NOT_SOLVED
    n_members = len(member_table(scene.n_modules, scene.module.joint_offset > 0).label)
    diagnostics = {
        "planner": "proof",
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
        "unreachable",
        target,
        f"The target is not reachable: {proof}",
        chk,
        scene.n_modules,
        actuators=start,
        iterations=0,
        diagnostics=diagnostics,
        termination="not_solved",
        verdict="unreachable",
        solve_time=time.perf_counter() - t0,
    )
