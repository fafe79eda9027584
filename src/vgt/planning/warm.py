"""Take the planners' paths once, up front (their kernels are compiled at install).

The top of the planning layer: it plans through ``vgt.planning.api.plan`` (what
:func:`vgt.plan` calls) and calls the compiled kernels by their public names, and
nothing else in :mod:`vgt.planning` imports it. The map engine (:mod:`vgt.maps`) runs it in
the client and on every worker.
"""

from __future__ import annotations

import time

__all__ = ["warm_up"]


def warm_up() -> float:
    """One small physical plan and each of its fallback paths once, before the timed work.

    Every planner kernel is Cython (``vgt.kernels``, compiled when the package
    is installed), so nothing is compiled here: the call loads the modules and
    QP solvers a plan's paths import, and touches each path once, so the first
    timed plan (or a map worker's first plan) pays none of that.

    Returns
    -------
    float
        Seconds taken.
    """
    import numpy as np

    from ..obstacles import Box, Capsule, Sphere
    from ..scene import Scene, paper_example
    from .api import plan

    t0 = time.perf_counter()
    paper = paper_example()
    # a sphere on the straight path (contact: every term of the SQP), the other shapes near it
    obstacles = (
        Sphere(np.array([800.0, 0.0, 0.0]), 120.0),
        Capsule(np.array([1200.0, 400.0, -300.0]), np.array([1200.0, 400.0, 300.0]), 40.0),
        Box(np.array([1600.0, -450.0, 0.0]), np.array([60.0, 60.0, 60.0])),
    )
    scene = Scene(paper.module, paper.n_modules, obstacles=obstacles)
    target = np.array([2300.0, 100.0, 100.0])
    plan(scene, target)
    _compile_fallbacks(scene, target)
    return time.perf_counter() - t0


def _compile_fallbacks(scene, target) -> None:
    """The paths a plan takes only off its fast path, each once on ``scene``.

    Where a trial's Newton misses the assembly branch, the structured SQP's
    line search runs step by step (``vgt.kernels.sqp_terms.trial_point``,
    ``vgt.kernels.sqp_terms.tip_correction``) and the numpy forward
    kinematics solves the pose (``vgt.kernels.chain_point.pose_values``).
    Chains of more than ``SMALL_QP / 3`` modules assemble their QP for PIQP
    (``vgt.kernels.sqp_terms.trust_box``,
    ``vgt.kernels.sqp_terms.elastic_qp``); where the dual active-set
    solve fails in ``vgt.kernels.sqp_terms.dense_step``, the QP is
    assembled alone (``vgt.kernels.sqp_terms.dense_qp``), solved by
    ``vgt.kernels.dual_qp.solve_qp`` called from Python, and the step's
    terms are taken alone (``vgt.kernels.sqp_terms.step_terms``).
    The tip polish, where an actuator is on a bound, takes its held-actuator
    step (part of ``vgt.kernels.polish.polish_tip``).
    Chains of :data:`~vgt.planning.physical.structured_sqp.LIFTED_MIN_MODULES`
    modules or more take the lifted QP (``vgt.kernels.lifted``, then
    ``vgt.kernels.riccati``, Cython, compiled at install): two of its
    iterations on this short chain.
    """
    import numpy as np

    from ..kernels import dual_qp, sqp_terms
    from .physical.compiled_model import CompiledChainModel
    from .physical.structured_sqp import StructuredProblem, sqp_solve

    g = scene.module
    start = np.clip(scene.start_actuators, g.actuator_min, g.actuator_max).ravel()
    prob = StructuredProblem(scene, target, start, 0.0, 0.5 * g.batten)
    y = prob.to_y(prob.evaluate(start).x)
    trial, _, _ = prob.trial(y, np.full_like(y, 1e-3), 1.0, np.zeros(0), "exact", prob.target)
    prob.tip_correction(trial, prob.target)
    # the long-chain QP's assembly and the dense QP's own solve from Python, on a small
    # problem: one tip row, one clearance row
    nv = len(y)
    h, grad, y_mid, radius = np.eye(nv), np.ones(nv), np.full(nv, 0.5), 0.1
    penalty = sqp_terms.ELASTIC_PENALTY
    j_eq, c_eq, j_in, c_in = np.ones((1, nv)), np.zeros(1), np.ones((1, nv)), np.zeros(1)
    lo, hi = sqp_terms.trust_box(y_mid, radius)
    sqp_terms.elastic_qp(h, grad, j_eq, c_eq, j_in, c_in, lo, hi, penalty, False)
    G, a, ct, b = sqp_terms.dense_qp(h, grad, j_eq, c_eq, j_in, c_in, y_mid, radius, penalty)
    dual_qp.solve_qp(G, a, ct, b, len(c_eq))
    d, lam = np.zeros(nv), np.zeros(1)
    sqp_terms.step_terms(grad, d, j_eq, lam, j_in, lam, c_eq, c_in, y_mid, 0.0)
    if isinstance(prob.model, CompiledChainModel):  # (every obstacle of the scene has a kernel)
        prob.model.evaluate_numpy_pose(start, prob.required, prob.slack)
    if prob.fused:
        prob.lifted = True
        sqp_solve(prob, prob.start, "exact", max_iter=2, kkt_tol=1e-7)
