# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
r"""The from-scratch check of one configuration, compiled: kinematics, joints, clearances.

Imports nothing from ``vgt`` but the cdef cores of ``vgt.kernels.kinematics``
and ``vgt.kernels.distance`` (cimported through their ``.pxd``): the chain's
forward kinematics from the cold start (each module's Newton from the
symmetric module of its mean length, with its continuation), every joint,
every member (rows of ``ends``) as a world segment and the exact signed
distance of every member x obstacle pair (no screening), with numpy-style
minima. Outputs go into arrays the caller allocated; a module that cannot be
assembled is reported by its index, never by an exception.
"""

from libc.math cimport NAN
from libc.stdint cimport int64_t

from .distance cimport _check_packed, _minima, _pair_clearances
from .kinematics cimport _chain_fk_one, _chain_joints_one, _check_p


cdef int _rows(str name, Py_ssize_t got, Py_ssize_t want) except -1:
    if got != want:
        raise ValueError(f"{name}: expected {want} rows, got {got}")
    return 0


def check_state(const double[::1] p, const double[:, ::1] act, const int64_t[:, ::1] ends,
                const int64_t[::1] kinds, const double[:, ::1] params, double radius,
                double[:, ::1] theta, double[:, ::1] nodes, double[:, :, ::1] rots,
                double[:, ::1] points, double[:, :, ::1] parent, unsigned char[::1] status,
                double[:, ::1] clear, double[::1] per_member, double[::1] per_obstacle):
    """Forward kinematics, joints and every member x obstacle clearance of one configuration.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
        The packed geometry (``vgt.kernels.kinematics``).
    act : array, shape (n, 3)
        Actuator lengths, module 1 first.
    ends : array of int64, shape (m, 2)
        Row indices into ``points`` of each member's end points.
    kinds, params : arrays, shapes (k,) int64 and (k, PARAM_SIZE) float64
        The packed obstacles (``vgt.kernels.distance``); ``k = 0`` measures none.
    radius : float
        Subtracted from every distance (the members' radius).
    theta, nodes : arrays, shape (n, 3)
        Outputs: face angles (rad) and world top centres ``O_1 .. O_n``.
    rots, parent : arrays, shape (n, 3, 3)
        Outputs: world rotations ``R_1 .. R_n`` and ``R_0 .. R_{n-1}``.
    points : array, shape (9 n + 3, 3)
        Output: the joints (``chain_joints`` of ``vgt.kernels.kinematics``).
    status : array of uint8, shape (n,)
        Output: each module's ``FORWARD_*`` status.
    clear : array, shape (k, m)
        Output: signed distance of member ``e`` to obstacle ``b``, minus ``radius``.
    per_member, per_obstacle : arrays, shapes (m,), (k,)
        Outputs: the minima over the obstacles and over the members.

    Returns
    -------
    (int, float, float, int)
        The first module that cannot be assembled (-1 if none: then nothing
        else is measured), the largest relative actuator-length residual, the
        smallest clearance (``+inf`` without pairs) and its flat index into
        ``clear`` (-1 without pairs).
    """
    cdef Py_ssize_t n = act.shape[0], k = kinds.shape[0], m = ends.shape[0], npt, e, first
    cdef double residual = NAN, best
    cdef Py_ssize_t worst = -1
    _check_p(p)
    _check_packed(kinds, params)
    npt = 9 * n + 3
    for name, got in (("theta", theta.shape[0]), ("nodes", nodes.shape[0]),
                      ("rots", rots.shape[0]), ("parent", parent.shape[0]),
                      ("status", status.shape[0])):
        _rows(name, got, n)
    _rows("points", points.shape[0], npt)
    _rows("clear", clear.shape[0], k)
    _rows("clear (members)", clear.shape[1], m)
    _rows("per_member", per_member.shape[0], m)
    _rows("per_obstacle", per_obstacle.shape[0], k)
    if n < 1:
        raise ValueError("act: expected at least one module")
    if ends.shape[1] != 2:
        raise ValueError(f"ends: expected 2 columns, got {ends.shape[1]}")
    for e in range(m):
        if not (0 <= ends[e, 0] < npt and 0 <= ends[e, 1] < npt):
            raise ValueError(f"ends: row {e} indexes outside the {npt} joints")
    with nogil:
        first = _chain_fk_one(&p[0], &act[0, 0], &act[0, 0], True, n, &theta[0, 0],
                              &nodes[0, 0], &rots[0, 0, 0], &residual, &status[0])
        if first >= 0:
            best = NAN
        else:
            _chain_joints_one(&p[0], &theta[0, 0], &nodes[0, 0], &rots[0, 0, 0], n,
                              &points[0, 0], &parent[0, 0, 0])
            _pair_clearances(points, ends, kinds, params, radius, clear)
            best, worst = _minima(clear, per_member, per_obstacle)
    return first, residual, best, worst
