# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The chain model's passes over one configuration: values, rates, second derivatives.

Imports nothing from ``vgt`` (the bottom layer, below the core).

Each is one kernel call of
``vgt.planning.physical.compiled_model.CompiledChainModel`` (whose numpy
reference is the tests' ``ChainModel``, tests/support/chain_model_oracle.py):

- :func:`point_values`: forward kinematics and every joint (the cores of
  ``vgt.kernels.kinematics``), the modules' chords, and the member x obstacle
  pairs within reach, measured (``vgt.kernels.clearance.screen_pairs``): all
  a line-search trial needs (``ChainModel.evaluate(..., derivatives=False)``);
  :func:`pose_values` is its second half, for a pose the numpy fallback solved;
- :func:`point_rates`: every module's pose derivatives, the world frame
  rates, the tip and normal Jacobians and the clearance rows
  (``vgt.kernels.chain_terms``): what ``ChainModel.complete`` adds;
  :func:`tip_jacobian` is its tip row alone;
- :func:`point_second`: the modules' exact second derivatives
  (``CompiledChainModel.local_second``), as views of one array (the structured
  SQP's cache of them, read by :func:`second_views`).

The kernels only chain those cores, in the order the separate calls took, so
they compute the same numbers as those calls.

Three tuples carry a point and its model between the kernels (and the
fused SQP kernels of ``sqp_terms``), in this order:

- *values* (:data:`VALUES`): ``x (3n,), theta (n, 3), nodes (n, 3),
  parent (n, 3, 3), points (J, 3), chords (n, 3), tip (3,), normal (3,),
  pairs int64 (r, 2), clearance (r,), ga (r, 3), gb (r, 3)``;
- *rates* (:data:`RATES`): ``dtop (n, 3, 3), omega_local (n, 3, 3),
  dg (n, 3, 3, 3), dh (n, 3, 3, 3), w_pos (n, 3, 3), w_rot (n, 3, 3),
  tip_jacobian (3, 3n), omega (3, 3n), normal_jacobian (3, 3n),
  clearance_jacobian (r, 3n)``;
- *model* (:data:`MODEL`): ``p (PARAM_SIZE,), members int64 (m, 2),
  member_module int64 (m,), kinds int64 (k,), params (k, P), ob_centre (k, 3),
  ob_radius (k,), level int64 (J,), local int64 (J,), fd_step, selves``: the packed
  geometry (``ModuleGeometry.packed``), the moving members, the packed
  obstacles (``vgt.distance.pack_obstacles``) and their bounding spheres, the
  joints' levels (``vgt.planning.physical.chain_model.chain_structure``), the
  central-difference step of the distances' curvature (length), and
  ``selves = (ends int64 (M, 2), module int64 (M,), shift)``, every member's
  joints and module (base battens ``-1``) and ``required_self - required``
  (length), or None (no self pairs; a tuple of ten entries means the same).

Self pairs (``vgt.kernels.self_clearance``: members of modules two or more
apart) follow the obstacle pairs in the values tuple, screened at the same
reach from their own requirement (surface distance within
``within - rho + shift``), as rows ``(-1 - a, b)`` (members ``a < b`` of
``ends``), value ``d_ab - 2 rho - shift`` (so that ``value - required`` is
``d_ab - 2 rho - required_self``), ``ga = u`` and ``gb = (s, t, 0)`` (the
kernel's closest-point parameters and unit vector); their rows in the rates
are ``(1-s) u``, ``s u`` on ``a``'s ends, ``-(1-t) u``, ``-t u`` on ``b``'s.

Shapes: ``n`` modules, ``J = 9 n + 3`` joints, ``m`` moving members, ``k``
obstacles, ``r`` measured pairs; lengths in the geometry's unit. Arrays are
C-contiguous float64 (int64 where said).
"""

import numpy as np

from libc.math cimport INFINITY
from libc.stdint cimport int64_t

from .chain_terms cimport _add_point_row, _frame_rates, _pair_rows, _tip_normal_jacobians
from .clearance cimport _screen_pairs
from .self_clearance cimport _self_pairs
from .kinematics cimport _chain_derivatives_core, _chain_second_core, _chain_state_core

#: Names of the values tuple's entries (the ChainPoint attributes they fill).
VALUES = ("x", "angles", "nodes", "parent", "points", "chords", "tip", "normal", "pairs",
          "clearance", "pair_ga", "pair_gb")
#: Names of the rates tuple's entries (the ChainPoint attributes they fill).
RATES = ("chord_jacobian", "local_omega", "dg", "dh", "w_pos", "w_rot", "tip_jacobian", "omega",
         "normal_jacobian", "clearance_jacobian")
#: Names of the model tuple's entries.
MODEL = ("p", "members", "member_module", "kinds", "params", "ob_centre", "ob_radius", "level",
         "local", "fd_step", "selves")

#: A self pair's closest-point parameter this close to 0 or 1 is at that end joint.
SELF_CLAMPED = 1e-9

#: Entries per module of a second-derivative cache (:func:`second_views`).
SECOND_SIZE = 219


# ------------------------------------------------------------ the passes (cpdef: C calls too)
cpdef tuple pose_values(object x, object theta, object nodes, object rots, object parent,
                        object points, tuple model, double within, double rho):
    """The values tuple (module docstring) of a solved pose.

    Parameters
    ----------
    x : array, shape (3n,)
        Actuator lengths.
    theta, nodes, rots, parent, points : arrays (n, 3), (n, 3), (n, 3, 3), (n, 3, 3), (J, 3)
        The pose (face angles, world tops ``O_1 .. O_n``, their rotations,
        the base rotations ``R_0 .. R_{n-1}``, every joint); put in the
        tuple as they are.
    model : tuple
        The model tuple (module docstring).
    within : float
        Pairs whose segment is farther than this from the obstacle are dropped.
    rho : float
        Member radius, subtracted from the distances.

    Returns
    -------
    tuple
        The values tuple. The chords are ``Ot_i`` in each module's base frame, the tip
        ``O_n``, the normal ``R_n e_x``; the pairs ``(obstacle, member)`` with their
        distance minus ``rho`` and its gradient w.r.t. the member's end points.
    """
    members, member_module, kinds, params, ob_centre, ob_radius = model[1:7]
    cdef const double[:, ::1] nd = nodes
    cdef const double[:, :, ::1] rt = rots
    cdef const double[:, :, ::1] pr = parent
    cdef const double[:, ::1] pts = points
    cdef const int64_t[:, ::1] mem = members
    cdef const int64_t[::1] kd = kinds
    cdef Py_ssize_t n = nd.shape[0], cap = kd.shape[0] * mem.shape[0], i, j, c, r
    chords_a = np.empty((n, 3))
    tip_a = np.empty(3)
    normal_a = np.empty(3)
    pairs_a = np.empty((cap, 2), dtype=np.int64)
    dist_a = np.empty(cap)
    ga_a = np.empty((cap, 3))
    gb_a = np.empty((cap, 3))
    cdef double[:, ::1] chords = chords_a
    cdef double[::1] tip = tip_a
    cdef double[::1] normal = normal_a
    cdef double[::1] dist = dist_a
    cdef double s
    with nogil:
        for c in range(3):
            chords[0, c] = nd[0, c]
        for i in range(1, n):
            for c in range(3):
                s = 0.0
                for j in range(3):
                    s += pr[i, j, c] * (nd[i, j] - nd[i - 1, j])
                chords[i, c] = s
        for c in range(3):
            tip[c] = nd[n - 1, c]
            normal[c] = rt[n - 1, c, 0]
    r = _screen_pairs(pts, mem, member_module, nd, kd, params, ob_centre, ob_radius, within,
                      pairs_a, dist, ga_a, gb_a)
    clearance_a = np.empty(r)
    cdef double[::1] clear = clearance_a
    for i in range(r):
        clear[i] = dist[i] - rho
    selves = model[10] if len(model) > 10 else None
    if selves is None or within == -INFINITY:
        return (x, theta, nodes, parent, points, chords_a, tip_a, normal_a, pairs_a[:r],
                clearance_a, ga_a[:r], gb_a[:r])
    # the self pairs within the same reach of their own requirement, after the obstacles'
    # (module docstring): within = required + rho + slack, their surface threshold is
    # required_self + slack = within - rho + shift
    ends, module, shift = selves
    spairs, sdist, st, unit = _self_pairs(pts, ends, module, rho, within - rho + shift)
    keep = _distinct_self(spairs, st, ends)
    if keep is not None:
        spairs, sdist, st, unit = spairs[keep], sdist[keep], st[keep], unit[keep]
    cdef Py_ssize_t q = sdist.shape[0]
    if q == 0:
        return (x, theta, nodes, parent, points, chords_a, tip_a, normal_a, pairs_a[:r],
                clearance_a, ga_a[:r], gb_a[:r])
    key = np.empty((q, 2), dtype=np.int64)
    key[:, 0] = -1 - spairs[:, 0]
    key[:, 1] = spairs[:, 1]
    sga = unit
    sgb = np.zeros((q, 3))
    sgb[:, :2] = st
    return (x, theta, nodes, parent, points, chords_a, tip_a, normal_a,
            np.concatenate((pairs_a[:r], key)), np.concatenate((clearance_a, sdist - shift)),
            np.concatenate((ga_a[:r], sga)), np.concatenate((gb_a[:r], sgb)))


cdef object _distinct_self(const int64_t[:, ::1] pairs, const double[:, ::1] st,
                           const int64_t[:, ::1] ends):
    """The self pairs (members ``a < b``, rows of ``ends``) to keep (indices), or None for all.

    A side whose closest point is an end joint (its parameter within
    :data:`SELF_CLAMPED` of 0 or 1: the closest-point formulas round there)
    measures from that joint, as every other member meeting there does: two
    pairs with the same joint or member on each side have identical rows (values
    and gradients), which leave the QP degenerate. The first of each is kept.
    """
    cdef Py_ssize_t q = pairs.shape[0], e, side
    cdef double u
    seen = set()
    keep = []
    cdef bint dropped = False
    for e in range(q):
        sides = []
        for side in range(2):
            u = st[e, side]
            if u <= SELF_CLAMPED or u >= 1.0 - SELF_CLAMPED:  # the joint (a non-negative key)
                sides.append(int(ends[pairs[e, side], 0 if u <= SELF_CLAMPED else 1]))
            else:  # the member (as a negative key)
                sides.append(-1 - int(pairs[e, side]))
        key = (sides[0], sides[1]) if sides[0] < sides[1] else (sides[1], sides[0])
        if key in seen:
            dropped = True
            continue
        seen.add(key)
        keep.append(e)
    return np.array(keep, dtype=np.intp) if dropped else None


cpdef tuple point_values(object x, const double[:, ::1] theta0, bint symmetric, tuple model,
                         double within, double rho):
    """Forward kinematics from ``theta0``, then :func:`pose_values`, in one call.

    Parameters
    ----------
    x : array, shape (3n,)
        Actuator lengths.
    theta0 : array, shape (n, 3)
        Newton start angles (rad), ignored if ``symmetric`` (start from the
        symmetric module of each module's mean length).
    model, within, rho
        As :func:`pose_values`.

    Returns
    -------
    ok : bool
        False if some module cannot be assembled or Newton misses the
        assembly branch: the values are then meaningless (NaN; use the numpy
        forward kinematics, then :func:`pose_values`).
    residual : float
        Largest relative actuator-length error over the modules.
    values : tuple
        The values tuple (module docstring).
    """
    cdef const double[::1] p = model[0]
    cdef const double[::1] xv = x
    cdef Py_ssize_t n = xv.shape[0] // 3
    theta_a = np.empty((n, 3))
    nodes_a = np.empty((n, 3))
    rots_a = np.empty((n, 3, 3))
    parent_a = np.empty((n, 3, 3))
    points_a = np.empty((9 * n + 3, 3))
    cdef double[:, ::1] theta = theta_a
    cdef double[:, ::1] nodes = nodes_a
    cdef double[:, :, ::1] rots = rots_a
    cdef double[:, :, ::1] parent = parent_a
    cdef double[:, ::1] points = points_a
    cdef double residual = 0.0
    cdef bint ok
    with nogil:
        ok = _chain_state_core(&p[0], &xv[0], &theta0[0, 0], symmetric, n, &theta[0, 0],
                               &nodes[0, 0], &rots[0, 0, 0], &parent[0, 0, 0], &points[0, 0],
                               &residual)
    # without a pose (not ok) the values are of NaN arrays and no pair is kept
    values = pose_values(x, theta_a, nodes_a, rots_a, parent_a, points_a, model,
                          within if ok else -INFINITY, rho)
    return ok, residual, values


cpdef tuple point_rates(tuple values, tuple model):
    """The rates tuple (module docstring) of a point, in one call.

    ``values`` and ``model`` are the point's values tuple and its model
    tuple. The clearance rows are ``ga . d a / dx + gb . d b / dx`` of the
    pairs' member end points ``a``, ``b``.
    """
    cdef const double[::1] x = values[0]
    cdef const double[:, ::1] theta = values[1]
    cdef const double[:, ::1] nodes = values[2]
    cdef const double[:, :, ::1] parent = values[3]
    cdef const double[:, ::1] points = values[4]
    cdef const int64_t[:, ::1] pairs = values[8]
    cdef const double[:, ::1] ga = values[10]
    cdef const double[:, ::1] gb = values[11]
    cdef const double[::1] p = model[0]
    cdef const int64_t[:, ::1] members = model[1]
    cdef Py_ssize_t n = nodes.shape[0], r = pairs.shape[0], e
    dtop_a = np.empty((n, 3, 3))
    om_a = np.empty((n, 3, 3))
    dg_a = np.empty((n, 3, 3, 3))
    dh_a = np.empty((n, 3, 3, 3))
    w_pos_a = np.empty((n, 3, 3))
    w_rot_a = np.empty((n, 3, 3))
    jt_a = np.empty((3, 3 * n))
    omega_a = np.empty((3, 3 * n))
    jn_a = np.empty((3, 3 * n))
    rows_a = np.empty((r, 3 * n))
    ia_a = np.empty(r, dtype=np.int64)
    ib_a = np.empty(r, dtype=np.int64)
    cdef double[:, :, ::1] dtop = dtop_a
    cdef double[:, :, ::1] om = om_a
    cdef double[:, :, :, ::1] dg = dg_a
    cdef double[:, :, :, ::1] dh = dh_a
    cdef double[:, :, ::1] w_pos = w_pos_a
    cdef double[:, :, ::1] w_rot = w_rot_a
    cdef int64_t[::1] ia = ia_a
    cdef int64_t[::1] ib = ib_a
    _tip_normal_jacobians_into(x, theta, nodes, parent, values[6], values[7], p, dtop, om, dg,
                               dh, w_pos, w_rot, jt_a, omega_a, jn_a)
    cdef Py_ssize_t ro = r
    while ro > 0 and pairs[ro - 1, 0] < 0:  # the self pairs come last
        ro -= 1
    for e in range(ro):  # the obstacle pairs' member end points
        ia[e] = members[pairs[e, 1], 0]
        ib[e] = members[pairs[e, 1], 1]
    _pair_rows(points, ia[:ro], ga[:ro], ib[:ro], gb[:ro], nodes, parent, w_pos, w_rot, dg, dh,
               model[7], model[8], rows_a[:ro])
    if ro < r:
        _self_rows(points, pairs[ro:], ga[ro:], gb[ro:], model[10][0], nodes, parent, w_pos,
                   w_rot, dg, dh, model[7], model[8], rows_a[ro:])
    return dtop_a, om_a, dg_a, dh_a, w_pos_a, w_rot_a, jt_a, omega_a, jn_a, rows_a


cdef void _self_rows(const double[:, ::1] points, const int64_t[:, ::1] pairs,
                     const double[:, ::1] unit, const double[:, ::1] st,
                     const int64_t[:, ::1] ends, const double[:, ::1] nodes,
                     const double[:, :, ::1] parent, const double[:, :, ::1] w_pos,
                     const double[:, :, ::1] w_rot, const double[:, :, :, ::1] dg,
                     const double[:, :, :, ::1] dh, const int64_t[::1] level,
                     const int64_t[::1] local, double[:, ::1] rows) noexcept nogil:
    """The self pairs' rows: ``(1-s) u``, ``s u`` on a's ends, ``-(1-t) u``, ``-t u`` on b's.

    ``pairs`` ``(-1 - a, b)``, ``unit`` their ``u``, ``st`` their ``(s, t, 0)`` (the
    values tuple's ``pairs``, ``ga``, ``gb`` of a self pair); ``ends`` every member's joints.
    """
    cdef Py_ssize_t q, c, k, side
    cdef int64_t member, joint
    cdef double w[3]
    cdef double f
    for q in range(rows.shape[0]):
        for c in range(rows.shape[1]):
            rows[q, c] = 0.0
        for side in range(2):
            member = -1 - pairs[q, 0] if side == 0 else pairs[q, 1]
            for k in range(2):  # the member's two end joints
                f = st[q, side] if k == 1 else 1.0 - st[q, side]
                if side == 1:
                    f = -f
                for c in range(3):
                    w[c] = f * unit[q, c]
                joint = ends[member, k]
                _add_point_row(&rows[q, 0], &points[joint, 0], w, joint, nodes, parent, w_pos,
                               w_rot, dg, dh, level, local)


cdef int _tip_normal_jacobians_into(const double[::1] x, const double[:, ::1] theta,
                                    const double[:, ::1] nodes, const double[:, :, ::1] parent,
                                    const double[::1] tip, const double[::1] normal,
                                    const double[::1] p, double[:, :, ::1] dtop,
                                    double[:, :, ::1] om, double[:, :, :, ::1] dg,
                                    double[:, :, :, ::1] dh, double[:, :, ::1] w_pos,
                                    double[:, :, ::1] w_rot, double[:, ::1] jt,
                                    double[:, ::1] omega, double[:, ::1] jn) except -1:
    """The modules' pose derivatives, the world frame rates, the tip and normal Jacobians."""
    with nogil:
        _chain_derivatives_core(&p[0], &x[0], &theta[0, 0], theta.shape[0], &dtop[0, 0, 0],
                                &om[0, 0, 0], &dg[0, 0, 0, 0], &dh[0, 0, 0, 0])
        _frame_rates(parent, dtop, om, w_pos, w_rot)
        _tip_normal_jacobians(w_pos, w_rot, nodes, tip, normal, jt, omega, jn)
    return 0


cpdef object tip_jacobian(tuple values, tuple model):
    """The tip Jacobian (3, 3n) of a point: the rates tuple's ``tip_jacobian`` alone."""
    cdef const double[:, ::1] nodes = values[2]
    cdef Py_ssize_t n = nodes.shape[0]
    jt_a = np.empty((3, 3 * n))
    e = np.empty
    _tip_normal_jacobians_into(values[0], values[1], nodes, values[3], values[6], values[7],
                               model[0], e((n, 3, 3)), e((n, 3, 3)), e((n, 3, 3, 3)),
                               e((n, 3, 3, 3)), e((n, 3, 3)), e((n, 3, 3)), jt_a, e((3, 3 * n)),
                               e((3, 3 * n)))
    return jt_a


cpdef tuple second_views(object cache, Py_ssize_t n):
    """``(x_ref (3n,), d2top, domega (n, 3, 3, 3), d2g, d2h (n, 3, 3, 3, 3))``: views of a cache.

    The cache is one float64 array of :data:`SECOND_SIZE` ``* n`` entries
    (``sqp_terms.iteration_terms`` fills it), the actuators the second
    derivatives were taken at, then the four arrays of :func:`point_second`.
    """
    cdef Py_ssize_t o1 = 3 * n, o2 = 30 * n, o3 = 57 * n, o4 = 138 * n
    return (cache[:o1], cache[o1:o2].reshape((n, 3, 3, 3)), cache[o2:o3].reshape((n, 3, 3, 3)),
            cache[o3:o4].reshape((n, 3, 3, 3, 3)), cache[o4:o4 + 81 * n].reshape((n, 3, 3, 3, 3)))


cdef object _packed_second(const double[::1] p, const double[::1] x, const double[:, ::1] theta):
    cdef Py_ssize_t n = theta.shape[0], i
    cache_a = np.empty(SECOND_SIZE * n)
    cdef double[::1] cache = cache_a
    with nogil:
        for i in range(3 * n):
            cache[i] = x[i]
        _chain_second_core(&p[0], &x[0], &theta[0, 0], n, &cache[3 * n], &cache[30 * n],
                           &cache[57 * n], &cache[138 * n])
    return cache_a


def point_second(const double[::1] p, const double[::1] x, const double[:, ::1] theta):
    """Exact module second derivatives ``(d2top, domega, d2g, d2h)`` at actuators ``x`` (3n,).

    Shapes (n, 3, 3, 3), (n, 3, 3, 3), (n, 3, 3, 3, 3), (n, 3, 3, 3, 3)
    (``d2top[j, a, coord, b] = d^2 Ot_j / dl_a dl_b``, in the module's
    frame; NaN for a degenerate module); ``p`` the packed geometry,
    ``theta`` (n, 3) the matching face angles. Views of one array (:func:`second_views`).
    """
    return second_views(_packed_second(p, x, theta), theta.shape[0])[1:]
