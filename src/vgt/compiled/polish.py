"""The tip polish after an exact solve of the structured planner, in one kernel call.

:func:`polish_tip` runs the Gauss-Newton iterations on ``tip(x) = target``
of ``vgt.planning.physical.structured_search._reference_polish_tip`` (its numpy
reference): minimum-norm steps in scaled actuators, the actuators at a bound
that a step would push out held, each step clipped to the stroke, stopping
when the tip is within the tolerance or a step is longer than a polish
(:data:`POLISH_STEP_LIMIT` of the stroke). Each evaluation is
:func:`~vgt.compiled.chain_point.point_values` (no pairs measured) from the
last pose's angles; where its Newton fails the kernel stops and says so, and
the caller goes on from there with the numpy forward kinematics.

Shapes: ``n`` modules, ``3n`` actuators; lengths in the geometry's unit.
"""

from __future__ import annotations

import numpy as np

from ._numba import jit
from .chain_point import point_values, tip_jacobian
from .sqp_terms import min_norm_lstsq

__all__ = ["POLISH_DONE", "POLISH_NEWTON_FAILED", "POLISH_STEP_LIMIT", "polish_tip", "tip_step"]

#: :func:`polish_tip` outcomes.
POLISH_DONE = 0  # tolerance met, a step too long, or every iteration taken
POLISH_NEWTON_FAILED = 1  # the chain at the returned x needs the numpy forward kinematics

#: Largest step (fraction of the stroke, any actuator) a polish takes: a longer one
#: means the point is not near the target, and it is kept as it is.
POLISH_STEP_LIMIT = 0.05


@jit
def tip_step(values, model, target, lower, upper, width, length):
    """The minimum-norm scaled step (3n,) on the tip error ``r = target - tip`` at a point.

    ``values`` is the point's values tuple (:mod:`vgt.compiled.chain_point`).
    With every actuator strictly inside the stroke: ``-lstsq(J w / L, (tip -
    target) / L)`` (the line search's second-order correction,
    :func:`~vgt.compiled.sqp_terms.tip_correction`, to the last bit); else the
    actuators at a bound whose step ``J^T r`` points out of the stroke are held
    (step 0) and the others take ``lstsq(J[:, free] w, r)``.
    """
    x, tip = values[0], values[6]
    nv = x.shape[0]
    jac = tip_jacobian(values, model)
    inside = True
    for i in range(nv):
        if not (x[i] > lower[i] and x[i] < upper[i]):
            inside = False
    if inside:
        sc = width / length
        for i in range(3):
            for c in range(nv):
                jac[i, c] = jac[i, c] * sc
        res = np.empty(3)
        for i in range(3):
            res[i] = (tip[i] - target[i]) / length
        return -min_norm_lstsq(jac, res)
    r = np.empty(3)
    for i in range(3):
        r[i] = target[i] - tip[i]
    free = np.empty(nv, dtype=np.bool_)
    count = 0
    for c in range(nv):
        g = jac[0, c] * r[0] + jac[1, c] * r[1] + jac[2, c] * r[2]
        held = (x[c] <= lower[c] and g < 0) or (x[c] >= upper[c] and g > 0)
        free[c] = not held
        count += not held
    dy = np.zeros(nv)
    if count == 0:
        return dy
    sub = np.empty((3, count))
    k = 0
    for c in range(nv):
        if free[c]:
            for i in range(3):
                sub[i, k] = jac[i, c] * width
            k += 1
    z = min_norm_lstsq(sub, r)
    k = 0
    for c in range(nv):
        if free[c]:
            dy[c] = z[k]
            k += 1
    return dy


@jit
def polish_tip(values, model, target, bounds, tol, iters, theta0, symmetric, rho):
    """Gauss-Newton on ``tip(x) = target`` from a point (module docstring), in one call.

    Parameters
    ----------
    values : tuple
        The values tuple of the first point (:mod:`vgt.compiled.chain_point`).
    model : tuple
        The model tuple.
    target : array, shape (3,)
    bounds : tuple
        ``(lower (3n,), upper (3n,), width, length)``: the stroke, its width
        and the length scale of the step (the batten).
    tol : float
        Tip error (length unit) at which the polish stops.
    iters : int
        Steps at most.
    theta0, symmetric
        Newton start of the first evaluation (as :func:`point_values` takes them).
    rho : float
        Member radius (no pair is measured).

    Returns
    -------
    outcome : int
        :data:`POLISH_DONE` or :data:`POLISH_NEWTON_FAILED` (at the returned ``x``).
    x : array, shape (3n,)
        The polished actuators (where the Newton failed: the point to evaluate next).
    steps : int
        Iterations started (the caller's next one, after a failed Newton).
    evaluations : int
        Points evaluated (successfully).
    theta : array, shape (n, 3)
        Angles of the last evaluated point (``theta0`` if none).
    """
    lower, upper, width, length = bounds
    x = values[0].copy()
    v = values
    theta = theta0
    evaluations = 0
    for k in range(iters):
        if k > 0:
            ok, _, v = point_values(x, theta, symmetric and evaluations == 0, model, -np.inf, rho)
            if not ok:
                return POLISH_NEWTON_FAILED, x, k, evaluations, theta
            evaluations += 1
            theta = v[1]
        tip = v[6]
        r = np.empty(3)
        for i in range(3):
            r[i] = target[i] - tip[i]
        if np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) <= tol:
            return POLISH_DONE, x, k, evaluations, theta
        step = width * tip_step(v, model, target, lower, upper, width, length)
        if np.abs(step).max() > POLISH_STEP_LIMIT * width:
            return POLISH_DONE, x, k, evaluations, theta
        x = np.minimum(np.maximum(x + step, lower), upper)
    return POLISH_DONE, x, iters, evaluations, theta
