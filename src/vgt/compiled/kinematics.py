r"""Compiled kinematics of one chain configuration: frames, joints, pose derivatives.

Numba copies (being retired: the numba SQP kernels still call them from inside
numba) of the compiled kernels of ``vgt.kernels.kinematics``, for one
configuration ``(n, 3)`` at a time, of

- :func:`vgt.chain.chain_fk` started from given face angles, followed by
  :func:`vgt.truss.world_joints` (:func:`chain_state`);
- :func:`vgt.module.pose_derivatives` of every module (:func:`chain_derivatives`);
- the module second derivatives of
  ``vgt.planning.physical.chain_model.ChainModel.local_second``
  (:func:`chain_second`: exact, or by the same central differences).

Forward kinematics is the Newton iteration of the kernels
(``vgt.module.forward_kinematics.newton``: cyclic bidiagonal step,
backtracking, same tolerances) for each module from its start angles. Where it
does not reach the assembly branch, or the lengths cannot be assembled,
:func:`chain_state` returns None and the caller falls back to
:func:`~vgt.chain.chain_fk` (with continuation, or :class:`~vgt.errors.AssemblyError`).

The exact second derivatives differentiate the first-order formulas of
``vgt.module.derivatives`` once more (``,a`` is ``d / dl_a``, the
module's own actuator ``a``; ``c_m, s_m`` the cosine and sine of ``theta_m``):

- ``J theta_{,ab} = -(d^2F/dtheta^2)[theta_{,a}, theta_{,b}] + 8 delta_{ka} delta_{kb}``
  (``dF_k/dl_k = -8 l_k``; ``J = dF/dtheta`` is cyclic bidiagonal);
- ``G_{m,ab} = N (-c_m e_m - s_m n0) theta_{m,a} theta_{m,b} + N (-s_m e_m + c_m n0) theta_{m,ab}``;
- ``w_{,ab} = e21_{,ab} x e31 + e21_{,b} x e31_{,a} + e21_{,a} x e31_{,b} + e21 x e31_{,ab}``;
- ``U_{,ab} = (w_{,ab} - U_{,a} (U.w_{,b}) - U_{,b} (U.w_{,a})
  - U (U_{,a}.w_{,b} + U.w_{,ab})) / |w|``;
- ``Ot_{,ab} = 2 d_{,ab} U + 2 d_{,b} U_{,a} + 2 d_{,a} U_{,b} + (2d + s) U_{,ab}``;
- ``omega_{b,a} = 2 U_{,a} x U_{,b} + 2 U x U_{,ab}``; ``H_{,ab} = G_{,ab} + s U_{,ab}``.

The jitted cores (``_chain_state_core``, ``_chain_derivatives_core``,
``_chain_second_core``, ``_chain_second_fd_core``, and per module
``_module_newton_core``, ``_module_derivatives_core``, ``_module_second_core``)
take the packed geometry vector of :class:`GeometryParams` (layout ``P_*``)
and write into preallocated arrays, so other kernels can call them from
inside numba. They return a
status instead of raising, and guard every division (the jit configuration
raises on division by zero).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..geometry import ModuleGeometry
from ..kernels.kinematics import (
    P_BATTEN,
    P_INWARD,
    P_LONGERON,
    P_MID,
    P_N,
    P_OFFSET,
    P_R,
    P_VERT,
    PARAM_SIZE,
    REL_TOL,
)
from ._numba import jit

__all__ = [
    "PARAM_SIZE",
    "P_BATTEN",
    "P_INWARD",
    "P_LONGERON",
    "P_MID",
    "P_N",
    "P_OFFSET",
    "P_R",
    "P_VERT",
    "ChainState",
    "GeometryParams",
    "chain_derivatives",
    "chain_second",
    "chain_state",
    "geometry_params",
]

# layout of the packed geometry vector: defined once, by the compiled kernels
# (``vgt.kernels.kinematics``), which read the same vector (``ModuleGeometry.packed``)

_SYMMETRIC_FALLBACK = math.acos(-1.0 / 3.0)  # start where the symmetric angle is undefined


class GeometryParams(NamedTuple):
    """A module geometry packed for the kernels (length units of the geometry).

    Attributes
    ----------
    packed : array, shape (PARAM_SIZE,)
        Every constant the kernels read, at the offsets ``P_*`` (read-only).
    N, r, batten, longeron, joint_offset : float
    midpoints, inward, vertices : array, shape (3, 3)
        Contiguous copies of the geometry's arrays (row ``i``: side / vertex ``i``).
    """

    packed: np.ndarray
    N: float
    r: float
    batten: float
    longeron: float
    joint_offset: float
    midpoints: np.ndarray
    inward: np.ndarray
    vertices: np.ndarray


@lru_cache(maxsize=32)
def geometry_params(geom: ModuleGeometry) -> GeometryParams:
    """The packed constants of ``geom`` (cached per geometry; geometries are frozen)."""
    mid = np.ascontiguousarray(geom.midpoints, dtype=float)
    inward = np.ascontiguousarray(geom.inward, dtype=float)
    verts = np.ascontiguousarray(geom.vertices, dtype=float)
    packed = geom.packed  # read-only
    for arr in (mid, inward, verts):
        arr.setflags(write=False)
    return GeometryParams(
        packed,
        float(geom.N),
        float(geom.r),
        float(geom.batten),
        float(geom.longeron),
        float(geom.joint_offset),
        mid,
        inward,
        verts,
    )


class ChainState(NamedTuple):
    """Forward kinematics and every joint of one configuration of ``n`` modules.

    Attributes
    ----------
    theta : array, shape (n, 3)
        Face angles (rad).
    nodes : array, shape (n, 3)
        World top centres ``O_1 .. O_n``.
    rotations : array, shape (n, 3, 3)
        World rotations ``R_1 .. R_n`` of the top frames.
    parent : array, shape (n, 3, 3)
        ``R_0 = I .. R_{n-1}``: the bottom frame of each module.
    points : array, shape (9 n + 3, 3)
        Every joint, in the order of :func:`vgt.truss.world_joints`.
    residual : float
        Largest relative actuator-length error over the modules (as ``ChainPose.residual``).
    """

    theta: np.ndarray
    nodes: np.ndarray
    rotations: np.ndarray
    parent: np.ndarray
    points: np.ndarray
    residual: float


# ----------------------------------------------------------------------------- closure equations


@jit
def _closure(p, c, s, cj, sj, length):
    """``F_k`` (length^2) for the cosines/sines of angles ``k`` and ``k + 1`` and ``l_k``."""
    n, r, l0, l = p[P_N], p[P_R], p[P_BATTEN], p[P_LONGERON]
    return (
        4 * n * n * (c * cj - 2 * s * sj)
        - 12 * n * r * (c + cj)
        + (8 * l * l - l0 * l0 - 4 * length * length)
    )


@jit
def _closure_partials(p, c, s, cj, sj):
    """``(dF_k/dtheta_k, dF_k/dtheta_{k+1})``."""
    n, r = p[P_N], p[P_R]
    d_i = -4 * n * n * s * cj - 8 * n * n * c * sj + 12 * n * r * s
    d_j = -4 * n * n * c * sj - 8 * n * n * s * cj + 12 * n * r * sj
    return d_i, d_j


@jit
def _closure_curvature(p, c, s, cj, sj):
    """Second partials ``(F_k,kk, F_k,kj, F_k,jj)`` for ``j = k + 1``."""
    n, r = p[P_N], p[P_R]
    a, b, e = 4 * n * n, -8 * n * n, -12 * n * r
    cross = -a * c * cj - b * s * sj
    return cross - e * c, a * s * sj + b * c * cj, cross - e * cj


@jit
def _cyclic_solve(a0, a1, a2, b0, b1, b2, r0, r1, r2):
    """``a_k x_k + b_k x_{k+1} = r_k`` (k mod 3): ``(ok, x0, x1, x2)``, ok False if singular."""
    det = a0 * a1 * a2 + b0 * b1 * b2
    if det == 0.0:
        return False, 0.0, 0.0, 0.0
    x0 = r0 * a1 * a2 - b0 * r1 * a2 + b0 * b1 * r2
    x1 = r1 * a2 * a0 - b1 * r2 * a0 + b1 * b2 * r0
    x2 = r2 * a0 * a1 - b2 * r0 * a1 + b2 * b0 * r1
    return True, x0 / det, x1 / det, x2 / det


@jit
def _max3(a, b, c):
    """Largest of three floats, NaN if any is NaN (as ``np.max``)."""
    if a != a or b != b or c != c:
        return math.nan
    return max(a, max(b, c))


@jit
def _closure_norm(p, t0, t1, t2, l0, l1, l2):
    """``max_k |F_k| / (4 l_k^2)`` at angles ``(t0, t1, t2)`` for lengths ``(l0, l1, l2)``."""
    c0, c1, c2 = math.cos(t0), math.cos(t1), math.cos(t2)
    s0, s1, s2 = math.sin(t0), math.sin(t1), math.sin(t2)
    f0 = _closure(p, c0, s0, c1, s1, l0)
    f1 = _closure(p, c1, s1, c2, s2, l1)
    f2 = _closure(p, c2, s2, c0, s0, l2)
    return _max3(abs(f0) / (4.0 * l0 * l0), abs(f1) / (4.0 * l1 * l1), abs(f2) / (4.0 * l2 * l2))


@jit
def _newton_step(p, t0, t1, t2, l0, l1, l2):
    """Full Newton step ``(ok, x0, x1, x2)`` on the closure equations at ``(t0, t1, t2)``."""
    c0, c1, c2 = math.cos(t0), math.cos(t1), math.cos(t2)
    s0, s1, s2 = math.sin(t0), math.sin(t1), math.sin(t2)
    a0, b0 = _closure_partials(p, c0, s0, c1, s1)
    a1, b1 = _closure_partials(p, c1, s1, c2, s2)
    a2, b2 = _closure_partials(p, c2, s2, c0, s0)
    f0 = _closure(p, c0, s0, c1, s1, l0)
    f1 = _closure(p, c1, s1, c2, s2, l1)
    f2 = _closure(p, c2, s2, c0, s0, l2)
    return _cyclic_solve(a0, a1, a2, b0, b1, b2, -f0, -f1, -f2)


# ----------------------------------------------------------------------------- forward kinematics


@jit
def _module_newton_core(p, lengths, theta):
    """Newton from ``theta`` (3,), in place: True if converged on the assembly branch.

    The algorithm of ``vgt.module.forward_kinematics.newton`` for one
    module (40 steps, 12 halvings, stop at ``REL_TOL / 4``, success at
    ``4 REL_TOL``), then the branch check ``pi/2 < theta_i < pi``. A singular
    step fails at once (as the kernels).
    """
    l0, l1, l2 = lengths[0], lengths[1], lengths[2]
    t0, t1, t2 = theta[0], theta[1], theta[2]
    norm = _closure_norm(p, t0, t1, t2, l0, l1, l2)
    for _ in range(40):
        if norm <= 0.25 * REL_TOL:
            break
        ok, x0, x1, x2 = _newton_step(p, t0, t1, t2, l0, l1, l2)
        if not ok:
            return False
        alpha = 1.0
        for _ in range(12):
            n0, n1, n2 = t0 + alpha * x0, t1 + alpha * x1, t2 + alpha * x2
            trial = _closure_norm(p, n0, n1, n2, l0, l1, l2)
            if (trial < norm) or not (norm > 1e-14):
                break
            alpha = 0.5 * alpha
        t0, t1, t2, norm = n0, n1, n2, trial
    theta[0], theta[1], theta[2] = t0, t1, t2
    if not (math.isfinite(norm) and norm <= 4 * REL_TOL):
        return False
    lo = 0.5 * np.pi
    return lo < t0 < np.pi and lo < t1 < np.pi and lo < t2 < np.pi


@jit
def _assemblable(lengths):
    """Positive lengths (3,) that satisfy the strict triangle inequality."""
    total = lengths[0] + lengths[1] + lengths[2]
    for k in range(3):
        if not lengths[k] > 0 or 2 * lengths[k] >= total:
            return False
    return True


@jit
def _symmetric_angle(p, length):
    """Face angle of the symmetric module with all actuators ``length`` (or the fallback)."""
    n, r, l0, l = p[P_N], p[P_R], p[P_BATTEN], p[P_LONGERON]
    k = 8 * l * l - l0 * l0 - 4 * length * length
    disc = r * r - (k - 8 * n * n) / 12.0
    if not disc >= 0:
        return _SYMMETRIC_FALLBACK
    c = (r - math.sqrt(disc)) / n
    if not -1.0 <= c <= 1.0:
        return _SYMMETRIC_FALLBACK
    return math.acos(c)


@jit
def _start_angles(p, lengths, theta0, symmetric, theta):
    """Write the Newton start (3,) into ``theta``: ``theta0``, or the symmetric module."""
    if symmetric:
        t = _symmetric_angle(p, (lengths[0] + lengths[1] + lengths[2]) / 3)
        theta[0], theta[1], theta[2] = t, t, t
        return
    for k in range(3):
        theta[k] = theta0[k] if math.isfinite(theta0[k]) else _SYMMETRIC_FALLBACK


@jit
def _trig(theta, cs):
    """``cos theta_m`` and ``sin theta_m`` into rows 0 and 1 of ``cs`` (2, 3)."""
    for m in range(3):
        cs[0, m], cs[1, m] = math.cos(theta[m]), math.sin(theta[m])


@jit
def _middle_nodes(p, cs, g):
    """Middle nodes ``G_m = M_m + N (cos theta_m e_m + sin theta_m n0)`` into ``g`` (3, 3).

    ``cs`` (2, 3) holds the cosines and sines of the face angles (:func:`_trig`).
    """
    nn = p[P_N]
    for m in range(3):
        c, s = cs[0, m], cs[1, m]
        for q in range(3):
            n0 = 1.0 if q == 0 else 0.0
            g[m, q] = p[P_MID + 3 * m + q] + nn * (c * p[P_INWARD + 3 * m + q] + s * n0)


@jit
def _middle_plane(g, u):
    """Unit normal ``U`` (into ``u``) of the plane through ``g``; returns ``(|w|, d = G_1.U)``."""
    ax, ay, az = g[1, 0] - g[0, 0], g[1, 1] - g[0, 1], g[1, 2] - g[0, 2]
    bx, by, bz = g[2, 0] - g[0, 0], g[2, 1] - g[0, 1], g[2, 2] - g[0, 2]
    wx, wy, wz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if not wn > 0:
        u[0], u[1], u[2] = math.nan, math.nan, math.nan
        return wn, math.nan
    u[0], u[1], u[2] = wx / wn, wy / wn, wz / wn
    return wn, g[0, 0] * u[0] + g[0, 1] * u[1] + g[0, 2] * u[2]


@jit
def _length_residual(g, lengths):
    """Largest relative error of the actuator lengths ``|G_{k+1} - G_k|`` against ``lengths``."""
    worst = 0.0
    for k in range(3):
        j = (k + 1) % 3
        dx, dy, dz = g[j, 0] - g[k, 0], g[j, 1] - g[k, 1], g[j, 2] - g[k, 2]
        err = abs(math.sqrt(dx * dx + dy * dy + dz * dz) - lengths[k]) / lengths[k]
        worst = _max3(worst, err, err)
    return worst


@jit
def _place_module(p, i, g, u, d, nodes, rots, parent, points):
    """Module ``i``'s frame, top and middle joints, from its local ``g``, ``U``, ``d``.

    ``O_i = O_{i-1} + R_{i-1} Ot``, ``R_i = R_{i-1} (I - 2 U U^T) diag(-1, 1, 1)``;
    ``G`` and ``H = G + s U`` mapped by ``(O_{i-1}, R_{i-1})`` into ``points``.
    """
    n = nodes.shape[0]
    s = p[P_OFFSET]
    lift = 2.0 * d + s
    for a in range(3):
        base = nodes[i - 1, a] if i > 0 else 0.0
        acc = 0.0
        for b in range(3):
            acc += parent[i, a, b] * (lift * u[b])
        nodes[i, a] = base + acc
        for b in range(3):
            qsum = 0.0  # (R_{i-1} Q)_{ab}, Q_{cb} = (delta_cb - 2 U_c U_b) mirror_b
            for c in range(3):
                qsum += parent[i, a, c] * ((1.0 if c == b else 0.0) - 2.0 * u[c] * u[b])
            rots[i, a, b] = -qsum if b == 0 else qsum
        uw = parent[i, a, 0] * u[0] + parent[i, a, 1] * u[1] + parent[i, a, 2] * u[2]
        for m in range(3):
            gw = base + parent[i, a, 0] * g[m, 0] + parent[i, a, 1] * g[m, 1]
            gw += parent[i, a, 2] * g[m, 2]
            points[3 * (n + 1) + 3 * i + m, a] = gw
            points[3 * (n + 1) + 3 * n + 3 * i + m, a] = gw + s * uw
    if i + 1 < n:  # element-wise: an array copy would compile a broadcast error path
        for a in range(3):
            for b in range(3):
                parent[i + 1, a, b] = rots[i, a, b]


@jit
def _triangle_vertices(p, nodes, rots, points):
    """Vertices ``T_{t,a} = O_t + R_t V_a`` of triangles ``t = 0 .. n`` into ``points[:3n+3]``."""
    n = nodes.shape[0]
    for t in range(n + 1):
        for a in range(3):
            for c in range(3):
                acc = 0.0 if t == 0 else nodes[t - 1, c]
                for b in range(3):
                    rot = (1.0 if c == b else 0.0) if t == 0 else rots[t - 1, c, b]
                    acc += rot * p[P_VERT + 3 * a + b]
                points[3 * t + a, c] = acc


@jit
def _chain_state_core(p, act, theta0, symmetric, theta, nodes, rots, parent, points):
    """Forward kinematics and joints of one configuration into preallocated arrays.

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    act : array, shape (n, 3)
        Actuator lengths.
    theta0 : array, shape (n, 3)
        Newton start angles (rad), ignored if ``symmetric``.
    symmetric : bool
        Start each module from the symmetric module of its mean length.
    theta, nodes, rots, parent, points : arrays (n, 3), (n, 3), (n, 3, 3), (n, 3, 3), (9n+3, 3)
        Outputs (:class:`ChainState`).

    Returns
    -------
    ok : bool
        False if a module's lengths cannot be assembled or Newton fails (outputs partial).
    residual : float
    """
    n = act.shape[0]
    for i in range(n):
        if not _assemblable(act[i]):
            return False, math.nan
        _start_angles(p, act[i], theta0[i], symmetric, theta[i])
        if not _module_newton_core(p, act[i], theta[i]):
            return False, math.nan
    g, u, cs = np.empty((3, 3)), np.empty(3), np.empty((2, 3))
    residual = 0.0
    for a in range(3):
        for b in range(3):
            parent[0, a, b] = 1.0 if a == b else 0.0
    for i in range(n):
        _trig(theta[i], cs)
        _middle_nodes(p, cs, g)
        wn, d = _middle_plane(g, u)
        if not wn > 0:
            return False, math.nan
        err = _length_residual(g, act[i])
        residual = _max3(residual, err, err)
        _place_module(p, i, g, u, d, nodes, rots, parent, points)
    _triangle_vertices(p, nodes, rots, points)
    return True, residual


# ----------------------------------------------------------------------------- first derivatives

# slots of the per-module work array (WORK_SLOTS, 3, 3) of the derivative kernels
W_TRIG = 0  # rows cos theta_m, sin theta_m (row 2 unused)
W_G = 1  # middle nodes G (node, coord)
W_VEC = 2  # row 0: U; row 1: dd/dl_k; row 2 unused
W_DTH = 3  # dtheta_m / dl_k (m, k)
W_DW = 4  # dw / dl_k (coord, k)
W_DU = 5  # dU / dl_k (coord, k)
W_PART = 6  # rows dF_k/dtheta_k, dF_k/dtheta_{k+1} (row 2 unused)
W_CURV = 7  # rows F_k,kk  F_k,kj  F_k,jj (j = k + 1)
WORK_SLOTS = 8


@jit
def _closure_derivatives(p, cs, part, curv):
    """First and second partials of the closure equations (column k: equation k)."""
    for k in range(3):
        j = (k + 1) % 3
        c, s, cj, sj = cs[0, k], cs[1, k], cs[0, j], cs[1, j]
        part[0, k], part[1, k] = _closure_partials(p, c, s, cj, sj)
        curv[0, k], curv[1, k], curv[2, k] = _closure_curvature(p, c, s, cj, sj)


@jit
def _angle_rates(lengths, part, dth):
    """``dtheta_m / dl_k`` into ``dth`` (m, k); False if ``dF/dtheta`` is singular."""
    for k in range(3):  # dF/dtheta . dtheta/dl_k = -dF/dl_k = 8 l_k e_k
        rhs = 8.0 * lengths[k]
        ok, x0, x1, x2 = _cyclic_solve(
            part[0, 0],
            part[0, 1],
            part[0, 2],
            part[1, 0],
            part[1, 1],
            part[1, 2],
            rhs if k == 0 else 0.0,
            rhs if k == 1 else 0.0,
            rhs if k == 2 else 0.0,
        )
        if not ok:
            return False
        dth[0, k], dth[1, k], dth[2, k] = x0, x1, x2
    return True


@jit
def _node_rates(p, cs, dth, dg):
    """``dG_m/dl_k = N (-sin theta_m e_m + cos theta_m n0) dtheta_m/dl_k`` into ``dg`` (m, q, k)."""
    nn = p[P_N]
    for m in range(3):
        for q in range(3):
            n0 = 1.0 if q == 0 else 0.0
            tangent = nn * (-cs[1, m] * p[P_INWARD + 3 * m + q] + cs[0, m] * n0)
            for k in range(3):
                dg[m, q, k] = tangent * dth[m, k]


@jit
def _cross(x, y):
    """``x x y`` for 3-tuples."""
    return (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])


@jit
def _rate_edge(dg, node, k):
    """``dG_node/dl_k - dG_1/dl_k`` as a 3-tuple (``dg``: node, coord, k)."""
    return (
        dg[node, 0, k] - dg[0, 0, k],
        dg[node, 1, k] - dg[0, 1, k],
        dg[node, 2, k] - dg[0, 2, k],
    )


@jit
def _normal_rates(g, u, wn, dg, dw, du):
    """``dw/dl_k`` and ``dU/dl_k = (I - U U^T) dw/dl_k / |w|`` into ``dw``, ``du`` (coord, k)."""
    e21 = (g[1, 0] - g[0, 0], g[1, 1] - g[0, 1], g[1, 2] - g[0, 2])
    e31 = (g[2, 0] - g[0, 0], g[2, 1] - g[0, 1], g[2, 2] - g[0, 2])
    for k in range(3):
        x = _cross(_rate_edge(dg, 1, k), e31)
        y = _cross(e21, _rate_edge(dg, 2, k))
        for c in range(3):
            dw[c, k] = x[c] + y[c]
        along = u[0] * dw[0, k] + u[1] * dw[1, k] + u[2] * dw[2, k]
        for c in range(3):
            du[c, k] = (dw[c, k] - u[c] * along) / wn


@jit
def _module_derivatives_core(p, lengths, theta, work, dtop, omega, dg, dh):
    """First derivatives of one module's pose w.r.t. its actuators (local frame).

    Parameters
    ----------
    p : array, shape (PARAM_SIZE,)
    lengths, theta : array, shape (3,)
        Actuator lengths and the matching face angles (rad).
    work : array, shape (WORK_SLOTS, 3, 3)
        Scratch; on return it holds the intermediates named by the ``W_*`` slots.
    dtop, omega : array, shape (3, 3)
        Outputs ``dOt/dl_k`` and the top frame's angular velocity (column k).
    dg, dh : array, shape (3, 3, 3)
        Outputs ``dG_m/dl_k``, ``dH_m/dl_k`` (node, coord, k).

    Returns
    -------
    ok : bool
        False if the closure Jacobian or the middle plane is degenerate (outputs partial).
    wn, d : float
        ``|w|`` and ``d = G_1 . U``.
    """
    s = p[P_OFFSET]
    cs, g, u, dd = work[W_TRIG], work[W_G], work[W_VEC, 0], work[W_VEC, 1]
    dth, du = work[W_DTH], work[W_DU]
    _trig(theta, cs)
    _middle_nodes(p, cs, g)
    wn, d = _middle_plane(g, u)
    _closure_derivatives(p, cs, work[W_PART], work[W_CURV])
    if not wn > 0 or not _angle_rates(lengths, work[W_PART], dth):
        return False, wn, d
    _node_rates(p, cs, dth, dg)
    _normal_rates(g, u, wn, dg, work[W_DW], du)
    for k in range(3):
        dd[k] = 0.0  # dd = dG_1 . U + G_1 . dU
        for c in range(3):
            dd[k] += dg[0, c, k] * u[c]
        for c in range(3):
            dd[k] += g[0, c] * du[c, k]
        for c in range(3):
            dtop[c, k] = 2.0 * u[c] * dd[k] + (2.0 * d + s) * du[c, k]
        om = _cross((u[0], u[1], u[2]), (du[0, k], du[1, k], du[2, k]))
        for c in range(3):
            omega[c, k] = 2.0 * om[c]
            for m in range(3):
                dh[m, c, k] = dg[m, c, k] + s * du[c, k]
    return True, wn, d


@jit
def _chain_derivatives_core(p, act, theta, dtop, omega, dg, dh):
    """:func:`_module_derivatives_core` of every module into (n, ...) outputs.

    A module whose closure Jacobian or middle plane is degenerate gets NaN;
    returns False if there was one.
    """
    work = np.empty((WORK_SLOTS, 3, 3))
    ok = True
    for i in range(act.shape[0]):
        good, _, _ = _module_derivatives_core(
            p, act[i], theta[i], work, dtop[i], omega[i], dg[i], dh[i]
        )
        if not good:
            ok = False
            dtop[i], omega[i], dg[i], dh[i] = math.nan, math.nan, math.nan, math.nan
    return ok


# ----------------------------------------------------------------------------- second derivatives


@jit
def _curvature_rhs(work, k, a, b):
    """``-F_k,thth[theta_a, theta_b] + 8 delta_ka delta_kb`` (equation ``k``, ``j = k + 1``).

    Indexes ``work`` directly: a view per call would cost reference counting.
    """
    j = (k + 1) % 3
    tka, tkb = work[W_DTH, k, a], work[W_DTH, k, b]
    tja, tjb = work[W_DTH, j, a], work[W_DTH, j, b]
    quad = (
        work[W_CURV, 0, k] * tka * tkb
        + work[W_CURV, 1, k] * (tka * tjb + tja * tkb)
        + work[W_CURV, 2, k] * tja * tjb
    )
    return -quad + (8.0 if (k == a and k == b) else 0.0)


@jit
def _angle_curvature(work, a, b):
    """``d^2 theta / dl_a dl_b`` as ``(ok, t0, t1, t2)``, from ``J theta_ab = rhs``."""
    return _cyclic_solve(
        work[W_PART, 0, 0],
        work[W_PART, 0, 1],
        work[W_PART, 0, 2],
        work[W_PART, 1, 0],
        work[W_PART, 1, 1],
        work[W_PART, 1, 2],
        _curvature_rhs(work, 0, a, b),
        _curvature_rhs(work, 1, a, b),
        _curvature_rhs(work, 2, a, b),
    )


@jit
def _node_curvature(p, work, th_ab, a, b, d2g):
    """``d^2 G_m / dl_a dl_b`` into ``d2g[a, m, :, b]`` (``d2g``: a, node, coord, b)."""
    nn = p[P_N]
    for m in range(3):
        c, s = work[W_TRIG, 0, m], work[W_TRIG, 1, m]
        rate = work[W_DTH, m, a] * work[W_DTH, m, b]
        for q in range(3):
            n0 = 1.0 if q == 0 else 0.0
            e = p[P_INWARD + 3 * m + q]
            bend = nn * (-c * e - s * n0)
            tangent = nn * (-s * e + c * n0)
            d2g[a, m, q, b] = bend * rate + tangent * th_ab[m]


@jit
def _curvature_edge(d2g, a, node, b):
    """``d^2 G_node - d^2 G_1`` along ``(a, b)`` as a 3-tuple (``d2g``: a, node, coord, b)."""
    return (
        d2g[a, node, 0, b] - d2g[a, 0, 0, b],
        d2g[a, node, 1, b] - d2g[a, 0, 1, b],
        d2g[a, node, 2, b] - d2g[a, 0, 2, b],
    )


@jit
def _wdot(work, slot, col, vec):
    """``work[slot, :, col] . vec`` for a 3-tuple ``vec``."""
    return work[slot, 0, col] * vec[0] + work[slot, 1, col] * vec[1] + work[slot, 2, col] * vec[2]


@jit
def _normal_curvature(work, wn, dg, d2g, a, b):
    """``d^2 U / dl_a dl_b`` as a 3-tuple, from ``d^2 w`` (module docstring)."""
    g0 = (work[W_G, 0, 0], work[W_G, 0, 1], work[W_G, 0, 2])
    e21 = (work[W_G, 1, 0] - g0[0], work[W_G, 1, 1] - g0[1], work[W_G, 1, 2] - g0[2])
    e31 = (work[W_G, 2, 0] - g0[0], work[W_G, 2, 1] - g0[1], work[W_G, 2, 2] - g0[2])
    t1 = _cross(_curvature_edge(d2g, a, 1, b), e31)
    t2 = _cross(_rate_edge(dg, 1, b), _rate_edge(dg, 2, a))
    t3 = _cross(_rate_edge(dg, 1, a), _rate_edge(dg, 2, b))
    t4 = _cross(e21, _curvature_edge(d2g, a, 2, b))
    d2w = (
        t1[0] + t2[0] + t3[0] + t4[0],
        t1[1] + t2[1] + t3[1] + t4[1],
        t1[2] + t2[2] + t3[2] + t4[2],
    )
    u = (work[W_VEC, 0, 0], work[W_VEC, 0, 1], work[W_VEC, 0, 2])
    along_a, along_b = _wdot(work, W_DW, a, u), _wdot(work, W_DW, b, u)
    du_a = (work[W_DU, 0, a], work[W_DU, 1, a], work[W_DU, 2, a])
    du_b = (work[W_DU, 0, b], work[W_DU, 1, b], work[W_DU, 2, b])
    mixed = _wdot(work, W_DW, b, du_a) + u[0] * d2w[0] + u[1] * d2w[1] + u[2] * d2w[2]
    return (
        (d2w[0] - du_a[0] * along_b - du_b[0] * along_a - u[0] * mixed) / wn,
        (d2w[1] - du_a[1] * along_b - du_b[1] * along_a - u[1] * mixed) / wn,
        (d2w[2] - du_a[2] * along_b - du_b[2] * along_a - u[2] * mixed) / wn,
    )


@jit
def _module_second_core(p, lengths, theta, work, first, dg, dh, d2top, domega, d2g, d2h):
    """Exact second derivatives of one module's pose w.r.t. its actuators (local frame).

    Parameters
    ----------
    p, lengths, theta, work
        As :func:`_module_derivatives_core`.
    first : array, shape (2, 3, 3)
        Scratch for ``dOt/dl`` and ``omega``.
    dg, dh : array, shape (3, 3, 3)
        Scratch for the first derivatives of the middle joints.
    d2top, domega : array, shape (3, 3, 3)
        Outputs ``d^2 Ot / dl_a dl_b`` and ``d omega_b / dl_a``, indexed ``(a, coord, b)``.
    d2g, d2h : array, shape (3, 3, 3, 3)
        Outputs ``d^2 G_m / dl_a dl_b`` and ``d^2 H_m / dl_a dl_b``, ``(a, node, coord, b)``.

    Returns
    -------
    ok : bool
        False if the module is degenerate (outputs partial).
    """
    s = p[P_OFFSET]
    ok, wn, d = _module_derivatives_core(p, lengths, theta, work, first[0], first[1], dg, dh)
    if not ok:
        return False
    g, u, dd, du = work[W_G], work[W_VEC, 0], work[W_VEC, 1], work[W_DU]
    for a in range(3):
        for b in range(a, 3):  # symmetric in (a, b) but for the spin term of omega
            ok, t0, t1, t2 = _angle_curvature(work, a, b)
            if not ok:
                return False
            _node_curvature(p, work, (t0, t1, t2), a, b, d2g)
            d2u = _normal_curvature(work, wn, dg, d2g, a, b)
            d2d = 0.0  # d^2 (G_1 . U)
            for c in range(3):
                d2d += d2g[a, 0, c, b] * u[c] + dg[0, c, b] * du[c, a]
                d2d += dg[0, c, a] * du[c, b] + g[0, c] * d2u[c]
            spin = _cross((du[0, a], du[1, a], du[2, a]), (du[0, b], du[1, b], du[2, b]))
            tilt = _cross((u[0], u[1], u[2]), d2u)
            for c in range(3):
                d2top[a, c, b] = (
                    2.0 * d2d * u[c]
                    + 2.0 * dd[b] * du[c, a]
                    + 2.0 * dd[a] * du[c, b]
                    + (2.0 * d + s) * d2u[c]
                )
                d2top[b, c, a] = d2top[a, c, b]
                domega[a, c, b] = 2.0 * spin[c] + 2.0 * tilt[c]
                domega[b, c, a] = -2.0 * spin[c] + 2.0 * tilt[c]
                for m in range(3):
                    d2g[b, m, c, a] = d2g[a, m, c, b]
                    d2h[a, m, c, b] = d2g[a, m, c, b] + s * d2u[c]
                    d2h[b, m, c, a] = d2h[a, m, c, b]
    return True


@jit
def _chain_second_core(p, act, theta, d2top, domega, d2g, d2h):
    """:func:`_module_second_core` of every module into (n, ...) outputs (NaN where degenerate)."""
    work = np.empty((WORK_SLOTS, 3, 3))
    first = np.empty((2, 3, 3))
    dg, dh = np.empty((3, 3, 3)), np.empty((3, 3, 3))
    ok = True
    for i in range(act.shape[0]):
        if not _module_second_core(
            p, act[i], theta[i], work, first, dg, dh, d2top[i], domega[i], d2g[i], d2h[i]
        ):
            ok = False
            d2top[i], domega[i], d2g[i], d2h[i] = math.nan, math.nan, math.nan, math.nan
    return ok


@jit
def _fd_jacobians(p, lengths, theta, h, a, sign, work, buf):
    """Module Jacobians at ``lengths + sign h e_a``, Newton from ``theta``, into ``buf``.

    ``buf`` (4, 3, 3, 3): ``buf[0, 0]`` dOt/dl, ``buf[0, 1]`` omega, ``buf[1]`` dG,
    ``buf[2]`` dH; ``buf[3, 0]`` holds the shifted lengths and ``buf[3, 1]`` the angles.
    """
    shifted, angles = buf[3, 0, 0], buf[3, 1, 0]
    for k in range(3):
        shifted[k] = lengths[k] + sign * h if k == a else lengths[k]
        angles[k] = theta[k]
    if not _assemblable(shifted) or not _module_newton_core(p, shifted, angles):
        return False
    ok, _, _ = _module_derivatives_core(
        p, shifted, angles, work, buf[0, 0], buf[0, 1], buf[1], buf[2]
    )
    return ok


@jit
def _chain_second_fd_core(p, act, theta, h, d2top, domega, d2g, d2h):
    """Central differences (step ``h``) of the module Jacobians, as ``ChainModel.local_second``.

    Outputs as :func:`_chain_second_core`. Returns False if a shifted module
    cannot be re-solved by Newton from ``theta`` on the assembly branch.
    """
    work = np.empty((WORK_SLOTS, 3, 3))
    plus, minus = np.empty((4, 3, 3, 3)), np.empty((4, 3, 3, 3))
    for i in range(act.shape[0]):
        for a in range(3):
            if not _fd_jacobians(p, act[i], theta[i], h, a, 1.0, work, plus):
                return False
            if not _fd_jacobians(p, act[i], theta[i], h, a, -1.0, work, minus):
                return False
            for c in range(3):
                for b in range(3):
                    d2top[i, a, c, b] = (plus[0, 0, c, b] - minus[0, 0, c, b]) / (2 * h)
                    domega[i, a, c, b] = (plus[0, 1, c, b] - minus[0, 1, c, b]) / (2 * h)
                    for m in range(3):
                        d2g[i, a, m, c, b] = (plus[1, m, c, b] - minus[1, m, c, b]) / (2 * h)
                        d2h[i, a, m, c, b] = (plus[2, m, c, b] - minus[2, m, c, b]) / (2 * h)
    return True


# ----------------------------------------------------------------------------- typed wrappers


def _chain_array(value: ArrayLike, name: str) -> np.ndarray:
    """A contiguous float64 (n, 3) copy-if-needed of ``value``."""
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (n, 3) with n >= 1, got {arr.shape}")
    return arr


def _matching_angles(value: ArrayLike, lengths: np.ndarray, name: str) -> np.ndarray:
    """:func:`_chain_array` of angles of the shape of ``lengths`` (kernels do not check bounds)."""
    angles = _chain_array(value, name)
    if angles.shape != lengths.shape:
        raise ValueError(f"{name}: expected shape {lengths.shape}, got {angles.shape}")
    return angles


def chain_state(
    geom: ModuleGeometry, act: ArrayLike, theta0: ArrayLike | None = None
) -> ChainState | None:
    """Forward kinematics and every joint of one configuration, compiled.

    Parameters
    ----------
    geom : ModuleGeometry
    act : array, shape (n, 3)
        Actuator lengths (length units of ``geom``).
    theta0 : array, shape (n, 3), optional
        Face angles (rad) to start each module's Newton from (non-finite entries
        start at ``arccos(-1/3)``, as the kernels); default the symmetric module of
        the module's mean length, as :func:`vgt.chain.chain_fk`.

    Returns
    -------
    ChainState or None
        None if some module's lengths are not positive or break the triangle
        inequality, or Newton does not reach the assembly branch: use
        :func:`vgt.chain.chain_fk` then (continuation, or the error).
    """
    lengths = _chain_array(act, "act")
    symmetric = theta0 is None
    start = lengths if theta0 is None else _matching_angles(theta0, lengths, "theta0")
    n = lengths.shape[0]
    theta, nodes = np.empty((n, 3)), np.empty((n, 3))
    rots, parent = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    points = np.empty((9 * n + 3, 3))
    ok, residual = _chain_state_core(
        geometry_params(geom).packed, lengths, start, symmetric, theta, nodes, rots, parent, points
    )
    if not ok:
        return None
    return ChainState(theta, nodes, rots, parent, points, float(residual))


def chain_derivatives(
    geom: ModuleGeometry, act: ArrayLike, theta: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every module's pose derivatives w.r.t. its actuators, local frames, compiled.

    The fields ``top, omega, middle, offset`` of :func:`vgt.module.pose_derivatives`.

    Parameters
    ----------
    geom : ModuleGeometry
    act : array, shape (n, 3)
        Actuator lengths.
    theta : array, shape (n, 3)
        The matching face angles (rad), e.g. ``chain_state(...).theta``.

    Returns
    -------
    dtop : array, shape (n, 3, 3)
        ``dOt_i / dl_k`` (coord, k), length per length.
    omega : array, shape (n, 3, 3)
        Top frame's angular velocity per unit actuator rate (coord, k), rad per length.
    dg, dh : array, shape (n, 3, 3, 3)
        ``dG_m / dl_k`` and ``dH_m / dl_k`` (node, coord, k).

    A module whose closure Jacobian or middle plane is degenerate gets NaN.
    """
    lengths = _chain_array(act, "act")
    angles = _matching_angles(theta, lengths, "theta")
    n = lengths.shape[0]
    dtop, omega = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    dg, dh = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    _chain_derivatives_core(geometry_params(geom).packed, lengths, angles, dtop, omega, dg, dh)
    return dtop, omega, dg, dh


