"""Exact signed distances, with gradients, from points and segments to obstacles.

Every function is vectorised over a leading batch axis and works in the world
frame; lengths carry the unit of the obstacle data (mm in the built-in example).
The signed distance is positive outside a shape, zero on its surface and
negative inside (minus the depth to the nearest surface point).

*Segments.* The distance of a segment ``a``-``b`` (the points
``x(t) = a + t (b - a)``, ``0 <= t <= 1``) to a shape is ``min_t d(x(t))``, ``d``
the point signed distance. Its gradient follows from the envelope theorem: with
``t*`` the minimiser and ``g`` the gradient of ``d`` there, ``d/da = (1 - t*) g``
and ``d/db = t* g``. Inside a box, where ``d`` is the maximum of six linear
functions and the minimiser is often at a kink, ``g`` is the convex combination
of the active faces' gradients that makes the derivative along the segment
vanish (the LP dual): the gradient of the value, not of the point function.

*Non-smooth points.* Where the distance is not differentiable (a point at a
sphere's centre, on a capsule's axis, on the box's medial surfaces; a segment
crossing a sphere's centre or a capsule's axis; parallel segments with a range
of minimisers) the returned gradient is one element of the generalised
gradient, chosen deterministically and, for points, of unit length.

*Methods.* Sphere and capsule are closed form; the capsule takes the best of the
interior stationary pair of the segment-segment problem and the four end-point
projections, which is robust for parallel and zero-length segments. For the box,
in its own frame: if the segment enters the box the minimum is that of the convex
piecewise-linear ``max_k (|x_k(t)| - h_k)``, found exactly among the end points
and the pairwise crossings of its six lines; otherwise it is the square root of
the minimum of the convex piecewise-quadratic ``sum_k max(|x_k(t)| - h_k, 0)^2``,
found exactly piece by piece between its breakpoints. No iteration.

*Implementation.* The closed forms are compiled once, in
``vgt.kernels.distance`` (loops over the batch in C); this module validates
the arguments and packs the obstacles for them: :func:`obstacle_code` and
:func:`pack_obstacles` give the integer kind and parameter vector the kernels
read. A shape class recognised
by its kernels (``point_kernel``, ``segment_kernel``, see
:class:`vgt.obstacles.Obstacle`) takes the compiled path; any other shape with
such kernels (structure-of-arrays functions) is served by its own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from . import kernels
from ._checks import check_array
from .errors import InputError

if TYPE_CHECKING:
    from .kernels.distance import BOX, CAPSULE, PARAM_SIZE, SPHERE

__all__ = [
    "BOX",
    "CAPSULE",
    "PARAM_SIZE",
    "SPHERE",
    "distances",
    "member_clearances",
    "obstacle_code",
    "pack_obstacles",
    "point_distance",
    "segment_distance",
]

#: The kernel's constants this module re-exports (PEP 562, read when asked for): the kinds
#: ``SPHERE`` (parameters: centre, radius), ``CAPSULE`` (a, b, radius) and ``BOX`` (centre,
#: half extents, row-major rotation), and ``PARAM_SIZE``, the length of a row of
#: :func:`pack_obstacles` (the box's; shorter vectors are zero-padded).
_KERNEL_CONSTANTS = ("SPHERE", "CAPSULE", "BOX", "PARAM_SIZE")


def __getattr__(name: str) -> int:
    """``SPHERE``, ``CAPSULE``, ``BOX``, ``PARAM_SIZE`` from ``vgt.kernels.distance``."""
    if name in _KERNEL_CONSTANTS:
        return int(getattr(kernels.distance, name))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --------------------------------------------------------------------------- public API


def point_distance(obstacle, points) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance from points to an obstacle's surface, and its gradient.

    Parameters
    ----------
    obstacle : Sphere, Capsule or Box
        The shape (see :mod:`vgt.obstacles`).
    points : array_like, shape (..., 3)
        Query points, world frame.

    Returns
    -------
    dist : ndarray, shape (...)
        Signed distance, negative inside (length unit of the obstacle data).
    grad : ndarray, shape (..., 3)
        Gradient of ``dist`` with respect to the point (a unit vector).

    Raises
    ------
    InputError
        If ``points`` is not a finite array of shape (..., 3), or ``obstacle``
        is not a known shape.
    """
    p = check_array(points, "points", (3,))
    shape = p.shape[:-1]
    rows = np.ascontiguousarray(p.reshape(-1, 3))
    code = _code_values(obstacle)
    if code is None:
        dist, grad = _kernel(obstacle, "point_kernel")(obstacle, np.ascontiguousarray(rows.T))
        return dist.reshape(shape), grad.T.reshape(*shape, 3)
    dist, grad = np.empty(rows.shape[0]), np.empty(rows.shape)
    kernels.distance.point_distances(code[0], np.array(code[1]), rows, dist, grad)
    return dist.reshape(shape), grad.reshape(*shape, 3)


