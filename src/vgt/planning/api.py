"""``vgt.plan``: build the problem for a scene and a target, solve it, check the answer.

For ``method="paper"`` the scene's rod model becomes problem (17)
(:class:`PaperProblem`), solved by the paper's Algorithm 1
(:func:`solve_paper_sqp`, or ``solver="fast"`` for the structured solver);
the planned nodes then go through the chain's inverse kinematics and every
actuator is checked against its stroke. A plan whose nodes no module reaches,
or whose actuators leave the stroke, is returned with status
``"unreachable"`` or ``"stroke_violation"``, never as a success.
"""

from __future__ import annotations

import functools
from types import ModuleType
from typing import Any

import numpy as np

from .. import kernels
from ..errors import AssemblyError, InputError, UnreachableError
from ..loads import FORCE_TOL, actuator_forces, force_margin
from ..module import stroke_margin
from ..module.inverse_kinematics import unreachable_reason
from ..scene import Scene
from ._options import check_target
from .options import DefaultOptions, PaperOptions, method_options
from .paper.scene_problem import paper_problem, scene_problem
from .result import FEASIBILITY_TOL, PlanResult, Termination, Verdict

__all__ = ["METHODS", "actuator_verdicts", "attach_actuators", "paper_problem", "plan"]

METHODS = ("default", "paper")
STROKE_TOL = 1e-6  # as FEASIBILITY_TOL: rods at their bound leave actuators ~1e-9 past the stroke


def attach_actuators(result: PlanResult, scene: Scene) -> PlanResult:
    """Fill ``result.actuators`` from the chain's inverse kinematics; judge a converged answer.

    The check of the paper method, on an answer the solver says converged
    (a run that did not converge keeps ``verdict`` None: its last iterate is
    not an answer): ``"infeasible"`` (a constraint of problem (17) violated by
    more than ``FEASIBILITY_TOL``), ``"unreachable"`` (a module cannot reach
    its planned node), ``"stroke_violation"`` (an actuator outside
    ``[actuator_min, actuator_max]``), ``"force_violation"`` (with ``[loads]
    actuator_force_max``: an actuator overloaded under the scene's load) or
    ``"ok"``, with a message naming the module and actuator. With ``[loads]``
    the actuator forces and the force margin are filled in. Records
    ``stroke_margin`` (smallest distance to a stroke end, negative outside) in
    ``result.diagnostics`` whenever the nodes are reachable.
    """
    geom = scene.module
    judge = result.termination is Termination.CONVERGED and result.verdict is None
    if judge and not result.max_violation <= FEASIBILITY_TOL:
        result.judge(
            Verdict.INFEASIBLE,
            f"The solver stopped with a constraint violated by {result.max_violation:.3g} "
            f"(> {FEASIBILITY_TOL:g}). {result.message}",
        )
        judge = False
    try:
        act, (worst_margin, i, k) = _actuators_and_worst_margin(geom, result.nodes)
    except UnreachableError as err:
        if judge:
            result.judge(Verdict.UNREACHABLE, f"The planned nodes are not reachable: {err}")
        return result
    result.actuators = act
    result.diagnostics["stroke_margin"] = worst_margin
    if not judge:
        return result
    overload = _forces(result, scene, act)
    if worst_margin < -STROKE_TOL:
        result.judge(
            Verdict.STROKE_VIOLATION,
            f"Module {i + 1} actuator l{k + 1} = {act[i, k]:.6g} is outside the stroke "
            f"[{geom.actuator_min:.6g}, {geom.actuator_max:.6g}] by {-worst_margin:.3g}.",
        )
    elif overload is not None:
        result.judge(Verdict.FORCE_VIOLATION, overload)
    else:
        result.judge(Verdict.OK)
    return result