def chain_second(
    geom: ModuleGeometry, act: ArrayLike, theta: ArrayLike, h: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Every module's second pose derivatives w.r.t. its actuators, local frames, compiled.

    The quantities of ``vgt.planning.physical.chain_model.ChainModel.local_second``
    (its return values and the ``d2g``, ``d2h`` it stores), in its axis layout.

    Parameters
    ----------
    geom : ModuleGeometry
    act, theta : array, shape (n, 3)
        Actuator lengths and the matching face angles (rad).
    h : float, optional
        None (default): exact derivatives. A step ``h > 0`` (length units):
        central differences of the analytic module Jacobians, each shifted
        module re-solved by Newton from ``theta``, as ``local_second``.

    Returns
    -------
    d2top, domega : array, shape (n, 3, 3, 3)
        ``d^2 Ot_i / dl_a dl_b`` and ``d omega_b / dl_a``, indexed ``(i, a, coord, b)``.
    d2g, d2h : array, shape (n, 3, 3, 3, 3)
        ``d^2 G_m / dl_a dl_b`` and ``d^2 H_m / dl_a dl_b``, ``(i, a, node, coord, b)``.
    None
        With ``h``, if a shifted module cannot be re-solved on the assembly
        branch (use ``local_second`` then). Exact derivatives are NaN for a
        degenerate module instead.
    """
    if h is not None and not h > 0:
        raise ValueError(f"h: expected a step > 0 or None, got {h}")
    lengths = _chain_array(act, "act")
    angles = _matching_angles(theta, lengths, "theta")
    n = lengths.shape[0]
    d2top, domega = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3, 3))
    d2g, d2h = np.empty((n, 3, 3, 3, 3)), np.empty((n, 3, 3, 3, 3))
    p = geometry_params(geom).packed
    if h is None:
        _chain_second_core(p, lengths, angles, d2top, domega, d2g, d2h)
    elif not _chain_second_fd_core(p, lengths, angles, float(h), d2top, domega, d2g, d2h):
        return None
    return d2top, domega, d2g, d2h