def segment_distance(obstacle, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance from segments to an obstacle, and its gradient w.r.t. the end points.

    The distance of the segment is ``min over t in [0, 1]`` of the point signed
    distance at ``a + t (b - a)``: positive if the segment misses the shape,
    negative (minus the largest depth reached) if it enters it.

    Parameters
    ----------
    obstacle : Sphere, Capsule or Box
        The shape (see :mod:`vgt.obstacles`).
    a, b : array_like, shape (..., 3)
        End points of the segments, world frame; broadcast against each other.

    Returns
    -------
    dist : ndarray, shape (...)
        Signed distance of each segment (length unit of the obstacle data).
    grad_a, grad_b : ndarray, shape (..., 3)
        Gradients of ``dist`` with respect to ``a`` and to ``b``:
        ``(1 - t*) g`` and ``t* g``, with ``g`` the point-distance gradient at
        the closest (deepest) point ``a + t* (b - a)``.

    Raises
    ------
    InputError
        If ``a`` or ``b`` is not a finite array of shape (..., 3), they do not
        broadcast, or ``obstacle`` is not a known shape.
    """
    A, B, shape = _check_segments(a, b)
    code = _code_values(obstacle)
    if code is None:
        dist, ga, gb = _own_segment_distance(obstacle, A, B)
    else:
        dist, ga, gb = np.empty(A.shape[0]), np.empty(A.shape), np.empty(A.shape)
        kernels.distance.segment_distances(code[0], np.array(code[1]), A, B, dist, ga, gb)
    return dist.reshape(shape), ga.reshape(*shape, 3), gb.reshape(*shape, 3)


def distances(obstacles: Sequence, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment signed distances to several obstacles at once.

    Parameters
    ----------
    obstacles : sequence of Sphere, Capsule or Box, length k
        The shapes.
    a, b : array_like, shape (..., 3)
        End points of the segments, world frame; broadcast against each other.

    Returns
    -------
    dist : ndarray, shape (k, ...)
        ``dist[j]`` is :func:`segment_distance` of ``obstacles[j]``.
    grad_a, grad_b : ndarray, shape (k, ..., 3)
        The matching gradients with respect to ``a`` and ``b``.

    Raises
    ------
    InputError
        As :func:`segment_distance`, for any obstacle.
    """
    _kernels = kernels.distance

    A, B, shape = _check_segments(a, b)
    obstacles = list(obstacles)
    k, m = len(obstacles), A.shape[0]
    dist, ga, gb = np.empty((k, m)), np.empty((k, m, 3)), np.empty((k, m, 3))
    packed = pack_obstacles(obstacles)
    if packed is not None:
        _kernels.packed_segment_distances(*packed, A, B, dist, ga, gb)
    else:
        for ob in obstacles:  # every shape checked before any is measured
            if _code_values(ob) is None:
                _kernel(ob, "segment_kernel")
        for j, ob in enumerate(obstacles):
            code = _code_values(ob)
            if code is None:
                dist[j], ga[j], gb[j] = _own_segment_distance(ob, A, B)
            else:
                _kernels.segment_distances(code[0], np.array(code[1]), A, B, dist[j], ga[j], gb[j])
    return dist.reshape(k, *shape), ga.reshape(k, *shape, 3), gb.reshape(k, *shape, 3)


def member_clearances(
    obstacles: Sequence,
    points: ArrayLike,
    ends: ArrayLike,
    radius: float = 0.0,
    packed: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int]:
    """Clearance of every member (a segment between two joints) to every obstacle, and minima.

    Every pair is measured exactly (:func:`segment_distance`, no screening);
    in one compiled call when every obstacle has a compiled kernel. Minima
    follow numpy's: NaN if any entry is, the first index in row-major order.

    Parameters
    ----------
    obstacles : sequence of Sphere, Capsule or Box, length k
    points : array_like, shape (p, 3)
        The joints, world frame.
    ends : array_like of int, shape (m, 2)
        Indices into ``points`` of each member's end points.
    radius : float
        Subtracted from every distance (the members' radius).
    packed : (kinds, params), optional
        :func:`pack_obstacles` of ``obstacles``, if the caller has it.

    Returns
    -------
    clearance : ndarray, shape (k, m)
        Signed distance of member ``e`` to obstacle ``b``, minus ``radius``.
    per_member : ndarray, shape (m,)
        Smallest over the obstacles (``+inf`` without obstacles).
    per_obstacle : ndarray, shape (k,)
        Smallest over the members.
    smallest : float
        Smallest entry (``+inf`` without pairs).
    worst_pair : int
        Row-major index into ``clearance`` of that entry (-1 without pairs).

    Raises
    ------
    InputError
        If ``points`` is not a finite (p, 3) array, ``ends`` not (m, 2)
        indices into it, or an obstacle is not a known shape.
    """
    _kernels = kernels.distance

    pts = np.ascontiguousarray(check_array(points, "points", (3,)))
    if pts.ndim != 2:
        raise InputError("points", f"array of shape {pts.shape}", "expected shape (p, 3)")
    idx = np.ascontiguousarray(ends, dtype=np.int64)
    if idx.ndim != 2 or idx.shape[1] != 2:
        raise InputError("ends", f"array of shape {idx.shape}", "expected shape (m, 2)")
    obstacles = list(obstacles)
    k, m = len(obstacles), idx.shape[0]
    clear, per_member, per_obstacle = np.empty((k, m)), np.empty(m), np.empty(k)
    if packed is None:
        packed = pack_obstacles(obstacles)
    if packed is not None:
        kinds, params = packed
        try:
            smallest, worst = _kernels.member_clearances(
                pts, idx, kinds, params, float(radius), clear, per_member, per_obstacle
            )
        except ValueError as err:
            if str(err).startswith("ends"):  # the kernel checks the indices, once
                raise InputError("ends", f"array of shape {idx.shape}", str(err)) from err
            raise
    else:
        if idx.size and (idx.min() < 0 or idx.max() >= pts.shape[0]):
            raise InputError("ends", f"indices {idx.min()}..{idx.max()}", f"expected < {len(pts)}")
        d, _, _ = distances(obstacles, pts[idx[:, 0]], pts[idx[:, 1]])
        np.subtract(d, float(radius), out=clear)
        smallest, worst = _kernels.clearance_minima(clear, per_member, per_obstacle)
    return clear, per_member, per_obstacle, smallest, worst


# ------------------------------------------------------------------------ obstacle codes


def obstacle_code(ob: object) -> tuple[int, np.ndarray] | None:
    """The kind and packed parameters of an obstacle, or None if it has no compiled kernel.

    Parameters
    ----------
    ob : Sphere, Capsule, Box or any other object
        The shape. It is recognised by the kernels its class uses
        (``point_kernel``, ``segment_kernel``), not by its name: a subclass
        with its own kernels has no compiled counterpart.

    Returns
    -------
    (kind, params) or None
        ``kind`` one of :data:`SPHERE`, :data:`CAPSULE`, :data:`BOX`;
        ``params`` a contiguous float64 vector of length 4, 7 or 15: a
        sphere's ``[centre (3), radius]``, a capsule's ``[a (3), b (3),
        radius]``, a box's ``[centre (3), half extents (3), rotation (9)]``
        (``R``, box frame to world, row-major: ``R[i, j] = params[6 + 3 i +
        j]``). None for a shape without a compiled kernel.
    """
    code = _code_values(ob)
    if code is None:
        return None
    return code[0], np.array(code[1], dtype=np.float64)


def pack_obstacles(obstacles: Sequence[object]) -> tuple[np.ndarray, np.ndarray] | None:
    """Kinds and parameters of a whole scene's obstacles, or None if any has no compiled kernel.

    Returns
    -------
    (kinds, params) or None
        ``kinds`` int64 (k,); ``params`` float64 (k, :data:`PARAM_SIZE`), row
        ``j`` the parameters of ``obstacles[j]`` (:func:`obstacle_code`) zero-padded.
    """
    PARAM_SIZE = kernels.distance.PARAM_SIZE

    kinds, rows = [], []
    for ob in obstacles:
        code = _code_values(ob)
        if code is None:
            return None
        kinds.append(code[0])
        rows.append(code[1] + [0.0] * (PARAM_SIZE - len(code[1])))
    params = np.array(rows, dtype=np.float64).reshape(len(rows), PARAM_SIZE)
    return np.array(kinds, dtype=np.int64), params


# parameters as lists of floats: one array built per call is cheaper than concatenating
def _sphere_params(ob) -> list[float]:
    return [*ob.center.tolist(), float(ob.radius)]


def _capsule_params(ob) -> list[float]:
    return [*ob.a.tolist(), *ob.b.tolist(), float(ob.radius)]


def _box_params(ob) -> list[float]:
    rotation = np.asarray(ob.rotation, dtype=np.float64).ravel().tolist()
    return [*ob.center.tolist(), *ob.half_extents.tolist(), *rotation]


def _code_values(ob: object) -> tuple[int, list[float]] | None:
    """The kind and parameters (a list) of an obstacle, or None (see :func:`obstacle_code`)."""
    cls = type(ob)
    entry = _CODES.get((getattr(cls, "point_kernel", None), getattr(cls, "segment_kernel", None)))
    if entry is None:
        return None
    kind, pack = entry
    return getattr(kernels.distance, kind), pack(ob)


# ------------------------------------------------- the shape classes' kernels (3, m) arrays
# The protocol of vgt.obstacles.Obstacle: ``point_kernel(shape, P (3, m)) -> (dist (m,),
# grad (3, m))``, ``segment_kernel(shape, A, B (3, m)) -> (dist, grad (3, m), t (m,))``.
# The built-in shapes' kernels are these, the compiled closed forms; a class with other
# kernels is measured by its own.


def _point_columns(kind: str, params: list[float], P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _kernels = kernels.distance

    rows = np.ascontiguousarray(np.asarray(P, dtype=np.float64).T)
    dist, grad = np.empty(rows.shape[0]), np.empty(rows.shape)
    _kernels.point_distances(getattr(_kernels, kind), np.array(params), rows, dist, grad)
    return dist, grad.T


def _segment_columns(
    kind: str, params: list[float], A: np.ndarray, B: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    _kernels = kernels.distance
    a = np.ascontiguousarray(np.asarray(A, dtype=np.float64).T)
    b = np.ascontiguousarray(np.asarray(B, dtype=np.float64).T)
    dist, grad, t = np.empty(a.shape[0]), np.empty(a.shape), np.empty(a.shape[0])
    _kernels.segment_minimisers(getattr(_kernels, kind), np.array(params), a, b, dist, grad, t)
    return dist, grad.T, t


def sphere_point(sph, P):
    """Sphere kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    return _point_columns("SPHERE", _sphere_params(sph), P)


def sphere_segment(sph, A, B):
    """Sphere kernel: segments ``A``-``B`` (3, m) -> distance, gradient, parameter ``t*``."""
    return _segment_columns("SPHERE", _sphere_params(sph), A, B)


def capsule_point(cap, P):
    """Capsule kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    return _point_columns("CAPSULE", _capsule_params(cap), P)


def capsule_segment(cap, A, B):
    """Capsule kernel: segments ``A``-``B`` (3, m) -> distance, gradient, ``t*``."""
    return _segment_columns("CAPSULE", _capsule_params(cap), A, B)


def box_point(box, P):
    """Box kernel: points ``P`` (3, m) -> distance (m,), unit gradient (3, m)."""
    return _point_columns("BOX", _box_params(box), P)


def box_segment(box, A, B):
    """Box kernel: segments ``A``-``B`` (3, m) -> distance, gradient, ``t*``."""
    return _segment_columns("BOX", _box_params(box), A, B)


# keyed by the kernels a shape class uses, so that a class takes the compiled path
# only if its behaviour is exactly the one compiled
_CODES: dict[tuple[Any, Any], tuple[str, Callable[[Any], list[float]]]] = {
    (sphere_point, sphere_segment): ("SPHERE", _sphere_params),
    (capsule_point, capsule_segment): ("CAPSULE", _capsule_params),
    (box_point, box_segment): ("BOX", _box_params),
}


# ------------------------------------------------------------------------------ internals


def _check_segments(a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """``a``, ``b`` validated and broadcast, as C-contiguous (m, 3) rows, and the batch shape."""
    a = check_array(a, "a", (3,))
    b = check_array(b, "b", (3,))
    try:
        shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
    except ValueError as err:
        raise InputError(
            "b", f"array of shape {b.shape}", f"does not broadcast with a of shape {a.shape}"
        ) from err
    A = np.ascontiguousarray(np.broadcast_to(a, (*shape, 3)).reshape(-1, 3))
    B = np.ascontiguousarray(np.broadcast_to(b, (*shape, 3)).reshape(-1, 3))
    return A, B, shape


def _kernel(obstacle, name: str):
    """The shape's own ``point_kernel`` or ``segment_kernel`` (see vgt.obstacles)."""
    kernel = getattr(type(obstacle), name, None)
    if kernel is None:
        raise InputError("obstacle", type(obstacle).__name__, "expected a Sphere, Capsule or Box")
    return kernel


def _own_segment_distance(obstacle, A: np.ndarray, B: np.ndarray):
    """A shape's own segment kernel on rows ``A``, ``B`` (m, 3) -> dist, grad_a, grad_b (m, 3)."""
    dist, g, t = _kernel(obstacle, "segment_kernel")(obstacle, A.T.copy(), B.T.copy())
    return dist, ((1.0 - t) * g).T, (t * g).T