def _forces(result: PlanResult, scene: Scene, act: np.ndarray) -> str | None:
    """With ``[loads]``: fill the result's actuator forces and force margin.

    Returns the message of an overloaded actuator (beyond
    :data:`vgt.loads.FORCE_TOL` times ``actuator_force_max``), or None.
    """
    loads = scene.loads
    if loads is None:
        return None
    try:
        forces = actuator_forces(scene, act)
    except AssemblyError:  # reachable nodes whose lengths leave what can be assembled
        return None
    result.actuator_forces = forces
    if loads.actuator_force_max is None:
        return None
    margin, worst = force_margin(scene, forces)
    result.force_margin = margin
    if margin >= -FORCE_TOL * loads.actuator_force_max:
        return None
    i, k = divmod(worst, 3)
    return (
        f"Under the load module {i + 1} actuator l{k + 1} carries {forces[i, k]:.6g} "
        f"(tension positive), beyond actuator_force_max {loads.actuator_force_max:.6g}."
    )


def _actuators_and_worst_margin(geom, nodes: np.ndarray):
    """Chain ik of one chain (n, 3), and its smallest stroke margin with its (module, actuator).

    One call of the kernel ``vgt.kernels.paper.chain_ik_stroke`` (numpy's
    per-call overhead would dominate for a few modules).

    Raises
    ------
    UnreachableError
        Naming the first module whose top centre is not reachable.
    """
    act = np.empty((nodes.shape[0], 3))
    code, module, tx, ty, tz, worst, i, k = kernels.paper.chain_ik_stroke(
        geom.packed,
        np.ascontiguousarray(nodes, dtype=float),
        geom.actuator_min,
        geom.actuator_max,
        act,
    )
    if code:
        raise UnreachableError(module, np.array([tx, ty, tz]), unreachable_reason(code))
    return act, (worst, i, k)


@functools.cache
def _fast_solver() -> ModuleType:
    """:mod:`vgt.planning.paper.fast`, imported on first use (it loads scipy) and cached."""
    from .paper import fast

    return fast


def actuator_verdicts(scene: Scene, nodes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised inverse kinematics and stroke check of many planned chains.

    Parameters
    ----------
    scene : Scene
    nodes : array, shape (k, n, 3)

    Returns
    -------
    actuators : array, shape (k, n, 3)
        NaN for a chain some module cannot reach.
    margin : array, shape (k,)
        Smallest distance of an actuator to a stroke end (negative outside).
    verdict : array of str, shape (k,)
        ``"ok"``, ``"unreachable"`` or ``"stroke_violation"``.
    """
    from ..chain import local_tops
    from ..module import actuator_lengths, inverse_angles, middle_nodes

    geom = scene.module
    theta, code = inverse_angles(geom, local_tops(np.asarray(nodes, dtype=float)))
    act = actuator_lengths(middle_nodes(geom, theta))
    margin = np.min(stroke_margin(geom, act), axis=(-2, -1))
    reach = ~np.any(code != 0, axis=-1)
    verdict = np.where(
        ~reach, "unreachable", np.where(margin < -STROKE_TOL, "stroke_violation", "ok")
    )
    return act, np.where(reach, margin, np.nan), verdict


def plan(
    scene: Scene,
    target,
    method: str = "default",
    options: DefaultOptions | PaperOptions | None = None,
    **legacy_options: Any,
) -> PlanResult:
    """Plan a final configuration whose tip reaches ``target`` (see :func:`vgt.plan`).

    Parameters
    ----------
    scene : Scene
    target : array_like, shape (3,)
    method : {"default", "paper"}
    options : DefaultOptions or PaperOptions, optional
        The method's options object.
    **legacy_options
        Fields of the method's options object, by keyword (they override
        ``options``' fields).

    Raises
    ------
    InputError
        For an unknown method, a bad target, an option the method's options
        do not have, an option of another solver, or a bad option value.
    """
    if method not in METHODS:
        raise InputError("method", method, f"expected one of {', '.join(METHODS)}")
    opts = method_options(method, options, legacy_options)
    target = check_target(target)
    if isinstance(opts, DefaultOptions):
        from .physical.structured import solve_default

        return solve_default(scene, target, opts)
    problem = scene_problem(scene, target, opts.problem_overrides)
    if opts.solver == "sqp":
        from .paper.sqp import solve_paper_sqp

        result = solve_paper_sqp(problem, **opts.solver_kwargs)
    else:
        result = _fast_solver().solve_paper_fast(problem, **opts.solver_kwargs)
    return attach_actuators(result, scene)
