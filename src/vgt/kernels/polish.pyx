# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The tip polish after an exact solve of the structured planner, in one kernel call.

Imports nothing from ``vgt`` (the bottom layer, below the core).

:func:`polish_tip` runs the Gauss-Newton iterations on ``tip(x) = target``
of ``vgt.planning.physical.structured_search._reference_polish_tip`` (its numpy
reference): minimum-norm steps in scaled actuators, the actuators at a bound
that a step would push out held, each step clipped to the stroke, stopping
when the tip is within the tolerance or a step is longer than a polish
(:data:`POLISH_STEP_LIMIT` of the stroke). Each evaluation is
``vgt.kernels.chain_point.point_values`` (no pairs measured) from the
last pose's angles; where its Newton fails the kernel stops and says so, and
the caller goes on from there with the numpy forward kinematics. The
least-squares steps are ``vgt.kernels.sqp_terms``' minimum-norm solve (LAPACK
``dgelsd``).

Shapes: ``n`` modules, ``3n`` actuators; lengths in the geometry's unit.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, sqrt

from .chain_point cimport point_values, tip_jacobian
from .sqp_terms cimport _free_lstsq, _min_norm_lstsq

#: :func:`polish_tip` outcomes.
POLISH_DONE = 0  # tolerance met, a step too long, or every iteration taken
POLISH_NEWTON_FAILED = 1  # the chain at the returned x needs the numpy forward kinematics

#: Largest step (fraction of the stroke, any actuator) a polish takes: a longer one
#: means the point is not near the target, and it is kept as it is.
POLISH_STEP_LIMIT = 0.05
cdef double _STEP_LIMIT = POLISH_STEP_LIMIT


cpdef object tip_step(tuple values, tuple model, const double[::1] target,
                      const double[::1] lower, const double[::1] upper, double width,
                      double length):
    """The minimum-norm scaled step (3n,) on the tip error ``r = target - tip`` at a point.

    ``values`` is the point's values tuple and ``model`` its model tuple
    (``vgt.kernels.chain_point``), ``target`` (3,), ``lower``, ``upper`` (3n,)
    the stroke, ``width`` its width and ``length`` the length scale of the
    step. With every actuator strictly inside the stroke: ``-lstsq(J w / L,
    (tip - target) / L)`` (the line search's second-order correction,
    ``sqp_terms.tip_correction``, to the last bit); else the actuators at a
    bound whose step ``J^T r`` points out of the stroke are held (step 0) and
    the others take ``lstsq(J[:, free] w, r)``.
    """
    cdef const double[::1] x = values[0]
    cdef const double[::1] tip = values[6]
    cdef Py_ssize_t nv = x.shape[0], i, c
    jac_a = tip_jacobian(values, model)
    cdef double[:, ::1] jac = jac_a
    cdef bint inside = True
    cdef double sc, g
    cdef double[::1] r = np.empty(3)  # the right-hand side of either least-squares problem
    for i in range(nv):
        if not (x[i] > lower[i] and x[i] < upper[i]):
            inside = False
    dy_a = np.zeros(nv)
    cdef double[::1] dy = dy_a
    if inside:
        sc = width / length
        for i in range(3):
            for c in range(nv):
                jac[i, c] = jac[i, c] * sc
        for i in range(3):
            r[i] = (tip[i] - target[i]) / length
        _min_norm_lstsq(jac, False, r, &dy[0])
        for c in range(nv):
            dy[c] = -dy[c]
        return dy_a
    for i in range(3):
        r[i] = target[i] - tip[i]
    free_a = np.empty(nv, dtype=np.uint8)
    cdef unsigned char[::1] free = free_a
    cdef Py_ssize_t count = 0
    cdef bint held
    for c in range(nv):
        g = jac[0, c] * r[0] + jac[1, c] * r[1] + jac[2, c] * r[2]
        held = (x[c] <= lower[c] and g < 0) or (x[c] >= upper[c] and g > 0)
        free[c] = not held
        count += not held
    if count == 0:
        return dy_a
    _free_lstsq(jac, free, count, width, r, dy)
    return dy_a


def polish_tip(tuple values, tuple model, const double[::1] target, tuple bounds, double tol,
               Py_ssize_t iters, theta0, bint symmetric, double rho):
    """Gauss-Newton on ``tip(x) = target`` from a point (module docstring), in one call.

    Parameters
    ----------
    values : tuple
        The values tuple of the first point (``vgt.kernels.chain_point``).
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
        Newton start of the first evaluation (as ``point_values`` takes them:
        angles (n, 3), or the symmetric start).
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
    lower_o, upper_o, width_o, length_o = bounds
    cdef const double[::1] lower = lower_o
    cdef const double[::1] upper = upper_o
    cdef double width = width_o, length = length_o
    x_a = np.array(values[0], dtype=np.float64, copy=True)
    cdef double[::1] x = x_a
    cdef Py_ssize_t nv = x.shape[0], k, i
    cdef tuple v = values
    theta = theta0
    cdef Py_ssize_t evaluations = 0
    cdef const double[::1] tip
    cdef double[::1] step
    cdef double[::1] xn
    cdef double r0, r1, r2, big, s
    for k in range(iters):
        if k > 0:
            ok, _, v = point_values(x_a, theta, symmetric and evaluations == 0, model,
                                     -INFINITY, rho)
            if not ok:
                return POLISH_NEWTON_FAILED, x_a, k, evaluations, theta
            evaluations += 1
            theta = v[1]
        tip = v[6]
        r0 = target[0] - tip[0]
        r1 = target[1] - tip[1]
        r2 = target[2] - tip[2]
        if sqrt(r0 * r0 + r1 * r1 + r2 * r2) <= tol:
            return POLISH_DONE, x_a, k, evaluations, theta
        step = tip_step(v, model, target, lower, upper, width, length)
        big = 0.0
        for i in range(nv):
            step[i] = width * step[i]
            if fabs(step[i]) > big:
                big = fabs(step[i])
        if big > _STEP_LIMIT * width:
            return POLISH_DONE, x_a, k, evaluations, theta
        xn_a = np.empty(nv)  # a fresh x: the last point's values tuple holds the previous one
        xn = xn_a
        for i in range(nv):  # np.minimum(np.maximum(x + step, lower), upper): NaN stays NaN
            s = x[i] + step[i]
            if s == s:
                s = s if s >= lower[i] else lower[i]
                s = s if s <= upper[i] else upper[i]
            xn[i] = s
        x_a = xn_a
        x = xn
    return POLISH_DONE, x_a, iters, evaluations, theta
